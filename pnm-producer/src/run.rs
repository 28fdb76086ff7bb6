//! A recording: header, frames as the [`Simulation`] steps from wet to dry,
//! and the end record with per-effect work counters, written to a sink.

use std::time::Instant;

use protocol::{
    DryingEnd, DryingPeriod, DryingStats, DryingStatus, EffectCounter, ForceFrame,
    INCIDENCE_CONVENTION, Message, MessageSink, PROTOCOL_VERSION, RecordingHeader, ThroatGeometry,
    ThroatSaturations,
};

use crate::error::Error;
use crate::frames::{ForceTracker, FramePolicy};
use crate::network::{Network, ThroatAxis};
use crate::regime::CLUSTER_LABELLING;
use crate::scene::{Scene, SolverKind};
use crate::simulation::Simulation;

/// Names of the drying-side effects reported in `DryingEnd.effects`.
pub const VAPOUR_SOLVE: &str = "vapour_solve";
pub const VAPOUR_RELAXATION: &str = "vapour_relaxation";
pub const FORCE_FRAMES: &str = "force_frames";
pub const THROAT_FRAMES: &str = "throat_frames";

/// What the loop reports after each event (the binary draws a progress bar).
#[derive(Debug, Clone)]
pub struct Progress {
    pub events: u64,
    pub time_s: f64,
    pub saturation: f64,
    pub normalised_rate: f64,
    pub period: DryingPeriod,
    pub frames: u64,
    pub vapour_solves: u64,
}

pub trait Observer {
    fn progress(&mut self, _p: &Progress) {}
    /// Polled once per event; true stops the run cleanly.
    fn stop_requested(&mut self) -> bool {
        false
    }
}

/// An observer that watches nothing.
#[derive(Debug, Default)]
pub struct Silent;
impl Observer for Silent {}

/// The simulation plus what is needed to write it out.
struct Recorder<'a> {
    scene: &'a Scene,
    sim: Simulation,
    forces: Option<ForceTracker>,
    policy: FramePolicy,
    frames: u64,
    /// Throat saturations written (values), for the effect counter.
    throat_values: u64,
}

/// Runs a scene to the dry state (or until the observer asks to stop),
/// writing the recording to `sink`; returns the end record, which is also
/// the last message. Bad input is refused before anything is written. If
/// the physics fails midway, the recording is still closed (end record
/// with the reason, sink finished) before the error is returned.
pub fn run(
    scene: &Scene,
    sink: &mut dyn MessageSink,
    observer: &mut dyn Observer,
) -> Result<DryingEnd, Error> {
    let wall = Instant::now();
    scene.validate()?;
    let sim = Simulation::new(scene)?;
    run_simulation(scene, sim, wall, sink, observer)
}

/// As [`run`] for a simulation already built from the validated `scene`
/// (e.g. with [`Simulation::with_regime`]); `wall` is when the run started.
pub fn run_simulation(
    scene: &Scene,
    sim: Simulation,
    wall: Instant,
    sink: &mut dyn MessageSink,
    observer: &mut dyn Observer,
) -> Result<DryingEnd, Error> {
    let scale = scene
        .forces
        .scale_n
        .unwrap_or_else(|| scene.default_force_scale_n(sim.net.mean_radius_m()));
    let forces = scene
        .output
        .forces
        .then(|| ForceTracker::new(&sim.net, &sim.phase, scale));
    let mut rec = Recorder {
        scene,
        policy: FramePolicy::new(&scene.frames),
        sim,
        forces,
        frames: 0,
        throat_values: 0,
    };
    sink.write(&Message::Header(rec.header(scale)))?;
    if scene.output.throats {
        sink.write(&Message::ThroatGeometry(throat_geometry(&rec.sim.net)))?;
    }
    match rec.drive(sink, observer) {
        Ok(status) => {
            let end = rec.end(status, wall.elapsed().as_secs_f64());
            sink.write(&Message::DryingEnd(end.clone()))?;
            sink.finish()?;
            Ok(end)
        }
        // The sink itself failed: nothing more can be written to it.
        Err(e @ Error::Protocol(_)) => Err(e),
        Err(e) => {
            let end = rec.end(
                DryingStatus::Stopped(format!("failed: {e}")),
                wall.elapsed().as_secs_f64(),
            );
            let _ = sink.write(&Message::DryingEnd(end));
            let _ = sink.finish();
            Err(e)
        }
    }
}

