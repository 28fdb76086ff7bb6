//! The numeric Cholesky factor of one stiffness state (the preconditioner
//! `K0` of [`super::pcg`]) on the fixed 6×6-block lattice pattern, through
//! faer's lower-level API so that the value buffer and the scratch are
//! allocated once.
//!
//! **Ordering**: faer's AMD. A geometric nested dissection of the lattice
//! (plane separators, recursive bisection) was tried and was worse at
//! 10×10×20: 5.8·10⁶ vs 3.9·10⁶ entries of L, factorisation and solve
//! about 2× slower.
//!
//! The symbolic analysis is done once per lattice; numeric factorisations
//! reuse it, its value buffer and one scratch buffer (no allocation per
//! factorisation or solve).
//!
//! **Split solves**: the factor is always supernodal, and its forward
//! (`L`) and backward (`Lᵀ`) halves are exposed separately, so that the
//! low-rank update can act between them on `L⁻¹`-space vectors and build
//! its columns by *sparse* forward solves ([`Factor::forward_sparse`]): a
//! right-hand side on one pair's 12 DOFs only reaches that pair's
//! supernodes' ancestors in the elimination tree (≈ 15 % of the rows and
//! 44 % of L's entries at 10×10×20, measured), and needs no backward half.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::supernodal::{SupernodalLltRef, SymbolicSupernodalCholesky};
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Accum, Conj, MatMut, MatRef, Par, Side};
use std::sync::Arc;

/// Symbolic analysis, numeric values and scratch of the factor.
pub struct Factor {
    symbolic: Arc<SymbolicCholesky<usize>>,
    /// The lower-triangle CSC pattern it was analysed for (shared with
    /// the assembly, and with a factorisation's worker thread).
    col_ptr: Arc<[usize]>,
    row_idx: Arc<[usize]>,
    tree: Arc<Tree>,
    values: Vec<f64>,
    scratch: MemBuffer,
    /// A vector in the factor's (permuted) order.
    permuted: Vec<f64>,
    /// Zero outside a running sparse forward solve.
    sparse_work: Vec<f64>,
    ready: bool,
    ndof: usize,
}

/// The supernodal elimination tree and the fill-reducing permutation.
#[derive(Debug)]
struct Tree {
    /// Supernode of each (permuted) column.
    supernode_of: Vec<usize>,
    /// Parent supernode; `usize::MAX` at a root.
    parent: Vec<usize>,
    /// Permuted position of each DOF, and the DOF at each position.
    position: Vec<usize>,
    dof_at: Vec<usize>,
}

/// The rows a sparse forward solve reaches: whole supernodes' column
/// ranges `(start, len)` in the factor's order, ascending.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Reach {
    pub ranges: Vec<(usize, usize)>,
    pub rows: usize,
}

impl Reach {
    /// Each range as (its rows in a full vector, its values in a vector
    /// stored over the ranges).
    fn spans(&self) -> impl Iterator<Item = (std::ops::Range<usize>, std::ops::Range<usize>)> {
        self.ranges.iter().scan(0, |at, &(start, len)| {
            let span = (start..start + len, *at..*at + len);
            *at += len;
            Some(span)
        })
    }

    /// `Σ y_i z_i` for `y` stored over the ranges, `z` a full vector.
    pub fn dot(&self, y: &[f64], z: &[f64]) -> f64 {
        self.spans().map(|(zr, yr)| dot(&y[yr], &z[zr])).sum()
    }

    /// `z −= a y` for `y` stored over the ranges.
    pub fn sub_scaled(&self, a: f64, y: &[f64], z: &mut [f64]) {
        for (zr, yr) in self.spans() {
            for (zi, yi) in z[zr].iter_mut().zip(&y[yr]) {
                *zi -= a * yi;
            }
        }
    }

    /// `z[rows] = y` for `y` stored over the ranges.
    pub fn write(&self, y: &[f64], z: &mut [f64]) {
        for (zr, yr) in self.spans() {
            z[zr].copy_from_slice(&y[yr]);
        }
    }

    /// `y = z[rows]`, stored over the ranges.
    pub fn read(&self, z: &[f64], y: &mut [f64]) {
        for (zr, yr) in self.spans() {
            y[yr].copy_from_slice(&z[zr]);
        }
    }

    /// `z[rows] = 0`.
    pub fn clear(&self, z: &mut [f64]) {
        for (zr, _) in self.spans() {
            z[zr].fill(0.0);
        }
    }

    /// One past the last row.
    pub fn end(&self) -> usize {
        self.ranges.last().map_or(0, |(s, l)| s + l)
    }
}

