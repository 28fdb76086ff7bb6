//! The parallel bond's slots (the Table 1 path), four at a time in AVX2
//! lanes (see `crate::kernel::simd` for the lane operations
//! and why the results are bit-identical to [`BondLaw::slot`]).

use pulp::x86::V3 as Avx2;

use super::ParallelBond;
use crate::kernel::simd::{
    BondLanes, add3, dot3, finish, intact, load, load1, mask_bits, motion, scale3, select3, store,
    sub3,
};
use crate::kernel::{Acc, Hot, Run};
#[allow(unused_imports)] // named in the docs
use crate::law::BondLaw;

/// Slots `at..at + 4`; false (and nothing stored) if one of them breaks.
#[inline(always)]
pub(in crate::law) fn group<const ROT: bool, const VISC: bool>(
    s: Avx2,
    h: &Hot<ParallelBond>,
    r: &mut Run<'_>,
    acc: &mut Acc<'_>,
    at: usize,
) -> bool {
    let g = at..at + 4;
    let zero = s.splat_f64x4(0.0);
    let k = |x: f64| s.splat_f64x4(x);
    let m = motion::<ParallelBond, ROT>(s, h, r, acc.d, at);
    let old_cs = load(s, &r.slots.contact_shear[g.clone()]);
    let c = h.law.part_lanes(s, &m, old_cs, h.dt, h.frictional, None);
    let n = m.n;

    let bonded = intact(r, at);
    let pb = &h.bond.pb;
    let fb_n_on = s.mul_f64x4(k(pb.normal_n_m), m.overlap);
    let old_bs = load(s, &r.slots.bond_shear[g.clone()]);
    let fb_s_on = sub3(
        s,
        sub3(s, old_bs, scale3(s, n, dot3(s, old_bs, n))),
        scale3(s, m.vs, k(h.bond.shear_dt)),
    );
    let dw = m.dw;
    let dwn = dot3(s, dw, n);
    let old_bm = load(s, &r.slots.bond_moment[g.clone()]);
    let mut mb_on = [zero; 3];
    if ROT {
        mb_on = sub3(
            s,
            old_bm,
            add3(
                s,
                scale3(s, dw, k(h.bond.bend_dt)),
                scale3(s, n, s.mul_f64x4(k(h.bond.twist_minus_bend_dt), dwn)),
            ),
        );
    }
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
    let (mut m_n, mut ms_sq) = (zero, zero);
    if ROT {
        m_n = dot3(s, c_m, n);
        ms_sq = s.sub_f64x4(dot3(s, c_m, c_m), s.mul_f64x4(m_n, m_n));
    }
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
    let mb = select3(s, bonded, mb_on, [zero; 3]);
    let mut moment = mb;
    if VISC && ROT {
        let damped = sub3(
            s,
            mb,
            add3(
                s,
                scale3(s, dw, k(h.viscous.bending_nm_s)),
                scale3(s, n, s.mul_f64x4(k(h.bond.twist_minus_bend_damping), dwn)),
            ),
        );
        moment = select3(s, bonded, damped, [zero; 3]);
    }
    let bond = BondLanes {
        normal: s.select_f64x4(bonded, fb_n_on, zero),
        shear: select3(s, bonded, fb_s_on, [zero; 3]),
        moment,
        holds: bonded,
    };
    finish::<ParallelBond, ROT, VISC>(s, h, r, acc, at, &m, &c, &bond);
    store(s, &mut r.slots.contact_shear[g.clone()], c.f_s);
    store(
        s,
        &mut r.slots.bond_shear[g.clone()],
        select3(s, bonded, fb_s_on, old_bs),
    );
    store(
        s,
        &mut r.slots.bond_moment[g],
        select3(s, bonded, mb_on, old_bm),
    );
    true
}
