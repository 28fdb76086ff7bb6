//! Sparse Cholesky (faer) on a growing unknown set, by bordering.
//!
//! One symbolic analysis of the full pattern of K serves the whole run:
//! nodes outside the set get an identity row, so every factorisation has
//! the same pattern. Between factorisations, nodes that join the set are
//! handled as a border on the last factor K₀ = K[U₀,U₀]:
//!
//! ```text
//! [K₀  B] [x₀']   [b₀]      W = K₀⁻¹ B          (one solve per added node)
//! [Bᵀ  D] [y  ] = [b_a]     S = D − Bᵀ W        (dense, Cholesky appended)
//!                           S y = b_a − Bᵀ K₀⁻¹ b₀,   x₀' = K₀⁻¹b₀ − W y
//! ```
//!
//! so a node costs one triangular solve pair instead of a factorisation;
//! after `refactor_after` added nodes the factor is rebuilt on the whole
//! set. `refactor_after = 0` refactorises at every solve.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{MatMut, Side};

use super::{GrowingSolver, diagonal};
use crate::error::Error;
use crate::network::Network;

pub struct CholeskySolver {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// Position in `values` of each adjacency entry's lower-triangle slot
    /// (`usize::MAX` for the upper one).
    adj_pos: Vec<usize>,
    diag_pos: Vec<usize>,
    symbolic: SymbolicLlt<usize>,
    llt: Option<Llt<usize, f64>>,
    values: Vec<f64>,
    /// b = far-field conductance · u∞ (nonzero on the top layer only).
    rhs: Vec<f64>,
    /// Membership of U₀ (the set of the current factor).
    base: Vec<bool>,
    /// K₀⁻¹ b₀.
    x0: Vec<f64>,
    /// Nodes bordered onto the factor, in order.
    added: Vec<u32>,
    /// Index in `added` per node (`u32::MAX` if not added).
    added_index: Vec<u32>,
    /// Columns of W (`None` when the node has no neighbour in U₀).
    w: Vec<Option<Vec<f64>>>,
    /// Packed lower-triangular Cholesky factor of S, row by row.
    ls: Vec<f64>,
    /// Forward-substituted right-hand side of the S system.
    z: Vec<f64>,
    refactor_after: usize,
    factorisations: u64,
    scratch: Vec<f64>,
}

impl CholeskySolver {
    pub fn new(net: &Network, u_far: f64, refactor_after: usize) -> Result<Self, Error> {
        let n = net.node_count;
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        let mut diag_pos = vec![0; n];
        let mut adj_pos = vec![usize::MAX; net.adj_node.len()];
        col_ptr.push(0);
        for j in 0..n {
            diag_pos[j] = row_idx.len();
            row_idx.push(j);
            let mut lower: Vec<(usize, usize)> = net
                .neighbours(j)
                .filter(|&k| net.adj_node[k] as usize > j)
                .map(|k| (net.adj_node[k] as usize, k))
                .collect();
            lower.sort_unstable();
            for (i, k) in lower {
                adj_pos[k] = row_idx.len();
                row_idx.push(i);
            }
            col_ptr.push(row_idx.len());
        }
        let sym_ref = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let symbolic = SymbolicLlt::try_new(sym_ref, Side::Lower)
            .map_err(|e| Error::Solver(format!("symbolic Cholesky failed: {e:?}")))?;
        let values = vec![0.0; row_idx.len()];
        let rhs = (0..n).map(|i| net.far_conductance[i] * u_far).collect();
        Ok(Self {
            n,
            col_ptr,
            row_idx,
            adj_pos,
            diag_pos,
            symbolic,
            llt: None,
            values,
            rhs,
            base: vec![false; n],
            x0: vec![0.0; n],
            added: Vec::new(),
            added_index: vec![u32::MAX; n],
            w: Vec::new(),
            ls: Vec::new(),
            z: Vec::new(),
            refactor_after,
            factorisations: 0,
            scratch: Vec::new(),
        })
    }

    /// Factorises K[U,U] ⊕ I for U = `active` and solves for x₀.
    fn refactor(&mut self, net: &Network, active: &[bool]) -> Result<(), Error> {
        self.values.fill(0.0);
        for j in 0..self.n {
            if active[j] {
                self.values[self.diag_pos[j]] = diagonal(net, j);
                for k in net.neighbours(j) {
                    let i = net.adj_node[k] as usize;
                    let p = self.adj_pos[k];
                    if p != usize::MAX && active[i] {
                        self.values[p] = -net.adj_conductance[k];
                    }
                }
            } else {
                self.values[self.diag_pos[j]] = 1.0;
            }
        }
        let sym = SymbolicSparseColMatRef::new_checked(
            self.n,
            self.n,
            &self.col_ptr,
            None,
            &self.row_idx,
        );
        let mat = SparseColMatRef::new(sym, &self.values);
        let llt = Llt::try_new_with_symbolic(self.symbolic.clone(), mat, Side::Lower)
            .map_err(|e| Error::Solver(format!("Cholesky factorisation failed: {e:?}")))?;
        for i in 0..self.n {
            self.x0[i] = if active[i] { self.rhs[i] } else { 0.0 };
        }
        llt.solve_in_place(MatMut::from_column_major_slice_mut(&mut self.x0, self.n, 1));
        self.llt = Some(llt);
        self.base.copy_from_slice(active);
        for &v in &self.added {
            self.added_index[v as usize] = u32::MAX;
        }
        self.added.clear();
        self.w.clear();
        self.ls.clear();
        self.z.clear();
        self.factorisations += 1;
        Ok(())
    }

