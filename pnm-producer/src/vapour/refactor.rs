//! Sparse Cholesky (faer) refactorised at every solve on one fixed pattern:
//! the pattern of K over every node, with an identity row for each node
//! outside the unknown set, so the symbolic analysis is done once per run
//! and each solve is a numeric factorisation plus one solve. The simple
//! baseline the bordered solver is measured against.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{MatMut, Side};

use super::{GrowingSolver, diagonal, far_field_rhs};
use crate::error::Error;
use crate::network::Network;

pub struct RefactorSolver {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// Slot in `values` of each adjacency entry that lies in the lower
    /// triangle (`usize::MAX` for the upper one).
    adj_pos: Vec<usize>,
    diag_pos: Vec<usize>,
    symbolic: SymbolicLlt<usize>,
    values: Vec<f64>,
    rhs: Vec<f64>,
    factorisations: u64,
}

impl RefactorSolver {
    pub fn new(net: &Network, u_far: f64) -> Result<Self, Error> {
        let n = net.node_count;
        let mut col_ptr = vec![0usize];
        let mut row_idx = Vec::new();
        let mut diag_pos = vec![0; n];
        let mut adj_pos = vec![usize::MAX; net.adj_node.len()];
        for (j, dp) in diag_pos.iter_mut().enumerate() {
            *dp = row_idx.len();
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
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let symbolic = SymbolicLlt::try_new(sym, Side::Lower)
            .map_err(|e| Error::Solver(format!("symbolic Cholesky failed: {e:?}")))?;
        Ok(Self {
            n,
            values: vec![0.0; row_idx.len()],
            col_ptr,
            row_idx,
            adj_pos,
            diag_pos,
            symbolic,
            rhs: far_field_rhs(net, u_far),
            factorisations: 0,
        })
    }
}

impl GrowingSolver for RefactorSolver {
    fn grow(
        &mut self,
        net: &Network,
        active: &[bool],
        _new: &[u32],
        u: &mut [f64],
    ) -> Result<(), Error> {
        self.values.fill(0.0);
        for j in 0..self.n {
            if !active[j] {
                self.values[self.diag_pos[j]] = 1.0;
                continue;
            }
            self.values[self.diag_pos[j]] = diagonal(net, j);
            for k in net.neighbours(j) {
                let p = self.adj_pos[k];
                if p != usize::MAX && active[net.adj_node[k] as usize] {
                    self.values[p] = -net.adj_conductance[k];
                }
            }
        }
        let sym = SymbolicSparseColMatRef::new_checked(
            self.n,
            self.n,
            &self.col_ptr,
            None,
            &self.row_idx,
        );
        let llt = Llt::try_new_with_symbolic(
            self.symbolic.clone(),
            SparseColMatRef::new(sym, &self.values),
            Side::Lower,
        )
        .map_err(|e| Error::Solver(format!("Cholesky factorisation failed: {e:?}")))?;
        for i in 0..self.n {
            u[i] = if active[i] { self.rhs[i] } else { 0.0 };
        }
        // Identity rows with a zero right-hand side solve to exactly zero.
        llt.solve_in_place(MatMut::from_column_major_slice_mut(u, self.n, 1));
        self.factorisations += 1;
        Ok(())
    }

    fn factorisations(&self) -> u64 {
        self.factorisations
    }
}
