//! Viscous liquid (Eq. 2; Metzger, Irawan & Tsotsas 2007): Poiseuille flow
//! in every cluster, mass flow π r⁴/(8 ν_w ℓ)·Δp [kg/s] with ν_w the
//! *kinematic* viscosity [m²/s] (mass flow = ρ·volume flow, ρ/μ = 1/ν) and ℓ
//! the liquid-filled length of the throat (L, or S·L for a partly filled
//! one whose meniscus has receded from its gas end towards its liquid
//! node). Nodes hold no liquid, so every liquid cell balances its flows.
//!
//! Each liquid throat with a gas end carries a meniscus at the liquid
//! pressure p_m behind it; with p_c = p_g − p_m:
//! - *stationary* (full throats only): the meniscus is pinned at the gas
//!   end and the liquid supplies exactly its evaporation, f = E, which it
//!   can do while p_c ≤ 2σ/r;
//! - *moving*: p_c = 2σ/r and the throat loses E − f (f the liquid flow
//!   into it); a full throat moves only while f ≤ E (it cannot advance past
//!   its end into the gas node), a partly filled one always (a meniscus
//!   inside a cylinder has no other curvature) and refills when f > E.
//!
//! Both conditions together say that the flow drawn at a full meniscus is
//! f = min(E, g·(p_i − p_D)), p_i the pressure of its liquid cell and p_D =
//! p_g − 2σ/r: the cell balances are a piecewise linear, concave M-function
//! of the pressures, and the meniscus iteration (states from the pressures,
//! pressures from the states, until the states repeat) is Newton's method
//! on it, which terminates after finitely many steps. A state is only
//! switched when the condition is violated by more than a round-off margin,
//! so ties (where both states give the same flow) cannot cycle; a cap on
//! the iterations turns any remaining oscillation into an error naming the
//! menisci.
//!
//! Limits: ν → 0 makes the pressure uniform in each cluster, so only its
//! widest meniscus moves and drains the cluster's whole evaporation (the
//! nonviscous regime); ν → ∞ leaves f → 0 and every meniscus drains its own
//! flux (the immobile regime). Throats whose ends are both gas hold an
//! isolated plug that can only evaporate.
//!
//! Pressures are solved relative to p_g − 2σ/r̄ (r̄ the mean radius) so that
//! the unknowns are the capillary differences, not 1.4 MPa offsets, and
//! round-off stays far below the viscous pressure drops even for small ν.
//! After the solve, each cluster's drains are corrected by its residual
//! imbalance (orders below 1e-12 of its rate) so that the liquid lost is
//! exactly the evaporation, as the event loop's mass balance requires.

mod flow;

use std::f64::consts::PI;
use std::time::Instant;

use protocol::EffectCounter;

use super::{CLUSTER_LABELLING, FluxChange, Regime, RegimeError};
use crate::clusters::Clusters;
use crate::network::Network;
use crate::phase::{Emptied, NodeState, Phase};
use crate::scene::Scene;
use flow::FlowSolver;

/// Names of the viscous regime's effects in `DryingEnd.effects`.
pub const MENISCUS_ITERATION: &str = "meniscus_iteration";
pub const LIQUID_FACTORISATION: &str = "liquid_pressure_factorisation";
pub const LIQUID_CG: &str = "liquid_pressure_cg";

/// Default cap on meniscus iterations per event.
pub const DEFAULT_MAX_ITERATIONS: u32 = 200;

/// Shortest liquid column used in a conductance, as a fraction of L: a
/// throat about to empty would otherwise have an unbounded conductance.
const MIN_FILL: f64 = 1e-6;

/// A state switches only if its condition is violated by more than this
/// fraction of the total evaporation rate (round-off margin).
const SWITCH_MARGIN: f64 = 1e-9;

/// Switch margin per unit of nodal imbalance accepted by the solve.
const MARGIN_PER_IMBALANCE: f64 = 100.0;

/// Largest nodal imbalance accepted from the pressure solve, as a fraction
/// of the total evaporation rate.
const SOLVE_TOLERANCE: f64 = 1e-11;

const NO_NODE: u32 = u32::MAX;

#[derive(Debug, Clone, Copy)]
struct Meniscus {
    throat: u32,
    /// Liquid cell behind the meniscus (`NO_NODE` for an isolated plug).
    cell: u32,
    cluster: u32,
    evaporation_kg_s: f64,
    /// Conductance of the liquid column π r⁴/(8 ν ℓ) [kg/(s·Pa)].
    conductance: f64,
    full: bool,
    /// Held at its capillary pressure (moving, or partly filled).
    dirichlet: bool,
}

