//! The liquid pressure system of Eq. 2 on the liquid network cells:
//! `(K + D) p = b`, K the Poiseuille Laplacian of the throats joining two
//! liquid cells, D the conductances of the menisci held at their capillary
//! pressure (moving or partly filled throats), b their pressures times
//! conductance minus the evaporation drawn at stationary menisci.
//!
//! From one event (or one meniscus iteration) to the next only a few
//! entries of K + D change: the conductance of the liquid columns that
//! moved, the menisci that switched state, the throats at the cell that
//! turned gas. So the matrix is factorised rarely (faer sparse Cholesky)
//! and each system is solved by conjugate gradients preconditioned with
//! the last factor: with a factor of the current matrix that is one
//! iteration, and a rank-k change since the factorisation costs at most
//! k more. When a solve needs more than [`REFACTOR_AFTER`] iterations the
//! next one refactorises. Cells that turned gas since the pattern was
//! built stay in it as decoupled identity rows, so the symbolic analysis
//! is reused until the liquid cells fall below [`REPATTERN_FRACTION`] of
//! the pattern; then it is redone on the liquid cells only.
//!
//! Everything is deterministic: no timing enters a decision.

use std::time::Instant;

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{MatMut, Side};

use crate::network::{NO_THROAT, Network};
use crate::phase::{NodeState, Phase};
use crate::regime::RegimeError;

const NOT_IN: u32 = u32::MAX;

/// CG iterations of one solve above which the next solve refactorises.
const REFACTOR_AFTER: u32 = 8;

/// CG iterations after which a solve gives up on the old factor.
const MAX_CG: u32 = 60;

/// Liquid cells / pattern cells below which the pattern is rebuilt.
const REPATTERN_FRACTION: f64 = 0.6;

pub struct FlowSolver {
    /// Compact index per network cell (`NOT_IN` outside the pattern).
    index: Vec<u32>,
    /// Pattern cells in compact order.
    cells: Vec<u32>,
    /// Compact CSR adjacency over internal throats: neighbour, throat.
    ptr: Vec<u32>,
    nbr: Vec<u32>,
    throat: Vec<u32>,
    /// Lower-triangular CSC structure for the factorisation.
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// Position in `values` of each lower off-diagonal, by CSR slot (or
    /// `usize::MAX` for the upper ones).
    slot_value: Vec<usize>,
    values: Vec<f64>,
    symbolic: Option<SymbolicLlt<usize>>,
    llt: Option<Llt<usize, f64>>,
    refactor_next: bool,
    /// Conductance of each internal throat [kg/(s·Pa)].
    g_throat: Vec<f64>,
    // Scratch, compact.
    liquid: Vec<bool>,
    diag: Vec<f64>,
    x: Vec<f64>,
    b: Vec<f64>,
    r: Vec<f64>,
    z: Vec<f64>,
    d: Vec<f64>,
    ad: Vec<f64>,
    pub factorisations: u64,
    pub factorisation_time_s: f64,
    pub cg_time_s: f64,
    pub symbolic_analyses: u64,
    pub cg_iterations: u64,
    pub solves: u64,
}

impl FlowSolver {
    pub fn new(g_throat: Vec<f64>) -> Self {
        Self {
            index: Vec::new(),
            cells: Vec::new(),
            ptr: Vec::new(),
            nbr: Vec::new(),
            throat: Vec::new(),
            col_ptr: Vec::new(),
            row_idx: Vec::new(),
            slot_value: Vec::new(),
            values: Vec::new(),
            symbolic: None,
            llt: None,
            refactor_next: true,
            g_throat,
            liquid: Vec::new(),
            diag: Vec::new(),
            x: Vec::new(),
            b: Vec::new(),
            r: Vec::new(),
            z: Vec::new(),
            d: Vec::new(),
            ad: Vec::new(),
            factorisations: 0,
            factorisation_time_s: 0.0,
            cg_time_s: 0.0,
            symbolic_analyses: 0,
            cg_iterations: 0,
            solves: 0,
        }
    }

