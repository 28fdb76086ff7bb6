//! Parallel-bond slots with rotation (the Table 1 path), four at a time in
//! AVX2 lanes, chosen at run time (pulp: safe intrinsics behind a CPU
//! check).
//!
//! Every lane does exactly the scalar slot's operations in the scalar
//! order — IEEE add, mul, div and sqrt are the same per lane, and nothing is
//! fused — so results are bit-identical to [`super::slot_forces`]. The
//! scalar branches become selects: both sides are computed and one is kept,
//! and where the scalar code adds or subtracts a zero (a part that is off)
//! the lanes add or subtract the same zero. A group in which any bond
//! reaches its strength is redone one slot at a time by the scalar code
//! (nothing of the group is stored before that test), so breaking stays in
//! one place. The `[f64; 3]` arrays are turned into x/y/z lanes and back by
//! 4×3 transposes: three loads and six shuffles per vector array.

use core::arch::x86_64::__m256d;

use pulp::x86::V3 as Avx2;
use pulp::{cast, f64x4, m64, m64x4};

use super::{Acc, Hot, MODEL_PARALLEL, Run, scalar_range};
use crate::vec3::V3;

type L3 = [f64x4; 3];

/// Evaluates the run in groups of four; returns how many slots it did
/// (the rest, fewer than four, is left to the scalar code).
#[inline(always)]
pub(super) fn parallel_run<const VISC: bool>(
    s: Avx2,
    h: &Hot,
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
        groups::<VISC>(s, h, r, acc)
    }
}

#[target_feature(enable = "avx,avx2")]
fn groups<const VISC: bool>(s: Avx2, h: &Hot, r: &mut Run<'_>, acc: &mut Acc<'_>) -> usize {
    let n = r.ui.len() / 4 * 4;
    let mut at = 0;
    while at < n {
        if !group::<VISC>(s, h, r, acc, at) {
            scalar_range::<MODEL_PARALLEL, true, VISC>(h, r, acc, at, at + 4);
        }
        at += 4;
    }
    n
}

