//! Particle and bond geometry as the recording header describes it:
//! `Px × Py × Pz` spheres of radius `R`, particle `(i,j,k)` at `2R·(i,j,k)`
//! with index `i + Px(j + Py k)`, z up; bonds between lattice neighbours,
//! x-bonds first, then y, then z, each group ordered by its lower particle
//! index (the upper one is `i+1`, `i+Px` or `i+Px·Py`).

use protocol::RecordingHeader;

use crate::{InspectError, Result};

#[derive(Debug, Clone, PartialEq)]
pub struct Lattice {
    /// Particles along x, y, z.
    pub size: [usize; 3],
    pub radius_m: f64,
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
        let size = header.lattice.map(|n| n as usize);
        if size.contains(&0) {
            return Err(bad(format!(
                "lattice {:?} has an empty axis",
                header.lattice
            )));
        }
        let r = header.particle_radius_m;
        if !(r.is_finite() && r > 0.0) {
            return Err(bad(format!(
                "particle_radius_m = {r} is not a positive length"
            )));
        }
        let lattice = Lattice { size, radius_m: r };
        let particles = size[0]
            .checked_mul(size[1])
            .and_then(|n| n.checked_mul(size[2]))
            .filter(|&n| n <= u32::MAX as usize)
            .ok_or_else(|| bad(format!("lattice {:?} is too large", header.lattice)))?;
        if particles != header.particle_count as usize {
            return Err(bad(format!(
                "lattice {:?} has {particles} particles but particle_count = {}",
                header.lattice, header.particle_count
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

    pub fn particle_count(&self) -> usize {
        self.size.iter().product()
    }

    /// Lattice spacing = particle diameter \[m\].
    pub fn spacing_m(&self) -> f64 {
        2.0 * self.radius_m
    }

    pub fn coords(&self, p: usize) -> [usize; 3] {
        let [px, py, _] = self.size;
        [p % px, (p / px) % py, p / (px * py)]
    }

    pub fn index(&self, c: [usize; 3]) -> usize {
        c[0] + self.size[0] * (c[1] + self.size[1] * c[2])
    }

    /// Reference position of particle `p` \[m\].
    pub fn position_m(&self, p: usize) -> [f64; 3] {
        self.coords(p).map(|c| c as f64 * self.spacing_m())
    }

    /// Index step to the neighbour along `axis`.
    pub fn stride(&self, axis: usize) -> usize {
        match axis {
            0 => 1,
            1 => self.size[0],
            _ => self.size[0] * self.size[1],
        }
    }

    /// Bonds along `axis`.
    pub fn bonds_along(&self, axis: usize) -> usize {
        let mut s = self.size;
        s[axis] -= 1;
        s.iter().product()
    }

    pub fn bond_count(&self) -> usize {
        (0..3).map(|a| self.bonds_along(a)).sum()
    }

    /// Every bond in id order.
    pub fn bonds(&self) -> Vec<Bond> {
        let mut out = Vec::with_capacity(self.bond_count());
        for axis in 0..3 {
            let stride = self.stride(axis);
            for p in 0..self.particle_count() {
                if self.coords(p)[axis] + 1 < self.size[axis] {
                    out.push(Bond {
                        particles: [p as u32, (p + stride) as u32],
                        axis: axis as u8,
                    });
                }
            }
        }
        out
    }

    /// Axis of bond `id` (x-bonds first, then y, then z).
    pub fn axis_of_bond(&self, id: usize) -> Option<u8> {
        let (nx, ny) = (self.bonds_along(0), self.bonds_along(1));
        match id {
            i if i < nx => Some(0),
            i if i < nx + ny => Some(1),
            i if i < self.bond_count() => Some(2),
            _ => None,
        }
    }

    /// Axis of the bond between particles `a` and `b`, if they are lattice
    /// neighbours.
    pub fn bond_axis(&self, a: u32, b: u32) -> Option<u8> {
        let n = self.particle_count();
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
        self.size.map(|n| (n - 1) as f64 * self.spacing_m())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lattice(size: [usize; 3]) -> Lattice {
        Lattice {
            size,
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
        let nx = l.bonds_along(0);
        let ny = l.bonds_along(1);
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