impl Recorder<'_> {
    fn header(&self, force_scale_n: f64) -> RecordingHeader {
        let n = &self.sim.net;
        RecordingHeader {
            protocol: PROTOCOL_VERSION,
            producer: format!("pnm-producer {}", env!("CARGO_PKG_VERSION")),
            units: "SI".into(),
            lattice: self.scene.lattice.particles,
            particle_radius_m: n.particle_radius_m,
            pore_length_m: n.pore_length_m,
            particle_count: n.particle_count() as u32,
            bond_count: n.bond_count() as u32,
            pore_node_count: n.cell_count as u32,
            throat_count: n.throat_count as u32,
            surface_throat_count: n.surface_throat_count() as u32,
            incidence_convention: INCIDENCE_CONVENTION.into(),
            force_scale_n,
            regime: self.scene.liquid.regime,
            seed: self.scene.network.seed,
            keyframe_interval: self.scene.frames.keyframe_interval,
            initial_liquid_mass_kg: self.sim.phase.initial_mass_kg,
            scene_toml: self.scene.to_toml(),
        }
    }

    /// Returns the final status (dry or interrupted).
    fn drive(
        &mut self,
        sink: &mut dyn MessageSink,
        observer: &mut dyn Observer,
    ) -> Result<DryingStatus, Error> {
        self.emit(sink)?;
        let mut emitted_now = true;
        while !self.sim.is_dry() {
            if observer.stop_requested() {
                if !emitted_now {
                    self.emit(sink)?;
                }
                return Ok(DryingStatus::Interrupted);
            }
            self.sim.step()?;
            if let Some(f) = self.forces.as_mut() {
                for &t in self.sim.touched() {
                    f.touch(t);
                }
                if self.policy.needs_forces_each_event() {
                    f.update(&self.sim.phase);
                }
            }
            let saturation = self.sim.saturation();
            let forces = &self.forces;
            emitted_now = self.sim.is_dry()
                || self.policy.due(saturation, || {
                    forces.as_ref().map_or(0.0, |f| f.max_change_n())
                });
            if emitted_now {
                self.emit(sink)?;
            }
            observer.progress(&Progress {
                events: self.sim.events(),
                time_s: self.sim.time_s(),
                saturation,
                normalised_rate: self.sim.normalised_rate(),
                period: self.sim.period(),
                frames: self.frames,
                vapour_solves: self.sim.vapour.solves,
            });
        }
        Ok(DryingStatus::Dry)
    }

    /// Writes one frame of the current state.
    fn emit(&mut self, sink: &mut dyn MessageSink) -> Result<(), Error> {
        let sim = &self.sim;
        let seq = self.frames;
        let saturation = sim.phase.saturation();
        let wet = sim.phase.wet_surface_throats as f64 / sim.net.surface_throat_count() as f64;
        if let Some(f) = self.forces.as_mut() {
            f.update(&sim.phase);
            let forces = f.emit(self.policy.is_keyframe(seq));
            sink.write(&Message::Forces(ForceFrame {
                seq,
                time_s: sim.time_s(),
                saturation,
                evaporation_rate_kg_s: sim.rate_kg_s(),
                normalised_rate: sim.normalised_rate(),
                surface_wet_fraction: wet,
                period: sim.period(),
                forces,
            }))?;
        }
        if self.scene.output.stats {
            sink.write(&Message::Stats(DryingStats {
                seq,
                time_s: sim.time_s(),
                saturation,
                evaporation_rate_kg_s: sim.rate_kg_s(),
                normalised_rate: sim.normalised_rate(),
                cluster_count: sim.cluster_count(),
                surface_wet_fraction: wet,
                period: sim.period(),
                events: sim.events(),
            }))?;
        }
        if self.scene.output.throats {
            let n = sim.net.throat_count;
            sink.write(&Message::Throats(ThroatSaturations {
                seq,
                time_s: sim.time_s(),
                saturation: (0..n).map(|t| sim.phase.saturation_of(t) as f32).collect(),
            }))?;
            self.throat_values += n as u64;
        }
        self.policy.emitted(saturation);
        self.frames += 1;
        // The frame is complete: a run killed from here on keeps it.
        sink.checkpoint()?;
        Ok(())
    }

    fn end(&self, status: DryingStatus, wall_time_s: f64) -> DryingEnd {
        let sim = &self.sim;
        let remaining = sim.phase.remaining_mass_kg();
        let mut effects = vec![EffectCounter {
            name: VAPOUR_SOLVE.into(),
            enabled: true,
            work: sim.vapour.solves,
            time_s: sim.vapour.solve_time_s,
        }];
        // Node relaxations of the local solver; its time is in vapour_solve.
        let local = sim.vapour.kind == SolverKind::Local;
        effects.push(EffectCounter {
            name: VAPOUR_RELAXATION.into(),
            enabled: local,
            work: if local { sim.vapour.iterations() } else { 0 },
            time_s: 0.0,
        });
        let mut regime_effects = sim.regime_effects();
        if !regime_effects.iter().any(|e| e.name == CLUSTER_LABELLING) {
            regime_effects.push(EffectCounter {
                name: CLUSTER_LABELLING.into(),
                enabled: false,
                work: 0,
                time_s: 0.0,
            });
        }
        effects.extend(regime_effects);
        effects.push(EffectCounter {
            name: FORCE_FRAMES.into(),
            enabled: self.forces.is_some(),
            work: self.forces.as_ref().map_or(0, |f| f.work),
            time_s: self.forces.as_ref().map_or(0.0, |f| f.time_s),
        });
        effects.push(EffectCounter {
            name: THROAT_FRAMES.into(),
            enabled: self.scene.output.throats,
            work: self.throat_values,
            time_s: 0.0,
        });
        DryingEnd {
            frames: self.frames,
            events: sim.events(),
            time_s: sim.time_s(),
            final_saturation: remaining / sim.phase.initial_mass_kg,
            vapour_solves: sim.vapour.solves,
            initial_liquid_mass_kg: sim.phase.initial_mass_kg,
            evaporated_mass_kg: sim.phase.initial_mass_kg - remaining,
            wall_time_s,
            effects,
            status,
        }
    }
}

/// Where every throat is, in throat numbering (README "Numbering").
fn throat_geometry(net: &Network) -> ThroatGeometry {
    let n = net.throat_count;
    let axis = |t: usize| match net.throat_axis(t) {
        ThroatAxis::X => 0,
        ThroatAxis::Y => 1,
        ThroatAxis::Z | ThroatAxis::Surface => 2,
    };
    ThroatGeometry {
        centre_m: (0..n).map(|t| net.face_centre_m(t)).collect(),
        axis: (0..n).map(axis).collect(),
        radius_m: net.throat_radius_m[..n].to_vec(),
        surface: (0..n)
            .map(|t| net.throat_axis(t) == ThroatAxis::Surface)
            .collect(),
    }
}