    /// Pattern over the cells that are liquid now.
    fn repattern(&mut self, net: &Network, phase: &Phase) -> Result<(), RegimeError> {
        self.index = vec![NOT_IN; net.cell_count];
        self.cells.clear();
        for c in 0..net.cell_count {
            if phase.state[c] == NodeState::Liquid {
                self.index[c] = self.cells.len() as u32;
                self.cells.push(c as u32);
            }
        }
        let m = self.cells.len();
        self.ptr.clear();
        self.nbr.clear();
        self.throat.clear();
        self.ptr.push(0);
        for &c in &self.cells {
            for k in net.neighbours(c as usize) {
                let t = net.adj_throat[k];
                let j = net.adj_node[k] as usize;
                if t != NO_THROAT && j < net.cell_count && self.index[j] != NOT_IN {
                    self.nbr.push(self.index[j]);
                    self.throat.push(t);
                }
            }
            self.ptr.push(self.nbr.len() as u32);
        }
        // CSC lower triangle: column c = diagonal, then the neighbours
        // below it in increasing row order (adjacency lists are ordered by
        // throat id, not by node, so sort).
        self.col_ptr.clear();
        self.row_idx.clear();
        self.slot_value = vec![usize::MAX; self.nbr.len()];
        self.col_ptr.push(0);
        let mut lower: Vec<(usize, usize)> = Vec::new();
        for c in 0..m {
            self.row_idx.push(c);
            lower.clear();
            for s in self.ptr[c] as usize..self.ptr[c + 1] as usize {
                let r = self.nbr[s] as usize;
                if r > c {
                    lower.push((r, s));
                }
            }
            lower.sort_unstable();
            for &(r, s) in &lower {
                self.slot_value[s] = self.row_idx.len();
                self.row_idx.push(r);
            }
            self.col_ptr.push(self.row_idx.len());
        }
        self.values = vec![0.0; self.row_idx.len()];
        self.symbolic = if m > 0 {
            let sym =
                SymbolicSparseColMatRef::new_checked(m, m, &self.col_ptr, None, &self.row_idx);
            Some(
                SymbolicLlt::try_new(sym, Side::Lower)
                    .map_err(|e| RegimeError::SymbolicFactor(format!("{e:?}")))?,
            )
        } else {
            None
        };
        self.llt = None;
        self.symbolic_analyses += 1;
        for v in [
            &mut self.diag,
            &mut self.x,
            &mut self.b,
            &mut self.r,
            &mut self.z,
            &mut self.d,
            &mut self.ad,
        ] {
            v.clear();
            v.resize(m, 0.0);
        }
        self.liquid = vec![false; m];
        Ok(())
    }

    fn factorise(&mut self) -> Result<(), RegimeError> {
        let t0 = Instant::now();
        let r = self.factorise_inner();
        self.factorisation_time_s += t0.elapsed().as_secs_f64();
        r
    }

    fn factorise_inner(&mut self) -> Result<(), RegimeError> {
        let m = self.cells.len();
        let Some(symbolic) = &self.symbolic else {
            return Ok(());
        };
        for c in 0..m {
            self.values[self.col_ptr[c]] = self.diag[c];
            for s in self.ptr[c] as usize..self.ptr[c + 1] as usize {
                let v = self.slot_value[s];
                if v != usize::MAX {
                    let r = self.nbr[s] as usize;
                    self.values[v] = if self.liquid[c] && self.liquid[r] {
                        -self.g_throat[self.throat[s] as usize]
                    } else {
                        0.0
                    };
                }
            }
        }
        let sym = SymbolicSparseColMatRef::new_checked(m, m, &self.col_ptr, None, &self.row_idx);
        let mat = SparseColMatRef::new(sym, &self.values);
        let llt = Llt::try_new_with_symbolic(symbolic.clone(), mat, Side::Lower)
            .map_err(|e| RegimeError::NumericFactor(format!("{e:?}")))?;
        self.llt = Some(llt);
        self.factorisations += 1;
        self.refactor_next = false;
        Ok(())
    }

