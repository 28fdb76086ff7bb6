//! A whole recording in memory: every decoded message, grouped by kind, in
//! recording order, checked for the sizes the header implies.
//!
//! A run often lives in two files: the producer's recording (header, force
//! frames, drying stats, throat data) and the consumer's output (header,
//! stats, bond breaks, equilibrium, snapshots, summary; it does not repeat
//! the force frames). [`Recording::open_all`] merges such files: the
//! headers must describe the same run, and each kind of record is taken
//! from the first file that has any.

use std::path::{Path, PathBuf};

use protocol::transport::McapSource;
use protocol::*;

use crate::lattice::Lattice;
use crate::{InspectError, Result};

#[derive(Debug, Clone)]
pub struct Recording {
    /// The file(s) read, for messages.
    pub name: String,
    pub header: RecordingHeader,
    pub lattice: Lattice,
    pub throat_geometry: Option<ThroatGeometry>,
    pub forces: Vec<ForceFrame>,
    pub stats: Vec<DryingStats>,
    pub throats: Vec<ThroatSaturations>,
    pub breaks: Vec<BondBreak>,
    pub equilibrium: Vec<EquilibriumReport>,
    pub snapshots: Vec<ContactForceSnapshot>,
    pub crack_counts: Vec<FrameCrackCounts>,
    pub drying_end: Option<DryingEnd>,
    pub summary: Option<RunSummary>,
}

impl Recording {
    /// Reads one MCAP file (messages on topics this build does not know are
    /// skipped, as the protocol reader does).
    pub fn open(path: &Path) -> Result<Self> {
        let name = path.display().to_string();
        let mut source = McapSource::open_file(path)?;
        let mut msgs = Vec::new();
        while let Some(m) = source.next_message() {
            msgs.push(m?);
        }
        Self::from_messages(&name, msgs)
    }

    /// [`Recording::open`] of a recording that may stop short (killed
    /// writer, full disk): every complete message before the cut, and the
    /// error that reported the cut (`None` for a complete file). Any other
    /// error (damage, a missing header) is still an error.
    pub fn open_prefix(path: &Path) -> Result<(Self, Option<ProtocolError>)> {
        let name = path.display().to_string();
        let mut source = McapSource::open_file(path)?;
        let mut msgs = Vec::new();
        let mut cut = None;
        while let Some(m) = source.next_message() {
            match m {
                Ok(m) => msgs.push(m),
                Err(e @ ProtocolError::Truncated { .. }) => {
                    cut = Some(e);
                    break;
                }
                Err(e) => return Err(e.into()),
            }
        }
        match (Self::from_messages(&name, msgs), cut) {
            (Ok(rec), cut) => Ok((rec, cut)),
            // Cut before the header was complete: the cut is the news.
            (Err(_), Some(cut)) => Err(cut.into()),
            (Err(e), None) => Err(e),
        }
    }

    /// Reads and merges several files of one run (see the module doc).
    pub fn open_all(paths: &[PathBuf]) -> Result<Self> {
        let (first, rest) = paths
            .split_first()
            .ok_or_else(|| InspectError::Usage("no recording given".into()))?;
        let mut rec = Self::open(first)?;
        for p in rest {
            rec = rec.merge(Self::open(p)?)?;
        }
        Ok(rec)
    }

    /// Builds a recording from decoded messages; `name` appears in errors.
    pub fn from_messages(name: &str, msgs: impl IntoIterator<Item = Message>) -> Result<Self> {
        let mut header = None;
        let mut b = Parts::default();
        for m in msgs {
            match m {
                Message::Header(h) => {
                    if header.is_some() {
                        return Err(InspectError::recording(
                            name,
                            "a second /pnm/header in one recording",
                        ));
                    }
                    header = Some(h);
                }
                Message::ThroatGeometry(g) => {
                    if b.throat_geometry.is_some() {
                        return Err(InspectError::recording(
                            name,
                            "a second /pnm/throat_geometry in one recording",
                        ));
                    }
                    b.throat_geometry = Some(g);
                }
                Message::Forces(f) => b.forces.push(f),
                Message::Stats(s) => b.stats.push(s),
                Message::Throats(t) => b.throats.push(t),
                Message::BondBreak(x) => b.breaks.push(x),
                Message::Equilibrium(e) => b.equilibrium.push(e),
                Message::ContactForces(c) => b.snapshots.push(c),
                Message::CrackCounts(c) => b.crack_counts.push(c),
                Message::DryingEnd(e) => b.drying_end = Some(e),
                Message::Summary(s) => b.summary = Some(s),
            }
        }
        let header = header.ok_or_else(|| {
            InspectError::recording(name, "no /pnm/header message: not a recording of a run")
        })?;
        let lattice = Lattice::from_header(&header, name)?;
        let mut rec = Recording {
            name: name.into(),
            header,
            lattice,
            throat_geometry: b.throat_geometry,
            forces: b.forces,
            stats: b.stats,
            throats: b.throats,
            breaks: b.breaks,
            equilibrium: b.equilibrium,
            snapshots: b.snapshots,
            crack_counts: b.crack_counts,
            drying_end: b.drying_end,
            summary: b.summary,
        };
        rec.forces.sort_by_key(|f| f.seq);
        rec.stats.sort_by_key(|s| s.seq);
        rec.throats.sort_by_key(|t| t.seq);
        rec.breaks.sort_by_key(|x| x.frame_seq);
        rec.equilibrium.sort_by_key(|e| e.frame_seq);
        rec.snapshots.sort_by_key(|s| s.frame_seq);
        rec.crack_counts.sort_by_key(|c| c.frame_seq);
        rec.check()?;
        Ok(rec)
    }

