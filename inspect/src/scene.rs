//! The Foxglove 3-D scene of a recording: a copy of the recording with an
//! added `/viz/scene` topic of `foxglove.SceneUpdate` (JSON) at every
//! `every`-th frame (and the last).
//!
//! Each update replaces five entities (ids below) in the frame `world`,
//! stamped with the frame's log time (drying time, see [`protocol::time`]):
//! - `particles`: spheres at reference position + displacement of the
//!   latest /dem/contact_forces snapshot at or before the frame;
//! - `throats` (with throat data): cylinders one pore length long through
//!   each throat centre along its axis, blended from grey (empty,
//!   translucent) to blue (full) by saturation;
//! - `capillary_forces`: arrows from each particle centre along its force
//!   (rebuilt from /pnm/forces keyframes and sparse updates), the largest
//!   force of the exported frames one lattice spacing long; forces below
//!   1e-3 of that are not drawn;
//! - `cracks`: discs (thin cylinders across the bond) at every bond break
//!   so far, magenta for normal cracks, yellow for shear cracks;
//! - `contact_forces`: cylinders along intact bonds of the latest
//!   snapshot, green in compression and red in tension, diameter ∝ |F_n|
//!   (the largest of all snapshots 0.3 spacing thick; below 1e-2 of it not drawn).
//!
//! Foxglove's 3-D panel works in metres and clips objects far below a
//! millimetre, so scene coordinates are SI positions divided by
//! `metres_per_unit` (default: one lattice spacing 2R per scene metre);
//! the value is in every update's `particles` metadata. Every entity is in
//! the one frame `world`, the root of the scene, so no
//! `foxglove.FrameTransform` is needed.
//!
//! The copy keeps every channel (schema, encoding, metadata) and message
//! (log and publish time) of the input except an existing `/viz/scene`,
//! which is replaced; messages are renumbered 0, 1, 2, … in file order as
//! [`protocol`] writers do, so the protocol reader still reads the copy.

use std::collections::HashMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;
use nalgebra as na;
use protocol::CrackKind;
use protocol::output::{End, PendingFile};

use crate::foxglove::*;
use crate::raw;
use crate::recording::Recording;
use crate::timeline::{self, ForceReplay};
use crate::{InspectError, Result};

/// Topic of the scene updates.
pub const SCENE_TOPIC: &str = "/viz/scene";
/// Frame every entity is in.
pub const WORLD_FRAME: &str = "world";

const PARTICLE: Color = Color::rgba(0.72, 0.72, 0.75, 0.35);
const GAS: Color = Color::rgba(0.8, 0.8, 0.8, 0.12);
const LIQUID: Color = Color::rgba(0.13, 0.4, 0.85, 0.9);
const FORCE: Color = Color::rgba(1.0, 0.55, 0.0, 1.0);
const NORMAL_CRACK: Color = Color::rgba(0.85, 0.1, 0.85, 1.0);
const SHEAR_CRACK: Color = Color::rgba(1.0, 0.85, 0.0, 1.0);
const COMPRESSION: Color = Color::rgba(0.1, 0.75, 0.2, 0.9);
const TENSION: Color = Color::rgba(0.9, 0.1, 0.1, 0.9);

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SceneOptions {
    /// Every how many frames an update is written (the last frame always).
    pub every: usize,
    /// Metres per scene unit; `None` = one lattice spacing.
    pub metres_per_unit: Option<f64>,
}

impl Default for SceneOptions {
    fn default() -> Self {
        Self {
            every: 10,
            metres_per_unit: None,
        }
    }
}

/// One scene update with the log time it is written at.
#[derive(Debug, Clone)]
pub struct TimedUpdate {
    pub log_time_ns: u64,
    pub frame_seq: u64,
    pub update: SceneUpdate,
}

