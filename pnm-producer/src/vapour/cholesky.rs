//! Sparse Cholesky (faer) on a growing unknown set, by bordering.
//!
//! A factorisation covers the unknown set U₀ of its moment (pattern and
//! symbolic analysis of K\[U₀,U₀\] only, so early factors are small). Nodes
//! that join later are bordered onto it:
//!
//! ```text
//! [K₀  B] [x₀']   [b₀]      W = K₀⁻¹ B          (one solve per added node)
//! [Bᵀ  D] [y  ] = [b_a]     S = D − Bᵀ W        (dense, Cholesky appended)
//!                           S y = b_a − Bᵀ K₀⁻¹ b₀,   x₀' = K₀⁻¹b₀ − W y
//! ```
//!
//! A node thus costs one pair of triangular solves instead of a
//! factorisation, plus O(m) per value of u read with m bordered nodes: u is
//! assembled only on the rows the caller reads (the unknowns next to
//! menisci), not on the whole set. The factor is rebuilt after
//! 8·√|U₀| bordered nodes, or after `max_bordered` nodes (0 = refactorise
//! at every solve).

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{MatMut, Side};

use super::{GrowingSolver, diagonal, far_field_rhs};
use crate::error::Error;
use crate::network::Network;

const NOT_IN: u32 = u32::MAX;

/// Bordered nodes allowed per √(unknowns of the factor) before a refactorisation.
const BORDER_PER_SQRT_UNKNOWN: f64 = 8.0;

/// Cap on the stored columns of W (2²⁶ values = 512 MiB).
const MAX_W_ENTRIES: usize = 1 << 26;

pub struct CholeskySolver {
    n: usize,
    /// b = far-field conductance · u∞ (nonzero on the top layer only).
    rhs: Vec<f64>,
    /// Compact index in U₀ per node (`NOT_IN` outside).
    base_index: Vec<u32>,
    /// Nodes of U₀ in compact order.
    base_nodes: Vec<u32>,
    llt: Option<Llt<usize, f64>>,
    /// K₀⁻¹ b₀ (compact).
    x0: Vec<f64>,
    /// Nodes bordered onto the factor, in order, and their index there.
    added: Vec<u32>,
    added_index: Vec<u32>,
    /// Columns of W (compact; `None` when the node has no neighbour in U₀).
    w: Vec<Option<Vec<f64>>>,
    /// Packed lower-triangular Cholesky factor of S, row by row.
    ls: Vec<f64>,
    /// Forward-substituted right-hand side of the S system.
    z: Vec<f64>,
    max_bordered: usize,
    factorisations: u64,
}

impl CholeskySolver {
    pub fn new(net: &Network, u_far: f64, max_bordered: usize) -> Result<Self, Error> {
        let n = net.node_count;
        Ok(Self {
            n,
            rhs: far_field_rhs(net, u_far),
            base_index: vec![NOT_IN; n],
            base_nodes: Vec::new(),
            llt: None,
            x0: Vec::new(),
            added: Vec::new(),
            added_index: vec![NOT_IN; n],
            w: Vec::new(),
            ls: Vec::new(),
            z: Vec::new(),
            max_bordered,
            factorisations: 0,
        })
    }

