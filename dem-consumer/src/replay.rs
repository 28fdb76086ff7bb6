//! Replaying one recording against one material set: rebuild the lattice
//! from the header, relax every frame, write the records.
//!
//! Output order (one MCAP timeline): the producer's header; then, as the
//! input goes, the producer's drying stats and end record passed through,
//! and for every force frame its `BondBreak`s as they happen, one
//! `EquilibriumReport`, one `FrameCrackCounts` and, when due, a
//! `ContactForceSnapshot` (frames whose `seq` is a multiple of
//! `outputs.snapshot_every_frames`, and the last frame if
//! `outputs.snapshot_last`); finally one `RunSummary` whose `status`
//! (complete, interrupted, or failed with the reason) is set where the run
//! stops. Whatever was computed before an error is written and the output
//! is finalised. When writing the output fails, the summary returned (not
//! the one written) says so.

use std::time::Instant;

use protocol::{
    BondBreak, ContactForceSnapshot, CrackCounts, DryingPeriod, EquilibriumReport, ForceFrame,
    FrameCrackCounts, Message, MessageSink, MessageSource, RecordingHeader, RunStatus, RunSummary,
};

use crate::bond_creation::create_in_saturated_equilibrium;
use crate::dem::Dem;
use crate::error::{DemError, InputError};
use crate::frame::{apply, lattice_from_header};
use crate::kernel::BreakEvent;
use crate::material::{BondCreation, EngineKind, MaterialSource};
use crate::relax::{Engine, Relaxation, StopRequest};

/// Turn a protocol source into the replay's input, stopping at the first error.
pub fn source_items(
    src: &mut dyn MessageSource,
) -> impl Iterator<Item = Result<Message, InputError>> + '_ {
    let mut failed = false;
    std::iter::from_fn(move || {
        if failed {
            return None;
        }
        match src.next_message()? {
            Ok(m) => Some(Ok(m)),
            Err(e) => {
                failed = true;
                Some(Err(e.into()))
            }
        }
    })
}

struct Running {
    dem: Dem,
    engine: Engine,
    frames: u64,
    steps: u64,
    first: CrackCounts,
    second: CrackCounts,
    last_seq: Option<u64>,
    last_time_s: f64,
    last_snapshot_seq: Option<u64>,
}

/// Replay `input` against `material` (an `Err` item ends the input and
/// becomes the run's status), writing to `sink`; returns the summary that
/// was written last. Never panics on bad input: errors end the run with a
/// status naming them.
pub fn replay(
    input: impl Iterator<Item = Result<Message, InputError>>,
    material: &MaterialSource,
    sink: &mut dyn MessageSink,
    threads: usize,
) -> RunSummary {
    replay_with(input, material, sink, threads, true)
}

