//! Liquid regimes: how the evaporation at the menisci is taken out of the
//! liquid. One module per regime, chosen by `liquid.regime`; the event loop
//! in [`crate::run()`] knows only this trait.
//!
//! A regime turns the current meniscus fluxes into per-throat rates of liquid loss (flux shares from
//! [`Phase::throat_flux`]). The loop advances time to the
//! first throat that empties (or, for a negative rate, refills), applies
//! every rate for that step and reports the topology change back. The
//! viscous regime (Eq. 2) fits the same shape: its `rates` solves the
//! liquid pressure field and iterates the meniscus states.

mod immobile;
mod nonviscous;
pub mod viscous;

pub use immobile::Immobile;
pub use nonviscous::Nonviscous;
pub use viscous::Viscous;

use protocol::EffectCounter;

use crate::network::Network;
use crate::phase::{Emptied, Phase};
use crate::scene::{RegimeKind, Scene};

/// Which meniscus fluxes changed since the last [`Regime::rates`].
#[derive(Debug, Clone, Copy)]
pub enum FluxChange<'a> {
    /// All of them (after a vapour re-solve, and on the first call).
    All,
    /// Only the shares of throats at these nodes.
    Nodes(&'a [u32]),
}

/// Why a regime has no rates for the current state; the event loop stops
/// with it (as a stall naming the event).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RegimeError {
    #[error(
        "meniscus iteration did not converge in {iterations} iterations \
         (liquid.regime = \"viscous\"); menisci (throat ids) that {kind}: {throats:?}"
    )]
    MeniscusIteration {
        iterations: u32,
        /// "still switching" or "switched state more than once".
        kind: &'static str,
        throats: Vec<u32>,
    },
    #[error(
        "liquid pressure solve: residual above {tolerance_kg_s:e} kg/s after {iterations} CG \
         iterations on a fresh factor"
    )]
    PressureSolve {
        tolerance_kg_s: f64,
        iterations: u32,
    },
    #[error("symbolic Cholesky of the liquid pressure system failed: {0}")]
    SymbolicFactor(String),
    #[error("Cholesky factorisation of the liquid pressure system failed: {0}")]
    NumericFactor(String),
}

pub trait Regime {
    fn name(&self) -> &'static str;

    /// Rates of liquid loss [kg/s] per throat (negative = refilling) for the
    /// current state. The phase fluxes are up to date. An error says why no
    /// rates exist (the viscous meniscus iteration did not converge); the
    /// event loop stops with it.
    fn rates(
        &mut self,
        net: &Network,
        phase: &Phase,
        changed: FluxChange<'_>,
        out: &mut Vec<(u32, f64)>,
    ) -> Result<(), RegimeError>;

    /// Throat `t` emptied; `phase` is already updated, `changed` holds the
    /// nodes that changed state in this emptying.
    fn on_emptied(&mut self, net: &Network, phase: &Phase, t: usize, changed: &Emptied);

    /// Throat `t` filled up completely (only regimes with negative rates).
    fn on_refilled(&mut self, _net: &Network, _phase: &Phase, _t: usize) {}

    /// Whether every rate is a sum of meniscus flux shares, so that scaling
    /// all fluxes by s scales all rates by s (true for the nonviscous and
    /// immobile regimes; the viscous liquid flow is not proportional to
    /// evaporation). The event loop applies an approximate solver's
    /// total-flux correction through this (see `Simulation::step`).
    fn rates_scale_with_fluxes(&self) -> bool {
        true
    }

    /// Liquid clusters, if the regime labels them (0 otherwise).
    fn cluster_count(&self) -> u32;

    /// Work counters of the effects this regime owns or leaves out.
    fn effects(&self) -> Vec<EffectCounter>;
}

/// Builds the regime a scene names, on the saturated network.
pub fn build(scene: &Scene, net: &Network, phase: &Phase) -> Box<dyn Regime> {
    match scene.liquid.regime {
        RegimeKind::Nonviscous => Box::new(Nonviscous::new(net, phase)),
        RegimeKind::Immobile => Box::new(Immobile),
        RegimeKind::Viscous => Box::new(Viscous::new(scene, net, phase)),
    }
}

/// Name of the cluster-labelling effect in `DryingEnd.effects`.
pub const CLUSTER_LABELLING: &str = "cluster_labelling";