    /// Adds what `other` (another file of the same run) has and `self` lacks.
    pub fn merge(mut self, other: Recording) -> Result<Self> {
        let (a, b) = (&self.header, &other.header);
        let same = a.lattice == b.lattice
            && a.particle_radius_m == b.particle_radius_m
            && a.seed == b.seed
            && a.throat_count == b.throat_count
            && a.scene_toml == b.scene_toml;
        if !same {
            return Err(InspectError::recording(
                &other.name,
                format!(
                    "not the same run as {}: lattice {:?} vs {:?}, R {} vs {} m, seed {} vs {}, \
                     or the scenes differ",
                    self.name,
                    b.lattice,
                    a.lattice,
                    b.particle_radius_m,
                    a.particle_radius_m,
                    b.seed,
                    a.seed
                ),
            ));
        }
        fn take<T>(mine: &mut Vec<T>, theirs: Vec<T>) {
            if mine.is_empty() {
                *mine = theirs;
            }
        }
        if self.throat_geometry.is_none() {
            self.throat_geometry = other.throat_geometry;
        }
        take(&mut self.forces, other.forces);
        take(&mut self.stats, other.stats);
        take(&mut self.throats, other.throats);
        take(&mut self.breaks, other.breaks);
        take(&mut self.equilibrium, other.equilibrium);
        take(&mut self.snapshots, other.snapshots);
        take(&mut self.crack_counts, other.crack_counts);
        if self.drying_end.is_none() {
            self.drying_end = other.drying_end;
        }
        if self.summary.is_none() {
            self.summary = other.summary;
        }
        self.name = format!("{} + {}", self.name, other.name);
        self.check()?;
        Ok(self)
    }

    /// Throats in the recording's geometry (0 without one).
    pub fn throat_count(&self) -> usize {
        self.throat_geometry.as_ref().map_or(0, ThroatGeometry::len)
    }

    /// Sizes every message must have for this lattice and network.
    fn check(&self) -> Result<()> {
        let n = self.lattice.particle_count;
        let bonds = self.lattice.bond_count();
        let bad = |reason: String| Err(InspectError::recording(&self.name, reason));
        for f in &self.forces {
            match &f.forces {
                ForceUpdate::Keyframe { force_n } if force_n.len() != n => {
                    return bad(format!(
                        "/pnm/forces frame {}: keyframe has {} forces for {n} particles",
                        f.seq,
                        force_n.len()
                    ));
                }
                ForceUpdate::Sparse { particle, force_n } => {
                    if particle.len() != force_n.len() {
                        return bad(format!(
                            "/pnm/forces frame {}: {} particle ids but {} forces",
                            f.seq,
                            particle.len(),
                            force_n.len()
                        ));
                    }
                    if let Some(p) = particle.iter().find(|&&p| p as usize >= n) {
                        return bad(format!(
                            "/pnm/forces frame {}: particle {p} does not exist ({n} particles)",
                            f.seq
                        ));
                    }
                }
                _ => {}
            }
        }
        for s in &self.snapshots {
            let lens = [
                s.normal_force_n.len(),
                s.shear_force_n.len(),
                s.broken.len(),
            ];
            if lens.iter().any(|&l| l != bonds) || s.displacement_m.len() != n {
                return bad(format!(
                    "/dem/contact_forces frame {}: {:?} bond values and {} displacements \
                     for {bonds} bonds and {n} particles",
                    s.frame_seq,
                    lens,
                    s.displacement_m.len()
                ));
            }
        }
        for x in &self.breaks {
            if x.bond as usize >= bonds || x.particles.iter().any(|&p| p as usize >= n) {
                return bad(format!(
                    "/dem/bond_breaks frame {}: bond {} / particles {:?} do not exist \
                     ({bonds} bonds, {n} particles)",
                    x.frame_seq, x.bond, x.particles
                ));
            }
        }
        if let Some(g) = &self.throat_geometry {
            let t = g.len();
            if g.axis.len() != t || g.radius_m.len() != t || g.surface.len() != t {
                return bad(format!(
                    "/pnm/throat_geometry: {} centres, {} axes, {} radii, {} surface flags",
                    t,
                    g.axis.len(),
                    g.radius_m.len(),
                    g.surface.len()
                ));
            }
            if let Some(i) = g.axis.iter().position(|&a| a > 2) {
                return bad(format!(
                    "/pnm/throat_geometry: throat {i} has axis {} (0, 1 or 2 expected)",
                    g.axis[i]
                ));
            }
            if t != self.header.throat_count as usize {
                return bad(format!(
                    "/pnm/throat_geometry has {t} throats but the header says throat_count = {}",
                    self.header.throat_count
                ));
            }
            for s in &self.throats {
                if s.saturation.len() != t {
                    return bad(format!(
                        "/pnm/throats frame {}: {} saturations for {t} throats",
                        s.seq,
                        s.saturation.len()
                    ));
                }
            }
        }
        Ok(())
    }
}

#[derive(Default)]
struct Parts {
    throat_geometry: Option<ThroatGeometry>,
    forces: Vec<ForceFrame>,
    stats: Vec<DryingStats>,
    throats: Vec<ThroatSaturations>,
    breaks: Vec<BondBreak>,
    equilibrium: Vec<EquilibriumReport>,
    snapshots: Vec<ContactForceSnapshot>,
    crack_counts: Vec<FrameCrackCounts>,
    drying_end: Option<DryingEnd>,
    summary: Option<RunSummary>,
}