/// [`replay`]; without `timing` the wall-clock fields of the summary
/// (`wall_time_s`, every `effects[].time_s`) are written as 0, so that the
/// same input gives a byte-identical output file.
pub fn replay_with(
    input: impl Iterator<Item = Result<Message, InputError>>,
    material: &MaterialSource,
    sink: &mut dyn MessageSink,
    threads: usize,
    timing: bool,
) -> RunSummary {
    let t0 = Instant::now();
    let mut run: Option<Running> = None;
    let mut status: Option<RunStatus> = None;
    let mut header_seen = false;
    for item in input {
        let msg = match item {
            Ok(m) => m,
            Err(e) => {
                status = Some(RunStatus::from(&e));
                break;
            }
        };
        let result: Result<(), DemError> = match msg {
            Message::Header(h) => {
                if header_seen {
                    Err(DemError::Recording(
                        "a second header in one recording".into(),
                    ))
                } else {
                    header_seen = true;
                    sink.write(&Message::Header(h.clone()))
                        .map_err(DemError::from)
                        .and_then(|()| start(&h, material, threads))
                        .map(|r| run = Some(r))
                }
            }
            Message::Forces(f) => match run.as_mut() {
                Some(r) => r.frame(&f, sink),
                None => Err(DemError::Recording(format!(
                    "force frame {} before the recording header",
                    f.seq
                ))),
            },
            // The drying side's records are copied so one output file tells the whole story.
            m @ (Message::Stats(_)
            | Message::DryingEnd(_)
            | Message::ThroatGeometry(_)
            | Message::Throats(_)) => sink.write(&m).map_err(DemError::from),
            // Mechanics records in the input (a re-fed output) are not ours
            // to repeat. Listed, not caught by `_`: a new topic must be
            // placed on one side or the other.
            Message::BondBreak(_)
            | Message::Equilibrium(_)
            | Message::ContactForces(_)
            | Message::CrackCounts(_)
            | Message::Summary(_) => Ok(()),
        };
        if let Err(e) = result {
            status = Some(RunStatus::from(&e));
            break;
        }
    }
    if status.is_none() && !header_seen {
        status = Some(RunStatus::Failed("the recording has no header".into()));
    }
    if status.is_none() && run.as_ref().is_some_and(|r| r.frames == 0) {
        status = Some(RunStatus::Failed(format!(
            "the recording has no force frames ({}): nothing to relax (a consumer's output, a \
             visualisation file, or a drying run with output.forces = false?)",
            protocol::topics::FORCES
        )));
    }
    let mut status = status.unwrap_or(RunStatus::Complete);
    if let Some(r) = run.as_mut()
        && r.dem.material.snapshot_last
        && r.last_seq.is_some()
        && r.last_snapshot_seq != r.last_seq
        && let Err(e) = r.snapshot(sink)
    {
        status = RunStatus::Failed(format!("{status}; output error: {e}"));
    }
    let mut summary = summary(run.as_ref(), material, &status, t0);
    if !timing {
        summary.wall_time_s = 0.0;
        for e in &mut summary.effects {
            e.time_s = 0.0;
        }
    }
    // A run whose output is lost (a full disk, a closed pipe) is not
    // complete: the summary returned says so, though the written one could
    // not.
    let wrote = sink.write(&Message::Summary(summary.clone()));
    let finished = sink.finish();
    if let Err(e) = wrote.and(finished) {
        summary.status = RunStatus::Failed(format!("{}; output error: {e}", summary.status));
    }
    summary
}

/// Memory a replay needs at least, per particle with the dynamic engine
/// (0.8 KiB measured, peak resident size, at 20×20×40 and 40×40×80) and
/// per particle^(4/3) with the static engine, whose sparse factorisation
/// fills in as a 3-D mesh does (2.2 KiB measured at 10×10×20 and
/// 20×20×40; 40×40×80 passed 19 GB). A header refused for these figures
/// could never have been replayed.
const MIN_BYTES_PER_PARTICLE_DYNAMIC: f64 = 512.0;
const MIN_BYTES_PER_PARTICLE_4_3_STATIC: f64 = 2048.0;

/// Refuses a header whose lattice could not be replayed in the memory this
/// process may use, before anything is allocated.
fn check_memory(h: &RecordingHeader, engine: EngineKind) -> Result<(), DemError> {
    let n: f64 = h.lattice.iter().map(|&p| f64::from(p)).product();
    let (need, engine_name) = match engine {
        EngineKind::Dynamic => (n * MIN_BYTES_PER_PARTICLE_DYNAMIC, "dynamic"),
        EngineKind::Static => (
            n.powf(4.0 / 3.0) * MIN_BYTES_PER_PARTICLE_4_3_STATIC,
            "static",
        ),
    };
    let [px, py, pz] = h.lattice;
    let what = format!("replaying a {px}×{py}×{pz} lattice with the {engine_name} engine");
    // `as` saturates: an absurd need stays absurd.
    protocol::input::check_memory(need as u64, &what)
        .map_err(|reason| DemError::Recording(format!("header: {reason}")))
}

fn start(h: &RecordingHeader, src: &MaterialSource, threads: usize) -> Result<Running, DemError> {
    if h.keyframe_interval == 0 {
        return Err(DemError::Recording(
            "header: keyframe_interval = 0: a keyframe interval is ≥ 1 (frame 0 and every \
             interval-th frame carry every particle's force)"
                .into(),
        ));
    }
    if !(h.force_scale_n.is_finite() && h.force_scale_n > 0.0) {
        return Err(DemError::Recording(format!(
            "header: force_scale_n = {} N: a force scale is finite and > 0",
            h.force_scale_n
        )));
    }
    let lattice = lattice_from_header(h)?;
    let material = src.resolve(h.particle_radius_m, h.force_scale_n)?;
    check_memory(h, material.engine)?;
    let mut engine = Engine::for_material(&material);
    engine.set_stop_request(StopRequest(protocol::interrupt::requested));
    let dem = Dem::new(lattice, material, threads)?;
    Ok(Running {
        dem,
        engine,
        frames: 0,
        steps: 0,
        first: CrackCounts::default(),
        second: CrackCounts::default(),
        last_seq: None,
        last_time_s: 0.0,
        last_snapshot_seq: None,
    })
}

