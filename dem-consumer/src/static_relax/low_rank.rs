//! Low-rank (Woodbury) update of the factored stiffness, so that a break
//! or a contact that opens costs one multi-column triangular solve instead
//! of a refactorisation or ≈ rank PCG iterations per Newton step.
//!
//! A pair's stiffness is a sum of six rank-one channels `λ g gᵀ` over its
//! 12 DOFs (normal, two shear, twist, two bending directions; a slipping
//! contact's shear channels lie along and across its slip direction).
//! When a pair's stiffness-state code changes, the difference of its
//! channels from the ones `K0` (or an earlier update) holds becomes new
//! columns, `K = K0 + G Λ Gᵀ`, and the preconditioner applies
//! `K⁻¹ = Pᵀ L⁻ᵀ (I − Y C⁻¹ Yᵀ) L⁻¹ P` with `K0 = Pᵀ L Lᵀ P`,
//! `Y = L⁻¹ P G`, `C = Λ⁻¹ + Yᵀ Y` (Woodbury split between the factor's
//! halves), exact for every code change. A column of `Y` is one sparse
//! forward solve ([`Factor::forward_sparse`]) and is stored on its reach
//! only; `K0⁻¹ G` itself is never formed. Only a slipping contact's tangent *values* (which
//! move every Newton step with friction) stay at the ones last represented;
//! PCG on the true operator absorbs that drift, as it did before.
//! Past a column cap the caller refactorises (`K0 := K`).

use super::factor::{Factor, Reach};
use super::*;

/// One rank-one channel `λ g gᵀ` of a pair.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Channel {
    lambda: f64,
    g: [f64; 12],
}

/// The columns `G`, `Λ`, `Y = L⁻¹ P G` and the LU factors of `C`.
#[derive(Debug, Clone, Default)]
pub(super) struct LowRank {
    lambda: Vec<f64>,
    /// The rows each batch of columns (one pair's) reaches.
    reaches: Vec<Reach>,
    /// Per column: its batch's reach and the offset of its values in `y`.
    col_reach: Vec<usize>,
    col_at: Vec<usize>,
    y: Vec<f64>,
    /// The LU factors of `C` (row-major `m × m`) with the row pivots,
    /// and `C`'s largest entry.
    lu: Vec<f64>,
    c_max: f64,
    pivots: Vec<usize>,
    /// Per pair slot `d·n + p`: the code and slip tangent `(c, t̂)` that
    /// `K0` plus the columns hold.
    rep_code: Vec<u8>,
    rep_slip: Vec<(f64, V3)>,
}

impl LowRank {
    pub fn columns(&self) -> usize {
        self.lambda.len()
    }

    fn column(&self, j: usize) -> (&Reach, &[f64]) {
        let reach = &self.reaches[self.col_reach[j]];
        (reach, &self.y[self.col_at[j]..self.col_at[j] + reach.rows])
    }

    /// `o := K⁻¹ o` (K0 and the columns), `t` scratch.
    pub fn solve(&self, factor: &mut Factor, o: &mut [f64], t: &mut Vec<f64>) {
        factor.solve_with(o, |z| self.correct(z, t));
    }

    /// Between the halves: `z −= Y C⁻¹ Yᵀ z`.
    fn correct(&self, z: &mut [f64], t: &mut Vec<f64>) {
        let m = self.columns();
        if m == 0 {
            return;
        }
        t.clear();
        t.extend((0..m).map(|i| {
            let (reach, y) = self.column(i);
            reach.dot(y, z)
        }));
        lu_solve(&self.lu, &self.pivots, m, t);
        for (j, s) in t.iter().enumerate() {
            if *s != 0.0 {
                let (reach, y) = self.column(j);
                reach.sub_scaled(*s, y, z);
            }
        }
    }
}