/// The scene updates of `rec`.
pub fn build_updates(rec: &Recording, opts: &SceneOptions) -> Result<Vec<TimedUpdate>> {
    let l = &rec.lattice;
    let spacing = l.spacing_m();
    let unit = opts.metres_per_unit.unwrap_or(spacing);
    if !(unit.is_finite() && unit > 0.0) {
        return Err(InspectError::Usage(format!(
            "metres per scene unit must be a positive length, not {unit}"
        )));
    }
    let s = |v: na::Vector3<f64>| -> [f64; 3] { (v / unit).into() };
    let a = spacing / unit;
    let frames = timeline::frames(rec);
    let selected = timeline::decimate(frames.len(), opts.every);
    let n = l.particle_count;
    let bonds = l.bonds();

    // Scales shared by all updates, so sizes compare across time.
    let mut forces = ForceReplay::new(rec);
    let mut force_states = Vec::with_capacity(selected.len());
    let mut f_max: f64 = 0.0;
    for &i in &selected {
        let f = forces.advance_to(frames[i].seq)?.to_vec();
        f_max = f
            .iter()
            .map(|&v| na::Vector3::from(v).norm())
            .filter(|m| m.is_finite())
            .fold(f_max, f64::max);
        force_states.push(f);
    }
    let fn_max = rec
        .snapshots
        .iter()
        .flat_map(|s| s.normal_force_n.iter())
        .map(|v| v.abs())
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let r_mean = rec.throat_geometry.as_ref().map_or(1.0, |g| {
        g.radius_m.iter().sum::<f64>() / g.len().max(1) as f64
    });

    let mut out = Vec::with_capacity(selected.len());
    for (&i, force) in selected.iter().zip(&force_states) {
        let f = &frames[i];
        let log_time_ns = protocol::time::log_time_ns(f.time_s);
        let ts = Time::from_ns(log_time_ns);
        let snap = timeline::latest_at(&rec.snapshots, f.seq, |s| s.frame_seq);
        let pos: Vec<na::Vector3<f64>> = (0..n)
            .map(|p| {
                let x = na::Vector3::from(l.position_m(p));
                snap.map_or(x, |s| x + na::Vector3::from(s.displacement_m[p]))
            })
            .collect();
        check_finite(
            rec,
            f.seq,
            "particle positions",
            pos.iter().flat_map(|x| x.iter()),
        )?;

        let mut particles = SceneEntity::new("particles", WORLD_FRAME, ts)
            .with_metadata("frame_seq", f.seq)
            .with_metadata("time_s", f.time_s)
            .with_metadata("network_saturation", f.saturation)
            .with_metadata("metres_per_unit", unit)
            .with_metadata(
                "snapshot_frame",
                snap.map_or("none".to_string(), |s| s.frame_seq.to_string()),
            );
        particles.spheres = pos
            .iter()
            .map(|&p| SpherePrimitive {
                pose: Pose::at(s(p)),
                size: Vector3::uniform(0.95 * a),
                color: PARTICLE,
            })
            .collect();

        let mut throats = SceneEntity::new("throats", WORLD_FRAME, ts);
        if let Some(g) = &rec.throat_geometry
            && let Some(st) = timeline::latest_at(&rec.throats, f.seq, |t| t.seq)
        {
            throats = throats.with_metadata("throats_frame", st.seq);
            let len = rec.header.pore_length_m / unit;
            for t in 0..g.len() {
                let mut dir = [0.0; 3];
                dir[g.axis[t] as usize] = 1.0;
                let d = (0.3 * a * g.radius_m[t] / r_mean).clamp(0.1 * a, 0.5 * a);
                let sat = f64::from(st.saturation[t]);
                check_finite(
                    rec,
                    f.seq,
                    "throat geometry",
                    g.centre_m[t].iter().chain([&d, &sat]),
                )?;
                throats.cylinders.push(CylinderPrimitive::new(
                    s(g.centre_m[t].into()),
                    dir,
                    d,
                    len,
                    GAS.blend(LIQUID, sat),
                ));
            }
        }

        let mut arrows = SceneEntity::new("capillary_forces", WORLD_FRAME, ts)
            .with_metadata("largest_force_n", f_max);
        if f_max > 0.0 {
            for (p, v) in force.iter().enumerate() {
                let m = na::Vector3::from(*v).norm();
                if !(m.is_finite() && m >= 1e-3 * f_max) {
                    continue;
                }
                let len = a * m / f_max;
                arrows.arrows.push(ArrowPrimitive {
                    pose: Pose::x_along(s(pos[p]), *v),
                    shaft_length: 0.7 * len,
                    shaft_diameter: 0.06 * a,
                    head_length: 0.3 * len,
                    head_diameter: 0.15 * a,
                    color: FORCE,
                });
            }
        }

        let mut cracks = SceneEntity::new("cracks", WORLD_FRAME, ts);
        for b in timeline::breaks_up_to(&rec.breaks, f.seq) {
            check_finite(rec, f.seq, "bond break position", b.position_m.iter())?;
            let mut dir = [0.0; 3];
            dir[l.axis_of_bond(b.bond as usize).unwrap_or(2) as usize] = 1.0;
            let color = match b.kind {
                CrackKind::Normal => NORMAL_CRACK,
                CrackKind::Shear => SHEAR_CRACK,
            };
            cracks.cylinders.push(CylinderPrimitive::new(
                s(b.position_m.into()),
                dir,
                0.9 * a,
                0.06 * a,
                color,
            ));
        }

        let mut contacts = SceneEntity::new("contact_forces", WORLD_FRAME, ts)
            .with_metadata("largest_normal_force_n", fn_max);
        if let Some(snap) = snap
            && fn_max > 0.0
        {
            contacts = contacts.with_metadata("snapshot_frame", snap.frame_seq);
            for (id, b) in bonds.iter().enumerate() {
                let fn_ = snap.normal_force_n[id];
                let visible = fn_.is_finite() && fn_.abs() >= 1e-2 * fn_max;
                if snap.broken[id] || !visible {
                    continue;
                }
                let (p, q) = (pos[b.particles[0] as usize], pos[b.particles[1] as usize]);
                let dir = q - p;
                contacts.cylinders.push(CylinderPrimitive::new(
                    s((p + q) * 0.5),
                    dir.into(),
                    0.3 * a * fn_.abs() / fn_max,
                    dir.norm() / unit,
                    if fn_ > 0.0 { COMPRESSION } else { TENSION },
                ));
            }
        }

        out.push(TimedUpdate {
            log_time_ns,
            frame_seq: f.seq,
            update: SceneUpdate {
                deletions: Vec::new(),
                entities: vec![particles, throats, arrows, cracks, contacts],
            },
        });
    }
    Ok(out)
}