impl Running {
    fn frame(&mut self, f: &ForceFrame, sink: &mut dyn MessageSink) -> Result<(), DemError> {
        if let Some(last) = self.last_seq
            && f.seq != last + 1
        {
            return Err(DemError::BadFrame {
                frame: f.seq,
                reason: format!("follows frame {last}: frames are missing or out of order"),
            });
        }
        if !(f.time_s.is_finite() && f.saturation.is_finite()) {
            return Err(DemError::BadFrame {
                frame: f.seq,
                reason: format!(
                    "time {} s / saturation {} is not finite",
                    f.time_s, f.saturation
                ),
            });
        }
        if f.time_s < 0.0 {
            return Err(DemError::BadFrame {
                frame: f.seq,
                reason: format!("time_s = {} s: drying time is ≥ 0", f.time_s),
            });
        }
        if self.last_seq.is_some() && f.time_s < self.last_time_s {
            return Err(DemError::BadFrame {
                frame: f.seq,
                reason: format!(
                    "time_s = {} s is before the previous frame's {} s: drying time never \
                     goes back",
                    f.time_s, self.last_time_s
                ),
            });
        }
        if !(0.0..=1.0).contains(&f.saturation) {
            return Err(DemError::BadFrame {
                frame: f.seq,
                reason: format!(
                    "saturation = {}: a saturation is within 0..=1",
                    f.saturation
                ),
            });
        }
        apply(f, &mut self.dem.particles.external_force_n)?;
        self.dem.external_forces_changed();
        let lattice = self.dem.lattice.clone();
        let radius = lattice.radius_m;
        let (first, second) = (&mut self.first, &mut self.second);
        let mut write_error = None;
        let mut on_break = |id: u32, b: &BreakEvent, step: u64| {
            let (d, p) = (b.dir as usize, b.slot as usize);
            let c = lattice.position_m(p);
            let mut pos = c;
            pos[d] += radius;
            for (x, m) in pos.iter_mut().zip(b.mean_displacement_m) {
                *x += m;
            }
            match f.period {
                DryingPeriod::First => first.add(b.kind),
                DryingPeriod::Second => second.add(b.kind),
            }
            let rec = BondBreak {
                bond: id,
                particles: lattice.bond_particles(d, p),
                kind: b.kind,
                frame_seq: f.seq,
                time_s: f.time_s,
                saturation: f.saturation,
                period: f.period,
                step_in_frame: step,
                position_m: pos,
                normal_stress_pa: b.normal_stress_pa,
                shear_stress_pa: b.shear_stress_pa,
            };
            if write_error.is_none()
                && let Err(e) = sink.write(&Message::BondBreak(rec))
            {
                write_error = Some(e);
            }
        };
        let out = if self.frames == 0
            && self.dem.material.bond_created == BondCreation::SaturatedEquilibrium
        {
            let made = create_in_saturated_equilibrium(&mut self.dem, &mut self.engine);
            if !made.converged && !made.interrupted && made.failure.is_none() {
                return Err(DemError::BadFrame {
                    frame: f.seq,
                    reason: format!(
                        "bonds cannot be made in the saturated equilibrium (bond.created = \
                         \"saturated_equilibrium\"): the {} engine left {} = {:e} after {} steps",
                        self.engine.name(),
                        made.balance.key(),
                        made.balance.value(),
                        made.steps
                    ),
                });
            }
            made
        } else {
            self.engine.relax(&mut self.dem, &mut on_break)
        };
        if let Some(e) = write_error {
            return Err(e.into());
        }
        if let Some(reason) = &out.failure {
            return Err(DemError::BadFrame {
                frame: f.seq,
                reason: format!("{} engine could not relax it: {reason}", self.engine.name()),
            });
        }
        if out.interrupted && !out.balance.value().is_finite() {
            // Stopped before the engine first measured its balance (the
            // dynamic engine starts from ∞): nothing to report for the
            // frame, and the run ends as interrupted, not as a numerical
            // failure.
            return Err(DemError::Interrupted(f.seq));
        }
        if !out.balance.value().is_finite() {
            // Never written: JSON has no NaN/∞, and a reader could not
            // tell it from a real value.
            return Err(DemError::BadFrame {
                frame: f.seq,
                reason: format!(
                    "{} engine returned a non-finite {} ({})",
                    self.engine.name(),
                    out.balance.key(),
                    out.balance.value()
                ),
            });
        }
        self.frames += 1;
        self.steps += out.steps;
        self.last_seq = Some(f.seq);
        self.last_time_s = f.time_s;
        sink.write(&Message::Equilibrium(EquilibriumReport {
            frame_seq: f.seq,
            time_s: f.time_s,
            saturation: f.saturation,
            steps: out.steps,
            balance: out.balance,
            converged: out.converged,
            kinetic_energy_j: out.kinetic_energy_j,
            max_displacement_m: out.max_displacement_m,
            bonds_broken: out.bonds_broken,
        }))?;
        if out.interrupted {
            // Reported above as an unconverged frame; nothing after it runs.
            return Err(DemError::Interrupted(f.seq));
        }
        let normal = self.first.normal + self.second.normal;
        let shear = self.first.shear + self.second.shear;
        sink.write(&Message::CrackCounts(FrameCrackCounts {
            frame_seq: f.seq,
            time_s: f.time_s,
            saturation: f.saturation,
            normal,
            shear,
            total: normal + shear,
        }))?;
        let every = self.dem.material.snapshot_every_frames;
        if every > 0 && f.seq.is_multiple_of(every) {
            self.snapshot(sink)?;
        }
        // The frame's records are complete: a run killed from here on keeps them.
        sink.checkpoint()?;
        Ok(())
    }