/// Extend the LU factors (partial pivoting, row-major) of the leading
/// `m0 × m0` block of the row-major `m × m` matrix `a` to all of it: `a`
/// holds the factors in that block and the bordering rows and columns as
/// they are; `pivots` the leading block's row swaps. Costs `O(m² (m − m0))`
/// instead of a refactorisation's `O(m³)`; pivots are searched among the
/// new rows only (block LU: the leading block's pivots stay). False if the
/// matrix is singular to working precision relative to `scale` (the
/// largest entry of the matrix).
fn lu_extend(a: &mut [f64], pivots: &mut Vec<usize>, m0: usize, m: usize, scale: f64) -> bool {
    pivots.truncate(m0);
    // The leading block's row swaps, on the new columns of its rows.
    for (k, &p) in pivots.iter().enumerate() {
        if p != k {
            for j in m0..m {
                a.swap(k * m + j, p * m + j);
            }
        }
    }
    for k in 0..m {
        if k >= m0 {
            let (mut best, mut piv) = (0.0, k);
            for i in k..m {
                let v = a[i * m + k].abs();
                if v > best {
                    best = v;
                    piv = i;
                }
            }
            if !(best > 1e-300 && best > f64::EPSILON * 1e-4 * scale) {
                return false;
            }
            pivots.push(piv);
            if piv != k {
                for j in 0..m {
                    a.swap(k * m + j, piv * m + j);
                }
            }
        }
        let inv = 1.0 / a[k * m + k];
        // Rows of the leading block: only their new columns are not yet
        // eliminated; new rows: everything right of column k.
        for i in k + 1..m {
            let (f, from) = if i < m0 {
                (a[i * m + k], m0)
            } else {
                let f = a[i * m + k] * inv;
                a[i * m + k] = f;
                (f, k + 1)
            };
            if f != 0.0 {
                for j in from..m {
                    a[i * m + j] -= f * a[k * m + j];
                }
            }
        }
    }
    true
}

fn lu_solve(lu: &[f64], pivots: &[usize], m: usize, b: &mut [f64]) {
    for (k, &p) in pivots.iter().enumerate() {
        b.swap(k, p);
    }
    for i in 0..m {
        let s: f64 = (0..i).map(|j| lu[i * m + j] * b[j]).sum();
        b[i] -= s;
    }
    for i in (0..m).rev() {
        let s: f64 = (i + 1..m).map(|j| lu[i * m + j] * b[j]).sum();
        b[i] = (b[i] - s) / lu[i * m + i];
    }
}

impl<B: BondLaw> Solver<B> {
    /// The six channels of pair `(d, p)` in stiffness state `code` with
    /// slip tangent `(c, t̂)`; held DOFs carry zeros (as in
    /// [`Self::assemble`], whose matrix they sum to).
    fn channels(&self, d: usize, p: usize, code: u8, slip: (f64, V3)) -> [Channel; 6] {
        let (a, b, twist, bend) = self.coefficients(code);
        let axis = |k: usize| Vector3::from(AXES[k % 3]);
        let (e, e1, e2) = (axis(d), axis(d + 1), axis(d + 2));
        let bm = &self.shear_kin[d];
        let gm = timestep::contact_kinematics(AXES[d], 1.0).1;
        let q = p + self.lattice.strides[d];
        let along = |m: &Kinematics, w: Vector3<f64>, lambda: f64| {
            let mut g: [f64; 12] = m.tr_mul(&w).into();
            for (k, v) in g.iter_mut().enumerate() {
                let dof = if k < 6 { 6 * p + k } else { 6 * q + k - 6 };
                if self.held(dof) {
                    *v = 0.0;
                }
            }
            Channel { lambda, g }
        };
        let st = self.shear_tangent(code, b, slip);
        let (s1, s2) = if st.dir == Vector3::zeros() {
            (along(bm, e1, st.across), along(bm, e2, st.across))
        } else {
            (
                along(bm, st.dir, st.along),
                along(bm, e.cross(&st.dir), st.across),
            )
        };
        let r2 = self.lattice.radius_m * self.lattice.radius_m;
        [
            along(bm, e, a),
            s1,
            s2,
            along(&gm, e, twist / r2),
            along(&gm, e1, bend / r2),
            along(&gm, e2, bend / r2),
        ]
    }

    pub(super) fn slip_of(&self, d: usize, p: usize) -> (f64, V3) {
        (self.pairs[d].slip_c[p], self.pairs[d].slip_dir[p])
    }

