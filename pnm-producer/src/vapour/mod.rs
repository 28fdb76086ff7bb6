//! Quasi-steady vapour diffusion in the gas domain (Eq. 1).
//!
//! With Φ = ln(p_g − p_v) Eq. 1 is linear: Σ_j g_ij (Φ_i − Φ_j) = 0. We
//! solve for u = Φ − Φ*, so every meniscus (at p_v*) is a homogeneous
//! boundary (u = 0) and the only source is the far field, u∞ = Φ∞ − Φ*.
//!
//! The unknowns are the dry nodes. Three facts keep the work small:
//! - A dry node's links are all gas (a liquid node has no empty throat, so
//!   it never neighbours a dry one), so the system on any dry set U is the
//!   principal submatrix K\[U,U\] of one fixed matrix K, and the right-hand
//!   side never changes: the system only ever *grows*.
//! - A dry pocket that reaches the far field only through menisci has
//!   u ≡ 0 exactly (all its boundary values are 0): it is not solved until
//!   a newly dry node joins it to the boundary-layer component (tracked by
//!   a union–find, since dry nodes never rewet).
//! - A re-solve is owed only when the solved set grows; an emptying whose
//!   end nodes still touch liquid leaves the field unchanged.

mod cg;
mod cholesky;
mod local;
mod refactor;

use std::time::Instant;

use crate::error::Error;
use crate::network::Network;
use crate::phase::{NodeState, Phase};
use crate::scene::{Scene, SolverKind};

pub use cg::CgSolver;
pub use cholesky::CholeskySolver;
pub use local::LocalSolver;
pub use refactor::RefactorSolver;

/// A linear solver for K\[U,U\] u = b\[U\] on a growing set U.
pub trait GrowingSolver {
    /// Adds `new` to the unknowns (they were at u = 0); `active` already
    /// includes them. May leave `u` stale until [`GrowingSolver::fill`].
    fn grow(
        &mut self,
        net: &Network,
        active: &[bool],
        new: &[u32],
        u: &mut [f64],
    ) -> Result<(), Error>;
    /// Makes `u` exact on `rows` (every unknown for `None`). Solvers that
    /// update all of `u` in `grow` need nothing here.
    fn fill(&self, _rows: Option<&[u32]>, _u: &mut [f64]) {}
    /// Numeric factorisations (Cholesky) so far.
    fn factorisations(&self) -> u64 {
        0
    }
    /// Iterations (CG) or node relaxations (local) so far.
    fn iterations(&self) -> u64 {
        0
    }
    /// The nodes whose u changed in the last [`GrowingSolver::grow`], if
    /// the solver knows them (then `u` is valid everywhere after `grow`
    /// and only menisci next to these nodes need their flux refreshed);
    /// `None`: any value may have changed.
    fn changed_nodes(&self) -> Option<&[u32]> {
        None
    }
    /// Residual bound τ_i [kg/s] an approximate solver guarantees at
    /// unknown i after every solve (|b − K u|_i ≤ τ_i); `None` for the
    /// exact solvers.
    fn threshold(&self, _i: usize) -> Option<f64> {
        None
    }
    /// First-order estimate C of the total meniscus flux the residual has
    /// not delivered yet [kg/s] (exact F* − F up to a term quadratic in the
    /// residual; see `local.rs`); 0 for the exact solvers.
    fn pending_meniscus_flux(&self) -> f64 {
        0.0
    }
}

/// The vapour field and the bookkeeping of which dry nodes are solved.
pub struct VapourField {
    /// Φ − Φ* at every node; 0 off the solved set.
    pub u: Vec<f64>,
    /// Φ∞ − Φ* = ln((p_g − p_v,∞)/(p_g − p_v*)) > 0.
    pub u_far: f64,
    /// Solved unknowns: dry and connected to the far field through dry nodes.
    pub active: Vec<bool>,
    active_count: usize,
    dry: Vec<bool>,
    parent: Vec<u32>,
    size: Vec<u32>,
    /// Per union–find root: reaches the far field.
    reaches_far: Vec<bool>,
    /// Per root of a pocket (not reaching the far field): its nodes.
    members: Vec<Vec<u32>>,
    solver: Box<dyn GrowingSolver>,
    /// The solver that runs (`Auto` resolved for this network).
    pub kind: SolverKind,
    pub solves: u64,
    pub solve_time_s: f64,
    scratch: Vec<u32>,
}