pub struct Viscous {
    clusters: Clusters,
    /// π r⁴/(8 ν L) per throat [kg/(s·Pa)].
    g_full: Vec<f64>,
    /// Pressure of a moving meniscus relative to p_g − 2σ/r̄:
    /// 2σ/r̄ − 2σ/r \[Pa\].
    p_moving_pa: Vec<f64>,
    radius_m: Vec<f64>,
    /// 2σ/r̄ \[Pa\], the offset of the solved pressures.
    p_ref_pa: f64,
    /// State of each full meniscus throat (kept across events as the
    /// iteration's starting point).
    moving: Vec<bool>,
    /// Liquid pressure per network cell, relative to p_g − 2σ/r̄ \[Pa\].
    p_pa: Vec<f64>,
    extra: Vec<f64>,
    rhs: Vec<f64>,
    solver: FlowSolver,
    menisci: Vec<Meniscus>,
    /// Per cluster label: Σ E, Σ drain, correction weight, Dirichlet count, widest.
    per_cluster: Vec<ClusterSums>,
    flips: Vec<u32>,
    last_switched: Vec<u32>,
    max_iterations: u32,
    /// Rate evaluations (events + the saturated state) and iterations.
    pub evaluations: u64,
    pub iterations: u64,
    pub max_iterations_seen: u32,
    /// Largest per-cluster mass correction relative to the cluster's rate.
    pub max_correction: f64,
    time_s: f64,
}

#[derive(Debug, Clone, Copy, Default)]
struct ClusterSums {
    evaporation_kg_s: f64,
    drain_kg_s: f64,
    weight: f64,
    dirichlet: u32,
    /// Widest full meniscus with a liquid cell (index into `menisci`).
    widest: Option<usize>,
}

impl Viscous {
    pub fn new(scene: &Scene, net: &Network, phase: &Phase) -> Self {
        Self::with_max_iterations(scene, net, phase, DEFAULT_MAX_ITERATIONS)
    }

    /// As [`Viscous::new`] with another cap on the meniscus iterations per
    /// event (tests use it to provoke a non-converging iteration).
    pub fn with_max_iterations(
        scene: &Scene,
        net: &Network,
        phase: &Phase,
        max_iterations: u32,
    ) -> Self {
        let nu = scene.water.kinematic_viscosity_m2_s;
        let sigma = scene.water.surface_tension_n_m;
        let l = net.pore_length_m;
        let g_full: Vec<f64> = net
            .throat_radius_m
            .iter()
            .map(|r| PI * r.powi(4) / (8.0 * nu * l))
            .collect();
        let p_ref = 2.0 * sigma / net.mean_radius_m();
        let p_moving_pa = net
            .throat_radius_m
            .iter()
            .map(|r| p_ref - 2.0 * sigma / r)
            .collect();
        let internal: Vec<f64> = g_full.clone();
        Self {
            clusters: Clusters::label_all(net, phase),
            g_full,
            p_moving_pa,
            radius_m: net.throat_radius_m.clone(),
            p_ref_pa: p_ref,
            moving: vec![false; net.throat_count],
            p_pa: vec![0.0; net.cell_count],
            extra: vec![0.0; net.cell_count],
            rhs: vec![0.0; net.cell_count],
            solver: FlowSolver::new(internal),
            menisci: Vec::new(),
            per_cluster: Vec::new(),
            flips: vec![0; net.throat_count],
            last_switched: Vec::new(),
            max_iterations: max_iterations.max(1),
            evaluations: 0,
            iterations: 0,
            max_iterations_seen: 0,
            max_correction: 0.0,
            time_s: 0.0,
        }
    }

    /// Changes the cap on meniscus iterations per event.
    pub fn set_max_iterations(&mut self, max_iterations: u32) {
        self.max_iterations = max_iterations.max(1);
    }

    pub fn clusters(&self) -> &Clusters {
        &self.clusters
    }

    /// Liquid pressure of a cell relative to the gas, p_w − p_g \[Pa\], from
    /// the last evaluation (meaningful for liquid cells only).
    pub fn liquid_pressure_pa(&self, cell: usize) -> f64 {
        self.p_pa[cell] - self.p_ref_pa
    }

    /// Poiseuille conductance of a full throat, π r⁴/(8 ν L) [kg/(s·Pa)].
    pub fn conductance(&self, t: usize) -> f64 {
        self.g_full[t]
    }

    /// Moving (or partly filled) menisci after the last evaluation.
    pub fn moving_menisci(&self) -> Vec<u32> {
        self.menisci
            .iter()
            .filter(|m| m.dirichlet)
            .map(|m| m.throat)
            .collect()
    }