    fn snapshot(&mut self, sink: &mut dyn MessageSink) -> Result<(), DemError> {
        let t = Instant::now();
        let snap = snapshot_of(&self.dem, self.last_seq.unwrap_or(0), self.last_time_s);
        sink.write(&Message::ContactForces(snap))?;
        self.last_snapshot_seq = self.last_seq;
        let c = &mut self.dem.effects.snapshots;
        c.work += 1;
        c.time_s += t.elapsed().as_secs_f64();
        Ok(())
    }
}

/// Bond forces (by bond id) and particle displacements of the current state.
pub fn snapshot_of(dem: &Dem, frame_seq: u64, time_s: f64) -> ContactForceSnapshot {
    let l = &dem.lattice;
    let nb = l.bond_count();
    let mut normal = Vec::with_capacity(nb);
    let mut shear = Vec::with_capacity(nb);
    let mut broken = Vec::with_capacity(nb);
    let bonded = dem.material.bond.bonds();
    for id in 0..nb as u32 {
        let (d, p) = l.bond_slot(id).expect("dense bond ids");
        let (f_n, f_s) = dem.bond_force_components(d, p);
        normal.push(f_n);
        shear.push(f_s);
        broken.push(bonded && !dem.bonds.dirs[d].intact[p]);
    }
    ContactForceSnapshot {
        frame_seq,
        time_s,
        normal_force_n: normal,
        shear_force_n: shear,
        broken,
        displacement_m: dem.particles.displacement_m.clone(),
    }
}

fn summary(
    run: Option<&Running>,
    src: &MaterialSource,
    status: &RunStatus,
    t0: Instant,
) -> RunSummary {
    match run {
        Some(r) => {
            let bonds = r.dem.lattice.bond_count() as u64;
            let normal = r.first.normal + r.second.normal;
            let shear = r.first.shear + r.second.shear;
            RunSummary {
                material: r.dem.material.name.clone(),
                bonds_total: bonds,
                cracks_normal: normal,
                cracks_shear: shear,
                first_period: r.first,
                second_period: r.second,
                broken_fraction: if bonds > 0 {
                    (normal + shear) as f64 / bonds as f64
                } else {
                    0.0
                },
                frames: r.frames,
                dem_steps_total: r.steps,
                time_step_s: r.dem.time_step_s(),
                mass_scaling: r.dem.material.mass_scaling,
                wall_time_s: t0.elapsed().as_secs_f64(),
                effects: {
                    let mut e = r.dem.effects.to_protocol();
                    e.extend(r.engine.effect_counters());
                    e
                },
                status: status.clone(),
            }
        }
        None => RunSummary {
            material: src.name.clone(),
            bonds_total: 0,
            cracks_normal: 0,
            cracks_shear: 0,
            first_period: CrackCounts::default(),
            second_period: CrackCounts::default(),
            broken_fraction: 0.0,
            frames: 0,
            dem_steps_total: 0,
            time_step_s: 0.0,
            mass_scaling: 1.0,
            wall_time_s: t0.elapsed().as_secs_f64(),
            effects: Vec::new(),
            status: status.clone(),
        },
    }
}