fn check_finite<'a>(
    rec: &Recording,
    seq: u64,
    what: &str,
    mut values: impl Iterator<Item = &'a f64>,
) -> Result<()> {
    match values.find(|v| !v.is_finite()) {
        Some(v) => Err(InspectError::recording(
            &rec.name,
            format!("frame {seq}: {what} contain {v}, which a scene cannot draw"),
        )),
        None => Ok(()),
    }
}

/// What [`write_scene_copy`] wrote.
#[derive(Debug, Clone)]
pub struct SceneReport {
    pub output: PathBuf,
    pub copied: u64,
    /// Messages of an earlier `/viz/scene` left out of the copy.
    pub replaced: u64,
    pub updates: usize,
}

/// Copies `input` to `output` and adds the scene; `also` are further files
/// of the same run whose content the scene may use (e.g. the producer's
/// recording next to the consumer's output) but which are not copied.
/// An `output` that is `input` or one of `also` (same file, however the
/// path is spelled or linked) is refused before anything is read; the
/// output appears under its name only once complete.
pub fn write_scene_copy(
    input: &Path,
    also: &[PathBuf],
    output: &Path,
    opts: &SceneOptions,
) -> Result<SceneReport> {
    let inputs: Vec<End> = std::iter::once(input)
        .chain(also.iter().map(PathBuf::as_path))
        .map(End::Path)
        .collect();
    protocol::output::refuse_inputs_as_outputs(&inputs, &[End::Path(output)])?;
    let mut paths = vec![input.to_path_buf()];
    paths.extend_from_slice(also);
    let rec = Recording::open_all(&paths)?;
    let updates = build_updates(&rec, opts)?;
    let bodies: Vec<(u64, Vec<u8>)> = updates
        .iter()
        .map(|u| {
            serde_json::to_vec(&u.update)
                .map(|b| (u.log_time_ns, b))
                .map_err(|e| InspectError::recording(&rec.name, format!("scene JSON: {e}")))
        })
        .collect::<Result<_>>()?;

    let mcap_err = |e: mcap::McapError| match e {
        mcap::McapError::Io(e) => InspectError::output(output, e),
        other => InspectError::output(output, std::io::Error::other(other)),
    };
    let (out_file, file) = PendingFile::create(output).map_err(InspectError::writing)?;
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .library(concat!(
            "pnm-inspect/",
            env!("CARGO_PKG_VERSION"),
            " (mcap-rs)"
        ))
        .create(BufWriter::with_capacity(1 << 20, file))
        .map_err(mcap_err)?;
    let scene_schema = w
        .add_schema(
            SCENE_UPDATE,
            SCHEMA_ENCODING,
            SCENE_UPDATE_SCHEMA.as_bytes(),
        )
        .map_err(mcap_err)?;
    let scene_channel = w
        .add_channel(
            scene_schema,
            SCENE_TOPIC,
            MESSAGE_ENCODING,
            &Default::default(),
        )
        .map_err(mcap_err)?;
    let mut channels: HashMap<u16, u16> = HashMap::new();
    let mut written: u64 = 0;
    let mut pending = bodies.iter().peekable();
    let (mut copied, mut replaced) = (0, 0);
    let mut write = |w: &mut mcap::Writer<BufWriter<File>>,
                     channel_id: u16,
                     log_time: u64,
                     publish_time: u64,
                     data: &[u8]| {
        let header = MessageHeader {
            channel_id,
            sequence: u32::try_from(written).unwrap_or(u32::MAX),
            log_time,
            publish_time,
        };
        written += 1;
        w.write_to_known_channel(&header, data)
    };
    raw::for_each_message(input, |m| {
        if m.channel.topic == SCENE_TOPIC {
            replaced += 1;
            return Ok(());
        }
        while let Some((t, body)) = pending.next_if(|(t, _)| *t < m.log_time) {
            write(&mut w, scene_channel, *t, *t, body).map_err(mcap_err)?;
        }
        let id = match channels.get(&m.channel.id) {
            Some(&id) => id,
            None => {
                let schema_id = match &m.channel.schema {
                    Some(s) => w
                        .add_schema(&s.name, &s.encoding, &s.data)
                        .map_err(mcap_err)?,
                    None => 0,
                };
                let id = w
                    .add_channel(
                        schema_id,
                        &m.channel.topic,
                        &m.channel.message_encoding,
                        &m.channel.metadata,
                    )
                    .map_err(mcap_err)?;
                channels.insert(m.channel.id, id);
                id
            }
        };
        write(&mut w, id, m.log_time, m.publish_time, &m.data).map_err(mcap_err)?;
        copied += 1;
        Ok(())
    })?;
    for (t, body) in pending {
        write(&mut w, scene_channel, *t, *t, body).map_err(mcap_err)?;
    }
    w.finish().map_err(mcap_err)?;
    let mut inner = w.into_inner();
    std::io::Write::flush(&mut inner).map_err(|e| InspectError::output(output, e))?;
    drop(inner);
    out_file.commit().map_err(InspectError::writing)?;
    Ok(SceneReport {
        output: output.to_path_buf(),
        copied,
        replaced,
        updates: updates.len(),
    })
}
