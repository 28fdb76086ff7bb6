//! What a relaxation engine is: the [`Relaxation`] trait the replay calls
//! on every frame, and the [`RelaxOutcome`] it reports. The engines
//! ([`crate::relax::DynamicRelaxation`], [`crate::static_relax`]) and the
//! engine choice ([`crate::relax::Engine`]) build on this.

use protocol::Balance;

use crate::dem::Dem;
use crate::error::StaticError;
use crate::kernel::BreakEvent;

/// What relaxing one frame achieved.
#[derive(Debug, Clone, PartialEq)]
pub struct RelaxOutcome {
    pub steps: u64,
    /// The engine's distance from equilibrium (its own measure).
    pub balance: Balance,
    pub converged: bool,
    pub kinetic_energy_j: f64,
    pub max_displacement_m: f64,
    pub bonds_broken: u32,
    /// The frame was cut short by the engine's [`StopRequest`] (the replay
    /// passes SIGINT/SIGTERM): the state is whatever the engine had
    /// reached, and the replay stops after reporting it.
    pub interrupted: bool,
    /// Why the frame could not be relaxed at all (a failed factorisation
    /// of the static engine), if so.
    pub failure: Option<StaticError>,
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

/// Asks a running engine to stop at its next look (a frame can take an
/// hour). The physics does not know where the request comes from: the
/// replay injects the process's signal flag, tests their own; by default
/// nothing asks. Engines compare equal regardless of it.
#[derive(Clone, Copy)]
pub struct StopRequest(pub fn() -> bool);

impl StopRequest {
    /// The request that never comes.
    pub const NEVER: StopRequest = StopRequest(|| false);

    pub fn requested(&self) -> bool {
        (self.0)()
    }
}

impl Default for StopRequest {
    fn default() -> Self {
        Self::NEVER
    }
}

impl PartialEq for StopRequest {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl std::fmt::Debug for StopRequest {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("StopRequest")
    }
}