    /// Borders node v onto the factor. Returns false if S lost positive
    /// definiteness to round-off (the caller then refactorises).
    fn border(&mut self, net: &Network, v: usize) -> bool {
        let Some(llt) = self.llt.as_ref() else {
            return false;
        };
        // B_v: coupling of v to U₀ (K entries are −g).
        let mut has_base_neighbour = false;
        self.scratch.clear();
        self.scratch.resize(self.n, 0.0);
        for k in net.neighbours(v) {
            let i = net.adj_node[k] as usize;
            if self.base[i] {
                self.scratch[i] = -net.adj_conductance[k];
                has_base_neighbour = true;
            }
        }
        let w_v = if has_base_neighbour {
            let mut col = self.scratch.clone();
            llt.solve_in_place(MatMut::from_column_major_slice_mut(&mut col, self.n, 1));
            Some(col)
        } else {
            None
        };
        // Row of S: S_vj = K_vj − B_vᵀ w_j for earlier added j, then S_vv.
        let m = self.added.len();
        let bv: Vec<(usize, f64)> = net
            .neighbours(v)
            .filter(|&k| self.base[net.adj_node[k] as usize])
            .map(|k| (net.adj_node[k] as usize, -net.adj_conductance[k]))
            .collect();
        let mut s = vec![0.0; m + 1];
        for k in net.neighbours(v) {
            let i = net.adj_node[k] as usize;
            let idx = self.added_index[i];
            if idx != u32::MAX {
                s[idx as usize] -= net.adj_conductance[k];
            }
        }
        for (j, wj) in self.w.iter().enumerate() {
            if let Some(wj) = wj {
                s[j] -= bv.iter().map(|&(i, g)| g * wj[i]).sum::<f64>();
            }
        }
        s[m] = diagonal(net, v)
            - w_v
                .as_ref()
                .map_or(0.0, |wv| bv.iter().map(|&(i, g)| g * wv[i]).sum::<f64>());
        // Append to the Cholesky factor of S: L l = s[..m], λ² = s_m − l·l.
        let mut l = vec![0.0; m + 1];
        for i in 0..m {
            let row = &self.ls[i * (i + 1) / 2..(i + 1) * (i + 2) / 2];
            let dot: f64 = (0..i).map(|j| row[j] * l[j]).sum();
            l[i] = (s[i] - dot) / row[i];
        }
        let lam2 = s[m] - (0..m).map(|j| l[j] * l[j]).sum::<f64>();
        if !(lam2 > 1e-12 * s[m].abs()) {
            return false;
        }
        l[m] = lam2.sqrt();
        let r_v = self.rhs[v] - bv.iter().map(|&(i, g)| g * self.x0[i]).sum::<f64>();
        let zdot: f64 = (0..m).map(|j| l[j] * self.z[j]).sum();
        self.z.push((r_v - zdot) / l[m]);
        self.ls.extend_from_slice(&l);
        self.added_index[v] = m as u32;
        self.added.push(v as u32);
        self.w.push(w_v);
        true
    }

    /// u = x₀ − W y on U₀, y on the added nodes.
    fn assemble(&self, active: &[bool], u: &mut [f64]) {
        let m = self.added.len();
        let mut y = self.z.clone();
        for i in (0..m).rev() {
            let diag = self.ls[i * (i + 1) / 2 + i];
            y[i] /= diag;
            let yi = y[i];
            for j in 0..i {
                y[j] -= self.ls[i * (i + 1) / 2 + j] * yi;
            }
        }
        for i in 0..self.n {
            u[i] = if self.base[i] { self.x0[i] } else { 0.0 };
        }
        for (j, wj) in self.w.iter().enumerate() {
            if let Some(wj) = wj {
                let yj = y[j];
                for (ui, wi) in u.iter_mut().zip(wj) {
                    *ui -= wi * yj;
                }
            }
        }
        for (j, &v) in self.added.iter().enumerate() {
            u[v as usize] = y[j];
        }
        debug_assert!((0..self.n).all(|i| active[i] || u[i] == 0.0));
    }
}

impl GrowingSolver for CholeskySolver {
    fn grow(
        &mut self,
        net: &Network,
        active: &[bool],
        new: &[u32],
        u: &mut [f64],
    ) -> Result<(), Error> {
        let fits = self.llt.is_some() && self.added.len() + new.len() <= self.refactor_after;
        let mut ok = fits;
        if fits {
            for &v in new {
                if !self.border(net, v as usize) {
                    ok = false;
                    break;
                }
            }
        }
        if !ok {
            self.refactor(net, active)?;
        }
        self.assemble(active, u);
        Ok(())
    }

    fn factorisations(&self) -> u64 {
        self.factorisations
    }
}
