//! Four slots at a time in AVX2, chosen at run time (pulp: safe
//! intrinsics behind a CPU check): the lane operations, the parts of a
//! slot every law shares (the pair's motion, [`motion`]; the totals,
//! dashpots and outputs, [`finish`]) and the loop over a run's groups
//! ([`groups`]). A bond law's four-lane path
//! (`crate::law::BondLaw::group`) is written with these, and the contact
//! spring's with `crate::law::contact::ContactLaw::part_lanes`.
//!
//! Every lane does exactly the scalar slot's operations in the scalar
//! order — IEEE add, mul, div and sqrt are the same per lane, and nothing is
//! fused — so results are bit-identical to the scalar law. The scalar
//! branches become selects: both sides are computed and one is kept, and
//! where the scalar code adds or subtracts a zero (a part that is off) the
//! lanes add or subtract the same zero. The `[f64; 3]` arrays are turned
//! into x/y/z lanes and back by 4×3 transposes: three loads and six
//! shuffles per vector array.

use core::arch::x86_64::__m256d;

use pulp::x86::V3 as Avx2;
use pulp::{cast, f64x4, m64, m64x4};

use crate::kernel::{Acc, Hot, Run, scalar_range};
use crate::law::BondLaw;
use crate::law::contact::ContactLanes;
use crate::vec3::V3;

pub(crate) type L3 = [f64x4; 3];

// ---------------------------------------------------------------------------
// Groups

/// Evaluates the run in groups of four with the law's lane path; returns
/// how many slots it did (the rest, fewer than four, is left to the scalar
/// code). A group the law declines (one of its bonds breaks) is redone one
/// slot at a time by the scalar code, so breaking stays in one place.
#[inline(always)]
pub(crate) fn run<B: BondLaw, const ROT: bool, const VISC: bool>(
    s: Avx2,
    h: &Hot<B>,
    r: &mut Run<'_>,
    acc: &mut Acc<'_>,
) -> usize {
    // pulp's `vectorize` left its closure outlined (every intrinsic became
    // a call, 20× slower), so the AVX2 context is a `target_feature`
    // function of our own.
    #[allow(unsafe_code)]
    // SAFETY: `s` exists only if the CPU has AVX and AVX2 (pulp checked
    // them at run time), the features `groups` is compiled for.
    unsafe {
        groups::<B, ROT, VISC>(s, h, r, acc)
    }
}

#[target_feature(enable = "avx,avx2")]
fn groups<B: BondLaw, const ROT: bool, const VISC: bool>(
    s: Avx2,
    h: &Hot<B>,
    r: &mut Run<'_>,
    acc: &mut Acc<'_>,
) -> usize {
    let n = r.ui.len() / 4 * 4;
    let mut at = 0;
    while at < n {
        if !B::group::<ROT, VISC>(s, h, r, acc, at) {
            scalar_range::<B, ROT, VISC>(h, r, acc, at, at + 4);
        }
        at += 4;
    }
    n
}

/// The lanes of `crate::law::PairMotion` for slots `at..at + 4`, and the
/// normal relative speed the dashpots need.
pub(crate) struct MotionLanes {
    pub n: L3,
    pub overlap: f64x4,
    pub vn: f64x4,
    pub vs: L3,
    /// Relative spin `ω_j − ω_i` (zero without rotation).
    pub dw: L3,
}

