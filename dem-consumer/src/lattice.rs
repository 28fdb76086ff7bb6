//! The simple cubic packing rebuilt from a recording header: the shared
//! numbering ([`protocol::lattice`]: particle index `i + Px·(j + Py·k)`,
//! bonds by direction and slot, public ids x then y then z) plus the
//! reference geometry: particle `(i,j,k)` sits at `2R·(i,j,k)` (z up).
//! Bonds are stored by direction in *slots* indexed by their lower particle
//! `p`, so the upper particle is always `p + stride(d)`: the hot loop needs
//! no index arrays. A slot whose upper neighbour would fall off the lattice
//! holds no bond (its outputs stay zero).

use nalgebra::{Matrix3, Vector3};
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

    /// Mean reference position of `particles` (none: the origin).
    pub fn centroid_m(&self, particles: impl Iterator<Item = usize>) -> Vector3<f64> {
        let (mut sum, mut n) = (Vector3::zeros(), 0usize);
        for p in particles {
            sum += Vector3::from(self.position_m(p));
            n += 1;
        }
        sum * (1.0 / n.max(1) as f64)
    }
}

/// Orbital inertia per unit particle mass of points at `arms` from their
/// centre, `Σ (|x|² I − x xᵀ)` \[m²\].
pub fn orbital_inertia_m2(arms: impl Iterator<Item = Vector3<f64>>) -> Matrix3<f64> {
    let mut j = Matrix3::zeros();
    for x in arms {
        j += Matrix3::identity() * x.dot(&x) - x * x.transpose();
    }
    j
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
