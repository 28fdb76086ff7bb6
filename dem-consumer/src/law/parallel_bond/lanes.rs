//! The parallel bond's slots with rotation (the Table 1 path), four at a
//! time in AVX2 lanes (see `crate::kernel::simd` for the lane operations
//! and why the results are bit-identical to [`BondLaw::slot`]).
//!
//! A group in which any bond reaches its strength is redone one slot at a
//! time by the scalar code (nothing of the group is stored before that
//! test), so breaking stays in one place.

use pulp::x86::V3 as Avx2;
use pulp::{m64, m64x4};

use super::ParallelBond;
use crate::kernel::simd::{
    add3, cross3, dot3, load, load1, mask_bits, neg, scale3, select3, store, sub3,
};
use crate::kernel::{Acc, Hot, Run, scalar_range};
#[allow(unused_imports)] // named in the docs
use crate::law::BondLaw;

/// Evaluates the run in groups of four; returns how many slots it did
/// (the rest, fewer than four, is left to the scalar code).
#[inline(always)]
pub(in crate::law) fn parallel_run<const VISC: bool>(
    s: Avx2,
    h: &Hot<ParallelBond>,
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
fn groups<const VISC: bool>(
    s: Avx2,
    h: &Hot<ParallelBond>,
    r: &mut Run<'_>,
    acc: &mut Acc<'_>,
) -> usize {
    let n = r.ui.len() / 4 * 4;
    let mut at = 0;
    while at < n {
        if !group::<VISC>(s, h, r, acc, at) {
            scalar_range::<ParallelBond, true, VISC>(h, r, acc, at, at + 4);
        }
        at += 4;
    }
    n
}

/// Slots `at..at + 4`; false (and nothing stored) if one of them breaks.
#[inline(always)]
fn group<const VISC: bool>(
    s: Avx2,
    h: &Hot<ParallelBond>,
    r: &mut Run<'_>,
    acc: &mut Acc<'_>,
    at: usize,
) -> bool {
    let d = acc.d;
    let g = at..at + 4;
    let zero = s.splat_f64x4(0.0);
    let k = |x: f64| s.splat_f64x4(x);

    // Geometry (see `crate::kernel`'s `geometry`).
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
    let pb = &h.bond.pb;
    let fb_n_on = s.mul_f64x4(k(pb.normal_n_m), overlap);
    let old_bs = load(s, &r.slots.bond_shear[g.clone()]);
    let fb_s_on = sub3(
        s,
        sub3(s, old_bs, scale3(s, n, dot3(s, old_bs, n))),
        scale3(s, vs, k(h.bond.shear_dt)),
    );
    let dw = sub3(s, wj, wi);
    let dwn = dot3(s, dw, n);
    let old_bm = load(s, &r.slots.bond_moment[g.clone()]);
    let mb_on = sub3(
        s,
        old_bm,
        add3(
            s,
            scale3(s, dw, k(h.bond.bend_dt)),
            scale3(s, n, s.mul_f64x4(k(h.bond.twist_minus_bend_dt), dwn)),
        ),
    );
    // What counts toward the strength (see [`BondLaw::slot`]).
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

    // Totals (see the end of `crate::kernel`'s `slot_forces`).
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
                scale3(s, n, s.mul_f64x4(k(h.bond.twist_minus_bend_damping), dwn)),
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
