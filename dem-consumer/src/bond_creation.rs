//! How the parallel bonds start (`bond.created`).
//!
//! `"unloaded"` (the default): the bonds are made in the touching lattice
//! before any load, at zero force, so every load the aggregate carries
//! afterwards counts toward their strength — the saturated first frame
//! included.
//!
//! `"saturated_equilibrium"`: PFC, with which the paper was computed,
//! starts a parallel bond's force and moment at zero when the bond is made;
//! they grow only with the relative motion that follows, and what the
//! packing carried before stays "locked in" (Potyondy & Cundall 2004). For
//! the stiff aggregate the paper starts "with a fully saturated network …
//! and the particles in mechanical equilibrium". So here the first frame is
//! relaxed to equilibrium with bonds that cannot break, and then every
//! intact bond is made stress-free in that state: the force and moment it
//! carries there are locked in — they stay in the pair while the bond holds
//! and go with it when it breaks — and only what is added afterwards counts
//! toward its strength. Both engines check the strength that way (the
//! kernel's `slot_forces` and the static engine's ranking).
//!
//! Why the bonds stand during that first relaxation instead of the
//! packing alone: a simple cubic packing of spheres without bonds has no
//! equilibrium under the capillary load (with free spins it rolls apart,
//! frictionless it buckles; `docs/notes/2026-12-19-bonds-created-in-saturated-equilibrium.md`).
//! Of the normal load the bonds take only `k̄_n A / (k̄_n A + k_n/2)`
//! (0.4 % for Table 1); what they must hold for the packing to stand are
//! the moments, and those are what this reading locks in.

use crate::dem::Dem;
use crate::relax::{Engine, RelaxOutcome, Relaxation};

/// Unbalanced-force ratio the dynamic engine's first relaxation must
/// reach: the bonds are made in an equilibrium, not in a transient. At
/// 10⁻⁹ the soft bond modes still creep afterwards by 0.4 % of σ̄_c
/// (4×4×6, Table 1); at 10⁻¹³, the held-load tests' level, by < 10⁻⁶.
pub const CREATION_TOLERANCE: f64 = 1e-13;
/// Step cap of that relaxation.
pub const CREATION_MAX_STEPS: u64 = 2_000_000;

/// Relaxes the current (first) frame with bonds that cannot break, then
/// locks in what every bond carries (see the module docs). The bonds are
/// made only if the relaxation converged and was not interrupted; the
/// outcome is that of the relaxation.
pub fn create_in_saturated_equilibrium(dem: &mut Dem, engine: &mut Engine) -> RelaxOutcome {
    // Unbreakable bonds: nothing reaches the break callback.
    let mut no_breaks = |_: u32, _: &crate::kernel::BreakEvent, _: u64| {};
    let out = dem.with_unbreakable_bonds(|dem| match engine {
        Engine::Dynamic(e) => {
            let cap = (e.tolerance, e.max_steps);
            (e.tolerance, e.max_steps) = (CREATION_TOLERANCE, CREATION_MAX_STEPS);
            let out = e.relax(dem, &mut no_breaks);
            (e.tolerance, e.max_steps) = cap;
            out
        }
        Engine::Static(e) => e.relax(dem, &mut no_breaks),
    });
    if out.converged && !out.interrupted {
        dem.lock_in_bond_loads(|dem, d, p| engine.bond_load(dem, d, p).map(|(l, _)| l));
    }
    out
}