    /// Forget the columns: `K0` was just factorised for the current codes.
    pub(super) fn reset_low_rank(&mut self) {
        let n = self.n;
        let slips: Vec<(f64, V3)> = (0..3 * n).map(|i| self.slip_of(i / n, i % n)).collect();
        let lr = &mut self.low_rank;
        lr.lambda.clear();
        lr.reaches.clear();
        lr.col_reach.clear();
        lr.col_at.clear();
        lr.y.clear();
        lr.c_max = 0.0;
        lr.lu.clear();
        lr.pivots.clear();
        lr.rep_code.clone_from(&self.codes);
        lr.rep_code.truncate(3 * n);
        lr.rep_slip = slips;
    }

    /// Add the columns for every pair whose code changed since it was last
    /// represented. False when the update would exceed the column cap or
    /// `C` is singular: the caller refactorises. With a cap of 0 there is
    /// no update and PCG alone absorbs the change (the engine before it).
    pub(super) fn sync_low_rank(&mut self) -> bool {
        let n = self.n;
        if self.low_rank_cap == 0 {
            return true;
        }
        if self.low_rank.rep_code.len() != 3 * n {
            return false;
        }
        let mut new: Vec<((usize, usize), Channel)> = Vec::new();
        let mut changed = Vec::new();
        for i in 0..3 * n {
            let (code, old) = (self.codes[i], self.low_rank.rep_code[i]);
            if code == old {
                continue;
            }
            let (d, p) = (i / n, i % n);
            let base = (6 * p, 6 * (p + self.lattice.strides[d]));
            let before = self.channels(d, p, old, self.low_rank.rep_slip[i]);
            let slip = self.slip_of(d, p);
            let after = self.channels(d, p, code, slip);
            for (o, a) in before.iter().zip(&after) {
                if o.g == a.g {
                    let lambda = a.lambda - o.lambda;
                    if lambda != 0.0 {
                        new.push((base, Channel { lambda, g: a.g }));
                    }
                } else {
                    for ch in [
                        *a,
                        Channel {
                            lambda: -o.lambda,
                            g: o.g,
                        },
                    ] {
                        if ch.lambda != 0.0 && ch.g.iter().any(|v| *v != 0.0) {
                            new.push((base, ch));
                        }
                    }
                }
            }
            changed.push((i, code, slip));
        }
        if !new.is_empty() && !self.add_columns(&new) {
            return false;
        }
        for (i, code, slip) in changed {
            self.low_rank.rep_code[i] = code;
            self.low_rank.rep_slip[i] = slip;
        }
        true
    }