impl VapourField {
    /// Initial field: the boundary layer above a fully wet surface.
    pub fn new(net: &Network, scene: &Scene, phase: &Phase) -> Result<Self, Error> {
        let p_g = scene.air.gas_pressure_pa;
        let u_far = ((p_g - scene.far_field_vapour_pressure_pa())
            / (p_g - scene.water.saturation_vapour_pressure_pa))
            .ln();
        let kind = scene
            .vapour
            .solver
            .resolve(net.throat_count, scene.liquid.regime);
        let solver: Box<dyn GrowingSolver> = match kind {
            SolverKind::Cholesky => Box::new(CholeskySolver::new(
                net,
                u_far,
                scene.vapour.max_bordered_nodes as usize,
            )?),
            SolverKind::CholeskyRefactor => Box::new(RefactorSolver::new(net, u_far)?),
            SolverKind::Cg => Box::new(CgSolver::new(net, u_far, scene.vapour.cg_tolerance)),
            SolverKind::Local => Box::new(LocalSolver::new(
                net,
                u_far,
                scene.vapour.local_correction_tolerance,
            )),
            SolverKind::Auto => unreachable!("resolve() never returns Auto"),
        };
        let n = net.node_count;
        let mut field = Self {
            u: vec![0.0; n],
            u_far,
            active: vec![false; n],
            active_count: 0,
            dry: vec![false; n],
            parent: (0..n as u32).collect(),
            size: vec![1; n],
            reaches_far: net.far_conductance.iter().map(|&g| g > 0.0).collect(),
            members: vec![Vec::new(); n],
            solver,
            kind,
            solves: 0,
            solve_time_s: 0.0,
            scratch: Vec::new(),
        };
        let initially_dry: Vec<u32> = (0..n as u32)
            .filter(|&k| phase.state[k as usize] == NodeState::Dry)
            .collect();
        field.mark_dry(net, &initially_dry)?;
        field.fill(None);
        Ok(field)
    }

    fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let p = self.parent[x as usize];
            self.parent[x as usize] = self.parent[p as usize];
            x = p;
        }
        x
    }

    /// Joins two dry sets; a pocket joining the far-field component has its
    /// members appended to `activate`.
    fn union(&mut self, a: u32, b: u32, activate: &mut Vec<u32>) {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return;
        }
        if self.size[ra as usize] < self.size[rb as usize] {
            std::mem::swap(&mut ra, &mut rb);
        }
        // rb is merged into ra.
        let (fa, fb) = (self.reaches_far[ra as usize], self.reaches_far[rb as usize]);
        let mb = std::mem::take(&mut self.members[rb as usize]);
        match (fa, fb) {
            (true, true) => {}
            (true, false) => activate.extend(mb),
            (false, true) => activate.append(&mut self.members[ra as usize]),
            (false, false) => self.members[ra as usize].extend(mb),
        }
        self.parent[rb as usize] = ra;
        self.size[ra as usize] += self.size[rb as usize];
        self.reaches_far[ra as usize] = fa || fb;
    }

    /// Registers newly dry nodes; re-solves if the solved set grew.
    /// Returns whether a solve ran; if so, `u` is exact only after
    /// [`VapourField::fill`] on the rows that will be read.
    pub fn mark_dry(&mut self, net: &Network, nodes: &[u32]) -> Result<bool, Error> {
        let mut activate = std::mem::take(&mut self.scratch);
        activate.clear();
        for &v in nodes {
            debug_assert!(!self.dry[v as usize]);
            self.dry[v as usize] = true;
            if self.reaches_far[v as usize] {
                activate.push(v);
            } else {
                self.members[v as usize].push(v);
            }
            for k in net.neighbours(v as usize) {
                let w = net.adj_node[k];
                if self.dry[w as usize] {
                    self.union(v, w, &mut activate);
                }
            }
        }
        let solved = !activate.is_empty();
        if solved {
            // Activation order is the order of discovery; sorting makes the
            // bordering order independent of union–find internals.
            activate.sort_unstable();
            for &v in &activate {
                self.active[v as usize] = true;
            }
            self.active_count += activate.len();
            let t0 = Instant::now();
            self.solver
                .grow(net, &self.active, &activate, &mut self.u)?;
            self.solve_time_s += t0.elapsed().as_secs_f64();
            self.solves += 1;
        }
        self.scratch = activate;
        Ok(solved)
    }

    /// Makes `u` exact on `rows`, or on every node for `None`.
    pub fn fill(&mut self, rows: Option<&[u32]>) {
        let t0 = Instant::now();
        self.solver.fill(rows, &mut self.u);
        self.solve_time_s += t0.elapsed().as_secs_f64();
    }

    pub fn active_count(&self) -> usize {
        self.active_count
    }

    pub fn factorisations(&self) -> u64 {
        self.solver.factorisations()
    }

    pub fn iterations(&self) -> u64 {
        self.solver.iterations()
    }

    /// See [`GrowingSolver::changed_nodes`].
    pub fn changed_nodes(&self) -> Option<&[u32]> {
        self.solver.changed_nodes()
    }

    /// See [`GrowingSolver::pending_meniscus_flux`].
    pub fn pending_meniscus_flux(&self) -> f64 {
        self.solver.pending_meniscus_flux()
    }

    /// See [`GrowingSolver::threshold`].
    pub fn threshold(&self, i: usize) -> Option<f64> {
        self.solver.threshold(i)
    }

    /// Net vapour inflow of Eq. 1 at every solved node, with the scale its
    /// round-off is relative to: Σ g (|u_i| + |u_j|). (Deep in a dry
    /// region the fluxes g·(u_j − u_i) can be far below g·|u|, and no
    /// solver resolves a difference below the round-off of u itself.)
    pub fn residuals(&self, net: &Network) -> Vec<(usize, f64, f64)> {
        (0..net.node_count)
            .filter(|&i| self.active[i])
            .map(|i| {
                let ui = self.u[i];
                let gf = net.far_conductance[i];
                let mut r = gf * (self.u_far - ui);
                let mut scale = gf * (self.u_far.abs() + ui.abs());
                for k in net.neighbours(i) {
                    let uj = self.u[net.adj_node[k] as usize];
                    let g = net.adj_conductance[k];
                    r += g * (uj - ui);
                    scale += g * (uj.abs() + ui.abs());
                }
                (i, r, scale)
            })
            .collect()
    }

    /// Vapour mass flow into the far field [kg/s].
    pub fn far_field_flux(&self, net: &Network) -> f64 {
        (0..net.node_count)
            .filter(|&i| net.far_conductance[i] > 0.0)
            .map(|i| net.far_conductance[i] * (self.u_far - self.u[i]))
            .sum()
    }

    /// Σ_i |b − K u|_i over the unknowns [kg/s]: a bound on the L1 error
    /// of the meniscus fluxes, Σ_m |F*_m − F_m| (a unit of residual at an
    /// unknown reaches the menisci with probability ≤ 1; see `local.rs`);
    /// round-off for the exact solvers. O(N): for tests and diagnostics.
    pub fn flux_error_bound(&self, net: &Network) -> f64 {
        self.residuals(net).iter().map(|e| e.1.abs()).sum()
    }
}

/// The diagonal of K at node i: every link is gas once i is dry.
pub(crate) fn diagonal(net: &Network, i: usize) -> f64 {
    net.far_conductance[i]
        + net
            .neighbours(i)
            .map(|k| net.adj_conductance[k])
            .sum::<f64>()
}

/// The right-hand side b of K u = b at every node: the far field's pull,
/// far-field conductance × u∞ (zero off the boundary layer's top).
pub(crate) fn far_field_rhs(net: &Network, u_far: f64) -> Vec<f64> {
    (0..net.node_count)
        .map(|i| net.far_conductance[i] * u_far)
        .collect()
}
