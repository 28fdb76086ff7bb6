//! The numbering of the simple cubic packing, which every message that
//! names a particle or a bond refers to (`BondBreak.bond`,
//! `BondBreak.particles`, snapshot arrays): one definition for the
//! producer, the consumer and the inspector.
//!
//! Particle `(i, j, k)` has index `i + Px·(j + Py·k)` (z up). There is one
//! bond per lattice-neighbour pair. A bond is addressed by its direction
//! `d` (0 = x, 1 = y, 2 = z) and its *slot*, the index `p` of its lower
//! particle; the upper one is `p + stride(d)` with strides
//! `(1, Px, Px·Py)`. Public bond ids number the x-bonds first, then y,
//! then z, each group in order of the lower particle (5×5×10 → 625 bonds,
//! 10×10×20 → 5 500: the paper's counts). Geometry (the radius, positions)
//! is the users' business: this module knows indices only.

/// A lattice that cannot be numbered.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LatticeError {
    #[error("lattice {0:?} has an empty dimension")]
    Empty([usize; 3]),
    #[error("lattice {0:?} is too large (more than 2^32 - 1 particles)")]
    TooLarge([usize; 3]),
}

/// The numbering of a `Px × Py × Pz` lattice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CubicLattice {
    /// Particles along x, y, z.
    pub dims: [usize; 3],
    /// Index offset from a particle to its +x, +y, +z neighbour.
    pub strides: [usize; 3],
    pub particle_count: usize,
    /// Bonds in each direction: `(Px-1)·Py·Pz`, `Px·(Py-1)·Pz`, `Px·Py·(Pz-1)`.
    pub bonds_per_dir: [usize; 3],
}

impl CubicLattice {
    /// Refuses an empty dimension, and more particles than a `u32` index
    /// (the wire type of particle ids) can name.
    pub fn new(dims: [usize; 3]) -> Result<Self, LatticeError> {
        if dims.contains(&0) {
            return Err(LatticeError::Empty(dims));
        }
        let [px, py, pz] = dims;
        let particle_count = px
            .checked_mul(py)
            .and_then(|v| v.checked_mul(pz))
            .filter(|&n| n <= u32::MAX as usize)
            .ok_or(LatticeError::TooLarge(dims))?;
        Ok(Self {
            dims,
            strides: [1, px, px * py],
            particle_count,
            bonds_per_dir: [(px - 1) * py * pz, px * (py - 1) * pz, px * py * (pz - 1)],
        })
    }

    pub fn bond_count(&self) -> usize {
        self.bonds_per_dir.iter().sum()
    }

    /// Index of the particle at lattice coordinates `c`.
    pub fn index(&self, c: [usize; 3]) -> usize {
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// Lattice coordinates of particle `p`.
    pub fn coords(&self, p: usize) -> [usize; 3] {
        let [px, py, _] = self.dims;
        [p % px, (p / px) % py, p / (px * py)]
    }

    /// Whether slot `p` of direction `d` holds a bond (its +d neighbour exists).
    pub fn slot_has_bond(&self, d: usize, p: usize) -> bool {
        p < self.particle_count && self.coords(p)[d] + 1 < self.dims[d]
    }

    /// Public id of the bond in slot `p` of direction `d` (None if no bond).
    pub fn bond_id(&self, d: usize, p: usize) -> Option<u32> {
        if !self.slot_has_bond(d, p) {
            return None;
        }
        let [px, py, _] = self.dims;
        let [i, j, k] = self.coords(p);
        let offset: usize = self.bonds_per_dir[..d].iter().sum();
        let within = match d {
            0 => (px - 1) * (j + py * k) + i,
            1 => px * (py - 1) * k + px * j + i,
            _ => p,
        };
        Some((offset + within) as u32)
    }

    /// Inverse of [`Self::bond_id`]: direction and slot (= lower particle).
    pub fn bond_slot(&self, id: u32) -> Option<(usize, usize)> {
        let mut id = id as usize;
        let [px, py, _] = self.dims;
        for d in 0..3 {
            if id < self.bonds_per_dir[d] {
                let p = match d {
                    0 => {
                        let row = id / (px - 1);
                        row * px + id % (px - 1)
                    }
                    1 => {
                        let per_layer = px * (py - 1);
                        let k = id / per_layer;
                        k * px * py + id % per_layer
                    }
                    _ => id,
                };
                return Some((d, p));
            }
            id -= self.bonds_per_dir[d];
        }
        None
    }

    /// Particles joined by the bond in slot `p` of direction `d`, lower first.
    pub fn bond_particles(&self, d: usize, p: usize) -> [u32; 2] {
        [p as u32, (p + self.strides[d]) as u32]
    }

    /// Every slot that holds a bond, as `(d, p)`, in bond-id order: by
    /// direction, then by lower particle — also the order of the consumer's
    /// slot arrays, which every sum over bonds follows (floating-point sums
    /// must not depend on the loop that visits them). Coordinates are
    /// stepped, not divided out per slot.
    pub fn slots(&self) -> Slots {
        Slots {
            dims: self.dims,
            d: 0,
            c: [0; 3],
            p: 0,
        }
    }
}

/// Iterator of [`CubicLattice::slots`]; owns a copy of the dimensions, so
/// whatever holds the lattice may be changed while it runs.
#[derive(Debug, Clone)]
pub struct Slots {
    dims: [usize; 3],
    d: usize,
    /// Coordinates of particle `p`.
    c: [usize; 3],
    p: usize,
}

impl Iterator for Slots {
    type Item = (usize, usize);

