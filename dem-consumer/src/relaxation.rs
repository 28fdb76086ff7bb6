//! What a relaxation engine is: the [`Relaxation`] trait the replay calls
//! on every frame, and the [`RelaxOutcome`] it reports. The engines
//! ([`crate::relax::DynamicRelaxation`], [`crate::static_relax`]) and the
//! engine choice ([`crate::relax::Engine`]) build on this.

use protocol::Balance;

use crate::dem::Dem;
use crate::kernel::BreakEvent;

/// What relaxing one frame achieved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelaxOutcome {
    pub steps: u64,
    /// The engine's distance from equilibrium (its own measure).
    pub balance: Balance,
    pub converged: bool,
    pub kinetic_energy_j: f64,
    pub max_displacement_m: f64,
    pub bonds_broken: u32,
    /// The frame was cut short by SIGINT/SIGTERM
    /// ([`protocol::interrupt::requested`]): the state is whatever the
    /// engine had reached, and the replay stops after reporting it.
    pub interrupted: bool,
}

/// A way of bringing the model to equilibrium under its current external
/// forces. `on_break(bond id, event, step within the frame)` is called for
/// every bond that breaks, in order.
pub trait Relaxation {
    fn name(&self) -> &'static str;
    fn relax(
        &mut self,
        dem: &mut Dem,
        on_break: &mut dyn FnMut(u32, &BreakEvent, u64),
    ) -> RelaxOutcome;
}
