//! Anderson acceleration of the Coulomb fixed point on the slip limits.
//!
//! The frictional solve alternates a Tresca solve (slip limits `s`
//! frozen, a convex problem) with `s := μ F_n(u(s))`. That map converges
//! only linearly (≈ 0.7 per step on the Table 1 lattice, so ≈ 60 Tresca
//! solves to reach 10⁻¹² of the load). Anderson mixing (Walker & Ni 2011,
//! type II, memory [`DEPTH`]) extrapolates from the last few iterates:
//! `x⁺ = x + f − (ΔX + ΔF) γ`, `γ = argmin ‖f − ΔF γ‖`, `f = G(x) − x`.
//! The history is cleared at the start of every break round (a broken
//! bond makes the map a different one); clearing it also whenever a
//! contact changes state (opens, closes, sticks or slips) costs 13 % more
//! solves on the 10×10×20 Table 2 frames (docs/notes/2026-12-22-break-round-probes.md).

/// Number of past differences kept.
pub const DEPTH: usize = 5;

#[derive(Debug, Clone, Default)]
pub struct Anderson {
    /// Past iterates `x` and map values `G(x)`, oldest first.
    xs: Vec<Vec<f64>>,
    gs: Vec<Vec<f64>>,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl Anderson {
    pub fn reset(&mut self) {
        self.xs.clear();
        self.gs.clear();
    }

    /// The next iterate from `x` and `g = G(x)`; written into `g`.
    pub fn mix(&mut self, x: &[f64], g: &mut [f64]) {
        if self.xs.len() > DEPTH {
            self.xs.remove(0);
            self.gs.remove(0);
        }
        self.xs.push(x.to_vec());
        self.gs.push(g.to_vec());
        let m = self.xs.len() - 1;
        if m == 0 {
            return;
        }
        let f = |i: usize| -> Vec<f64> {
            self.gs[i]
                .iter()
                .zip(&self.xs[i])
                .map(|(g, x)| g - x)
                .collect()
        };
        let fk = f(m);
        let df: Vec<Vec<f64>> = (0..m)
            .map(|j| {
                let (a, b) = (f(j + 1), f(j));
                a.iter().zip(&b).map(|(a, b)| a - b).collect()
            })
            .collect();
        // Normal equations (ΔFᵀΔF + λI) γ = ΔFᵀ f, λ a relative Tikhonov
        // term so that nearly dependent differences do not blow γ up.
        let mut a = vec![vec![0.0; m]; m];
        let mut rhs = vec![0.0; m];
        for i in 0..m {
            for j in 0..=i {
                let v = dot(&df[i], &df[j]);
                a[i][j] = v;
                a[j][i] = v;
            }
            rhs[i] = dot(&df[i], &fk);
        }
        let trace: f64 = (0..m).map(|i| a[i][i]).sum();
        if !(trace > 0.0 && trace.is_finite()) {
            return;
        }
        for (i, row) in a.iter_mut().enumerate() {
            row[i] += 1e-10 * trace;
        }
        let Some(gamma) = solve_spd(a, rhs) else {
            return;
        };
        // x⁺ = g_k − ΔG γ.
        for (j, gj) in gamma.iter().enumerate() {
            let (g1, g0) = (&self.gs[j + 1], &self.gs[j]);
            for i in 0..g.len() {
                g[i] -= gj * (g1[i] - g0[i]);
            }
        }
    }
}

/// Solve a small SPD system by Cholesky; `None` if it is not SPD.
fn solve_spd(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for j in 0..n {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        let d = d.sqrt();
        a[j][j] = d;
        for i in j + 1..n {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s / d;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i][k] * b[k];
        }
        b[i] = s / a[i][i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[k][i] * b[k];
        }
        b[i] = s / a[i][i];
    }
    Some(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_a_linear_fixed_point_in_few_steps() {
        // G(x) = M x + c with spectral radius 0.9: plain iteration needs
        // ≈ 260 steps for 10⁻¹²; Anderson(5) on a 4-D linear map is exact
        // after at most 5 differences (it spans the Krylov space).
        let m = [
            [0.9, 0.05, 0.0, 0.0],
            [0.0, 0.5, 0.1, 0.0],
            [0.0, 0.0, -0.3, 0.2],
            [0.1, 0.0, 0.0, 0.7],
        ];
        let c = [1.0, -2.0, 0.5, 3.0];
        let map = |x: &[f64]| -> Vec<f64> {
            (0..4)
                .map(|i| (0..4).map(|j| m[i][j] * x[j]).sum::<f64>() + c[i])
                .collect()
        };
        let mut acc = Anderson::default();
        let mut x = vec![0.0; 4];
        let mut steps = 0;
        loop {
            let mut g = map(&x);
            let res: f64 = g
                .iter()
                .zip(&x)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            if res < 1e-12 {
                break;
            }
            acc.mix(&x, &mut g);
            x = g;
            steps += 1;
            assert!(steps < 20, "Anderson did not converge: residual {res}");
        }
        assert!(steps <= 8, "{steps} steps");
    }
}