    /// Factorises K\[U,U\] for U = `active` and solves for x₀.
    fn refactor(&mut self, net: &Network, active: &[bool]) -> Result<(), Error> {
        for &v in &self.base_nodes {
            self.base_index[v as usize] = NOT_IN;
        }
        for &v in &self.added {
            self.added_index[v as usize] = NOT_IN;
        }
        self.base_nodes.clear();
        for (i, _) in active.iter().enumerate().filter(|a| *a.1) {
            self.base_index[i] = self.base_nodes.len() as u32;
            self.base_nodes.push(i as u32);
        }
        let m = self.base_nodes.len();
        let mut col_ptr = Vec::with_capacity(m + 1);
        let mut row_idx = Vec::new();
        let mut values = Vec::new();
        col_ptr.push(0usize);
        let mut lower: Vec<(usize, f64)> = Vec::new();
        for (c, &v) in self.base_nodes.iter().enumerate() {
            let v = v as usize;
            row_idx.push(c);
            values.push(diagonal(net, v));
            lower.clear();
            for k in net.neighbours(v) {
                let r = self.base_index[net.adj_node[k] as usize];
                if r != NOT_IN && r as usize > c {
                    lower.push((r as usize, -net.adj_conductance[k]));
                }
            }
            lower.sort_unstable_by_key(|e| e.0);
            for &(r, g) in &lower {
                row_idx.push(r);
                values.push(g);
            }
            col_ptr.push(row_idx.len());
        }
        self.x0 = self
            .base_nodes
            .iter()
            .map(|&v| self.rhs[v as usize])
            .collect();
        if m > 0 {
            let sym = SymbolicSparseColMatRef::new_checked(m, m, &col_ptr, None, &row_idx);
            let symbolic = SymbolicLlt::try_new(sym, Side::Lower)
                .map_err(|e| Error::Solver(format!("symbolic Cholesky failed: {e:?}")))?;
            let mat = SparseColMatRef::new(sym, &values);
            let llt = Llt::try_new_with_symbolic(symbolic, mat, Side::Lower)
                .map_err(|e| Error::Solver(format!("Cholesky factorisation failed: {e:?}")))?;
            llt.solve_in_place(MatMut::from_column_major_slice_mut(&mut self.x0, m, 1));
            self.llt = Some(llt);
        } else {
            self.llt = None;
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
        let m0 = self.base_nodes.len();
        // B_v: coupling of v to U₀ (K entries are −g), compact rows.
        let bv: Vec<(usize, f64)> = net
            .neighbours(v)
            .filter_map(|k| {
                let r = self.base_index[net.adj_node[k] as usize];
                (r != NOT_IN).then(|| (r as usize, -net.adj_conductance[k]))
            })
            .collect();
        let w_v = match (&self.llt, bv.is_empty()) {
            (Some(llt), false) => {
                let mut col = vec![0.0; m0];
                for &(r, g) in &bv {
                    col[r] = g;
                }
                llt.solve_in_place(MatMut::from_column_major_slice_mut(&mut col, m0, 1));
                Some(col)
            }
            _ => None,
        };
        // Row of S: S_vj = K_vj − B_vᵀ w_j for earlier added j, then S_vv.
        let m = self.added.len();
        let mut s = vec![0.0; m + 1];
        for k in net.neighbours(v) {
            let idx = self.added_index[net.adj_node[k] as usize];
            if idx != NOT_IN {
                s[idx as usize] -= net.adj_conductance[k];
            }
        }
        for (j, wj) in self.w.iter().enumerate() {
            if let Some(wj) = wj {
                s[j] -= bv.iter().map(|&(r, g)| g * wj[r]).sum::<f64>();
            }
        }
        s[m] = diagonal(net, v)
            - w_v
                .as_ref()
                .map_or(0.0, |wv| bv.iter().map(|&(r, g)| g * wv[r]).sum::<f64>());
        // Append to the Cholesky factor of S: L l = s[..m], λ² = s_m − l·l.
        let mut l = vec![0.0; m + 1];
        for i in 0..m {
            let row = &self.ls[i * (i + 1) / 2..(i + 1) * (i + 2) / 2];
            let dot: f64 = (0..i).map(|j| row[j] * l[j]).sum();
            l[i] = (s[i] - dot) / row[i];
        }
        let lam2 = s[m] - (0..m).map(|j| l[j] * l[j]).sum::<f64>();
        if lam2.is_nan() || lam2 <= 1e-12 * s[m].abs() {
            return false;
        }
        l[m] = lam2.sqrt();
        let r_v = self.rhs[v] - bv.iter().map(|&(r, g)| g * self.x0[r]).sum::<f64>();
        let zdot: f64 = (0..m).map(|j| l[j] * self.z[j]).sum();
        self.z.push((r_v - zdot) / l[m]);
        self.ls.extend_from_slice(&l);
        self.added_index[v] = m as u32;
        self.added.push(v as u32);
        self.w.push(w_v);
        true
    }

    /// y = S⁻¹ b_a' (back-substitution on the appended factor).
    fn border_values(&self) -> Vec<f64> {
        let m = self.added.len();
        let mut y = self.z.clone();
        for i in (0..m).rev() {
            let row = i * (i + 1) / 2;
            y[i] /= self.ls[row + i];
            let yi = y[i];
            for (yj, l) in y[..i].iter_mut().zip(&self.ls[row..row + i]) {
                *yj -= l * yi;
            }
        }
        y
    }

    /// u = x₀ − W y on U₀, y on the added nodes.
    fn write(&self, y: &[f64], node: usize, u: &mut [f64]) {
        let c = self.base_index[node];
        if c != NOT_IN {
            let c = c as usize;
            let mut x = self.x0[c];
            for (wj, &yj) in self.w.iter().zip(y) {
                if let Some(wj) = wj {
                    x -= wj[c] * yj;
                }
            }
            u[node] = x;
        } else {
            let a = self.added_index[node];
            if a != NOT_IN {
                u[node] = y[a as usize];
            }
        }
    }
}

impl GrowingSolver for CholeskySolver {
    fn grow(
        &mut self,
        net: &Network,
        active: &[bool],
        new: &[u32],
        _u: &mut [f64],
    ) -> Result<(), Error> {
        // The m-th bordered node costs O(m²) (its row of S) plus O(m) per
        // value read, while a factorisation costs roughly |U₀|^1.5–2 (3-D
        // nested dissection), so the balance point grows like √|U₀|; the factor 8 is the measured optimum at
        // 10×10×20 and 15×15×30 (4 and 16 are slower, 32 twice as slow).
        // Deterministic on purpose: a timing-based rule would change
        // round-off from run to run.
        let limit = ((BORDER_PER_SQRT_UNKNOWN * (self.base_nodes.len() as f64).sqrt()).ceil()
            as usize)
            .max(8)
            .min(self.max_bordered)
            .min(MAX_W_ENTRIES / self.base_nodes.len().max(1));
        let mut ok = self.factorisations > 0 && self.added.len() + new.len() <= limit;
        if ok {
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
        Ok(())
    }

    fn fill(&self, rows: Option<&[u32]>, u: &mut [f64]) {
        let y = self.border_values();
        match rows {
            Some(rows) => {
                for &i in rows {
                    self.write(&y, i as usize, u);
                }
            }
            None => {
                for i in 0..self.n {
                    self.write(&y, i, u);
                }
            }
        }
    }

    fn factorisations(&self) -> u64 {
        self.factorisations
    }
}
