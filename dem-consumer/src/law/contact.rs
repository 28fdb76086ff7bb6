//! Linear contact (Cundall & Strack): `F_n = K_n U_n` for overlap `U_n`,
//! incremental shear `ΔF_s = −K_s V_s Δt`, Coulomb cap `|F_s| ≤ μ F_n`.
//!
//! Stiffnesses here are *contact* stiffnesses: two balls with per-ball
//! stiffness `k` in series give `K = k_i k_j/(k_i+k_j) = k/2` (docs/architecture.md, Contacts and bonds).

use super::{ContactPart, PairMotion};
#[cfg(target_arch = "x86_64")]
use crate::kernel::simd::{L3, MotionLanes, dot3, mask_bits, scale3, select3, sub3};
use crate::vec3::{V3, dot, scale, sub};
#[cfg(target_arch = "x86_64")]
use pulp::{f64x4, m64x4, x86::V3 as Avx2};

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLaw {
    pub normal_stiffness_n_m: f64,
    pub shear_stiffness_n_m: f64,
    pub friction: f64,
}

impl ContactLaw {
    /// Contact between two equal balls of per-ball stiffnesses `k_n`, `k_s`.
    pub fn from_per_ball(k_n: f64, k_s: f64, friction: f64) -> Self {
        Self {
            normal_stiffness_n_m: series(k_n, k_n),
            shear_stiffness_n_m: series(k_s, k_s),
            friction,
        }
    }

    /// Shear force carried over from the last step, turned into the current
    /// contact plane, plus this step's increment. Turning by projection is
    /// enough for the small rotations of a quasi-static lattice; the
    /// magnitude change it causes is second order in the rotation.
    #[inline(always)]
    pub fn shear_update(&self, old: V3, n: V3, v_shear: V3, dt: f64) -> V3 {
        let o = sub(old, scale(n, dot(old, n)));
        sub(o, scale(v_shear, self.shear_stiffness_n_m * dt))
    }

    /// The contact spring's part of a slot in the explicit kernel: the
    /// spring acts while the balls touch or while a bond grips it
    /// (`gripped`: then in tension too, and without slip); otherwise the
    /// shear force is capped at `μ F_n` (`frictional`) or zero.
    #[inline(always)]
    pub(crate) fn part(
        &self,
        m: &PairMotion,
        old_shear: V3,
        dt: f64,
        frictional: bool,
        gripped: bool,
    ) -> ContactPart {
        let touching = m.overlap > 0.0;
        let mut c = ContactPart {
            f_n: 0.0,
            f_s: [0.0; 3],
            active: touching || gripped,
            touching,
            friction: 0,
        };
        if c.active {
            c.f_n = self.normal_stiffness_n_m * m.overlap;
            c.f_s = self.shear_update(old_shear, m.n, m.vs, dt);
            if !gripped {
                if frictional {
                    c.friction += 1;
                    c.f_s = coulomb_cap(c.f_s, self.friction * c.f_n);
                } else {
                    c.f_s = [0.0; 3];
                }
            }
        }
        c
    }

    /// [`Self::part`] for four slots (see `crate::kernel::simd`): the
    /// spring where the balls touch or `gripped` holds it (`None`: a law
    /// that never grips), capped or zeroed where it is free.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub(crate) fn part_lanes(
        &self,
        s: Avx2,
        m: &MotionLanes,
        old_shear: L3,
        dt: f64,
        frictional: bool,
        gripped: Option<m64x4>,
    ) -> ContactLanes {
        let zero = s.splat_f64x4(0.0);
        let k = |x: f64| s.splat_f64x4(x);
        let touching = s.cmp_gt_f64x4(m.overlap, zero);
        let (active, free) = match gripped {
            Some(g) => (
                s.or_m64x4(touching, g),
                s.and_m64x4(touching, s.not_m64x4(g)),
            ),
            None => (touching, touching),
        };
        let f_n_on = s.mul_f64x4(k(self.normal_stiffness_n_m), m.overlap);
        let o = sub3(s, old_shear, scale3(s, m.n, dot3(s, old_shear, m.n)));
        let f_s_on = sub3(s, o, scale3(s, m.vs, k(self.shear_stiffness_n_m * dt)));
        let mut f_s_free = [zero; 3];
        let mut friction = 0;
        if frictional {
            friction = (mask_bits(s, free) as u64).count_ones() as u64;
            f_s_free = f_s_on;
            let limit = s.mul_f64x4(k(self.friction), f_n_on);
            let m2 = dot3(s, f_s_on, f_s_on);
            let over = s.cmp_gt_f64x4(m2, s.mul_f64x4(limit, limit));
            if mask_bits(s, s.and_m64x4(over, free)) != 0 {
                let m = s.sqrt_f64x4(m2);
                let scaled = scale3(s, f_s_on, s.div_f64x4(limit, m));
                let capped = select3(s, s.cmp_gt_f64x4(limit, zero), scaled, [zero; 3]);
                f_s_free = select3(s, over, capped, f_s_on);
            }
        }
        let f_s = match gripped {
            Some(g) => select3(s, g, f_s_on, f_s_free),
            None => f_s_free,
        };
        ContactLanes {
            f_n: s.select_f64x4(active, f_n_on, zero),
            f_s: select3(s, active, f_s, [zero; 3]),
            active,
            friction,
        }
    }

    /// Elastic energy \[J\] of a closed contact with overlap `overlap` and
    /// shear force `shear`: `½ K_n U_n² + |F_s|²/(2 K_s)`.
    pub fn energy_j(&self, overlap: f64, shear: V3) -> f64 {
        let mut e = 0.5 * self.normal_stiffness_n_m * overlap * overlap;
        if self.shear_stiffness_n_m > 0.0 {
            e += 0.5 * dot(shear, shear) / self.shear_stiffness_n_m;
        }
        e
    }
}

/// The lanes of [`ContactPart`] (see [`ContactLaw::part_lanes`]).
#[cfg(target_arch = "x86_64")]
pub(crate) struct ContactLanes {
    pub f_n: f64x4,
    pub f_s: L3,
    pub active: m64x4,
    pub friction: u64,
}

/// Two springs in series.
pub fn series(a: f64, b: f64) -> f64 {
    if a + b > 0.0 { a * b / (a + b) } else { 0.0 }
}

/// Coulomb cap: scale `fs` down to `limit` if it exceeds it.
#[inline(always)]
pub fn coulomb_cap(fs: V3, limit: f64) -> V3 {
    // Compared squared: the root is only needed when the cap applies.
    let m2 = dot(fs, fs);
    if m2 > limit * limit {
        let m = m2.sqrt();
        if limit > 0.0 {
            scale(fs, limit / m)
        } else {
            [0.0; 3]
        }
    } else {
        fs
    }
}
