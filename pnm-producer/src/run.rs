//! The event loop: from the saturated network to the dry one, one emptying
//! at a time, writing header, frames and the end record to a sink.
//!
//! Between events every rate is constant (quasi-steady vapour field, fixed
//! topology), so the step to the next event is exact: Δt = min over the
//! draining throats of (liquid left)/(rate). Every draining throat loses
//! rate·Δt; throats left with less than 1e-12 of their content empty in the
//! same event (simultaneous emptying, e.g. std = 0). The mass of each throat
//! is tracked individually, so the liquid lost equals the integral of the
//! evaporation rate up to round-off.

use std::time::Instant;

use protocol::{
    DryingEnd, DryingPeriod, DryingStats, EffectCounter, ForceFrame, INCIDENCE_CONVENTION,
    Message, MessageSink, PROTOCOL_VERSION, PeriodTracker, RecordingHeader,
};

use crate::error::Error;
use crate::frames::{ForceTracker, FramePolicy};
use crate::network::Network;
use crate::phase::{Emptied, Phase};
use crate::regime::{self, CLUSTER_LABELLING, Regime};
use crate::scene::Scene;
use crate::vapour::VapourField;

/// Names of the drying-side effects reported in `DryingEnd.effects`.
pub const VAPOUR_SOLVE: &str = "vapour_solve";
pub const FORCE_FRAMES: &str = "force_frames";

/// Relative content below which a draining throat counts as empty.
const EMPTY_FRACTION: f64 = 1e-12;

/// What the loop reports as it goes (the binary draws a progress bar).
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

/// Everything the loop works on.
struct Drying<'a> {
    scene: &'a Scene,
    net: Network,
    phase: Phase,
    vapour: VapourField,
    regime: Box<dyn Regime>,
    forces: Option<ForceTracker>,
    policy: FramePolicy,
    periods: PeriodTracker,
    period: DryingPeriod,
    rates: Vec<(u32, f64)>,
    rate_kg_s: f64,
    initial_rate_kg_s: f64,
    time_s: f64,
    events: u64,
    frames: u64,
    remaining_kg: f64,
}

/// Runs a validated scene to the dry state (or until the observer asks to
/// stop), writing the recording to `sink`; returns the end record, also
/// written as the last message. The sink is finished in every case where
/// it still accepts writes.
pub fn run(
    scene: &Scene,
    sink: &mut dyn MessageSink,
    observer: &mut dyn Observer,
) -> Result<DryingEnd, Error> {
    let wall = Instant::now();
    scene.validate()?;
    let mut d = Drying::prepare(scene)?;
    sink.write(&Message::Header(d.header()))?;
    match d.drive(sink, observer) {
        Ok(status) => {
            let end = d.end(status, wall.elapsed().as_secs_f64());
            sink.write(&Message::DryingEnd(end.clone()))?;
            sink.finish()?;
            Ok(end)
        }
        // The sink itself failed: nothing more can be written to it.
        Err(e @ Error::Protocol(_)) => Err(e),
        Err(e) => {
            // Keep what was computed: close the recording with the reason.
            let end = d.end(format!("failed: {e}"), wall.elapsed().as_secs_f64());
            let _ = sink.write(&Message::DryingEnd(end));
            let _ = sink.finish();
            Err(e)
        }
    }
}

impl<'a> Drying<'a> {
    /// Builds network, phase, initial vapour field and regime: everything
    /// that can fail on input fails here, before anything is written.
    fn prepare(scene: &'a Scene) -> Result<Self, Error> {
        let net = Network::build(scene)?;
        let phase = Phase::saturated(&net, scene.water.density_kg_m3);
        let vapour = VapourField::new(&net, scene, &phase)?;
        let regime = regime::build(scene.liquid.regime, &net, &phase);
        let scale = scene
            .forces
            .scale_n
            .unwrap_or_else(|| scene.default_force_scale_n(net.mean_radius_m()));
        let forces = scene
            .output
            .forces
            .then(|| ForceTracker::new(&net, &phase, scale));
        let remaining_kg = phase.initial_mass_kg;
        let mut d = Self {
            scene,
            policy: FramePolicy::new(&scene.frames),
            net,
            phase,
            vapour,
            regime,
            forces,
            periods: PeriodTracker::new(),
            period: DryingPeriod::First,
            rates: Vec::new(),
            rate_kg_s: 0.0,
            initial_rate_kg_s: 0.0,
            time_s: 0.0,
            events: 0,
            frames: 0,
            remaining_kg,
        };
        d.update_rates();
        d.initial_rate_kg_s = d.rate_kg_s;
        if !(d.initial_rate_kg_s > 0.0) {
            return Err(Error::Stalled {
                event: 0,
                saturation: 1.0,
                reason: format!(
                    "the saturated network evaporates {} kg/s",
                    d.initial_rate_kg_s
                ),
            });
        }
        d.period = d.periods.classify(1.0);
        Ok(d)
    }

