//! ParaView time series of a recording: `run.pvd` plus, per exported
//! frame, `particles_<seq>.vtp` (points), `bonds_<seq>.vtp` (lines) and,
//! with throat data, `throats_<seq>.vtp` (lines). The `.pvd` lists them as
//! parts 0, 1, 2 of each time step (ParaView shows a multiblock), at the
//! frame's drying time \[s\].
//!
//! Per frame:
//! - particles: reference position `2R·(i,j,k)`; `displacement_m` from the
//!   latest /dem/contact_forces snapshot at or before the frame (zero
//!   before the first, and `snapshot_frame` = -1 in the field data);
//!   `capillary_force_n` rebuilt from /pnm/forces keyframes and sparse
//!   updates (zero without force frames).
//! - bonds: `broken` (0/1), `kind` (0 intact, 1 normal crack, 2 shear
//!   crack, 3 broken in a snapshot with no break record), `normal_force_n`
//!   (positive = compression) and `shear_force_n` from the same snapshot
//!   (zero before the first), `axis` (0, 1, 2).
//! - throats: a segment of one pore length along the throat axis through
//!   its centre, with `saturation` from the latest /pnm/throats at or
//!   before the frame (frames before the first have no throat part),
//!   `radius_m`, `surface`, `axis`.
//!
//! Use "Warp By Vector" with `displacement_m` to see the deformation.

use std::path::{Path, PathBuf};

use protocol::CrackKind;

use crate::recording::Recording;
use crate::timeline::{self, ForceReplay};
use crate::vtk::{DataArray, PolyData, PvdEntry, Values, write_pvd, write_vtp};
use crate::{InspectError, Result};

/// What [`export`] wrote.
#[derive(Debug, Clone)]
pub struct ExportReport {
    pub pvd: PathBuf,
    pub frames: usize,
    pub files: usize,
}

/// Writes the time series of every `every`-th frame (and the last) into `dir`.
pub fn export(rec: &Recording, dir: &Path, every: usize) -> Result<ExportReport> {
    let frames = timeline::frames(rec);
    if frames.is_empty() {
        return Err(InspectError::recording(
            &rec.name,
            "no frames to export (no /pnm/forces, /pnm/stats, /dem/equilibrium or \
             /dem/crack_counts messages)",
        ));
    }
    std::fs::create_dir_all(dir).map_err(|e| InspectError::output(dir, e))?;
    let l = &rec.lattice;
    let n = l.particle_count;
    let bonds = l.bonds();
    let points: Vec<[f64; 3]> = (0..n).map(|p| l.position_m(p)).collect();
    let lines: Vec<[u32; 2]> = bonds.iter().map(|b| b.particles).collect();
    let axis: Vec<u8> = bonds.iter().map(|b| b.axis).collect();
    let mut forces = ForceReplay::new(rec);
    let mut entries = Vec::new();
    let selected = timeline::decimate(frames.len(), every);
    for &i in &selected {
        let f = &frames[i];
        let force = forces.advance_to(f.seq)?.to_vec();
        let snap = timeline::latest_at(&rec.snapshots, f.seq, |s| s.frame_seq);
        let field = vec![
            DataArray::scalars("TimeValue", Values::F64(vec![f.time_s])),
            DataArray::scalars("frame_seq", Values::F64(vec![f.seq as f64])),
            DataArray::scalars("network_saturation", Values::F64(vec![f.saturation])),
            DataArray::scalars(
                "snapshot_frame",
                Values::F64(vec![snap.map_or(-1.0, |s| s.frame_seq as f64)]),
            ),
        ];
        let displacement = snap.map_or_else(|| vec![[0.0; 3]; n], |s| s.displacement_m.clone());

        let particles = PolyData {
            points: points.clone(),
            verts: true,
            lines: Vec::new(),
            point_data: vec![
                DataArray::vectors("displacement_m", &displacement),
                DataArray::vectors("capillary_force_n", &force),
                DataArray::scalars("particle", Values::I32((0..n as i32).collect())),
            ],
            cell_data: Vec::new(),
            field_data: field.clone(),
        };

        let mut kind = vec![0i32; bonds.len()];
        if let Some(s) = snap {
            for (k, &b) in kind.iter_mut().zip(&s.broken) {
                if b {
                    *k = 3;
                }
            }
        }
        for b in timeline::breaks_up_to(&rec.breaks, f.seq) {
            kind[b.bond as usize] = match b.kind {
                CrackKind::Normal => 1,
                CrackKind::Shear => 2,
            };
        }
        let zeros = || vec![0.0; bonds.len()];
        let bond_data = PolyData {
            points: points.clone(),
            verts: false,
            lines: lines.clone(),
            point_data: vec![DataArray::vectors("displacement_m", &displacement)],
            cell_data: vec![
                DataArray::scalars(
                    "broken",
                    Values::U8(kind.iter().map(|&k| u8::from(k != 0)).collect()),
                ),
                DataArray::scalars("kind", Values::I32(kind)),
                DataArray::scalars(
                    "normal_force_n",
                    Values::F64(snap.map_or_else(zeros, |s| s.normal_force_n.clone())),
                ),
                DataArray::scalars(
                    "shear_force_n",
                    Values::F64(snap.map_or_else(zeros, |s| s.shear_force_n.clone())),
                ),
                DataArray::scalars("axis", Values::U8(axis.clone())),
            ],
            field_data: field.clone(),
        };

        let mut parts = vec![("particles", particles), ("bonds", bond_data)];
        if let Some(g) = &rec.throat_geometry
            && let Some(s) = timeline::latest_at(&rec.throats, f.seq, |t| t.seq)
        {
            let half = rec.header.pore_length_m / 2.0;
            let mut pts = Vec::with_capacity(2 * g.len());
            for t in 0..g.len() {
                let (mut a, mut b) = (g.centre_m[t], g.centre_m[t]);
                let ax = g.axis[t] as usize;
                a[ax] -= half;
                b[ax] += half;
                pts.push(a);
                pts.push(b);
            }
            parts.push((
                "throats",
                PolyData {
                    points: pts,
                    verts: false,
                    lines: (0..g.len() as u32).map(|t| [2 * t, 2 * t + 1]).collect(),
                    point_data: Vec::new(),
                    cell_data: vec![
                        DataArray::scalars(
                            "saturation",
                            Values::F64(s.saturation.iter().map(|&x| f64::from(x)).collect()),
                        ),
                        DataArray::scalars("radius_m", Values::F64(g.radius_m.clone())),
                        DataArray::scalars(
                            "surface",
                            Values::U8(g.surface.iter().map(|&x| u8::from(x)).collect()),
                        ),
                        DataArray::scalars("axis", Values::U8(g.axis.clone())),
                    ],
                    field_data: field,
                },
            ));
        }
        for (part, (name, data)) in parts.into_iter().enumerate() {
            let file = format!("{name}_{:06}.vtp", f.seq);
            write_vtp(&dir.join(&file), &data)?;
            entries.push(PvdEntry {
                time: f.time_s,
                part,
                name: name.into(),
                file,
            });
        }
    }
    let pvd = dir.join("run.pvd");
    write_pvd(&pvd, &entries)?;
    Ok(ExportReport {
        pvd,
        frames: selected.len(),
        files: entries.len(),
    })
}
