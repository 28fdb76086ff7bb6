//! Quasi-static relaxation of one frame, behind a small trait so that a
//! second (static, implicit) engine can sit beside the dynamic one: the
//! replay only calls [`Relaxation::relax`] on an [`Engine`].
//!
//! The convergence measure is in [`crate::balance`]; the trait and the
//! outcome in [`crate::relaxation`] (re-exported here).

use protocol::Balance;

use crate::dem::Dem;
use crate::kernel::BreakEvent;
use crate::law::parallel_bond::BondLoad;
use crate::material::{EngineKind, Material};
use crate::static_relax::{StaticRelaxation, StaticSettings};
use crate::vec3::{V3, add, scale, sub};

pub use crate::balance::unbalanced_ratio;
pub use crate::relaxation::{RelaxOutcome, Relaxation, StopRequest};

/// Steps of the dynamic engine between two looks at its stop request (an
/// atomic load for the signal flag: free at this spacing; a frame can run
/// 10⁶ steps).
pub const STOP_POLL_STEPS: u64 = 256;

/// Damped explicit dynamic relaxation: step until the ratio is below the
/// tolerance or the step cap is reached (the paper: 500 steps). The ratio
/// is evaluated every `check_interval` steps and at the cap (its sums cost
/// two square roots per pair and particle, ~5–10 % of a step); a frame
/// therefore stops at a multiple of the interval or at the cap.
///
/// **Load ramp** (`load_ramp_steps = n > 0`): a frame's forces are not
/// applied at once but blended (smoothstep 3x² − 2x³) from the previous
/// frame's over its first n steps (frame 0 ramps up from zero). A load applied at once sets
/// an under-damped lattice ringing with up to twice the static stress, and
/// the transient breaks bonds that equilibrium would not; the ramp takes
/// the quasi-static path the drying takes (forces grow over seconds, the
/// lattice's periods are nanoseconds). Convergence is only tested once the
/// full load is on. n = 0 is the paper's procedure.
#[derive(Debug, Clone, PartialEq)]
pub struct DynamicRelaxation {
    pub tolerance: f64,
    pub max_steps: u64,
    pub check_interval: u64,
    pub load_ramp_steps: u64,
    /// Looked at every [`STOP_POLL_STEPS`] steps.
    pub stop: StopRequest,
    /// The previous frame's forces (the ramp's start) and this frame's.
    ramp_from: Vec<V3>,
    ramp_to: Vec<V3>,
}

impl DynamicRelaxation {
    pub fn new(tolerance: f64, max_steps: u64, check_interval: u64, load_ramp_steps: u64) -> Self {
        Self {
            tolerance,
            max_steps,
            check_interval,
            load_ramp_steps,
            stop: StopRequest::NEVER,
            ramp_from: Vec::new(),
            ramp_to: Vec::new(),
        }
    }

    /// Sets the applied forces of ramp step `k` of `n` (k = n: exactly the target).
    fn ramp_forces(&self, dem: &mut Dem, k: u64, n: u64) {
        let ext = &mut dem.particles.external_force_n;
        if k >= n {
            ext.copy_from_slice(&self.ramp_to);
        } else {
            // Smoothstep: the load rate is zero at both ends, so the lattice
            // is not left lagging behind a load that stops abruptly (the
            // lag's dashpot force would pass for balance in the ratio).
            let x = k as f64 / n as f64;
            let t = x * x * (3.0 - 2.0 * x);
            for ((e, a), b) in ext.iter_mut().zip(&self.ramp_from).zip(&self.ramp_to) {
                *e = add(*a, scale(sub(*b, *a), t));
            }
        }
    }
}

