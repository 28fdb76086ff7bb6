//! The drying physics, one event per [`Simulation::step`]: from the
//! saturated network to the dry one. Knows nothing about frames or sinks
//! (that is [`crate::run()`]), so tests can step it and look inside.
//!
//! Between events every rate is constant (quasi-steady vapour field, fixed
//! topology), so the step to the next event is exact: Δt = min over the
//! draining throats of (liquid left)/(rate). Every draining throat loses
//! rate·Δt; throats left with less than 1e-12 of their content empty in the
//! same event (simultaneous emptying, e.g. std = 0). The mass of each throat
//! is tracked individually, so the liquid lost equals the integral of the
//! evaporation rate up to round-off.

use protocol::{DryingPeriod, EffectCounter, PeriodTracker};

use crate::error::Error;
use crate::network::Network;
use crate::phase::{Emptied, NodeState, Phase};
use crate::regime::{self, FluxChange, Regime};
use crate::scene::Scene;
use crate::vapour::VapourField;

/// Relative content below which a draining throat counts as empty.
const EMPTY_FRACTION: f64 = 1e-12;

pub struct Simulation {
    pub net: Network,
    pub phase: Phase,
    pub vapour: VapourField,
    regime: Box<dyn Regime>,
    periods: PeriodTracker,
    period: DryingPeriod,
    /// Rates of liquid loss for the coming step.
    rates: Vec<(u32, f64)>,
    /// Throats whose content changed in the last step.
    touched: Vec<u32>,
    /// Throats that emptied in the last step.
    emptied: Vec<u32>,
    rate_kg_s: f64,
    /// s = 1 + C/F: the approximate solver's first-order estimate C of the
    /// meniscus flux its residual has not delivered yet, relative to the
    /// meniscus flux F it does deliver (1 for exact solvers).
    flux_scale: f64,
    initial_rate_kg_s: f64,
    time_s: f64,
    events: u64,
    remaining_kg: f64,
    changes: Emptied,
    newly_dry: Vec<u32>,
    ends: Vec<u32>,
    rows: Vec<u32>,
    /// Menisci next to a solved node (their flux changes with a re-solve).
    near_solved: Vec<u32>,
    stamp: Vec<u32>,
    stamp_epoch: u32,
}

impl Simulation {
    /// Builds network, phase, initial vapour field and regime for a
    /// validated scene: everything that can fail on input fails here.
    pub fn new(scene: &Scene) -> Result<Self, Error> {
        Self::with_regime(scene, regime::build)
    }

    /// As [`Simulation::new`] with the regime made by `build` instead of
    /// the one the scene names (tests inject regimes with other settings).
    pub fn with_regime(
        scene: &Scene,
        build: impl FnOnce(&Scene, &Network, &Phase) -> Box<dyn Regime>,
    ) -> Result<Self, Error> {
        let net = Network::build(scene)?;
        let phase = Phase::saturated(&net, scene.water.density_kg_m3);
        let vapour = VapourField::new(&net, scene, &phase)?;
        let regime = build(scene, &net, &phase);
        let remaining_kg = phase.initial_mass_kg;
        let mut sim = Self {
            net,
            phase,
            vapour,
            regime,
            periods: PeriodTracker::new(),
            period: DryingPeriod::First,
            rates: Vec::new(),
            touched: Vec::new(),
            emptied: Vec::new(),
            rate_kg_s: 0.0,
            flux_scale: 1.0,
            initial_rate_kg_s: 0.0,
            time_s: 0.0,
            events: 0,
            remaining_kg,
            changes: Emptied::default(),
            newly_dry: Vec::new(),
            ends: Vec::new(),
            rows: Vec::new(),
            near_solved: Vec::new(),
            stamp: Vec::new(),
            stamp_epoch: 0,
        };
        sim.stamp = vec![0; sim.net.node_count];
        sim.update_rates(true)?;
        sim.initial_rate_kg_s = sim.rate_kg_s;
        if sim.initial_rate_kg_s.is_nan() || sim.initial_rate_kg_s <= 0.0 {
            return Err(Error::Stalled {
                event: 0,
                saturation: 1.0,
                reason: format!(
                    "the saturated network evaporates {} kg/s",
                    sim.initial_rate_kg_s
                ),
            });
        }
        sim.period = sim.periods.classify(1.0);
        Ok(sim)
    }

    /// Meniscus fluxes and regime rates for the current state. Only the
    /// menisci whose flux can have changed are recomputed: the ends of the
    /// throats that emptied and, after a re-solve, the menisci next to a
    /// solved node (every other meniscus neighbours only Φ* nodes).
    fn update_rates(&mut self, first: bool) -> Result<(), Error> {
        if self.phase.liquid_throats == 0 {
            self.rate_kg_s = 0.0;
            self.rates.clear();
            return Ok(());
        }
        self.ends.extend_from_slice(&self.near_solved);
        let meniscus_flux = self.phase.refresh_fluxes(
            &self.net,
            &self.vapour.u,
            self.vapour.u_far,
            first,
            &self.ends,
        );
        self.flux_scale = if self.regime.rates_scale_with_fluxes() && meniscus_flux > 0.0 {
            // A correction beyond ±50 % means the tolerance is far too
            // loose for a first-order estimate; bound it rather than let
            // time run backwards.
            (1.0 + self.vapour.pending_meniscus_flux() / meniscus_flux).clamp(0.5, 2.0)
        } else {
            1.0
        };
        self.rate_kg_s = meniscus_flux * self.flux_scale;
        let changed = if first {
            FluxChange::All
        } else {
            FluxChange::Nodes(&self.ends)
        };
        self.regime
            .rates(&self.net, &self.phase, changed, &mut self.rates)
            .map_err(|reason| Error::Stalled {
                event: self.events,
                saturation: self.saturation(),
                reason: format!(
                    "while computing the rates after event {}: {reason}",
                    self.events
                ),
            })
    }