/// Dot product in four lanes (a plain fold does not vectorise).
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..4 {
            acc[l] += x[l] * y[l];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

fn supernodal(symbolic: &SymbolicCholesky<usize>) -> &SymbolicSupernodalCholesky<usize> {
    match symbolic.raw() {
        SymbolicCholeskyRaw::Supernodal(s) => s,
        SymbolicCholeskyRaw::Simplicial(_) => unreachable!("analysed as supernodal"),
    }
}

impl Tree {
    fn new(symbolic: &SymbolicCholesky<usize>) -> Self {
        let s = supernodal(symbolic);
        let n = s.nrows();
        let ns = s.n_supernodes();
        let mut supernode_of = vec![0; n];
        for k in 0..ns {
            supernode_of[s.supernode_begin()[k]..s.supernode_end()[k]].fill(k);
        }
        // A supernode's first off-diagonal row lies in its parent.
        let parent = (0..ns)
            .map(|k| {
                s.supernode(k)
                    .pattern()
                    .first()
                    .map_or(usize::MAX, |&r| supernode_of[r])
            })
            .collect();
        let (dof_at, position) = match symbolic.perm() {
            Some(p) => (p.arrays().0.to_vec(), p.arrays().1.to_vec()),
            None => ((0..n).collect(), (0..n).collect()),
        };
        Self {
            supernode_of,
            parent,
            position,
            dof_at,
        }
    }
}

impl std::fmt::Debug for Factor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Factor")
            .field("ndof", &self.ndof)
            .field("len", &self.values.len())
            .field("ready", &self.ready)
            .finish_non_exhaustive()
    }
}

use crate::error::FactorError;
use crate::relaxation::StopRequest;

/// How often a running factorisation looks at its stop request.
const STOP_POLL: std::time::Duration = std::time::Duration::from_millis(20);

fn scratch_for(symbolic: &SymbolicCholesky<usize>) -> Result<MemBuffer, FactorError> {
    let req = StackReq::any_of(&[
        symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
    ]);
    MemBuffer::try_new(req).map_err(|e| FactorError::Scratch(format!("{e:?}")))
}

impl Clone for Factor {
    fn clone(&self) -> Self {
        Self {
            symbolic: self.symbolic.clone(),
            col_ptr: self.col_ptr.clone(),
            row_idx: self.row_idx.clone(),
            values: self.values.clone(),
            tree: self.tree.clone(),
            scratch: scratch_for(&self.symbolic).expect("allocated once already"),
            permuted: self.permuted.clone(),
            sparse_work: self.sparse_work.clone(),
            ready: self.ready,
            ndof: self.ndof,
        }
    }
}

impl Factor {
    /// Analyse the lower-triangle CSC pattern (`col_ptr`, `row_idx`).
    pub fn analyse(col_ptr: &Arc<[usize]>, row_idx: &Arc<[usize]>) -> Result<Self, FactorError> {
        let ndof = col_ptr.len() - 1;
        let sym = SymbolicSparseColMatRef::new_checked(ndof, ndof, col_ptr, None, row_idx);
        let symbolic = factorize_symbolic_cholesky(
            sym,
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams {
                supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
                ..Default::default()
            },
        )
        .map_err(|e| FactorError::Symbolic(format!("{e:?}")))?;
        let scratch = scratch_for(&symbolic)?;
        Ok(Self {
            values: vec![0.0; symbolic.len_val()],
            tree: Arc::new(Tree::new(&symbolic)),
            symbolic: Arc::new(symbolic),
            col_ptr: Arc::clone(col_ptr),
            row_idx: Arc::clone(row_idx),
            scratch,
            permuted: vec![0.0; ndof],
            sparse_work: Vec::new(),
            ready: false,
            ndof,
        })
    }

    /// Row indices of the analysed pattern.
    #[cfg(test)]
    pub fn row_idx(&self) -> &[usize] {
        &self.row_idx
    }

