//! The simple cubic packing rebuilt from a recording header: the shared
//! numbering ([`protocol::lattice`]: particle index `i + Px·(j + Py·k)`,
//! bonds by direction and slot, public ids x then y then z) plus the
//! reference geometry: particle `(i,j,k)` sits at `2R·(i,j,k)` (z up).
//! Bonds are stored by direction in *slots* indexed by their lower particle
//! `p`, so the upper particle is always `p + stride(d)`: the hot loop needs
//! no index arrays. A slot whose upper neighbour would fall off the lattice
//! holds no bond (its outputs stay zero).

use protocol::lattice::CubicLattice;

use crate::error::DemError;

/// Unit vectors of the three bond directions in the reference state.
pub const AXES: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// The numbering (its fields and methods through `Deref`) and the radius.
#[derive(Debug, Clone, PartialEq)]
pub struct Lattice {
    numbering: CubicLattice,
    pub radius_m: f64,
}

impl std::ops::Deref for Lattice {
    type Target = CubicLattice;

    fn deref(&self) -> &CubicLattice {
        &self.numbering
    }
}

impl Lattice {
    pub fn new(dims: [usize; 3], radius_m: f64) -> Result<Self, DemError> {
        let numbering = CubicLattice::new(dims).map_err(|e| DemError::Geometry(e.to_string()))?;
        if !(radius_m.is_finite() && radius_m > 0.0) {
            return Err(DemError::Geometry(format!(
                "particle radius {radius_m} m is not a positive finite number"
            )));
        }
        Ok(Self {
            numbering,
            radius_m,
        })
    }

    /// Reference (undeformed) centre of particle `p`.
    pub fn position_m(&self, p: usize) -> [f64; 3] {
        let c = self.coords(p);
        let s = 2.0 * self.radius_m;
        [s * c[0] as f64, s * c[1] as f64, s * c[2] as f64]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_empty_or_bad_geometry() {
        assert!(Lattice::new([0, 2, 2], 1.0).is_err());
        assert!(Lattice::new([2, 2, 2], f64::NAN).is_err());
        assert!(Lattice::new([2, 2, 2], -1.0).is_err());
    }
}