    /// y = A x on the current matrix (identity rows for gas cells).
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        for c in 0..self.cells.len() {
            if !self.liquid[c] {
                y[c] = x[c];
                continue;
            }
            let mut v = self.diag[c] * x[c];
            for s in self.ptr[c] as usize..self.ptr[c + 1] as usize {
                let j = self.nbr[s] as usize;
                if self.liquid[j] {
                    v -= self.g_throat[self.throat[s] as usize] * x[j];
                }
            }
            y[c] = v;
        }
    }

    fn precondition(&self, r: &[f64], z: &mut [f64]) {
        z.copy_from_slice(r);
        if let Some(llt) = &self.llt {
            let m = z.len();
            llt.solve_in_place(MatMut::from_column_major_slice_mut(z, m, 1));
        }
    }

    /// Solves for the pressure of every liquid cell. `extra[c]` is the
    /// summed conductance of the menisci of cell c held at their capillary
    /// pressure, `rhs[c]` the right-hand side, `p[c]` the warm start and
    /// result (per network cell; gas cells are left alone). `tol_kg_s` is
    /// the largest nodal mass imbalance asked for; returns the one accepted
    /// (it cannot be below the round-off of the terms summed).
    pub fn solve(
        &mut self,
        net: &Network,
        phase: &Phase,
        extra: &[f64],
        rhs: &[f64],
        p: &mut [f64],
        tol_kg_s: f64,
    ) -> Result<f64, RegimeError> {
        let liquid_cells = self
            .cells
            .iter()
            .filter(|&&c| phase.state[c as usize] == NodeState::Liquid)
            .count();
        if self.symbolic.is_none()
            || (liquid_cells as f64) < REPATTERN_FRACTION * self.cells.len() as f64
        {
            self.repattern(net, phase)?;
        }
        let m = self.cells.len();
        let mut scale = 0.0f64;
        for c in 0..m {
            let cell = self.cells[c] as usize;
            let liquid = phase.state[cell] == NodeState::Liquid;
            self.liquid[c] = liquid;
            if liquid {
                let mut d = extra[cell];
                for s in self.ptr[c] as usize..self.ptr[c + 1] as usize {
                    let j = self.cells[self.nbr[s] as usize] as usize;
                    if phase.state[j] == NodeState::Liquid {
                        d += self.g_throat[self.throat[s] as usize];
                    }
                }
                self.diag[c] = d;
                self.b[c] = rhs[cell];
                self.x[c] = p[cell];
                scale = scale.max(rhs[cell].abs()).max((d * p[cell]).abs());
            } else {
                self.diag[c] = 1.0;
                self.b[c] = 0.0;
                self.x[c] = 0.0;
            }
        }
        // Below a few ulps of the terms being summed no residual is real.
        let tol = tol_kg_s.max(16.0 * f64::EPSILON * scale);
        self.solves += 1;
        let mut iterations = 0u32;
        for attempt in 0..2 {
            if self.refactor_next || self.llt.is_none() || attempt == 1 {
                self.factorise()?;
            }
            let t0 = Instant::now();
            let (k, converged) = self.cg(tol);
            self.cg_time_s += t0.elapsed().as_secs_f64();
            iterations += k;
            if converged {
                break;
            }
            if attempt == 1 {
                return Err(RegimeError::PressureSolve {
                    tolerance_kg_s: tol,
                    iterations,
                });
            }
        }
        if iterations > REFACTOR_AFTER {
            self.refactor_next = true;
        }
        self.cg_iterations += u64::from(iterations);
        for c in 0..m {
            if self.liquid[c] {
                p[self.cells[c] as usize] = self.x[c];
            }
        }
        Ok(tol)
    }

    /// Preconditioned CG from `x`; returns iterations and convergence.
    fn cg(&mut self, tol: f64) -> (u32, bool) {
        let mut r = std::mem::take(&mut self.r);
        let mut z = std::mem::take(&mut self.z);
        let mut d = std::mem::take(&mut self.d);
        let mut ad = std::mem::take(&mut self.ad);
        self.apply(&self.x, &mut ad);
        for c in 0..r.len() {
            r[c] = self.b[c] - ad[c];
        }
        let norm = |v: &[f64]| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let mut result = (0, norm(&r) <= tol);
        if !result.1 {
            self.precondition(&r, &mut z);
            d.copy_from_slice(&z);
            let mut rz: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
            for k in 1..=MAX_CG {
                self.apply(&d, &mut ad);
                let dad: f64 = d.iter().zip(&ad).map(|(a, b)| a * b).sum();
                if dad.is_nan() || rz.is_nan() || dad <= 0.0 || rz <= 0.0 {
                    result = (k, false);
                    break;
                }
                let alpha = rz / dad;
                for c in 0..r.len() {
                    self.x[c] += alpha * d[c];
                    r[c] -= alpha * ad[c];
                }
                if norm(&r) <= tol {
                    result = (k, true);
                    break;
                }
                self.precondition(&r, &mut z);
                let rz_new: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
                let beta = rz_new / rz;
                rz = rz_new;
                for c in 0..d.len() {
                    d[c] = z[c] + beta * d[c];
                }
                result = (k, false);
            }
        }
        self.r = r;
        self.z = z;
        self.d = d;
        self.ad = ad;
        result
    }
}
