//! Particle and bond geometry as the recording header describes it:
//! `Px × Py × Pz` spheres of radius `R`, particle `(i,j,k)` at `2R·(i,j,k)`,
//! z up, numbered as every crate numbers them ([`protocol::lattice`]:
//! index `i + Px(j + Py k)`; bonds x first, then y, then z, each group by
//! its lower particle).

use protocol::RecordingHeader;
use protocol::lattice::CubicLattice;

use crate::{InspectError, Result};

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

/// One bond: its two particles (lower index first) and its axis (0, 1, 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bond {
    pub particles: [u32; 2],
    pub axis: u8,
}

impl Lattice {
    /// The lattice of `header`, checked against the counts the header
    /// states; `path` names the recording in errors.
    pub fn from_header(header: &RecordingHeader, path: &str) -> Result<Self> {
        let bad = |reason: String| InspectError::recording(path, format!("header: {reason}"));
        let numbering = CubicLattice::new(header.lattice.map(|n| n as usize))
            .map_err(|e| bad(e.to_string()))?;
        let r = header.particle_radius_m;
        if !(r.is_finite() && r > 0.0) {
            return Err(bad(format!(
                "particle_radius_m = {r} is not a positive length"
            )));
        }
        let lattice = Lattice {
            numbering,
            radius_m: r,
        };
        if lattice.particle_count != header.particle_count as usize {
            return Err(bad(format!(
                "lattice {:?} has {} particles but particle_count = {}",
                header.lattice, lattice.particle_count, header.particle_count
            )));
        }
        if lattice.bond_count() != header.bond_count as usize {
            return Err(bad(format!(
                "lattice {:?} has {} bonds but bond_count = {}",
                header.lattice,
                lattice.bond_count(),
                header.bond_count
            )));
        }
        Ok(lattice)
    }

    /// Lattice spacing = particle diameter \[m\].
    pub fn spacing_m(&self) -> f64 {
        2.0 * self.radius_m
    }

    /// Reference position of particle `p` \[m\].
    pub fn position_m(&self, p: usize) -> [f64; 3] {
        self.coords(p).map(|c| c as f64 * self.spacing_m())
    }

    /// Every bond in id order.
    pub fn bonds(&self) -> Vec<Bond> {
        self.slots()
            .map(|(d, p)| Bond {
                particles: self.bond_particles(d, p),
                axis: d as u8,
            })
            .collect()
    }

    /// Axis of bond `id` (x-bonds first, then y, then z).
    pub fn axis_of_bond(&self, id: usize) -> Option<u8> {
        let id = u32::try_from(id).ok()?;
        self.bond_slot(id).map(|(d, _)| d as u8)
    }

    /// Axis of the bond between particles `a` and `b`, if they are lattice
    /// neighbours.
    pub fn bond_axis(&self, a: u32, b: u32) -> Option<u8> {
        let n = self.particle_count;
        if a as usize >= n || b as usize >= n {
            return None;
        }
        let (ca, cb) = (self.coords(a as usize), self.coords(b as usize));
        let diff: Vec<usize> = (0..3).filter(|&d| ca[d] != cb[d]).collect();
        match diff.as_slice() {
            [d] if ca[*d].abs_diff(cb[*d]) == 1 => Some(*d as u8),
            _ => None,
        }
    }

    /// Extent of the particle centres: the far corner \[m\] (the near one is 0).
    pub fn extent_m(&self) -> [f64; 3] {
        self.dims.map(|n| (n - 1) as f64 * self.spacing_m())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lattice(size: [usize; 3]) -> Lattice {
        Lattice {
            numbering: CubicLattice::new(size).unwrap(),
            radius_m: 1e-7,
        }
    }

    #[test]
    fn bond_counts_match_the_papers() {
        assert_eq!(lattice([5, 5, 10]).bond_count(), 625);
        assert_eq!(lattice([10, 10, 20]).bond_count(), 5500);
        assert_eq!(lattice([10, 10, 20]).bonds().len(), 5500);
    }

    #[test]
    fn bonds_are_x_then_y_then_z_by_lower_index() {
        let l = lattice([3, 2, 2]);
        let b = l.bonds();
        let [nx, ny, _] = l.bonds_per_dir;
        assert_eq!(b[0].particles, [0, 1]);
        assert_eq!(b[1].particles, [1, 2]);
        assert_eq!(b[2].particles, [3, 4]);
        assert_eq!(b[nx].particles, [0, 3]);
        assert_eq!(b[nx + ny].particles, [0, 6]);
        for (axis, range) in [(0, 0..nx), (1, nx..nx + ny), (2, nx + ny..b.len())] {
            let group = &b[range];
            assert!(group.iter().all(|x| x.axis == axis));
            assert!(
                group
                    .windows(2)
                    .all(|w| w[0].particles[0] < w[1].particles[0])
            );
            for x in group {
                assert_eq!(l.bond_axis(x.particles[0], x.particles[1]), Some(axis));
            }
        }
        assert_eq!(l.bond_axis(2, 3), None, "wraps around a row");
        assert_eq!(l.position_m(l.index([2, 1, 1])), [4e-7, 2e-7, 2e-7]);
    }
}
