//! The stiffness of the bonded lattice in `q = (u, Rθ)`: each pair's
//! stiffness-state code (which springs act), the assembly of `K` on the
//! fixed 6×6-block pattern for the factorisation, and the matrix-free
//! operator PCG iterates with (see the parent module on the element laws).

use super::*;

impl<B: BondLaw> Solver<B> {
    /// Stiffness-state code of pair `(d, p)` given the intact flag.
    pub(super) fn code(&self, d: usize, p: usize, intact: bool) -> u8 {
        let pd = &self.pairs[d];
        let mut c = 0;
        let cb_holds = B::GRIPS_CONTACT && intact;
        if cb_holds {
            c |= CODE_NORMAL | CODE_SHEAR;
        } else {
            if pd.closed[p] {
                c |= CODE_NORMAL;
            }
            // Tresca shear: K_s while it sticks, the slip tangent while it
            // slips, nothing at a zero limit (separated or unloaded).
            if self.mu > 0.0 && !(pd.slip[p] && pd.slip_c[p] == 0.0) {
                c |= CODE_SHEAR;
                if pd.slip[p] {
                    c |= CODE_SLIP;
                }
            }
        }
        if B::ADDS_SPRINGS && intact {
            c |= CODE_BOND;
        }
        c
    }

    pub(super) fn signature(&self, dem: &Dem) -> Vec<u8> {
        let mut s = Vec::with_capacity(4 * self.n);
        for d in 0..3 {
            for p in 0..self.n {
                s.push(if self.lattice.slot_has_bond(d, p) {
                    self.code(d, p, dem.bonds.dirs[d].intact[p])
                } else {
                    0
                });
            }
        }
        for p in 0..self.n {
            s.push(self.held_u[p] as u8 | ((self.held_t[p] as u8) << 1));
        }
        s
    }

    /// Position in `values` of lower entry (row, col), row ≥ col, for the
    /// pattern built in [`Self::new`]; `k` = index of `row`'s particle among
    /// `col`'s particle's upper neighbours (ignored on the diagonal block).
    pub(super) fn pos(&self, row: usize, col: usize, k: usize) -> usize {
        let (pc, a) = (col / 6, col % 6);
        let start = self.col_ptr[col];
        if row / 6 == pc {
            start + (row % 6 - a)
        } else {
            start + (6 - a) + 6 * k + row % 6
        }
    }

    /// Assemble `K + ε k_max I` (held DOFs: identity rows scaled by k_max).
    pub(super) fn assemble(&mut self, dem: &Dem) {
        self.values.fill(0.0);
        let strides = self.lattice.strides;
        let r2 = self.lattice.radius_m * self.lattice.radius_m;
        for (d, p) in self.lattice.slots() {
            let code = self.code(d, p, dem.bonds.dirs[d].intact[p]);
            let (a, b, twist, bend) = self.coefficients(code);
            let st = self.shear_tangent(code, b, self.slip_of(d, p));
            let b = st.across;
            // Along t̂ the tangent differs from `across` by this.
            let extra = (st.along != st.across)
                .then(|| (st.along - st.across, self.shear_kin[d].tr_mul(&st.dir)));
            if a == 0.0 && b == 0.0 && twist == 0.0 && bend == 0.0 && extra.is_none() {
                continue;
            }
            let q = p + strides[d];
            // Index of q among p's upper neighbours (strides increase with d).
            let k = (0..d)
                .filter(|&dd| self.lattice.slot_has_bond(dd, p))
                .count();
            let bs = &self.basis[d];
            for r in 0..12 {
                let gr = if r < 6 { 6 * p + r } else { 6 * q + r - 6 };
                for c in 0..12 {
                    let gc = if c < 6 { 6 * p + c } else { 6 * q + c - 6 };
                    if gr < gc || self.held(gr) || self.held(gc) {
                        continue;
                    }
                    let mut v = a * bs[0][(r, c)]
                        + b * bs[1][(r, c)]
                        + twist / r2 * bs[2][(r, c)]
                        + bend / r2 * bs[3][(r, c)];
                    if let Some((lambda, g)) = &extra {
                        v += lambda * g[r] * g[c];
                    }
                    if v != 0.0 {
                        let at = self.pos(gr, gc, k);
                        self.values[at] += v;
                    }
                }
            }
        }
        let mut kmax: f64 = 0.0;
        for col in 0..6 * self.n {
            kmax = kmax.max(self.values[self.col_ptr[col]]);
        }
        if !(kmax > 0.0 && kmax.is_finite()) {
            kmax = 1.0;
        }
        // The grounding spring is fixed at the first assembly (the
        // reference state, the stiffest), so that K0 and the PCG operator
        // carry the same one whatever was refactorised since.
        if self.ground_k == 0.0 {
            self.ground_k = kmax;
        }
        let kmax = self.ground_k;
        for col in 0..6 * self.n {
            let at = self.col_ptr[col];
            if self.held(col) {
                self.values[at] = kmax;
            } else {
                self.values[at] += self.grounding * kmax;
            }
        }
    }

