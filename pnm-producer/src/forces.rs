//! Capillary forces on the particles (Eq. 11): F_p = f Σ_j S_j û_pj over
//! the faces j the particle is a corner of, û_pj the unit vector from the
//! particle centre to the face centre, one of (±1,±1,0)/√2 and its
//! permutations. Wall faces (sides, bottom) carry no throat and count as
//! S = 0, which is what pushes surface particles inward.
//!
//! The incidence is built once (CSR by particle). A particle's force is
//! always recomputed as a fresh sum in incidence order, never updated by
//! increments, so equal saturations give bitwise-equal forces.

use std::f64::consts::FRAC_1_SQRT_2;

use crate::network::Network;
use crate::phase::Phase;

#[derive(Debug, Clone)]
pub struct Incidence {
    /// Particle p's faces are `ptr[p]..ptr[p+1]`.
    pub ptr: Vec<u32>,
    pub throat: Vec<u32>,
    pub direction: Vec<[f64; 3]>,
    /// The four particles of each throat's face.
    pub throat_particles: Vec<[u32; 4]>,
}

impl Incidence {
    pub fn build(net: &Network) -> Self {
        let p_count = net.particle_count();
        let mut entries: Vec<(u32, u32, [f64; 3])> = Vec::with_capacity(4 * net.throat_count);
        let mut throat_particles = Vec::with_capacity(net.throat_count);
        for t in 0..net.throat_count {
            let corners = net.face_particles(t);
            // Face centre and corners in units of R: the centre is the mean
            // of the corners, so each difference is exactly (±1,±1,0) up to
            // permutation (lattice spacing 2R).
            let mut centre2 = [0i64; 3];
            for c in corners {
                for d in 0..3 {
                    centre2[d] += 2 * c[d] as i64;
                }
            }
            let mut tp = [0u32; 4];
            for (k, c) in corners.into_iter().enumerate() {
                let p = net.particle_index(c) as u32;
                tp[k] = p;
                let mut dir = [0.0; 3];
                for d in 0..3 {
                    // (centre − corner) in units of R = (Σ 2c)/4 − 2c, times ½ for spacing 2R.
                    let diff = centre2[d] - 8 * c[d] as i64; // in units of R/4
                    dir[d] = match diff.signum() {
                        1 => FRAC_1_SQRT_2,
                        -1 => -FRAC_1_SQRT_2,
                        _ => 0.0,
                    };
                }
                entries.push((p, t as u32, dir));
            }
            throat_particles.push(tp);
        }
        entries.sort_by_key(|e| (e.0, e.1));
        let mut ptr = vec![0u32; p_count + 1];
        for e in &entries {
            ptr[e.0 as usize + 1] += 1;
        }
        for p in 0..p_count {
            ptr[p + 1] += ptr[p];
        }
        Self {
            ptr,
            throat: entries.iter().map(|e| e.1).collect(),
            direction: entries.iter().map(|e| e.2).collect(),
            throat_particles,
        }
    }

    pub fn faces(&self, p: usize) -> std::ops::Range<usize> {
        self.ptr[p] as usize..self.ptr[p + 1] as usize
    }

    /// F_p \[N\] for the current saturations.
    pub fn force(&self, p: usize, phase: &Phase, scale_n: f64) -> [f64; 3] {
        let mut s = [0.0; 3];
        for k in self.faces(p) {
            let t = self.throat[k] as usize;
            let sat = phase.saturation_of(t);
            let d = self.direction[k];
            s[0] += sat * d[0];
            s[1] += sat * d[1];
            s[2] += sat * d[2];
        }
        [scale_n * s[0], scale_n * s[1], scale_n * s[2]]
    }
}

/// Sum of all particle forces and the bound round-off allows for it: each
/// face's four vectors cancel exactly, so only the summation error remains.
pub fn force_sum(forces: &[[f64; 3]], scale_n: f64) -> ([f64; 3], f64) {
    let mut s = [0.0; 3];
    for f in forces {
        for d in 0..3 {
            s[d] += f[d];
        }
    }
    (
        s,
        64.0 * f64::EPSILON * scale_n * forces.len().max(1) as f64,
    )
}

/// Panics (debug builds) if the forces do not sum to zero.
pub fn debug_check_zero_sum(forces: &[[f64; 3]], scale_n: f64) {
    if cfg!(debug_assertions) {
        let (s, tol) = force_sum(forces, scale_n);
        assert!(
            s.iter().all(|c| c.abs() <= tol),
            "capillary forces do not sum to zero: {s:?} (tolerance {tol:e} N)"
        );
    }
}