/// The pair motion of slots `at..at + 4`: the geometry of
/// `crate::kernel`'s `geometry`, the relative velocity of its
/// `slot_forces`.
#[inline(always)]
pub(crate) fn motion<B: BondLaw, const ROT: bool>(
    s: Avx2,
    h: &Hot<B>,
    r: &Run<'_>,
    d: usize,
    at: usize,
) -> MotionLanes {
    let g = at..at + 4;
    let k = |x: f64| s.splat_f64x4(x);
    let ui = load(s, &r.ui[g.clone()]);
    let uj = load(s, &r.uj[g.clone()]);
    let du = sub3(s, uj, ui);
    let mut dv = du;
    dv[d] = s.add_f64x4(dv[d], k(h.two_r));
    let len = s.sqrt_f64x4(dot3(s, dv, dv));
    let floor = k(1e-12 * h.two_r);
    let len = s.select_f64x4(s.cmp_gt_f64x4(len, floor), len, floor);
    let len_2r = s.add_f64x4(len, k(h.two_r));
    let inv = s.div_f64x4(k(1.0), s.mul_f64x4(len, len_2r));
    let n = scale3(s, dv, s.mul_f64x4(len_2r, inv));
    let overlap = s.mul_f64x4(
        neg(
            s,
            s.add_f64x4(s.mul_f64x4(k(2.0 * h.two_r), du[d]), dot3(s, du, du)),
        ),
        s.mul_f64x4(len, inv),
    );

    let vi = load(s, &r.vi[g.clone()]);
    let vj = load(s, &r.vj[g.clone()]);
    let mut vrel = sub3(s, vj, vi);
    let mut dw = [k(0.0); 3];
    if ROT {
        let wi = load(s, &r.wi[g.clone()]);
        let wj = load(s, &r.wj[g]);
        vrel = sub3(s, vrel, cross3(s, scale3(s, add3(s, wi, wj), k(h.r)), n));
        dw = sub3(s, wj, wi);
    }
    let vn = dot3(s, vrel, n);
    let vs = sub3(s, vrel, scale3(s, n, vn));
    MotionLanes {
        n,
        overlap,
        vn,
        vs,
        dw,
    }
}

/// The lanes of `crate::law::BondPart` for a group that does not break.
pub(crate) struct BondLanes {
    /// Elastic normal force (compression positive) and shear force.
    pub normal: f64x4,
    pub shear: L3,
    /// Moment on the upper particle, dashpots included.
    pub moment: L3,
    /// The bond's springs act (selects the viscous coefficient).
    pub holds: m64x4,
}

impl BondLanes {
    /// A law that adds nothing to the contact spring.
    #[inline(always)]
    pub(crate) fn none(s: Avx2) -> Self {
        let zero = s.splat_f64x4(0.0);
        Self {
            normal: zero,
            shear: [zero; 3],
            moment: [zero; 3],
            holds: s.splat_m64x4(m64::new(false)),
        }
    }
}

/// The end of `crate::kernel`'s `slot_forces` for slots `at..at + 4`:
/// the elastic totals (and their magnitude when measured), the dashpots,
/// and the force and moments stored; the friction count is added.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn finish<B: BondLaw, const ROT: bool, const VISC: bool>(
    s: Avx2,
    h: &Hot<B>,
    r: &mut Run<'_>,
    acc: &mut Acc<'_>,
    at: usize,
    m: &MotionLanes,
    c: &ContactLanes,
    b: &BondLanes,
) {
    let g = at..at + 4;
    let k = |x: f64| s.splat_f64x4(x);
    // Both shear parts lie in the contact plane, so |F|² = F_n² + |F_s|².
    let shear_elastic = add3(s, c.f_s, b.shear);
    let normal_elastic = s.add_f64x4(c.f_n, b.normal);
    if h.measure {
        let e = s.sqrt_f64x4(s.add_f64x4(
            s.mul_f64x4(normal_elastic, normal_elastic),
            dot3(s, shear_elastic, shear_elastic),
        ));
        acc.elastic += e.0;
        acc.elastic += e.1;
        acc.elastic += e.2;
        acc.elastic += e.3;
    } else {
        // The scalar path adds 0.0 per slot: a no-op on the sum, which
        // starts at +0 and only grows.
    }
    let mut normal_total = normal_elastic;
    let mut shear_total = shear_elastic;
    if VISC {
        // State index: bit 0 = contact spring, bit 1 = bond holds.
        let t = &h.viscous;
        let pick = |x: &[f64; 4]| {
            s.select_f64x4(
                c.active,
                s.select_f64x4(b.holds, k(x[3]), k(x[1])),
                s.select_f64x4(b.holds, k(x[2]), k(x[0])),
            )
        };
        normal_total = s.sub_f64x4(normal_total, s.mul_f64x4(pick(&t.normal_n_s_m), m.vn));
        shear_total = sub3(s, shear_total, scale3(s, m.vs, pick(&t.shear_n_s_m)));
    }
    let force = add3(s, scale3(s, m.n, normal_total), shear_total);
    store(s, &mut r.slots.force[g.clone()], force);
    if ROT {
        // −R n × F_s on both balls; the bond moment +M̄ on the upper, −M̄
        // on the lower.
        let t = scale3(s, cross3(s, shear_total, m.n), k(h.r));
        store(
            s,
            &mut r.slots.moment_lower[g.clone()],
            sub3(s, t, b.moment),
        );
        store(s, &mut r.slots.moment_upper[g], add3(s, t, b.moment));
    }
    acc.friction += c.friction;
}