    fn force_scale_n(&self) -> f64 {
        self.scene
            .forces
            .scale_n
            .unwrap_or_else(|| self.scene.default_force_scale_n(self.net.mean_radius_m()))
    }

    fn header(&self) -> RecordingHeader {
        let n = &self.net;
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
            force_scale_n: self.force_scale_n(),
            regime: self.regime.name().into(),
            seed: self.scene.network.seed,
            keyframe_interval: self.scene.frames.keyframe_interval,
            initial_liquid_mass_kg: self.phase.initial_mass_kg,
            scene_toml: self.scene.to_toml(),
        }
    }

    /// Meniscus fluxes and regime rates for the current state.
    fn update_rates(&mut self) {
        if self.phase.liquid_throats == 0 {
            self.rate_kg_s = 0.0;
            self.rates.clear();
            return;
        }
        self.rate_kg_s = self
            .phase
            .compute_fluxes(&self.net, &self.vapour.u, self.vapour.u_far);
        self.regime.rates(&self.net, &self.phase, &mut self.rates);
    }

    fn normalised_rate(&self) -> f64 {
        self.rate_kg_s / self.initial_rate_kg_s
    }

    /// Returns the final status ("dry" or "interrupted").
    fn drive(
        &mut self,
        sink: &mut dyn MessageSink,
        observer: &mut dyn Observer,
    ) -> Result<String, Error> {
        self.emit(sink)?;
        let mut changes = Emptied::default();
        let mut newly_dry: Vec<u32> = Vec::new();
        let mut emptied: Vec<u32> = Vec::new();
        let mut emitted_now = true;
        while self.phase.liquid_throats > 0 {
            if observer.stop_requested() {
                if !emitted_now {
                    self.emit(sink)?;
                }
                return Ok("interrupted".into());
            }
            // The next event: the first throat to empty (or refill).
            let mut best: Option<(f64, u32)> = None;
            for &(t, q) in &self.rates {
                let m = self.phase.mass_kg[t as usize];
                let tau = if q > 0.0 {
                    m / q
                } else {
                    (self.phase.full_mass_kg[t as usize] - m) / -q
                };
                if best.is_none_or(|(bt, bi)| tau < bt || (tau == bt && t < bi)) {
                    best = Some((tau, t));
                }
            }
            let Some((dt, first)) = best.filter(|(dt, _)| dt.is_finite()) else {
                return Err(Error::Stalled {
                    event: self.events,
                    saturation: self.phase.saturation(),
                    reason: "no throat drains although liquid is left".into(),
                });
            };
            emptied.clear();
            let mut lost = 0.0;
            for &(t, q) in &self.rates {
                let ti = t as usize;
                let m = self.phase.mass_kg[ti];
                let full = self.phase.full_mass_kg[ti];
                let mut next = if t == first {
                    if q > 0.0 { 0.0 } else { full }
                } else {
                    m - q * dt
                };
                if q > 0.0 && next <= EMPTY_FRACTION * full {
                    next = 0.0;
                } else if q < 0.0 && next >= full * (1.0 - EMPTY_FRACTION) {
                    next = full;
                }
                lost += m - next;
                self.phase.mass_kg[ti] = next;
                if next == 0.0 {
                    emptied.push(t);
                } else if next == full && q < 0.0 {
                    self.regime.on_refilled(&self.net, &self.phase, ti);
                }
                if let Some(f) = self.forces.as_mut() {
                    f.touch(t);
                }
            }
            self.remaining_kg -= lost;
            self.time_s += dt;
            self.events += 1;
            emptied.sort_unstable();
            newly_dry.clear();
            for &t in &emptied {
                changes.clear();
                self.phase.empty_throat(&self.net, t as usize, &mut changes);
                self.regime
                    .on_emptied(&self.net, &self.phase, t as usize, &changes);
                newly_dry.extend_from_slice(&changes.newly_dry);
            }
            if self.phase.liquid_throats > 0 {
                self.vapour.mark_dry(&self.net, &newly_dry)?;
            }
            self.update_rates();
            self.period = self.periods.classify(self.normalised_rate());
            let dry = self.phase.liquid_throats == 0;
            if let Some(f) = self.forces.as_mut()
                && self.policy.needs_forces_each_event()
            {
                f.update(&self.phase);
            }
            let saturation = self.remaining_kg / self.phase.initial_mass_kg;
            let forces = &self.forces;
            emitted_now = dry
                || self.policy.due(saturation, || {
                    forces.as_ref().map_or(0.0, |f| f.max_change_n())
                });
            if emitted_now {
                self.emit(sink)?;
            }
            observer.progress(&Progress {
                events: self.events,
                time_s: self.time_s,
                saturation,
                normalised_rate: self.normalised_rate(),
                period: self.period,
                frames: self.frames,
                vapour_solves: self.vapour.solves,
            });
        }
        Ok("dry".into())
    }

    /// Writes one frame of the current state.
    fn emit(&mut self, sink: &mut dyn MessageSink) -> Result<(), Error> {
        let seq = self.frames;
        let saturation = self.phase.saturation();
        let wet = self.phase.wet_surface_throats as f64 / self.net.surface_throat_count() as f64;
        if let Some(f) = self.forces.as_mut() {
            f.update(&self.phase);
            let forces = f.emit(self.policy.is_keyframe(seq));
            sink.write(&Message::Forces(ForceFrame {
                seq,
                time_s: self.time_s,
                saturation,
                evaporation_rate_kg_s: self.rate_kg_s,
                normalised_rate: self.normalised_rate(),
                surface_wet_fraction: wet,
                period: self.period,
                forces,
            }))?;
        }
        if self.scene.output.stats {
            sink.write(&Message::Stats(DryingStats {
                seq,
                time_s: self.time_s,
                saturation,
                evaporation_rate_kg_s: self.rate_kg_s,
                normalised_rate: self.normalised_rate(),
                cluster_count: self.regime.cluster_count(),
                surface_wet_fraction: wet,
                period: self.period,
                events: self.events,
            }))?;
        }
        self.policy.emitted(saturation);
        self.frames += 1;
        Ok(())
    }

    fn end(&self, status: String, wall_time_s: f64) -> DryingEnd {
        let remaining = self.phase.remaining_mass_kg();
        let mut effects = vec![EffectCounter {
            name: VAPOUR_SOLVE.into(),
            enabled: true,
            work: self.vapour.solves,
            time_s: self.vapour.solve_time_s,
        }];
        let mut regime_effects = self.regime.effects();
        if !regime_effects.iter().any(|e| e.name == CLUSTER_LABELLING) {
            regime_effects.push(EffectCounter {
                name: CLUSTER_LABELLING.into(),
                enabled: false,
                work: 0,
                time_s: 0.0,
            });
        }
        effects.extend(regime_effects);
        effects.push(match &self.forces {
            Some(f) => EffectCounter {
                name: FORCE_FRAMES.into(),
                enabled: true,
                work: f.work,
                time_s: f.time_s,
            },
            None => EffectCounter {
                name: FORCE_FRAMES.into(),
                enabled: false,
                work: 0,
                time_s: 0.0,
            },
        });
        DryingEnd {
            frames: self.frames,
            events: self.events,
            time_s: self.time_s,
            final_saturation: remaining / self.phase.initial_mass_kg,
            vapour_solves: self.vapour.solves,
            initial_liquid_mass_kg: self.phase.initial_mass_kg,
            evaporated_mass_kg: self.phase.initial_mass_kg - remaining,
            wall_time_s,
            effects,
            status,
        }
    }
}