    /// Number of stored entries of L.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_ready(&self) -> bool {
        self.ready
    }

    /// Factorise the matrix with the analysed pattern and lower-triangle
    /// `values`.
    ///
    /// The factorisation runs on a worker thread while this one looks at
    /// `stop` every [`STOP_POLL`]: one factorisation is a single call into
    /// faer that can take minutes on a large lattice (≥ 12 min at
    /// 40×40×80), and a stop must not wait for it. A stop abandons it (the
    /// worker finishes on its own and its result is dropped; the engine then
    /// ends its frame) and leaves the factor not ready. The arithmetic is
    /// the same on any thread, so results do not change.
    pub fn factorise(&mut self, values: &[f64], stop: &StopRequest) -> Result<(), FactorError> {
        self.ready = false;
        if self.values.len() != self.symbolic.len_val() {
            // An abandoned factorisation took the buffers with it.
            self.values = vec![0.0; self.symbolic.len_val()];
            self.scratch = scratch_for(&self.symbolic)?;
        }
        let n = self.ndof;
        let symbolic = Arc::clone(&self.symbolic);
        let (col_ptr, row_idx) = (Arc::clone(&self.col_ptr), Arc::clone(&self.row_idx));
        // The worker may outlive this call (a stop abandons it): it owns a
        // copy of the values.
        let matrix = values.to_vec();
        let mut l_values = std::mem::take(&mut self.values);
        let mut scratch = std::mem::replace(&mut self.scratch, MemBuffer::new(StackReq::EMPTY));
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::Builder::new()
            .name("static-factorisation".into())
            .spawn(move || {
                let sym = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
                let res = symbolic
                    .factorize_numeric_llt::<f64>(
                        &mut l_values,
                        SparseColMatRef::new(sym, &matrix),
                        Side::Lower,
                        LltRegularization::default(),
                        Par::Seq,
                        MemStack::new(&mut scratch),
                        Default::default(),
                    )
                    .map(|_| ())
                    .map_err(|e| FactorError::Numeric(format!("{e:?}")));
                // The receiver is gone if the factorisation was abandoned.
                let _ = tx.send((res, l_values, scratch));
            })
            .map_err(|e| FactorError::Numeric(format!("cannot start its thread: {e}")))?;
        loop {
            match rx.recv_timeout(STOP_POLL) {
                Ok((res, l_values, scratch)) => {
                    self.values = l_values;
                    self.scratch = scratch;
                    res?;
                    self.ready = true;
                    return Ok(());
                }
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                    if stop.requested() {
                        return Err(FactorError::Interrupted);
                    }
                }
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(FactorError::Numeric(
                        "its thread ended without a result".into(),
                    ));
                }
            }
        }
    }

    /// `rhs := L⁻ᵀ (between(L⁻¹ rhs))` with the permutations around it:
    /// `K0⁻¹ rhs` when `between` does nothing. `between` gets the vector
    /// in the factor's order.
    pub fn solve_with(&mut self, rhs: &mut [f64], between: impl FnOnce(&mut [f64])) {
        let mut x = std::mem::take(&mut self.permuted);
        for (xi, &d) in x.iter_mut().zip(&self.tree.dof_at) {
            *xi = rhs[d];
        }
        let l = SupernodalLltRef::new(supernodal(&self.symbolic), &self.values);
        let n = self.ndof;
        l.l_solve_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut x, n, 1),
            Par::Seq,
            MemStack::new(&mut self.scratch),
        );
        between(&mut x);
        l.l_transpose_solve_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut x, n, 1),
            Par::Seq,
            MemStack::new(&mut self.scratch),
        );
        for (r, &p) in rhs.iter_mut().zip(&self.tree.position) {
            *r = x[p];
        }
        self.permuted = x;
    }

    /// `rhs := K0⁻¹ rhs`.
    #[cfg(test)]
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) {
        self.solve_with(rhs, |_| {});
    }

    /// `Y = L⁻¹ P B` for the `k` columns of `B` that are nonzero only on
    /// `dofs` (`b` column-major, `dofs.len() × k`): the rows it reaches and
    /// `Y` on them (`reach.rows × k`, column-major). Only the ancestors of
    /// the DOFs' supernodes are visited.
    pub fn forward_sparse(&mut self, dofs: &[usize], b: &[f64], k: usize) -> (Reach, Vec<f64>) {
        let n = self.ndof;
        let tree = &self.tree;
        let sym = supernodal(&self.symbolic);
        let mut nodes: Vec<usize> = Vec::new();
        for &d in dofs {
            let mut s = tree.supernode_of[tree.position[d]];
            while s != usize::MAX && !nodes.contains(&s) {
                nodes.push(s);
                s = tree.parent[s];
            }
        }
        nodes.sort_unstable();
        let mut ws = std::mem::take(&mut self.sparse_work);
        if ws.len() < n * k {
            ws.resize(n * k, 0.0);
        }
        for j in 0..k {
            for (a, &d) in dofs.iter().enumerate() {
                ws[j * n + tree.position[d]] += b[j * dofs.len() + a];
            }
        }
        let l = SupernodalLltRef::new(sym, &self.values);
        let mut tmp = Vec::new();
        for &s in &nodes {
            let node = l.supernode(s);
            let size = node.val().ncols();
            let (top, bot): (MatRef<f64>, MatRef<f64>) = node.val().split_at_row(size);
            let mut x = MatMut::from_column_major_slice_mut(&mut ws[..n * k], n, k);
            solve_lower_triangular_in_place(
                top,
                x.rb_mut().subrows_mut(node.start(), size),
                Par::Seq,
            );
            let rows = node.pattern().len();
            tmp.clear();
            tmp.resize(rows * k, 0.0);
            let t = MatMut::from_column_major_slice_mut(&mut tmp, rows, k);
            matmul(
                t,
                Accum::Replace,
                bot,
                x.rb().subrows(node.start(), size),
                1.0,
                Par::Seq,
            );
            for j in 0..k {
                for (idx, &i) in node.pattern().iter().enumerate() {
                    ws[j * n + i] -= tmp[j * rows + idx];
                }
            }
        }
        let mut reach = Reach::default();
        for &s in &nodes {
            let (start, end) = (sym.supernode_begin()[s], sym.supernode_end()[s]);
            match reach.ranges.last_mut() {
                Some((st, len)) if *st + *len == start => *len += end - start,
                _ => reach.ranges.push((start, end - start)),
            }
            reach.rows += end - start;
        }
        let mut y = vec![0.0; reach.rows * k];
        for j in 0..k {
            let col = &mut ws[j * n..(j + 1) * n];
            reach.read(col, &mut y[j * reach.rows..(j + 1) * reach.rows]);
            // Every row the solve touched is in the reach.
            reach.clear(col);
        }
        self.sparse_work = ws;
        (reach, y)
    }
}