    /// `(a, b, k̄_s J, k̄_n I)` of a stiffness-state code.
    pub(super) fn coefficients(&self, code: u8) -> (f64, f64, f64, f64) {
        let mut a = 0.0;
        let mut b = 0.0;
        let mut twist = 0.0;
        let mut bend = 0.0;
        if code & CODE_NORMAL != 0 {
            a += self.kn;
        }
        if code & CODE_SHEAR != 0 {
            b += self.ks;
        }
        if code & CODE_BOND != 0 {
            let sp = self.bond.springs();
            a += sp.normal_n_m;
            b += sp.shear_n_m;
            if self.rotation {
                twist += sp.twisting_nm;
                bend += sp.bending_nm;
            }
        }
        (a, b, twist, bend)
    }

    /// The shear tangent of a pair in state `code` whose shear coefficient
    /// is `b` ([`Self::coefficients`]): `b` in every tangent direction,
    /// except that a slipping contact's `K_s` is replaced by its slip
    /// tangent `c (I − t̂ t̂ᵀ)` plus the regularisation along t̂
    /// (`slip` = `(c, t̂)`; t̂ = 0 while the slip direction is undefined).
    /// The one definition [`Self::assemble`], [`Self::apply_k`] and the
    /// low-rank channels use.
    pub(super) fn shear_tangent(&self, code: u8, b: f64, (c, t): (f64, V3)) -> ShearTangent {
        if code & CODE_SLIP == 0 {
            return ShearTangent {
                across: b,
                along: b,
                dir: Vector3::zeros(),
            };
        }
        let base = b - self.ks;
        ShearTangent {
            across: base + c,
            along: if t == [0.0; 3] {
                base + c
            } else {
                base + SLIP_REGULARISATION * self.ks
            },
            dir: t.into(),
        }
    }

    /// `out = K x` for the current stiffness state (the linear part of
    /// [`Self::net_forces`]: `K x = −Σ pair forces(x)` with offsets, slip
    /// loads and external forces left out), in `q` units; held DOFs 0.
    pub(super) fn apply_k(&self, x: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        let n = self.n;
        let strides = self.lattice.strides;
        let inv_r = 1.0 / self.lattice.radius_m;
        let v3 = |v: &[f64], i: usize| Vector3::new(v[i], v[i + 1], v[i + 2]);
        for d in 0..3 {
            let e = Vector3::from(AXES[d]);
            let stride = strides[d];
            for p in 0..n {
                let code = self.codes[d * n + p];
                if code == 0 {
                    continue;
                }
                let (a, b, twist, bend) = self.coefficients(code);
                let q = p + stride;
                let (up, rp) = (v3(x, 6 * p), v3(x, 6 * p + 3));
                let (uq, rq) = (v3(x, 6 * q), v3(x, 6 * q + 3));
                let delta = (uq - up) + e.cross(&(rp + rq));
                let mut ds = delta;
                ds[d] = 0.0;
                let shear = self.shear_tangent(code, b, self.slip_of(d, p)).force(ds);
                let mut f = shear;
                f[d] -= a * delta[d];
                let phi = (rq - rp) * inv_r;
                let mut ps = phi;
                ps[d] = 0.0;
                // M̄ / R of the bond (the kernel's sign: −k φ).
                let mut m = ps * (-bend * inv_r);
                m[d] -= twist * phi[d] * inv_r;
                let t = shear.cross(&e);
                let (ml, mu) = (t - m, t + m);
                for k in 0..3 {
                    out[6 * q + k] -= f[k];
                    out[6 * p + k] += f[k];
                    out[6 * q + 3 + k] -= mu[k];
                    out[6 * p + 3 + k] -= ml[k];
                }
            }
        }
        // The grounded operator K + ε k_max I (SPD even with mechanisms);
        // the restarts of [`Self::solve_round`] against the true residual
        // remove the grounding's effect, as refinement would.
        let g = self.grounding * self.ground_k;
        for (dof, v) in out.iter_mut().enumerate() {
            if self.held(dof) {
                *v = 0.0;
            } else {
                *v += g * x[dof];
            }
        }
    }
}

/// A pair's shear tangent stiffness \[N/m\]: `along` for shear along
/// `dir` (a unit vector, or 0), `across` for shear across it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ShearTangent {
    pub across: f64,
    pub along: f64,
    pub dir: Vector3<f64>,
}

impl ShearTangent {
    /// The shear force `−T ds` of a tangential displacement `ds`.
    pub fn force(&self, ds: Vector3<f64>) -> Vector3<f64> {
        let on = self.dir * ds.dot(&self.dir);
        (ds - on) * -self.across - on * self.along
    }
}
