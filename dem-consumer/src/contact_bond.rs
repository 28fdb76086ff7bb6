//! Contact bond (PFC; paper Table 4): the linear contact law continued into
//! tension. It breaks as a *normal crack* when the tensile force `−F_n`
//! reaches `F_n,max`, or as a *shear crack* when `|F_s|` reaches `F_s,max`;
//! afterwards the pair is an ordinary frictional contact (its shear force
//! is set to the friction limit `μ max(F_n, 0)`).
//!
//! Stresses reported at break are force / `πR²` (the particle's
//! cross-section), since a contact bond has no area of its own.

use protocol::CrackKind;

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactBond {
    pub normal_strength_n: f64,
    pub shear_strength_n: f64,
    pub area_m2: f64,
}

impl ContactBond {
    /// The crack for tensile force `tension` (positive = tension) and shear
    /// force magnitude `shear`, if any; the larger ratio wins a tie-in-step.
    #[inline(always)]
    pub fn crack(&self, tension: f64, shear: f64) -> Option<CrackKind> {
        // Fast reject without division (the hot path).
        if tension < self.normal_strength_n && shear < self.shear_strength_n {
            return None;
        }
        let (normal, shear) = self.ratios(tension, shear);
        crate::crack::from_ratios(normal, shear)
    }

    /// Load-to-strength ratios `(−F_n/F_n,max, |F_s|/F_s,max)`.
    #[inline(always)]
    pub fn ratios(&self, tension: f64, shear: f64) -> (f64, f64) {
        (
            tension / self.normal_strength_n,
            shear / self.shear_strength_n,
        )
    }
}
