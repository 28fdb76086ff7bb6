//! Bonds made in the saturated equilibrium (`bond.created =
//! "saturated_equilibrium"`).
//!
//! PFC, with which the paper was computed, starts a parallel bond's force
//! and moment at zero when the bond is created; they grow only with the
//! relative motion that follows (Potyondy & Cundall 2004: what the packing
//! carried before stays "locked in" at the contacts). For the stiff
//! aggregate the paper starts "with a fully saturated network … and the
//! particles in mechanical equilibrium". This reading: the first frame is
//! relaxed with every bond dormant — contacts and capillary forces only, so
//! nothing can break — and then every intact bond is made stress-free in
//! that configuration: its normal force counts from the overlap reached
//! there, its shear force and moment start at zero. The contacts keep what
//! they carry; the replay then goes on as with bonds made unloaded.

use crate::dem::Dem;
use crate::kernel::{MODEL_NONE, MODEL_PARALLEL};
use crate::relax::{DynamicRelaxation, RelaxOutcome, Relaxation};

/// Ratio the dormant-bond relaxation must reach: the bonds are made in an
/// equilibrium, not in a transient.
pub const CREATION_TOLERANCE: f64 = 1e-9;
/// Step cap of that relaxation.
pub const CREATION_MAX_STEPS: u64 = 2_000_000;

impl Dem {
    /// Relax the current load with every bond dormant, then make the bonds
    /// stress-free in the state reached (see the module docs). The outcome
    /// is that of the dormant relaxation; the bonds are made only if it
    /// converged and was not interrupted.
    pub fn create_bonds_in_equilibrium(&mut self) -> RelaxOutcome {
        assert_eq!(
            self.effect_set.model, MODEL_PARALLEL,
            "material validation admits only parallel bonds here"
        );
        self.effect_set.model = MODEL_NONE;
        let spins = self.effect_set.rotation;
        // Free spins roll the unbonded cubic packing apart; held, the
        // contacts stick (see the dated note).
        self.effect_set.rotation = false;
        let mut dormant = DynamicRelaxation::new(CREATION_TOLERANCE, CREATION_MAX_STEPS, 10, 0);
        let out = dormant.relax(self, &mut |_, _, _| {
            unreachable!("a dormant bond cannot break")
        });
        self.effect_set.model = MODEL_PARALLEL;
        self.effect_set.rotation = spins;
        if out.converged && !out.interrupted {
            for (d, p) in self.lattice.slots() {
                let (_, overlap) = self.pair_geometry(d, p, &self.particles.displacement_m);
                let b = &mut self.bonds.dirs[d];
                b.bond_rest_overlap_m[p] = overlap;
                b.bond_shear_n[p] = [0.0; 3];
                b.bond_moment_nm[p] = [0.0; 3];
            }
        }
        out
    }
}
