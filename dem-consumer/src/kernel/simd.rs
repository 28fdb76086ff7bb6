//! Lane operations for four slots at a time in AVX2, chosen at run time
//! (pulp: safe intrinsics behind a CPU check). A bond law's four-lane path
//! (`crate::law::BondLaw::lanes`) is written with these.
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
use pulp::{cast, f64x4, m64x4};

use crate::vec3::V3;

pub(crate) type L3 = [f64x4; 3];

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
