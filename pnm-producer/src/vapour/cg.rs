//! Jacobi-preconditioned conjugate gradients on the unknown set, warm-started
//! from the previous field (the nodes that join start at their old value,
//! u = 0, which is exact at the moment they join).
//!
//! Hand-written rather than faer's `matrix_free` CG: the operator is the
//! node adjacency itself, and an explicit initial guess is the whole point.

use super::{GrowingSolver, diagonal, far_field_rhs};
use crate::error::Error;
use crate::network::Network;

pub struct CgSolver {
    tolerance: f64,
    nodes: Vec<u32>,
    inv_diag: Vec<f64>,
    rhs: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    ap: Vec<f64>,
    iterations: u64,
}

impl CgSolver {
    pub fn new(net: &Network, u_far: f64, tolerance: f64) -> Self {
        let n = net.node_count;
        Self {
            tolerance,
            nodes: Vec::new(),
            inv_diag: (0..n).map(|i| 1.0 / diagonal(net, i)).collect(),
            rhs: far_field_rhs(net, u_far),
            r: vec![0.0; n],
            z: vec![0.0; n],
            p: vec![0.0; n],
            ap: vec![0.0; n],
            iterations: 0,
        }
    }

    /// (K x)_i for i in the set; x must vanish off the set.
    fn apply(net: &Network, nodes: &[u32], x: &[f64], out: &mut [f64]) {
        for &i in nodes {
            let i = i as usize;
            let mut s = net.far_conductance[i] * x[i];
            for k in net.neighbours(i) {
                s += net.adj_conductance[k] * (x[i] - x[net.adj_node[k] as usize]);
            }
            out[i] = s;
        }
    }
}

impl GrowingSolver for CgSolver {
    fn grow(
        &mut self,
        net: &Network,
        _active: &[bool],
        new: &[u32],
        u: &mut [f64],
    ) -> Result<(), Error> {
        self.nodes.extend_from_slice(new);
        let nodes = &self.nodes;
        Self::apply(net, nodes, u, &mut self.ap);
        let mut b_norm2 = 0.0;
        let mut rz = 0.0;
        let mut r_norm2 = 0.0;
        for &i in nodes {
            let i = i as usize;
            self.r[i] = self.rhs[i] - self.ap[i];
            self.z[i] = self.r[i] * self.inv_diag[i];
            self.p[i] = self.z[i];
            b_norm2 += self.rhs[i] * self.rhs[i];
            rz += self.r[i] * self.z[i];
            r_norm2 += self.r[i] * self.r[i];
        }
        let target2 = self.tolerance * self.tolerance * b_norm2;
        let max_iter = 20 * nodes.len() + 1000;
        let mut it = 0;
        while r_norm2 > target2 {
            if it >= max_iter {
                return Err(Error::Solver(format!(
                    "CG did not reach ‖r‖/‖b‖ ≤ {:e} in {max_iter} iterations on {} unknowns (reached {:e})",
                    self.tolerance,
                    nodes.len(),
                    (r_norm2 / b_norm2).sqrt()
                )));
            }
            Self::apply(net, nodes, &self.p, &mut self.ap);
            let pap: f64 = nodes
                .iter()
                .map(|&i| self.p[i as usize] * self.ap[i as usize])
                .sum();
            let alpha = rz / pap;
            let mut rz_new = 0.0;
            r_norm2 = 0.0;
            for &i in nodes {
                let i = i as usize;
                u[i] += alpha * self.p[i];
                self.r[i] -= alpha * self.ap[i];
                self.z[i] = self.r[i] * self.inv_diag[i];
                rz_new += self.r[i] * self.z[i];
                r_norm2 += self.r[i] * self.r[i];
            }
            let beta = rz_new / rz;
            rz = rz_new;
            for &i in nodes {
                let i = i as usize;
                self.p[i] = self.z[i] + beta * self.p[i];
            }
            it += 1;
        }
        self.iterations += it as u64;
        Ok(())
    }

    fn iterations(&self) -> u64 {
        self.iterations
    }
}