/// The group of a law that adds nothing to the contact spring (no bond,
/// the contact bond): the spring, held where `gripped` holds it (`None`:
/// a law that never grips); false, with nothing stored, if `declines`
/// finds a lane of the spring's forces that may break.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn spring_group<B: BondLaw, const ROT: bool, const VISC: bool>(
    s: Avx2,
    h: &Hot<B>,
    r: &mut Run<'_>,
    acc: &mut Acc<'_>,
    at: usize,
    gripped: Option<m64x4>,
    declines: impl FnOnce(&ContactLanes) -> bool,
) -> bool {
    let g = at..at + 4;
    let m = motion::<B, ROT>(s, h, r, acc.d, at);
    let old = load(s, &r.slots.contact_shear[g.clone()]);
    let c = h.law.part_lanes(s, &m, old, h.dt, h.frictional, gripped);
    if declines(&c) {
        return false;
    }
    finish::<B, ROT, VISC>(s, h, r, acc, at, &m, &c, &BondLanes::none(s));
    store(s, &mut r.slots.contact_shear[g], c.f_s);
    true
}

/// The lanes of a run's intact flags.
#[inline(always)]
pub(crate) fn intact(r: &Run<'_>, at: usize) -> m64x4 {
    let b = &r.slots.intact[at..at + 4];
    m64x4(
        m64::new(b[0]),
        m64::new(b[1]),
        m64::new(b[2]),
        m64::new(b[3]),
    )
}

// ---------------------------------------------------------------------------
// Lanes

#[inline(always)]
pub(crate) fn mask_bits(s: Avx2, m: m64x4) -> i32 {
    s.avx._mm256_movemask_pd(cast(m))
}

#[inline(always)]
pub(crate) fn neg(s: Avx2, a: f64x4) -> f64x4 {
    s.xor_f64x4(a, s.splat_f64x4(-0.0))
}

/// Four consecutive scalars as one lane vector.
#[inline(always)]
pub(crate) fn load1(v: &[f64]) -> f64x4 {
    let a: [f64; 4] = v[..4].try_into().expect("four lanes");
    cast(a)
}

/// Four consecutive vectors `[a, b, c, d]` as lanes `[x, y, z]`.
#[inline(always)]
pub(crate) fn load(s: Avx2, v: &[V3]) -> L3 {
    let f = v[..4].as_flattened();
    let part = |i: usize| -> __m256d {
        let a: [f64; 4] = f[i..i + 4].try_into().expect("four lanes");
        cast(a)
    };
    let (r0, r1, r2) = (part(0), part(4), part(8));
    let x = &s.avx;
    // [a0 a1 c0 c1], [a2 b0 c2 d0], [b1 b2 d1 d2]
    let m03 = x._mm256_permute2f128_pd::<0x30>(r0, r1);
    let m14 = x._mm256_permute2f128_pd::<0x21>(r0, r2);
    let m25 = x._mm256_permute2f128_pd::<0x30>(r1, r2);
    [
        cast(x._mm256_shuffle_pd::<0b1010>(m03, m14)),
        cast(x._mm256_shuffle_pd::<0b0101>(m03, m25)),
        cast(x._mm256_shuffle_pd::<0b1010>(m14, m25)),
    ]
}