/// Slots `at..at + 4`; false (and nothing stored) if one of them breaks.
#[inline(always)]
fn group<const VISC: bool>(
    s: Avx2,
    h: &Hot,
    r: &mut Run<'_>,
    acc: &mut Acc<'_>,
    at: usize,
) -> bool {
    let d = acc.d;
    let g = at..at + 4;
    let zero = s.splat_f64x4(0.0);
    let k = |x: f64| s.splat_f64x4(x);

    // Geometry (see `super::geometry`).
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

    // Relative velocity at the contact point.
    let vi = load(s, &r.vi[g.clone()]);
    let vj = load(s, &r.vj[g.clone()]);
    let wi = load(s, &r.wi[g.clone()]);
    let wj = load(s, &r.wj[g.clone()]);
    let mut vrel = sub3(s, vj, vi);
    vrel = sub3(s, vrel, cross3(s, scale3(s, add3(s, wi, wj), k(h.r)), n));
    let vn = dot3(s, vrel, n);
    let vs = sub3(s, vrel, scale3(s, n, vn));

    // Contact spring and Coulomb cap.
    let touching = s.cmp_gt_f64x4(overlap, zero);
    let f_n_on = s.mul_f64x4(k(h.law.normal_stiffness_n_m), overlap);
    let old_cs = load(s, &r.slots.contact_shear[g.clone()]);
    let o = sub3(s, old_cs, scale3(s, n, dot3(s, old_cs, n)));
    let mut f_s_on = sub3(s, o, scale3(s, vs, k(h.law.shear_stiffness_n_m * h.dt)));
    let mut friction = 0;
    if h.frictional {
        friction = (mask_bits(s, touching) as u64).count_ones() as u64;
        let limit = s.mul_f64x4(k(h.law.friction), f_n_on);
        let m2 = dot3(s, f_s_on, f_s_on);
        let over = s.cmp_gt_f64x4(m2, s.mul_f64x4(limit, limit));
        if mask_bits(s, s.and_m64x4(over, touching)) != 0 {
            let m = s.sqrt_f64x4(m2);
            let scaled = scale3(s, f_s_on, s.div_f64x4(limit, m));
            let capped = select3(s, s.cmp_gt_f64x4(limit, zero), scaled, [zero; 3]);
            f_s_on = select3(s, over, capped, f_s_on);
        }
    } else {
        f_s_on = [zero; 3];
    }
    let f_n = s.select_f64x4(touching, f_n_on, zero);
    let f_s = select3(s, touching, f_s_on, [zero; 3]);

    // Parallel bond.
    let bonded = {
        let b = &r.slots.intact[g.clone()];
        m64x4(
            m64::new(b[0]),
            m64::new(b[1]),
            m64::new(b[2]),
            m64::new(b[3]),
        )
    };
    let pb = &h.pb;
    let fb_n_on = s.mul_f64x4(k(pb.normal_n_m), overlap);
    let old_bs = load(s, &r.slots.bond_shear[g.clone()]);
    let fb_s_on = sub3(
        s,
        sub3(s, old_bs, scale3(s, n, dot3(s, old_bs, n))),
        scale3(s, vs, k(h.pb_shear_dt)),
    );
    let dw = sub3(s, wj, wi);
    let dwn = dot3(s, dw, n);
    let old_bm = load(s, &r.slots.bond_moment[g.clone()]);
    let mb_on = sub3(
        s,
        old_bm,
        add3(
            s,
            scale3(s, dw, k(h.pb_bend_dt)),
            scale3(s, n, s.mul_f64x4(k(h.pb_twist_minus_bend_dt), dwn)),
        ),
    );
    // What counts toward the strength (see `super::slot_forces`).
    let (c_n, c_s, c_m) = if h.locked {
        (
            s.sub_f64x4(fb_n_on, load1(&r.slots.locked_normal[g.clone()])),
            sub3(s, fb_s_on, load(s, &r.slots.locked_shear[g.clone()])),
            sub3(s, mb_on, load(s, &r.slots.locked_moment[g.clone()])),
        )
    } else {
        (fb_n_on, fb_s_on, mb_on)
    };
    let m_n = dot3(s, c_m, n);
    let ms_sq = s.sub_f64x4(dot3(s, c_m, c_m), s.mul_f64x4(m_n, m_n));
    // `ParallelBond::check` without its rare branch.
    let fs_sq = dot3(s, c_s, c_s);
    let (k_i, k_j, inv_a) = (pb.radius_over_inertia, pb.radius_over_polar, pb.inv_area_m2);
    let sigma_room = s.add_f64x4(k(pb.normal_strength_pa), s.mul_f64x4(c_n, k(inv_a)));
    let normal = s.or_m64x4(
        s.cmp_le_f64x4(sigma_room, zero),
        s.cmp_ge_f64x4(
            s.mul_f64x4(ms_sq, k(k_i * k_i)),
            s.mul_f64x4(sigma_room, sigma_room),
        ),
    );
    let tau_room = s.sub_f64x4(
        k(pb.shear_strength_pa),
        s.mul_f64x4(s.abs_f64x4(m_n), k(k_j)),
    );
    let shear = s.or_m64x4(
        s.cmp_le_f64x4(tau_room, zero),
        s.cmp_ge_f64x4(
            s.mul_f64x4(fs_sq, k(inv_a * inv_a)),
            s.mul_f64x4(tau_room, tau_room),
        ),
    );
    if mask_bits(s, s.and_m64x4(bonded, s.or_m64x4(normal, shear))) != 0 {
        return false;
    }
    let fb_n = s.select_f64x4(bonded, fb_n_on, zero);
    let fb_s = select3(s, bonded, fb_s_on, [zero; 3]);
    let mb = select3(s, bonded, mb_on, [zero; 3]);

    // Totals (see the end of `super::slot_forces`).
    let shear_elastic = add3(s, f_s, fb_s);
    let normal_elastic = s.add_f64x4(f_n, fb_n);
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
        let pick = |c: &[f64; 4]| {
            s.select_f64x4(
                touching,
                s.select_f64x4(bonded, k(c[3]), k(c[1])),
                s.select_f64x4(bonded, k(c[2]), k(c[0])),
            )
        };
        normal_total = s.sub_f64x4(normal_total, s.mul_f64x4(pick(&t.normal_n_s_m), vn));
        shear_total = sub3(s, shear_total, scale3(s, vs, pick(&t.shear_n_s_m)));
    }
    let mut bond_moment = mb;
    if VISC {
        let damped = sub3(
            s,
            mb,
            add3(
                s,
                scale3(s, dw, k(h.viscous.bending_nm_s)),
                scale3(s, n, s.mul_f64x4(k(h.twist_minus_bend_damping), dwn)),
            ),
        );
        bond_moment = select3(s, bonded, damped, [zero; 3]);
    }
    let force = add3(s, scale3(s, n, normal_total), shear_total);
    let t = scale3(s, cross3(s, shear_total, n), k(h.r));

    store(s, &mut r.slots.contact_shear[g.clone()], f_s);
    store(
        s,
        &mut r.slots.bond_shear[g.clone()],
        select3(s, bonded, fb_s_on, old_bs),
    );
    store(
        s,
        &mut r.slots.bond_moment[g.clone()],
        select3(s, bonded, mb_on, old_bm),
    );
    store(s, &mut r.slots.force[g.clone()], force);
    store(
        s,
        &mut r.slots.moment_lower[g.clone()],
        sub3(s, t, bond_moment),
    );
    store(s, &mut r.slots.moment_upper[g], add3(s, t, bond_moment));
    acc.friction += friction;
    true
}