    /// Append the channels `new` as columns: one sparse forward solve per
    /// pair's batch, and border `C`. False past the column cap or if `C`
    /// is singular (the caller refactorises).
    fn add_columns(&mut self, new: &[((usize, usize), Channel)]) -> bool {
        let m0 = self.low_rank.columns();
        let k = new.len();
        if m0 + k > self.low_rank_cap {
            return false;
        }
        let Some(factor) = self.factor.as_mut() else {
            return false;
        };
        let t = std::time::Instant::now();
        let lr = &mut self.low_rank;
        for batch in new.chunk_by(|a, b| a.0 == b.0) {
            let (bp, bq) = batch[0].0;
            let dofs: Vec<usize> = (bp..bp + 6).chain(bq..bq + 6).collect();
            let b: Vec<f64> = batch.iter().flat_map(|(_, ch)| ch.g).collect();
            let (reach, y) = factor.forward_sparse(&dofs, &b, batch.len());
            for (c, (_, ch)) in batch.iter().enumerate() {
                lr.col_reach.push(lr.reaches.len());
                lr.col_at.push(lr.y.len() + c * reach.rows);
                lr.lambda.push(ch.lambda);
            }
            lr.y.extend_from_slice(&y);
            lr.reaches.push(reach);
        }
        self.counters.solve_time_s += t.elapsed().as_secs_f64();
        self.counters.solves += k as u64;
        self.counters.low_rank_columns += k as u64;
        // C grows by bordering: C_ij = y_iᵀ y_j, + 1/λ_i on the diagonal;
        // its LU factors are extended, not recomputed.
        let m = m0 + k;
        let mut a = vec![0.0; m * m];
        for i in 0..m0 {
            a[i * m..i * m + m0].copy_from_slice(&lr.lu[i * m0..(i + 1) * m0]);
        }
        let mut dense = vec![0.0; lr.reaches.iter().map(Reach::end).max().unwrap_or(0)];
        let mut c_max = lr.c_max;
        for j in m0..m {
            let (rj, yj) = lr.column(j);
            rj.write(yj, &mut dense);
            for i in 0..=j {
                let (ri, yi) = lr.column(i);
                let mut v = ri.dot(yi, &dense);
                if i == j {
                    v += 1.0 / lr.lambda[j];
                }
                c_max = c_max.max(v.abs());
                a[i * m + j] = v;
                a[j * m + i] = v;
            }
            rj.clear(&mut dense);
        }
        lr.c_max = c_max;
        let ok = lu_extend(&mut a, &mut lr.pivots, m0, m, c_max);
        lr.lu = a;
        ok
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::MaterialSource;

    /// A Table 1 (stiff-alumina) lattice with one material override.
    fn table1_dem(dims: [usize; 3], set: Option<&str>) -> Dem {
        let r = 250e-9;
        let mut src = MaterialSource::parse(
            "test",
            "test",
            include_str!("../../../materials/stiff-alumina.toml"),
        )
        .unwrap();
        if let Some(kv) = set {
            src.set(kv).unwrap();
        }
        let m = src.resolve(r, 1e-8).unwrap();
        Dem::new(Lattice::new(dims, r).unwrap(), m, 1).unwrap()
    }

    #[test]
    fn lu_solves_an_indefinite_system_and_refuses_a_singular_one() {
        // C = Λ⁻¹ + Gᵀ W is symmetric but indefinite (a broken bond has
        // λ < 0): partial pivoting must solve it to round-off.
        let m = 30;
        let entry = |i: usize, j: usize| {
            ((i * 7 + j * 13) % 17) as f64 - 8.0 + if i == j { 3.0 } else { 0.0 }
        };
        let a: Vec<f64> = (0..m * m).map(|k| entry(k / m, k % m)).collect();
        let x: Vec<f64> = (0..m).map(|i| (i as f64 * 0.37).sin()).collect();
        let b: Vec<f64> = (0..m)
            .map(|i| (0..m).map(|j| a[i * m + j] * x[j]).sum())
            .collect();
        let scale = a.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        let (mut lu, mut piv) = (a.clone(), Vec::new());
        assert!(lu_extend(&mut lu, &mut piv, 0, m, scale));
        let mut y = b.clone();
        lu_solve(&lu, &piv, m, &mut y);
        for (yi, xi) in y.iter().zip(&x) {
            assert!((yi - xi).abs() < 1e-10, "{yi} vs {xi}");
        }
        // Grown by bordering in steps of 7, 1 and the rest: the same solution.
        let mut grown = Vec::new();
        piv.clear();
        let mut m0 = 0;
        for step in [7, 1, m - 8] {
            let m1 = m0 + step;
            let mut next = vec![0.0; m1 * m1];
            for i in 0..m1 {
                for j in 0..m1 {
                    next[i * m1 + j] = if i < m0 && j < m0 {
                        grown[i * m0 + j]
                    } else {
                        a[i * m + j]
                    };
                }
            }
            assert!(lu_extend(&mut next, &mut piv, m0, m1, scale));
            (grown, m0) = (next, m1);
        }
        let mut y = b.clone();
        lu_solve(&grown, &piv, m, &mut y);
        for (yi, xi) in y.iter().zip(&x) {
            assert!((yi - xi).abs() < 1e-10, "bordered: {yi} vs {xi}");
        }
        // Two equal rows: singular.
        let mut s = a;
        for j in 0..m {
            s[m + j] = s[j];
        }
        assert!(!lu_extend(&mut s, &mut piv, 0, m, scale));
    }

    #[test]
    fn updated_preconditioner_is_the_inverse_of_the_current_stiffness() {
        // Law (Woodbury identity): K0⁻¹ plus the columns of the code
        // changes since K0 was factorised is K⁻¹ of the current codes —
        // after bonds break and bonded contacts open, z = P(K x) returns x.
        let mut dem = table1_dem([3, 3, 4], Some("contact.friction=0"));
        let pb = *dem.params.bond.parallel().unwrap();
        let mut s = Solver::new(&dem, pb, &StaticSettings::default()).unwrap();
        for p in 0..s.n {
            s.held_t[p] = !s.rotation;
        }
        s.prepare(&dem).unwrap();
        assert_eq!(s.counters.factorisations, 1);
        // Three interior bonds break, two bonded pairs' contacts open.
        for (d, p) in [(0, 4), (1, 13), (2, 10)] {
            assert!(s.lattice.slot_has_bond(d, p));
            dem.bonds.dirs[d].intact[p] = false;
        }
        s.pairs[0].closed[13] = false;
        s.pairs[2].closed[4] = false;
        s.prepare(&dem).unwrap();
        assert_eq!(
            s.counters.factorisations, 1,
            "the update, not a refactorisation"
        );
        assert!(s.low_rank.columns() >= 3 * 6);
        let ndof = 6 * s.n;
        let x: Vec<f64> = (0..ndof)
            .map(|i| {
                if s.held(i) {
                    0.0
                } else {
                    ((i * 37 % 101) as f64 - 50.0) * 1e-12
                }
            })
            .collect();
        let mut kx = vec![0.0; ndof];
        s.apply_k(&x, &mut kx);
        let mut z = kx.clone();
        s.low_rank
            .solve(s.factor.as_mut().unwrap(), &mut z, &mut Vec::new());
        for (i, v) in z.iter_mut().enumerate() {
            if s.held(i) {
                *v = 0.0;
            }
        }
        // Without the columns it is not the inverse (the check can fail).
        let mut z0 = kx.clone();
        s.factor.as_mut().unwrap().solve_in_place(&mut z0);
        for (i, v) in z0.iter_mut().enumerate() {
            if s.held(i) {
                *v = 0.0;
            }
        }
        // ‖K P r − r‖ / ‖r‖ for r = K x (x itself has rigid-mode parts
        // that only the grounding resolves, at cond · ε).
        let rel = |z: &[f64]| {
            let mut kz = vec![0.0; ndof];
            s.apply_k(z, &mut kz);
            let num: f64 = kz.iter().zip(&kx).map(|(a, b)| (a - b) * (a - b)).sum();
            let den: f64 = kx.iter().map(|b| b * b).sum();
            (num / den).sqrt()
        };
        let (err, err0) = (rel(&z), rel(&z0));
        assert!(err < 1e-10, "‖K P r − r‖ = {err:e} ‖r‖");
        assert!(err0 > 1e-5, "K0⁻¹ alone is already the inverse: {err0:e}");
    }

    #[test]
    fn sparse_forward_solve_is_the_dense_forward_solve_on_its_reach() {
        // Law: y = L⁻¹ P b for b on one pair's 12 DOFs is nonzero only on
        // the ancestors of the pair's supernodes (elimination-tree reach),
        // and there equals the dense forward half of K0⁻¹ b.
        let dem = table1_dem([5, 5, 10], None);
        let pb = *dem.params.bond.parallel().unwrap();
        let mut s = Solver::new(&dem, pb, &StaticSettings::default()).unwrap();
        s.prepare(&dem).unwrap();
        let ndof = 6 * s.n;
        let factor = s.factor.as_mut().unwrap();
        for (p, q) in [(0, 1), (62, 67), (248, 249)] {
            let dofs: Vec<usize> = (6 * p..6 * p + 6).chain(6 * q..6 * q + 6).collect();
            let k = 2;
            let b: Vec<f64> = (0..12 * k).map(|i| (i as f64 * 0.7).sin()).collect();
            let (reach, y) = factor.forward_sparse(&dofs, &b, k);
            assert!(reach.rows < ndof / 2, "reach {} of {ndof}", reach.rows);
            for j in 0..k {
                let mut v = vec![0.0; ndof];
                for (a, &d) in dofs.iter().enumerate() {
                    v[d] = b[j * 12 + a];
                }
                let mut dense = Vec::new();
                factor.solve_with(&mut v, |z| dense = z.to_vec());
                let yj = &y[j * reach.rows..(j + 1) * reach.rows];
                let mut on_reach = vec![0.0; ndof];
                reach.write(yj, &mut on_reach);
                let scale = dense.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                for (i, (a, d)) in on_reach.iter().zip(&dense).enumerate() {
                    assert!((a - d).abs() <= 1e-12 * scale, "row {i}: {a} vs {d}");
                }
                // Outside the reach the dense half is exactly zero.
                let mut outside = dense.clone();
                reach.clear(&mut outside);
                assert!(outside.iter().all(|v| *v == 0.0));
            }
        }
    }

    #[test]
    fn assembled_applied_and_channel_stiffness_are_one_operator_with_slip() {
        // Law: the shear tangent (sticking K_s, slipping c (I − t̂t̂ᵀ) plus
        // the regularisation along t̂, t̂ undefined) is one definition, so
        // the assembled K, the matrix-free K x and the sum of the pairs'
        // rank-one channels λ g gᵀ x are the same operator.
        let mut dem = table1_dem([3, 3, 4], None);
        let pb = *dem.params.bond.parallel().unwrap();
        let mut s = Solver::new(&dem, pb, &StaticSettings::default()).unwrap();
        assert!(s.mu > 0.0);
        dem.bonds.dirs[1].intact[4] = false;
        s.pairs[2].closed[3] = false;
        // Slipping contacts: two with a direction, one without.
        let ks = s.ks;
        for (d, p, c, t) in [
            (0, 4, 0.3 * ks, [0.0, 0.6, 0.8]),
            (2, 10, 0.7 * ks, [1.0, 0.0, 0.0]),
            (1, 13, 0.5 * ks, [0.0; 3]),
        ] {
            assert!(s.lattice.slot_has_bond(d, p));
            s.pairs[d].slip[p] = true;
            s.pairs[d].slip_c[p] = c;
            s.pairs[d].slip_dir[p] = t;
        }
        s.prepare(&dem).unwrap();
        assert_eq!(s.codes.iter().filter(|c| **c & CODE_SLIP != 0).count(), 3);
        let ndof = 6 * s.n;
        let x: Vec<f64> = (0..ndof)
            .map(|i| ((i * 37 % 101) as f64 - 50.0) * 1e-12)
            .collect();
        // Assembled (lower CSC, symmetric).
        s.assemble(&dem);
        let mut k_asm = vec![0.0; ndof];
        for col in 0..ndof {
            for at in s.col_ptr[col]..s.col_ptr[col + 1] {
                let row_idx = s.factor.as_ref().unwrap().row_idx();
                let (row, v) = (row_idx[at], s.values[at]);
                k_asm[row] += v * x[col];
                if row != col {
                    k_asm[col] += v * x[row];
                }
            }
        }
        let mut k_app = vec![0.0; ndof];
        s.apply_k(&x, &mut k_app);
        // Channels plus the grounding.
        let mut k_ch: Vec<f64> = x.iter().map(|v| s.grounding * s.ground_k * v).collect();
        let strides = s.lattice.strides;
        for (d, p) in s.lattice.slots() {
            let q = p + strides[d];
            let code = s.codes[d * s.n + p];
            for ch in s.channels(d, p, code, s.slip_of(d, p)) {
                let gx: f64 = (0..6)
                    .map(|a| ch.g[a] * x[6 * p + a] + ch.g[6 + a] * x[6 * q + a])
                    .sum();
                for a in 0..6 {
                    k_ch[6 * p + a] += ch.lambda * ch.g[a] * gx;
                    k_ch[6 * q + a] += ch.lambda * ch.g[6 + a] * gx;
                }
            }
        }
        let scale = k_asm.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for i in 0..ndof {
            assert!(
                (k_asm[i] - k_app[i]).abs() <= 1e-12 * scale,
                "DOF {i}: assembled {} vs applied {}",
                k_asm[i],
                k_app[i]
            );
            assert!(
                (k_asm[i] - k_ch[i]).abs() <= 1e-12 * scale,
                "DOF {i}: assembled {} vs channels {}",
                k_asm[i],
                k_ch[i]
            );
        }
    }
}