    fn collect(&mut self, net: &Network, phase: &Phase) {
        self.menisci.clear();
        for &t in phase.meniscus_throats.as_slice() {
            let ti = t as usize;
            let [a, b] = net.throat_nodes[ti];
            let cell = if phase.state[a as usize] == NodeState::Liquid {
                a
            } else if phase.state[b as usize] == NodeState::Liquid {
                b
            } else {
                NO_NODE
            };
            let full = phase.mass_kg[ti] == phase.full_mass_kg[ti];
            let fill = (phase.mass_kg[ti] / phase.full_mass_kg[ti]).max(MIN_FILL);
            self.menisci.push(Meniscus {
                throat: t,
                cell,
                cluster: self.clusters.label(ti),
                evaporation_kg_s: phase.throat_flux(net, ti),
                conductance: if full {
                    self.g_full[ti]
                } else {
                    self.g_full[ti] / fill
                },
                full,
                dirichlet: !full || cell == NO_NODE,
            });
        }
    }

    /// Sets each full meniscus's state from the current pressures; returns
    /// the number of switches.
    fn update_states(&mut self, margin_kg_s: f64) -> usize {
        let mut switched = 0;
        for m in &mut self.menisci {
            if m.cell == NO_NODE {
                continue;
            }
            if !m.full {
                m.dirichlet = true;
                continue;
            }
            let t = m.throat as usize;
            // Flow the column would carry with the meniscus at 2σ/r.
            let f = m.conductance * (self.p_pa[m.cell as usize] - self.p_moving_pa[t]);
            let was = self.moving[t];
            let now = if was {
                f <= m.evaporation_kg_s + margin_kg_s
            } else {
                f < m.evaporation_kg_s - margin_kg_s
            };
            if now != was {
                self.moving[t] = now;
                self.flips[t] += 1;
                switched += 1;
            }
            m.dirichlet = now;
        }
        switched
    }

    fn cluster_sums(&mut self) {
        let bound = self.clusters.id_bound();
        self.per_cluster.clear();
        self.per_cluster.resize(bound, ClusterSums::default());
        for (i, m) in self.menisci.iter().enumerate() {
            let c = &mut self.per_cluster[m.cluster as usize];
            c.evaporation_kg_s += m.evaporation_kg_s;
            if m.cell == NO_NODE {
                continue;
            }
            if m.dirichlet {
                c.dirichlet += 1;
            }
            if m.full {
                let wider = c.widest.is_none_or(|w| {
                    let o = &self.menisci[w];
                    let (r, ro) = (
                        self.radius_m[m.throat as usize],
                        self.radius_m[o.throat as usize],
                    );
                    r > ro || (r == ro && m.throat < o.throat)
                });
                if wider {
                    c.widest = Some(i);
                }
            }
        }
    }

    /// A cluster without a meniscus at its capillary pressure has no
    /// pressure level (and its evaporation nowhere to come from): its
    /// widest meniscus moves. Only reachable when the cluster evaporates
    /// nothing (all its menisci face vapour-saturated pockets).
    fn guard_singular(&mut self) {
        for c in 0..self.per_cluster.len() {
            let s = self.per_cluster[c];
            if s.dirichlet == 0
                && let Some(w) = s.widest
            {
                self.menisci[w].dirichlet = true;
                self.moving[self.menisci[w].throat as usize] = true;
            }
        }
    }

    /// Solves for the pressures; returns the nodal imbalance accepted [kg/s].
    fn solve(&mut self, net: &Network, phase: &Phase, tol_kg_s: f64) -> Result<f64, RegimeError> {
        for m in &self.menisci {
            if m.cell != NO_NODE {
                self.extra[m.cell as usize] = 0.0;
                self.rhs[m.cell as usize] = 0.0;
            }
        }
        for m in &self.menisci {
            if m.cell == NO_NODE {
                continue;
            }
            let c = m.cell as usize;
            if m.dirichlet {
                self.extra[c] += m.conductance;
                self.rhs[c] += m.conductance * self.p_moving_pa[m.throat as usize];
            } else {
                self.rhs[c] -= m.evaporation_kg_s;
            }
        }
        self.solver
            .solve(net, phase, &self.extra, &self.rhs, &mut self.p_pa, tol_kg_s)
    }