impl Relaxation for DynamicRelaxation {
    fn name(&self) -> &'static str {
        "dynamic"
    }

    fn relax(
        &mut self,
        dem: &mut Dem,
        on_break: &mut dyn FnMut(u32, &BreakEvent, u64),
    ) -> RelaxOutcome {
        let mut steps = 0;
        let mut ratio = f64::INFINITY;
        let mut converged = false;
        let mut broken = 0u32;
        let every = self.check_interval.max(1);
        let ramp = self.load_ramp_steps.min(self.max_steps);
        if ramp > 0 {
            let target = &dem.particles.external_force_n;
            self.ramp_to.clear();
            self.ramp_to.extend_from_slice(target);
            if self.ramp_from.len() != target.len() {
                self.ramp_from = vec![[0.0; 3]; target.len()];
            }
        }
        let mut interrupted = false;
        while steps < self.max_steps {
            if steps.is_multiple_of(STOP_POLL_STEPS) && self.stop.requested() {
                interrupted = true;
                break;
            }
            if steps < ramp {
                self.ramp_forces(dem, steps + 1, ramp);
            }
            let measure = steps + 1 >= ramp
                && ((steps + 1).is_multiple_of(every) || steps + 1 == self.max_steps);
            let sums = dem.step_with(measure);
            for (id, b) in &dem.breaks {
                on_break(*id, b, steps);
            }
            broken += sums.breaks as u32;
            steps += 1;
            if measure {
                ratio = dem.ratio(&sums);
                if ratio < self.tolerance {
                    converged = true;
                    break;
                }
            }
        }
        if ramp > 0 {
            std::mem::swap(&mut self.ramp_from, &mut self.ramp_to);
        }
        RelaxOutcome {
            steps,
            balance: Balance::UnbalancedRatio(ratio),
            converged,
            kinetic_energy_j: dem.kinetic_energy_j(),
            max_displacement_m: dem.max_displacement_m(),
            bonds_broken: broken,
            interrupted,
            failure: None,
        }
    }
}

/// The engines a material can select (`relaxation.engine`).
#[derive(Debug, Clone, PartialEq)]
pub enum Engine {
    Dynamic(DynamicRelaxation),
    /// Boxed: it carries the factorisation.
    Static(Box<StaticRelaxation>),
}

impl Engine {
    pub fn for_material(m: &Material) -> Self {
        match m.engine {
            EngineKind::Dynamic => Engine::Dynamic(DynamicRelaxation::new(
                m.tolerance,
                m.max_steps,
                m.check_interval,
                m.load_ramp_steps,
            )),
            EngineKind::Static => {
                Engine::Static(Box::new(StaticRelaxation::new(StaticSettings::default())))
            }
        }
    }

    /// Who may ask the engine to stop mid-frame.
    pub fn set_stop_request(&mut self, stop: StopRequest) {
        match self {
            Engine::Dynamic(e) => e.stop = stop,
            Engine::Static(e) => e.stop = stop,
        }
    }

    /// The force and moment the intact parallel bond of slot `p` of
    /// direction `d` carries in this engine's state, with the normal it
    /// acts along (`None` without one).
    pub fn bond_load(&self, dem: &Dem, d: usize, p: usize) -> Option<(BondLoad, V3)> {
        match self {
            Engine::Dynamic(_) => dem.bond_load(d, p),
            Engine::Static(e) => e.bond_load(dem, d, p),
        }
    }

    /// Peak tensile and shear stress `(σ, τ)` \[Pa\] that count toward the
    /// strength of that bond: of its load less what was locked in when it
    /// was made ([`crate::bond_creation`]).
    pub fn counted_bond_stresses_pa(&self, dem: &Dem, d: usize, p: usize) -> Option<(f64, f64)> {
        let (load, n) = self.bond_load(dem, d, p)?;
        let pb = dem.params.bond.parallel()?;
        Some(pb.stresses_of(&load.since(&dem.locked_load(d, p)), n))
    }

    /// Engine-specific counters for the run summary (the static engine's
    /// linear algebra; none for the dynamic engine, whose work is in
    /// [`crate::effects`]).
    pub fn effect_counters(&self) -> Vec<protocol::EffectCounter> {
        match self {
            Engine::Dynamic(_) => Vec::new(),
            Engine::Static(e) => e.effect_counters(),
        }
    }
}

impl Relaxation for Engine {
    fn name(&self) -> &'static str {
        match self {
            Engine::Dynamic(e) => e.name(),
            Engine::Static(e) => e.name(),
        }
    }

    fn relax(
        &mut self,
        dem: &mut Dem,
        on_break: &mut dyn FnMut(u32, &BreakEvent, u64),
    ) -> RelaxOutcome {
        match self {
            Engine::Dynamic(e) => e.relax(dem, on_break),
            Engine::Static(e) => e.relax(dem, on_break),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ratio_guards() {
        assert_eq!(unbalanced_ratio(0.0, 4, 0.0, 3, 0.0), 0.0);
        // First step of a loading: nothing but the applied force → 1.
        assert_eq!(unbalanced_ratio(4.0, 4, 0.0, 3, 1.0), 1.0);
        assert_eq!(unbalanced_ratio(1.0, 1, 6.0, 3, 0.5), 0.5);
    }
}
