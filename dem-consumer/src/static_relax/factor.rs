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

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use std::sync::Arc;

/// Symbolic analysis, numeric values and scratch of the factor.
pub struct Factor {
    symbolic: Arc<SymbolicCholesky<usize>>,
    values: Vec<f64>,
    scratch: MemBuffer,
    ready: bool,
    ndof: usize,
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

fn scratch_for(symbolic: &SymbolicCholesky<usize>) -> Result<MemBuffer, String> {
    let req = StackReq::any_of(&[
        symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        symbolic.solve_in_place_scratch::<f64>(1, Par::Seq),
    ]);
    MemBuffer::try_new(req).map_err(|e| format!("Cholesky scratch: {e:?}"))
}

impl Clone for Factor {
    fn clone(&self) -> Self {
        Self {
            symbolic: self.symbolic.clone(),
            values: self.values.clone(),
            scratch: scratch_for(&self.symbolic).expect("allocated once already"),
            ready: self.ready,
            ndof: self.ndof,
        }
    }
}

impl Factor {
    /// Analyse the lower-triangle CSC pattern (`col_ptr`, `row_idx`).
    pub fn analyse(col_ptr: &[usize], row_idx: &[usize]) -> Result<Self, String> {
        let ndof = col_ptr.len() - 1;
        let sym = SymbolicSparseColMatRef::new_checked(ndof, ndof, col_ptr, None, row_idx);
        let symbolic = factorize_symbolic_cholesky(
            sym,
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| format!("symbolic Cholesky failed: {e:?}"))?;
        let scratch = scratch_for(&symbolic)?;
        Ok(Self {
            values: vec![0.0; symbolic.len_val()],
            symbolic: Arc::new(symbolic),
            scratch,
            ready: false,
            ndof,
        })
    }

    /// Number of stored entries of L.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_ready(&self) -> bool {
        self.ready
    }

    /// Factorise the matrix with this pattern and lower-triangle `values`.
    pub fn factorise(
        &mut self,
        col_ptr: &[usize],
        row_idx: &[usize],
        values: &[f64],
    ) -> Result<(), String> {
        self.ready = false;
        let n = self.ndof;
        let sym = SymbolicSparseColMatRef::new_checked(n, n, col_ptr, None, row_idx);
        self.symbolic
            .factorize_numeric_llt::<f64>(
                &mut self.values,
                SparseColMatRef::new(sym, values),
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut self.scratch),
                Default::default(),
            )
            .map_err(|e| format!("Cholesky factorisation failed: {e:?}"))?;
        self.ready = true;
        Ok(())
    }

    /// `rhs := K0⁻¹ rhs` for `k` column-major right-hand sides at once
    /// (faster per column than one at a time; scratch allocated per call).
    pub fn solve_columns(&mut self, rhs: &mut [f64], k: usize) {
        let n = self.ndof;
        let req = self.symbolic.solve_in_place_scratch::<f64>(k, Par::Seq);
        let mut scratch = MemBuffer::new(req);
        LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, k),
            Par::Seq,
            MemStack::new(&mut scratch),
        );
    }

    /// `rhs := K0⁻¹ rhs`.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) {
        let n = self.ndof;
        LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, 1),
            Par::Seq,
            MemStack::new(&mut self.scratch),
        );
    }
}