    fn next(&mut self) -> Option<(usize, usize)> {
        while self.d < 3 {
            if self.c[2] == self.dims[2] {
                self.d += 1;
                self.c = [0; 3];
                self.p = 0;
                continue;
            }
            let (d, p, c) = (self.d, self.p, self.c);
            self.p += 1;
            self.c[0] += 1;
            if self.c[0] == self.dims[0] {
                self.c[0] = 0;
                self.c[1] += 1;
                if self.c[1] == self.dims[1] {
                    self.c[1] = 0;
                    self.c[2] += 1;
                }
            }
            if c[d] + 1 < self.dims[d] {
                return Some((d, p));
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_are_the_bonded_slots_in_slot_array_order() {
        for dims in [[1, 1, 1], [1, 3, 2], [4, 1, 1], [5, 5, 10], [3, 4, 5]] {
            let l = CubicLattice::new(dims).unwrap();
            let expected: Vec<(usize, usize)> = (0..3)
                .flat_map(|d| (0..l.particle_count).map(move |p| (d, p)))
                .filter(|&(d, p)| l.slot_has_bond(d, p))
                .collect();
            let got: Vec<(usize, usize)> = l.slots().collect();
            assert_eq!(got, expected, "{dims:?}");
            assert_eq!(got.len(), l.bond_count(), "{dims:?}");
        }
    }

    #[test]
    fn bond_counts_match_the_paper() {
        // Known counts (paper): 5×5×10 → 625 bonds, 10×10×20 → 5 500.
        assert_eq!(CubicLattice::new([5, 5, 10]).unwrap().bond_count(), 625);
        assert_eq!(CubicLattice::new([10, 10, 20]).unwrap().bond_count(), 5500);
    }

    #[test]
    fn bond_ids_are_dense_ordered_and_invertible() {
        let l = CubicLattice::new([3, 4, 5]).unwrap();
        let mut next = 0u32;
        for (d, p) in l.slots() {
            // x-bonds first, then y, then z, each by lower particle index.
            assert_eq!(l.bond_id(d, p), Some(next));
            assert_eq!(l.bond_slot(next), Some((d, p)));
            let [a, b] = l.bond_particles(d, p);
            let (ca, cb) = (l.coords(a as usize), l.coords(b as usize));
            assert_eq!(cb[d], ca[d] + 1);
            assert_eq!(l.index(ca), a as usize);
            next += 1;
        }
        assert_eq!(next as usize, l.bond_count());
        assert_eq!(l.bond_slot(next), None);
    }

    #[test]
    fn refuses_what_it_cannot_number() {
        assert_eq!(
            CubicLattice::new([0, 2, 2]),
            Err(LatticeError::Empty([0, 2, 2]))
        );
        let big = [1 << 11, 1 << 11, 1 << 11];
        assert_eq!(CubicLattice::new(big), Err(LatticeError::TooLarge(big)));
    }
}