// ---------------------------------------------------------------------------
// Lanes

#[inline(always)]
fn mask_bits(s: Avx2, m: m64x4) -> i32 {
    s.avx._mm256_movemask_pd(cast(m))
}

#[inline(always)]
fn neg(s: Avx2, a: f64x4) -> f64x4 {
    s.xor_f64x4(a, s.splat_f64x4(-0.0))
}

/// Four consecutive scalars as one lane vector.
#[inline(always)]
fn load1(v: &[f64]) -> f64x4 {
    let a: [f64; 4] = v[..4].try_into().expect("four lanes");
    cast(a)
}

/// Four consecutive vectors `[a, b, c, d]` as lanes `[x, y, z]`.
#[inline(always)]
fn load(s: Avx2, v: &[V3]) -> L3 {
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
fn store(s: Avx2, v: &mut [V3], l: L3) {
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
fn add3(s: Avx2, a: L3, b: L3) -> L3 {
    [
        s.add_f64x4(a[0], b[0]),
        s.add_f64x4(a[1], b[1]),
        s.add_f64x4(a[2], b[2]),
    ]
}

#[inline(always)]
fn sub3(s: Avx2, a: L3, b: L3) -> L3 {
    [
        s.sub_f64x4(a[0], b[0]),
        s.sub_f64x4(a[1], b[1]),
        s.sub_f64x4(a[2], b[2]),
    ]
}

#[inline(always)]
fn scale3(s: Avx2, a: L3, k: f64x4) -> L3 {
    [
        s.mul_f64x4(a[0], k),
        s.mul_f64x4(a[1], k),
        s.mul_f64x4(a[2], k),
    ]
}

#[inline(always)]
fn dot3(s: Avx2, a: L3, b: L3) -> f64x4 {
    s.add_f64x4(
        s.add_f64x4(s.mul_f64x4(a[0], b[0]), s.mul_f64x4(a[1], b[1])),
        s.mul_f64x4(a[2], b[2]),
    )
}

#[inline(always)]
fn cross3(s: Avx2, a: L3, b: L3) -> L3 {
    [
        s.sub_f64x4(s.mul_f64x4(a[1], b[2]), s.mul_f64x4(a[2], b[1])),
        s.sub_f64x4(s.mul_f64x4(a[2], b[0]), s.mul_f64x4(a[0], b[2])),
        s.sub_f64x4(s.mul_f64x4(a[0], b[1]), s.mul_f64x4(a[1], b[0])),
    ]
}

#[inline(always)]
fn select3(s: Avx2, m: m64x4, a: L3, b: L3) -> L3 {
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
