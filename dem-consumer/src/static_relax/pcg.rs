//! Preconditioned conjugate gradients for `K x = r` with the Cholesky
//! factor of a nearby stiffness `K0` as preconditioner.
//!
//! `K − K0` is a few opened/closed/slipping contacts and broken bonds: low
//! rank, so `K0⁻¹ K` has all but a few eigenvalues at 1 and PCG converges in
//! about (rank + 1) iterations — a Woodbury update without forming the
//! capacitance matrix. When `K0 = K` it is one iteration (plus round-off).
//! `K` may be singular (rigid modes of clusters) with a consistent
//! right-hand side; PCG then converges on the range of `K` and the null
//! component of `x` is removed by the caller.
//!
//! Sequential dot products in index order: bit-identical results whatever
//! the thread count.

/// Work vectors of one PCG run (kept between runs: no allocation per frame).
#[derive(Debug, Clone, Default)]
pub struct Work {
    z: Vec<f64>,
    p: Vec<f64>,
    w: Vec<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    pub iterations: u64,
    /// ‖r‖ of the recurrence at exit.
    pub residual_norm: f64,
    pub converged: bool,
}

pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Run PCG from `x` (the correction, usually 0) with residual `r = b − K x`,
/// updating both, until `‖r‖ ≤ tol` or `max_iterations`.
pub fn solve(
    x: &mut [f64],
    r: &mut [f64],
    tol: f64,
    max_iterations: u64,
    work: &mut Work,
    mut apply: impl FnMut(&[f64], &mut [f64]),
    mut precondition: impl FnMut(&[f64], &mut [f64]),
) -> Outcome {
    let n = x.len();
    work.z.resize(n, 0.0);
    work.p.resize(n, 0.0);
    work.w.resize(n, 0.0);
    let Work { z, p, w } = work;
    let mut rn = dot(r, r).sqrt();
    if rn <= tol {
        return Outcome {
            iterations: 0,
            residual_norm: rn,
            converged: true,
        };
    }
    precondition(r, z);
    p.copy_from_slice(z);
    let mut rz = dot(r, z);
    let mut it = 0;
    while it < max_iterations {
        apply(p, w);
        let pw = dot(p, w);
        if !(pw > 0.0 && rz > 0.0) {
            break;
        }
        let alpha = rz / pw;
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * w[i];
        }
        it += 1;
        rn = dot(r, r).sqrt();
        if rn <= tol || !rn.is_finite() {
            break;
        }
        precondition(r, z);
        let rz_new = dot(r, z);
        let beta = rz_new / rz;
        rz = rz_new;
        for i in 0..n {
            p[i] = z[i] + beta * p[i];
        }
    }
    Outcome {
        iterations: it,
        residual_norm: rn,
        converged: rn <= tol,
    }
}