/// The inverse of [`load`].
#[inline(always)]
pub(crate) fn store(s: Avx2, v: &mut [V3], l: L3) {
    let x = &s.avx;
    let (lx, ly, lz): (__m256d, __m256d, __m256d) = (cast(l[0]), cast(l[1]), cast(l[2]));
    let m03 = x._mm256_shuffle_pd::<0b0000>(lx, ly);
    let m14 = x._mm256_shuffle_pd::<0b1010>(lz, lx);
    let m25 = x._mm256_shuffle_pd::<0b1111>(ly, lz);
    let rows: [[f64; 4]; 3] = [
        cast(x._mm256_permute2f128_pd::<0x20>(m03, m14)),
        cast(x._mm256_permute2f128_pd::<0x30>(m25, m03)),
        cast(x._mm256_permute2f128_pd::<0x31>(m14, m25)),
    ];
    v[..4]
        .as_flattened_mut()
        .copy_from_slice(rows.as_flattened());
}

// The operations of `crate::vec3`, lane-wise, in the same order.

#[inline(always)]
pub(crate) fn add3(s: Avx2, a: L3, b: L3) -> L3 {
    [
        s.add_f64x4(a[0], b[0]),
        s.add_f64x4(a[1], b[1]),
        s.add_f64x4(a[2], b[2]),
    ]
}

#[inline(always)]
pub(crate) fn sub3(s: Avx2, a: L3, b: L3) -> L3 {
    [
        s.sub_f64x4(a[0], b[0]),
        s.sub_f64x4(a[1], b[1]),
        s.sub_f64x4(a[2], b[2]),
    ]
}

#[inline(always)]
pub(crate) fn scale3(s: Avx2, a: L3, k: f64x4) -> L3 {
    [
        s.mul_f64x4(a[0], k),
        s.mul_f64x4(a[1], k),
        s.mul_f64x4(a[2], k),
    ]
}

#[inline(always)]
pub(crate) fn dot3(s: Avx2, a: L3, b: L3) -> f64x4 {
    s.add_f64x4(
        s.add_f64x4(s.mul_f64x4(a[0], b[0]), s.mul_f64x4(a[1], b[1])),
        s.mul_f64x4(a[2], b[2]),
    )
}

#[inline(always)]
pub(crate) fn cross3(s: Avx2, a: L3, b: L3) -> L3 {
    [
        s.sub_f64x4(s.mul_f64x4(a[1], b[2]), s.mul_f64x4(a[2], b[1])),
        s.sub_f64x4(s.mul_f64x4(a[2], b[0]), s.mul_f64x4(a[0], b[2])),
        s.sub_f64x4(s.mul_f64x4(a[0], b[1]), s.mul_f64x4(a[1], b[0])),
    ]
}

#[inline(always)]
pub(crate) fn select3(s: Avx2, m: m64x4, a: L3, b: L3) -> L3 {
    [
        s.select_f64x4(m, a[0], b[0]),
        s.select_f64x4(m, a[1], b[1]),
        s.select_f64x4(m, a[2], b[2]),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transposes_round_trip() {
        let Some(s) = Avx2::try_new() else { return };
        let v: Vec<V3> = (0..4)
            .map(|i| [i as f64, 10.0 + i as f64, 20.0 + i as f64])
            .collect();
        let l = load(s, &v);
        assert_eq!(l[0], f64x4(0.0, 1.0, 2.0, 3.0));
        assert_eq!(l[1], f64x4(10.0, 11.0, 12.0, 13.0));
        assert_eq!(l[2], f64x4(20.0, 21.0, 22.0, 23.0));
        let mut back = vec![[0.0; 3]; 4];
        store(s, &mut back, l);
        assert_eq!(back, v);
    }
}