    fn evaluate(
        &mut self,
        net: &Network,
        phase: &Phase,
        out: &mut Vec<(u32, f64)>,
    ) -> Result<(), RegimeError> {
        self.collect(net, phase);
        let total: f64 = self.menisci.iter().map(|m| m.evaporation_kg_s).sum();
        let margin = SWITCH_MARGIN * total;
        let any_cell = self.menisci.iter().any(|m| m.cell != NO_NODE);
        let mut iterations = 0u32;
        if any_cell {
            self.update_states(margin);
            for m in &self.menisci {
                self.flips[m.throat as usize] = 0;
            }
            loop {
                self.cluster_sums();
                self.guard_singular();
                if iterations == self.max_iterations {
                    let mut oscillating: Vec<u32> = self
                        .menisci
                        .iter()
                        .filter(|m| self.flips[m.throat as usize] >= 2)
                        .map(|m| m.throat)
                        .collect();
                    let kind = if oscillating.is_empty() {
                        oscillating = self.last_switched.clone();
                        "still switching"
                    } else {
                        "switched state more than once"
                    };
                    return Err(RegimeError::MeniscusIteration {
                        iterations,
                        kind,
                        throats: oscillating,
                    });
                }
                let accepted = self.solve(net, phase, SOLVE_TOLERANCE * total)?;
                iterations += 1;
                // A meniscus's flow is known to about its cell's imbalance:
                // switching on less would follow round-off.
                let margin = margin.max(MARGIN_PER_IMBALANCE * accepted);
                let before: Vec<bool> = self.menisci.iter().map(|m| m.dirichlet).collect();
                let switched = self.update_states(margin);
                self.last_switched.clear();
                for (m, &b) in self.menisci.iter().zip(&before) {
                    if m.dirichlet != b {
                        self.last_switched.push(m.throat);
                    }
                }
                if switched == 0 {
                    break;
                }
            }
        }
        self.evaluations += 1;
        self.iterations += u64::from(iterations);
        self.max_iterations_seen = self.max_iterations_seen.max(iterations);
        self.drains(out);
        Ok(())
    }

    /// Drains E − f of the menisci held at their capillary pressure, then
    /// each cluster's residual imbalance spread over its draining menisci.
    fn drains(&mut self, out: &mut Vec<(u32, f64)>) {
        self.cluster_sums();
        out.clear();
        for m in &self.menisci {
            if !m.dirichlet {
                continue;
            }
            let mut drain = m.evaporation_kg_s;
            if m.cell != NO_NODE {
                let f = m.conductance
                    * (self.p_pa[m.cell as usize] - self.p_moving_pa[m.throat as usize]);
                drain -= f;
                // A full throat cannot refill: a deficit within the switch
                // margin is round-off.
                if m.full {
                    drain = drain.max(0.0);
                }
            }
            out.push((m.throat, drain));
        }
        for &(t, drain) in out.iter() {
            let c = self.clusters.label(t as usize) as usize;
            self.per_cluster[c].drain_kg_s += drain;
            if drain > 0.0 {
                self.per_cluster[c].weight += drain;
            }
        }
        for (t, drain) in out.iter_mut() {
            let s = &self.per_cluster[self.clusters.label(*t as usize) as usize];
            if s.weight > 0.0 && *drain > 0.0 {
                let delta = s.evaporation_kg_s - s.drain_kg_s;
                *drain += delta * (*drain / s.weight);
            }
        }
        for s in &self.per_cluster {
            if s.evaporation_kg_s > 0.0 {
                self.max_correction = self
                    .max_correction
                    .max((s.evaporation_kg_s - s.drain_kg_s).abs() / s.evaporation_kg_s);
            }
        }
        out.retain(|&(_, q)| q != 0.0);
    }
}

impl Regime for Viscous {
    fn name(&self) -> &'static str {
        "viscous"
    }

    fn rates(
        &mut self,
        net: &Network,
        phase: &Phase,
        _changed: FluxChange<'_>,
        out: &mut Vec<(u32, f64)>,
    ) -> Result<(), RegimeError> {
        let t0 = Instant::now();
        let result = self.evaluate(net, phase, out);
        if result.is_err() {
            out.clear();
        }
        self.time_s += t0.elapsed().as_secs_f64();
        result
    }

    fn on_emptied(&mut self, net: &Network, phase: &Phase, t: usize, changed: &Emptied) {
        self.clusters.on_emptied(net, phase, t, &changed.newly_gas);
        self.moving[t] = false;
    }

    fn rates_scale_with_fluxes(&self) -> bool {
        false
    }

    fn cluster_count(&self) -> u32 {
        self.clusters.count()
    }

    fn effects(&self) -> Vec<EffectCounter> {
        vec![
            EffectCounter {
                name: CLUSTER_LABELLING.into(),
                enabled: true,
                work: self.clusters.work,
                time_s: self.clusters.time_s,
            },
            EffectCounter {
                name: MENISCUS_ITERATION.into(),
                enabled: true,
                work: self.iterations,
                time_s: self.time_s,
            },
            EffectCounter {
                name: LIQUID_FACTORISATION.into(),
                enabled: true,
                work: self.solver.factorisations,
                time_s: self.solver.factorisation_time_s,
            },
            EffectCounter {
                name: LIQUID_CG.into(),
                enabled: true,
                work: self.solver.cg_iterations,
                time_s: self.solver.cg_time_s,
            },
        ]
    }
}