    /// Makes the vapour field exact where fluxes read it: the unknowns next
    /// to a meniscus (until the next re-solve no other value is read: a
    /// node that turns gas without a re-solve has no dry neighbour).
    /// Collects those menisci in `near_solved`.
    fn fill_read_rows(&mut self) {
        self.stamp_epoch = self.stamp_epoch.wrapping_add(1);
        if self.stamp_epoch == 0 {
            self.stamp.fill(0);
            self.stamp_epoch = 1;
        }
        self.rows.clear();
        // A solver that knows what it changed has `u` valid everywhere:
        // only menisci next to a changed node can have a new flux, and
        // finding them from the changes keeps the cost local (a scan of
        // every meniscus per solve is O(N) per event).
        if let Some(changed) = self.vapour.changed_nodes() {
            for &j in changed {
                for k in self.net.neighbours(j as usize) {
                    let n = self.net.adj_node[k];
                    if self.phase.state[n as usize] == NodeState::Meniscus
                        && self.stamp[n as usize] != self.stamp_epoch
                    {
                        self.stamp[n as usize] = self.stamp_epoch;
                        self.near_solved.push(n);
                    }
                }
            }
            return;
        }
        for &n in self.phase.menisci.as_slice() {
            let mut near = false;
            for k in self.net.neighbours(n as usize) {
                let j = self.net.adj_node[k];
                if self.vapour.active[j as usize] {
                    near = true;
                    if self.stamp[j as usize] != self.stamp_epoch {
                        self.stamp[j as usize] = self.stamp_epoch;
                        self.rows.push(j);
                    }
                }
            }
            if near {
                self.near_solved.push(n);
            }
        }
        self.vapour.fill(Some(&self.rows));
    }

    pub fn is_dry(&self) -> bool {
        self.phase.liquid_throats == 0
    }

    /// Advances to the next event: the first throat to empty (or refill).
    pub fn step(&mut self) -> Result<(), Error> {
        let mut best: Option<(f64, u32)> = None;
        for &(t, q) in &self.rates {
            if q == 0.0 {
                continue;
            }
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
                saturation: self.saturation(),
                reason: "no throat drains although liquid is left".into(),
            });
        };
        self.emptied.clear();
        self.touched.clear();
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
            self.touched.push(t);
            if next == 0.0 {
                self.emptied.push(t);
            } else if next == full && q < 0.0 {
                self.regime.on_refilled(&self.net, &self.phase, ti);
            }
        }
        self.remaining_kg -= lost;
        // Every rate is short by the same factor s to first order, so the
        // order of events is unchanged and only time stretches: the step's
        // liquid leaves at s × the applied rates, i.e. in dt / s.
        self.time_s += dt / self.flux_scale;
        self.events += 1;
        self.emptied.sort_unstable();
        self.newly_dry.clear();
        self.ends.clear();
        for &t in &self.emptied {
            self.ends
                .extend_from_slice(&self.net.throat_nodes[t as usize]);
            self.changes.clear();
            self.phase
                .empty_throat(&self.net, t as usize, &mut self.changes);
            self.regime
                .on_emptied(&self.net, &self.phase, t as usize, &self.changes);
            self.newly_dry.extend_from_slice(&self.changes.newly_dry);
        }
        // Once dry, no vapour field is needed any more.
        let resolved = !self.is_dry() && self.vapour.mark_dry(&self.net, &self.newly_dry)?;
        self.near_solved.clear();
        if resolved {
            self.fill_read_rows();
        }
        self.update_rates(false)?;
        self.period = self.periods.classify(self.normalised_rate());
        Ok(())
    }

    /// Throats whose content changed in the last step.
    pub fn touched(&self) -> &[u32] {
        &self.touched
    }

    /// Throats that emptied in the last step.
    pub fn emptied(&self) -> &[u32] {
        &self.emptied
    }

    /// Rates of liquid loss [kg/s] that the next step will apply.
    pub fn rates(&self) -> &[(u32, f64)] {
        &self.rates
    }

    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    pub fn events(&self) -> u64 {
        self.events
    }

    /// Evaporation rate of the current state [kg/s].
    pub fn rate_kg_s(&self) -> f64 {
        self.rate_kg_s
    }

    pub fn initial_rate_kg_s(&self) -> f64 {
        self.initial_rate_kg_s
    }

    pub fn normalised_rate(&self) -> f64 {
        self.rate_kg_s / self.initial_rate_kg_s
    }

    pub fn period(&self) -> DryingPeriod {
        self.period
    }

    /// Saturation from the running mass balance (cheap; frames use the
    /// exact sum over throats).
    pub fn saturation(&self) -> f64 {
        self.remaining_kg / self.phase.initial_mass_kg
    }

    pub fn regime_name(&self) -> &'static str {
        self.regime.name()
    }

    pub fn cluster_count(&self) -> u32 {
        self.regime.cluster_count()
    }

    pub fn regime_effects(&self) -> Vec<EffectCounter> {
        self.regime.effects()
    }
}
