//! Static (implicit) relaxation: each drying frame is solved as the
//! small-displacement equilibrium `K u = F` of the bonded lattice, instead
//! of being stepped towards it (docs/architecture.md).
//!
//! **Degrees of freedom.** Six per particle: displacement `u` \[m\] and
//! rotation `θ` \[rad\]. The linear system is written in `q = (u, Rθ)` so that
//! every entry of `K` is in N/m and one grounding ε applies to all DOFs.
//! Rotations are held at zero when the material does not integrate rotation
//! (as the dynamic engine, which never turns such particles); a particle with
//! inverse mass (inertia) zero keeps its displacement (rotation), as there.
//!
//! **Stiffness** (the dynamic engine's force laws linearised about the
//! undeformed lattice, bond normal `n = e_d` fixed). With the contact-point
//! relative displacement `δ = u_j − u_i + R e × (θ_i + θ_j)` and relative
//! rotation `φ = θ_j − θ_i`, a pair stores
//! `U = ½ δᵀ(a e eᵀ + b (I − e eᵀ))δ + ½ φᵀ(k̄_s J e eᵀ + k̄_n I (I − e eᵀ))φ`,
//! with `a` = contact `K_n` (while the contact is closed, or a contact bond
//! holds) + `k̄_n A` (parallel bond intact), `b` = contact `K_s` (contact bond
//! intact, or a closed frictional contact that sticks) + `k̄_s A`; the moment
//! terms only while a parallel bond is intact. `K = Σ Bᵀ D B + Γᵀ G Γ`
//! (same form as the time-step bound in [`crate::timestep`]). A frictionless
//! unbonded contact carries no shear (as in the kernel).
//!
//! **Zero modes.** A grounding spring `ε·k_max` (ε = [`DEFAULT_GROUNDING`],
//! `k_max` the largest diagonal entry) is added to every free DOF so that
//! the Cholesky factorisation exists whatever is broken. Its effect is then
//! removed: (1) the load is solved in residual form with iterative
//! refinement against the *ungrounded* law (each refinement multiplies the
//! grounding error by `εk/λ`, λ the softest deformation mode), and (2) per
//! connected cluster (particles joined by any stiffness), the rigid-body
//! part of the load is removed before the solve and the rigid-body part of
//! the displacement after it, both mass-weighted — the d'Alembert frame of a
//! free body, which is where the dynamic engine's momentum conservation puts
//! it. The six modes of the whole lattice are thus removed exactly; a
//! cluster that broke free under a net force is solved in its accelerating
//! frame, and its unbalanced force shows in the residual (the frame is then
//! not `converged`). A test checks that changing ε by 100× changes the
//! displacements by less than 10⁻⁹ relative.
//!
//! **Nonlinearities** (compression-only contacts and Coulomb friction,
//! exactly). A bare contact pushes with `K_n max(overlap, 0)`; a
//! frictional one carries the elastic trial shear `−K_s (δ_s − s0)` (`s0`
//! the offset committed at the end of the last frame) returned radially
//! onto its slip limit `μ F_n`. Coulomb's limit depends on the solution,
//! so the frame is solved as a sequence of Tresca problems (limits frozen),
//! each of which is the minimum of a convex energy: the springs', `½ K_n
//! max(overlap, 0)²`, and the Huber function of the trial shear whose
//! gradient is the radial return ([`anderson`]: the limit update `s :=
//! μ F_n(u(s))` is Anderson-accelerated; the frame's first solve starts
//! from infinite limits, all stick). Each Tresca problem is solved by
//! semismooth Newton with an Armijo line search on that energy (so it
//! cannot cycle between contact states, the failure of the earlier
//! open/close and stick/slip active set): the tangent has `K_n` while a
//! contact overlaps and `K_s (lim/|trial|) (I − t̂t̂ᵀ)` while it slips. In
//! the tangent only, a contact within 10⁻¹⁰ of the largest load of closing
//! counts as closed, and a slipping one keeps 10⁻³ `K_s` along t̂: either
//! exact choice can make the Newton step a mechanism that the line search
//! cuts back to the nearest kink step after step; the residual keeps the
//! exact law, so the solution does not change. The frame has converged when no limit moves by
//! more than 10⁻¹² of the largest applied force and the Newton solve is at
//! `10⁻¹⁴ ‖F‖`. The intermediate Tresca solves need not be that exact
//! (inexact outer iteration, [`StaticSettings::outer_forcing`]): after a
//! solve that moved the limits by Δ the next is solved to 0.1 Δ (at most
//! 10⁻⁴ of the load), and only the solve that ends the iteration is tight
//! (half the time of the 5×5×10 friction replay; same breaks, tested). At the end of the frame the shear offset is moved so that
//! the elastic law gives the frame's shear force (a separated contact's is
//! reset, as in the dynamic engine). Bond breakage by sequential
//! break-and-resolve: after the contact laws have converged, the intact bond
//! with the largest stress-to-strength ratio at or above 1 breaks (ratios
//! within [`TIE_FRACTION`] of the largest are ties and go to the lower bond
//! id: mirror bonds of the symmetric lattice are otherwise picked by
//! round-off), the state is re-solved, and so on until no bond is over
//! its strength. `step_in_frame` of a break is its order in the frame (0,
//! 1, …). Stresses and crack kinds are the bond law's own, the ones the
//! dynamic engine uses ([`BondLaw::ratios`], [`BondLaw::crack`]).
//!
//! **Linear solves** ([`pcg`], [`factor`]). The sparsity pattern (every
//! lattice pair, 6×6 blocks) is fixed: one symbolic analysis (AMD). One
//! numeric factorisation `K0` of a reference stiffness (the first frame's:
//! all bonds intact, all contacts closed) is kept; each solve is PCG on the
//! current grounded stiffness `K + ε k_max I` (matrix-free) with `K0⁻¹` as
//! preconditioner, from the current state, restarted from the true residual
//! of the force laws until `‖r‖ ≤ 10⁻¹⁴ ‖F‖` (or the round-off floor):
//! the answer is as exact as the old refactorise-every-change solve (the
//! tests hold at the same tolerances). `K − K0` = opened/closed/slipping
//! contacts and broken bonds is low rank: [`low_rank`] adds its columns
//! to `K0` by the Woodbury identity (applied between the factor's two
//! triangular halves, its columns by sparse forward solves), so the
//! preconditioner is the exact inverse after every code change and PCG takes about one iteration per
//! Newton step (without it, about rank + 1). Past its column cap, and
//! `K0 := K` also when one solve needs more than `refactor_after` (30)
//! iterations, or when the iterations since the last factorisation
//! (beyond two per solve while the low-rank update is on) exceed
//! `factor_cost_iterations` (20, ≈ factorisation / solve time at
//! 10×10×20): a fixed count, not a clock, so output does not depend on
//! timing. Tolerances scale with the larger of the frame's load and the
//! run's largest (the dry frame has no load but residual forces from its
//! committed contact offsets). While contacts slip, each Newton step's PCG
//! stops at `min(10⁻³, ‖r‖/‖F‖) ‖r‖` (inexact Newton with superlinear forcing).
//! The cap (`max_limit_iterations` Tresca solves per break round) ends
//! a slip-limit iteration that does not settle with an unconverged report.
//!
//! **Reports.** `steps` = number of Tresca solves (slip-limit and break
//! iterations), `balance.residual` = `‖K u − F‖/max ‖F‖` (net
//! generalised force, moments divided by R, over the largest applied load
//! of the run so far: the dry state's zero load is measured against the
//! run's force scale), kinetic energy 0.

// Indices address several parallel slot arrays (and 12×12 element
// blocks) at once; iterator chains would hide which DOF is which.
#![allow(clippy::needless_range_loop)]

mod anderson;
mod contact_state;
mod factor;
mod low_rank;
mod pcg;
mod rigid_modes;
mod stiffness;

use nalgebra::{Matrix3, Vector3};
use protocol::Balance;

pub use crate::error::{FactorError, StaticError};
use factor::Factor;

use crate::dem::Dem;
use std::sync::Arc;

use crate::kernel::BreakEvent;
use crate::lattice::{AXES, Lattice};
use crate::law::parallel_bond::BondLoad;
use crate::law::{BondLaw, PairLoad, WithLaw};
use crate::relaxation::{RelaxOutcome, Relaxation, StopRequest};
use crate::timestep::{self, Kinematics, M12};
use crate::vec3::{V3, add, cross, dot, norm, scale, sub};

/// Grounding spring on every DOF, as a fraction of the largest diagonal
/// stiffness. Small enough that two refinement solves remove its effect
/// (error ∝ (ε k/λ)² ≪ 10⁻⁹ for λ/k ≥ 10⁻⁴), large enough that the
/// factorisation's pivots of the rigid modes stay positive (round-off in
/// `K`'s rigid-mode energy is ~10⁻¹⁵ k).
pub const DEFAULT_GROUNDING: f64 = 1e-10;

/// Displacement, in particle radii, past which a frame has run away
/// ([`runaway`]).
const RUNAWAY_RADII: f64 = 10.0;

/// A frame is reported converged when the slip limits settled and the
/// relative residual is below this.
pub const RESIDUAL_TOLERANCE: f64 = 1e-9;

/// PCG stops once the (rigid-mode-free) residual is below this fraction
/// of the applied load.
const SOLVE_TOLERANCE: f64 = 1e-14;
/// A linear step that does not halve a residual below this fraction of
/// the load is at the force laws' round-off floor (above it, a slow step
/// is progress: contacts near their kink).
const ROUND_OFF_FLOOR: f64 = 1e-11;
/// Newton steps (each a PCG solve restarted from the true residual)
/// before a solve gives up.
const MAX_NEWTON_STEPS: usize = 60;
/// Consecutive Newton steps that do not halve the residual before a
/// frictional solve is taken to be at its round-off floor (the slip-limit
/// iteration solves again anyway). A frictionless solve is not cut off:
/// near dry, with many contacts at the opening kink, the line search
/// makes steady ≈ 10 % steps for tens of steps and then converges (two
/// frames of the 10×10×20 Table 2 drying stopped at 10⁻⁸ and 10⁻⁵ with
/// the cut-off; 30 % more time with friction without it).
const NEWTON_STALLS: usize = 20;
/// The loosest Tresca solve, as a fraction of the load (the frame's
/// elastic predictor and the first solve after a break).
const OUTER_CAP: f64 = 1e-4;
/// Inexact Newton: the tangent solve stops at this fraction of the
/// current residual.
const NEWTON_FORCING: f64 = 1e-3;
/// Width of the stiff-side band at a contact's opening kink, as a fraction
/// of the frame's largest load (changes the Newton path, not the solution;
/// a wider band stalls Newton on contacts that end just open, since their
/// tangent then has a spring the law does not).
const KINK_FRACTION: f64 = 1e-10;
/// Stiffness left along the slip direction in a slipping contact's tangent,
/// as a fraction of `K_s`: the exact tangent is 0 there, and a particle held
/// in that direction only by slipping contacts would make the Newton step
/// a mechanism (grounded at ε k: a huge step the line search must cut back
/// to the first kink, step after step). The residual keeps the exact law,
/// so this changes the Newton path only.
const SLIP_REGULARISATION: f64 = 1e-3;
/// Armijo fraction of the predicted energy decrease a step must achieve.
const ARMIJO: f64 = 1e-4;
/// Energy differences below this fraction of the summed magnitudes are
/// round-off (the line search then accepts).
const ENERGY_ROUNDOFF: f64 = 1e-13;
/// Backtracking steps of one line search.
const LINE_SEARCH_STEPS: usize = 30;
/// Stress-to-strength ratios this close (relative) to the largest count
/// as tied for breaking first: far above the solves' round-off
/// (10⁻¹⁴ of the load), far below any physical difference.
const TIE_FRACTION: f64 = 1e-9;

/// Settings of the static engine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticSettings {
    /// Grounding spring ε (see the module documentation).
    pub grounding: f64,
    /// Cap on Tresca solves (slip-limit iterations) between two breaks.
    pub max_limit_iterations: u64,
    /// Refactorise `K0 := K` when one solve needs more PCG iterations
    /// than this (see [`pcg`]).
    pub refactor_after: u64,
    /// Cost of one factorisation in PCG iterations: `K0 := K` once the
    /// PCG iterations spent since the last factorisation exceed it (the
    /// amortisation rule; a fixed count, not a clock, so that results do
    /// not depend on timing). Measured ≈ 20 at 10×10×20.
    pub factor_cost_iterations: u64,
    /// Column cap of the low-rank (Woodbury) update of `K0` (see
    /// [`low_rank`]); 0 = none: every stiffness change is left to PCG.
    pub low_rank_columns: usize,
    /// Inexact outer (Coulomb) iteration: a Tresca solve after which the
    /// slip limits moved by Δ is followed by one solved only to this
    /// fraction of Δ (0 = every Tresca solve to the tight tolerance). The
    /// solve that ends the iteration is always tight.
    pub outer_forcing: f64,
}

impl Default for StaticSettings {
    fn default() -> Self {
        Self {
            grounding: DEFAULT_GROUNDING,
            max_limit_iterations: 200,
            refactor_after: 30,
            factor_cost_iterations: 20,
            low_rank_columns: 120,
            outer_forcing: 0.1,
        }
    }
}

/// Counters of the linear algebra (for benchmarks and tests).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StaticCounters {
    pub factorisations: u64,
    /// Preconditioner applications (triangular solve pairs) plus low-rank
    /// columns (each a sparse forward half-solve).
    pub solves: u64,
    /// PCG iterations (operator applications).
    pub pcg_iterations: u64,
    /// Newton solves at frozen slip limits (one per slip-limit iteration).
    pub tresca_solves: u64,
    /// Line-search evaluations of the frictional Newton solve.
    pub line_search_steps: u64,
    /// Break rounds whose slip-limit iteration hit the cap (the frame is
    /// reported unconverged).
    pub limit_iterations_capped: u64,
    /// Columns added to the low-rank update of `K0`.
    pub low_rank_columns: u64,
    pub frames: u64,
    pub breaks: u64,
    /// Time spent in numeric factorisations \[s\].
    pub factor_time_s: f64,
    /// Time spent in triangular solves \[s\].
    pub solve_time_s: f64,
}

/// The static engine: settings plus the solver state, built at the first
/// frame (it needs the lattice).
#[derive(Debug)]
pub struct StaticRelaxation {
    pub settings: StaticSettings,
    state: Option<Box<dyn FrameSolver>>,
    /// Looked at before every Tresca round.
    pub stop: StopRequest,
}

impl Clone for StaticRelaxation {
    fn clone(&self) -> Self {
        Self {
            settings: self.settings,
            state: self.state.as_ref().map(|s| s.clone_box()),
            stop: self.stop,
        }
    }
}

impl PartialEq for StaticRelaxation {
    /// Engines are equal when configured alike (the solver state is a cache).
    fn eq(&self, other: &Self) -> bool {
        self.settings == other.settings
    }
}

impl StaticRelaxation {
    pub fn new(settings: StaticSettings) -> Self {
        Self {
            settings,
            state: None,
            stop: StopRequest::NEVER,
        }
    }

    pub fn counters(&self) -> StaticCounters {
        self.state
            .as_ref()
            .map_or_else(Default::default, |s| s.counters())
    }

    /// The counters as run-summary effects (work = count; time where one
    /// is measured): factorisations, preconditioner solves, PCG iterations,
    /// Tresca solves, line-search steps, break rounds whose slip-limit
    /// iteration hit the cap, low-rank columns, bonds broken.
    pub fn effect_counters(&self) -> Vec<protocol::EffectCounter> {
        let c = self.counters();
        let e = |name: &str, work: u64, time_s: f64| protocol::EffectCounter {
            name: name.into(),
            enabled: true,
            work,
            time_s,
        };
        vec![
            e("static_factorisations", c.factorisations, c.factor_time_s),
            e("static_solves", c.solves, c.solve_time_s),
            e("static_pcg_iterations", c.pcg_iterations, 0.0),
            e("static_tresca_solves", c.tresca_solves, 0.0),
            e("static_line_search_steps", c.line_search_steps, 0.0),
            e(
                "static_limit_iterations_capped",
                c.limit_iterations_capped,
                0.0,
            ),
            e("static_low_rank_columns", c.low_rank_columns, 0.0),
            e("static_breaks", c.breaks, 0.0),
        ]
    }

    /// Stored entries of the Cholesky factor (0 before the first frame).
    pub fn factor_entries(&self) -> usize {
        self.state.as_ref().map_or(0, |s| s.factor_entries())
    }

    /// The force and moment the intact bond of pair `(d, p)` carries with
    /// its own springs in the current state, with the normal it acts along
    /// (`None` without one, or before the first frame).
    pub fn bond_load(&self, dem: &Dem, d: usize, p: usize) -> Option<(BondLoad, V3)> {
        self.state.as_ref()?.bond_load(dem, d, p)
    }

    /// Whether the contact of pair `(d, p)` is closed after the last frame.
    pub fn contact_closed(&self, d: usize, p: usize) -> Option<bool> {
        self.state.as_ref().map(|s| s.contact_closed(d, p))
    }

    /// Net generalised force on every particle (force \[N\], moment [N m])
    /// of the current state: `F_ext + Σ pair forces`.
    pub fn particle_imbalance(&self, dem: &Dem) -> Option<Vec<(V3, V3)>> {
        self.state.as_ref().map(|s| s.particle_imbalance(dem))
    }
}

/// The frame-level interface of a solver for one bond law (the engine
/// keeps one per material, built at its first frame).
trait FrameSolver: std::fmt::Debug + Send {
    /// Built for this lattice and bond law.
    fn fits(&self, dem: &Dem) -> bool;
    fn counters(&self) -> StaticCounters;
    fn factor_entries(&self) -> usize;
    fn bond_load(&self, dem: &Dem, d: usize, p: usize) -> Option<(BondLoad, V3)>;
    fn contact_closed(&self, d: usize, p: usize) -> bool;
    fn particle_imbalance(&self, dem: &Dem) -> Vec<(V3, V3)>;
    fn relax(
        &mut self,
        settings: &StaticSettings,
        stop: &StopRequest,
        dem: &mut Dem,
        on_break: &mut dyn FnMut(u32, &BreakEvent, u64),
    ) -> RelaxOutcome;
    fn clone_box(&self) -> Box<dyn FrameSolver>;
}

/// Builds the solver for the material's bond law.
struct NewSolver<'a> {
    dem: &'a Dem,
    settings: &'a StaticSettings,
}

impl WithLaw for NewSolver<'_> {
    type Out = Result<Box<dyn FrameSolver>, StaticError>;
    fn run<B: BondLaw>(self, law: &B) -> Self::Out {
        Ok(Box::new(Solver::new(self.dem, *law, self.settings)?))
    }
}

/// Per-direction pair state, indexed by slot like [`crate::state::BondDir`].
#[derive(Debug, Clone)]
struct PairDir {
    /// Contact closed (bears compression; irrelevant while a contact bond holds).
    closed: Vec<bool>,
    /// Shear offset committed at the end of the last frame: a closed
    /// contact's elastic trial shear force is `−K_s (δ_s − s0)`.
    s0: Vec<V3>,
    /// Slip limit `μ F_n` of a closed frictional contact \[N\], frozen
    /// during one Newton solve (Tresca) and updated between them (Coulomb).
    limit: Vec<f64>,
    /// The contact slipped at the last linearisation: its shear tangent is
    /// `slip_c (I − t̂ t̂ᵀ)` in the tangent plane, t̂ = `slip_dir`.
    slip: Vec<bool>,
    slip_c: Vec<f64>,
    slip_dir: Vec<V3>,
}

/// Forces of one pair from the linearised laws.
#[derive(Debug, Clone, Copy, Default)]
struct PairForces {
    /// Force on the upper particle (−this on the lower) \[N\].
    force: V3,
    moment_lower: V3,
    moment_upper: V3,
    contact_normal: f64,
    contact_shear: V3,
    bond_normal: f64,
    bond_shear: V3,
    bond_moment: V3,
    /// Tangential relative displacement of the contact points \[m\].
    delta_s: V3,
    overlap: f64,
    /// Elastic energy of the pair's laws at this state \[J\] (the Tresca
    /// shear's is the Huber function whose gradient is the return mapping).
    energy: f64,
}

impl PairForces {
    fn bond_load(&self) -> BondLoad {
        BondLoad {
            normal_n: self.bond_normal,
            shear_n: self.bond_shear,
            moment_nm: self.bond_moment,
        }
    }

    /// What of the bond's load counts toward its strength: all of it, less
    /// what was locked in when the bond was made.
    fn counted(&self, dem: &Dem, d: usize, p: usize) -> BondLoad {
        if dem.bonds.locked_in {
            self.bond_load().since(&dem.locked_load(d, p))
        } else {
            self.bond_load()
        }
    }
}

#[derive(Debug, Clone)]
struct Cluster {
    particles: Vec<u32>,
    centroid: Vector3<f64>,
    /// Inverse of the (regularised) rotational inertia of the mode, if the
    /// cluster has a rotational zero mode.
    j_inv: Option<Matrix3<f64>>,
    /// The rotational mode includes the particle rotations (`θ = ω`).
    with_theta: bool,
}

#[derive(Debug, Clone)]
struct Solver<B: BondLaw> {
    lattice: Lattice,
    n: usize,
    rotation: bool,
    kn: f64,
    ks: f64,
    mu: f64,
    /// The bond law (its strengths refreshed every frame).
    bond: B,
    /// Looked at during every factorisation (set for each frame).
    stop: StopRequest,
    /// Column starts of the lower-triangle CSC pattern of `values` (its
    /// row indices are the factor's, [`Factor::analyse`]).
    col_ptr: Arc<[usize]>,
    values: Vec<f64>,
    /// Cholesky factor of the reference stiffness `K0` (the preconditioner).
    factor: Option<Factor>,
    /// Stiffness state `K0` was made for.
    factored: Vec<u8>,
    /// Stiffness state of the current iterate ([`Self::signature`]).
    codes: Vec<u8>,
    clusters_stale: bool,
    pcg: pcg::Work,
    /// PCG correction and operator scratch.
    x: Vec<f64>,
    w: Vec<f64>,
    basis: [[M12; 4]; 3],
    /// Contact-point kinematics `δ = B q` per direction (the slip tangent).
    shear_kin: [Kinematics; 3],
    theta: Vec<V3>,
    pairs: [PairDir; 3],
    /// Translation / rotation held (per particle).
    held_u: Vec<bool>,
    held_t: Vec<bool>,
    clusters: Vec<Cluster>,
    r: Vec<f64>,
    /// Residual at the start of a Newton step (the line search's slope).
    r_start: Vec<f64>,
    /// Projected load of the current step (the energy's work term).
    load_q: Vec<f64>,
    /// Force band around a contact law's kink inside which the tangent
    /// takes the stiffer side \[N\] ([`KINK_FRACTION`] of the frame's
    /// largest load).
    kink_n: f64,
    counters: StaticCounters,
    grounding: f64,
    refactor_after: u64,
    factor_cost: u64,
    /// Acceleration of the Coulomb fixed point on the slip limits.
    anderson: anderson::Anderson,
    /// Slip limits before / after one fixed-point update (per slot).
    lim_x: Vec<f64>,
    lim_g: Vec<f64>,
    /// `k_max` of the grounding spring (set at the first assembly).
    ground_k: f64,
    /// PCG iterations since the last factorisation.
    since_factor: u64,
    /// Woodbury update of `K0` to the current codes, and its column cap.
    low_rank: low_rank::LowRank,
    low_rank_cap: usize,
    /// Largest ‖F_ext‖² of any frame so far \[N²\] (the residual's scale).
    load_scale_sq: f64,
}

/// `Bᵀ D B` as a fresh matrix (see [`timestep::btdb`]).
fn btdb(bm: &Kinematics, e: V3, a: f64, b: f64) -> M12 {
    let mut out = M12::zeros();
    timestep::btdb(bm, e, a, b, &mut out);
    out
}

/// Element basis matrices of direction `d` in `q = (u, Rθ)`: normal and
/// shear translation (`B`), twist and bending (`Γ`, per unit `G/R²`).
fn basis(d: usize) -> [M12; 4] {
    let e = AXES[d];
    // In q = (u, Rθ) the lever arm is absorbed into the DOF: unit lever.
    let (bm, gm) = timestep::contact_kinematics(e, 1.0);
    [
        btdb(&bm, e, 1.0, 0.0),
        btdb(&bm, e, 0.0, 1.0),
        btdb(&gm, e, 1.0, 0.0),
        btdb(&gm, e, 0.0, 1.0),
    ]
}

// Stiffness-state code of a pair.
const CODE_NORMAL: u8 = 1;
const CODE_SHEAR: u8 = 2;
const CODE_BOND: u8 = 4;
/// A frictional contact slipping at the linearisation (tangent, not K_s).
const CODE_SLIP: u8 = 8;

/// Inverse by cofactors; `None` unless the determinant is finite and not
/// zero. Written out rather than `try_inverse`, which accepts a
/// non-finite determinant and forms some cofactors as `−(a − b)`: −0
/// where this gives +0.
fn solve3(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let det = m[(0, 0)] * (m[(1, 1)] * m[(2, 2)] - m[(1, 2)] * m[(2, 1)])
        - m[(0, 1)] * (m[(1, 0)] * m[(2, 2)] - m[(1, 2)] * m[(2, 0)])
        + m[(0, 2)] * (m[(1, 0)] * m[(2, 1)] - m[(1, 1)] * m[(2, 0)]);
    if !(det.is_finite() && det.abs() > 0.0) {
        return None;
    }
    Some(Matrix3::from_fn(|r, c| {
        let (r1, r2) = ((c + 1) % 3, (c + 2) % 3);
        let (c1, c2) = ((r + 1) % 3, (r + 2) % 3);
        (m[(r1, c1)] * m[(r2, c2)] - m[(r1, c2)] * m[(r2, c1)]) / det
    }))
}

impl<B: BondLaw> Solver<B> {
    fn new(dem: &Dem, bond: B, settings: &StaticSettings) -> Result<Self, StaticError> {
        let l = &dem.lattice;
        let n = l.particle_count;
        let ndof = 6 * n;
        // Lower-triangle CSC pattern: column (p, a) holds rows (p, a..6)
        // then the six rows of each upper neighbour in increasing index.
        let mut col_ptr = Vec::with_capacity(ndof + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for p in 0..n {
            let ups: Vec<usize> = (0..3)
                .filter(|&d| l.slot_has_bond(d, p))
                .map(|d| p + l.strides[d])
                .collect();
            for a in 0..6 {
                for b in a..6 {
                    row_idx.push(6 * p + b);
                }
                for &q in &ups {
                    for b in 0..6 {
                        row_idx.push(6 * q + b);
                    }
                }
                col_ptr.push(row_idx.len());
            }
        }
        let (col_ptr, row_idx): (Arc<[usize]>, Arc<[usize]>) = (col_ptr.into(), row_idx.into());
        let factor = Factor::analyse(&col_ptr, &row_idx)?;
        let p = &dem.params;
        let pair_dir = || PairDir {
            // Touching at the reference state: the first tangent is the closed one.
            closed: vec![true; n],
            s0: vec![[0.0; 3]; n],
            // All stick at the start: the first solve is the linear one.
            limit: vec![f64::INFINITY; n],
            slip: vec![false; n],
            slip_c: vec![0.0; n],
            slip_dir: vec![[0.0; 3]; n],
        };
        Ok(Self {
            lattice: l.clone(),
            n,
            rotation: dem.effect_set.rotation,
            kn: p.contact.normal_stiffness_n_m,
            ks: p.contact.shear_stiffness_n_m,
            mu: p.contact.friction,
            bond,
            stop: StopRequest::NEVER,
            values: vec![0.0; row_idx.len()],
            col_ptr,
            factor: Some(factor),
            factored: Vec::new(),
            codes: Vec::new(),
            clusters_stale: true,
            pcg: pcg::Work::default(),
            x: vec![0.0; ndof],
            w: vec![0.0; ndof],
            basis: [basis(0), basis(1), basis(2)],
            shear_kin: std::array::from_fn(|d| timestep::contact_kinematics(AXES[d], 1.0).0),
            theta: vec![[0.0; 3]; n],
            pairs: [pair_dir(), pair_dir(), pair_dir()],
            held_u: vec![false; n],
            held_t: vec![false; n],
            clusters: Vec::new(),
            r: vec![0.0; ndof],
            r_start: vec![0.0; ndof],
            load_q: Vec::new(),
            kink_n: 0.0,
            counters: StaticCounters::default(),
            grounding: settings.grounding,
            refactor_after: settings.refactor_after,
            factor_cost: settings.factor_cost_iterations,
            since_factor: 0,
            low_rank: low_rank::LowRank::default(),
            low_rank_cap: settings.low_rank_columns,
            load_scale_sq: 0.0,
            ground_k: 0.0,
            anderson: anderson::Anderson::default(),
            lim_x: Vec::new(),
            lim_g: Vec::new(),
        })
    }

    fn held(&self, dof: usize) -> bool {
        let p = dof / 6;
        if dof % 6 < 3 {
            self.held_u[p]
        } else {
            self.held_t[p]
        }
    }

    /// Refresh the stiffness codes of the current state (and its clusters
    /// when they changed); factorise `K0` if there is none yet or the held
    /// DOFs changed.
    fn prepare(&mut self, dem: &Dem) -> Result<bool, StaticError> {
        let sig = self.signature(dem);
        let changed = sig != self.codes;
        if changed || self.clusters_stale {
            self.codes = sig;
            self.build_clusters(dem);
            self.clusters_stale = false;
        }
        let held_changed = self.factored.len() != self.codes.len()
            || self.factored[3 * self.n..] != self.codes[3 * self.n..];
        let ready = self.factor.as_ref().is_some_and(Factor::is_ready);
        if !ready || held_changed || !self.sync_low_rank() {
            self.refactor(dem)?;
        }
        Ok(changed)
    }

    /// `K0 := K` of the current state (codes refreshed by [`Self::prepare`]).
    fn refactor(&mut self, dem: &Dem) -> Result<(), StaticError> {
        self.assemble(dem);
        let t = std::time::Instant::now();
        let factor = self.factor.as_mut().ok_or(FactorError::Missing)?;
        let res = factor.factorise(&self.values, &self.stop);
        self.counters.factor_time_s += t.elapsed().as_secs_f64();
        self.counters.factorisations += 1;
        res?;
        self.factored = self.codes.clone();
        self.since_factor = 0;
        self.reset_low_rank();
        Ok(())
    }

    /// Net generalised force with the rigid-body part of every cluster and
    /// the held DOFs removed; returns its norm.
    fn true_residual(&self, dem: &Dem, r: &mut [f64]) -> f64 {
        self.net_forces(dem, r);
        self.project(dem, r, None, true);
        for (dof, v) in r.iter_mut().enumerate() {
            if self.held(dof) {
                *v = 0.0;
            }
        }
        r.iter().map(|v| v * v).sum::<f64>().sqrt()
    }

    /// Add the correction `x` (q units) to the state, then remove the
    /// rigid-body part of the displacement.
    fn apply_correction(&mut self, dem: &mut Dem, x: &[f64]) {
        let n = self.n;
        let mut disp = std::mem::take(&mut self.w);
        for p in 0..n {
            for k in 0..3 {
                disp[6 * p + k] = dem.particles.displacement_m[p][k] + x[6 * p + k];
            }
            let t = scale(
                [x[6 * p + 3], x[6 * p + 4], x[6 * p + 5]],
                1.0 / self.lattice.radius_m,
            );
            self.theta[p] = add(self.theta[p], t);
        }
        let mut theta = std::mem::take(&mut self.theta);
        self.project(dem, &mut disp, Some(&mut theta), false);
        self.theta = theta;
        for p in 0..n {
            dem.particles.displacement_m[p] = [disp[6 * p], disp[6 * p + 1], disp[6 * p + 2]];
        }
        self.w = disp;
    }

    /// Forces of pair `(d, p)` in the current state.
    fn pair_forces(&self, dem: &Dem, d: usize, p: usize) -> PairForces {
        let q = p + self.lattice.strides[d];
        let e = AXES[d];
        let u = &dem.particles.displacement_m;
        let r = self.lattice.radius_m;
        let intact = dem.bonds.dirs[d].intact[p];
        let code = self.code(d, p, intact);
        let delta = add(
            sub(u[q], u[p]),
            scale(cross(e, add(self.theta[p], self.theta[q])), r),
        );
        let dn = delta[d];
        let mut ds = delta;
        ds[d] = 0.0;
        let overlap = -dn;
        let pd = &self.pairs[d];
        let mut f = PairForces {
            delta_s: ds,
            overlap,
            ..Default::default()
        };
        let cb_holds = B::GRIPS_CONTACT && intact;
        // A contact bond also holds tension; a bare contact only pushes.
        let squeeze = if cb_holds { overlap } else { overlap.max(0.0) };
        f.contact_normal = self.kn * squeeze;
        f.energy = 0.5 * self.kn * squeeze * squeeze;
        if cb_holds || self.mu > 0.0 {
            // A contact bond's offset stays 0: its shear is total-form.
            let trial = scale(sub(ds, pd.s0[p]), -self.ks);
            let tn = norm(trial);
            let lim = pd.limit[p];
            if cb_holds || tn <= lim {
                f.contact_shear = trial;
                f.energy += 0.5 * tn * tn / self.ks;
            } else {
                // Tresca at the frozen limit: radial return onto the cone.
                f.contact_shear = scale(trial, lim / tn);
                f.energy += (lim * tn - 0.5 * lim * lim) / self.ks;
            }
        }
        if code & CODE_BOND != 0 {
            let phi = self.rotation.then(|| sub(self.theta[q], self.theta[p]));
            let l = self.bond.static_load(d, overlap, ds, phi, &mut f.energy);
            f.bond_normal = l.normal_n;
            f.bond_shear = l.shear_n;
            f.bond_moment = l.moment_nm;
        }
        let shear = add(f.contact_shear, f.bond_shear);
        f.force = add(scale(e, f.contact_normal + f.bond_normal), shear);
        // Shear at the contact point: −R n × F_s on both balls; the bond
        // moment +M̄ on the upper, −M̄ on the lower (as in the kernel).
        let t = scale(cross(shear, e), r);
        f.moment_lower = sub(t, f.bond_moment);
        f.moment_upper = add(t, f.bond_moment);
        f
    }

    /// Net generalised force per DOF in `q` units (force; moment / R).
    fn net_forces(&self, dem: &Dem, r: &mut [f64]) {
        let rr = self.lattice.radius_m;
        for (p, f) in dem.particles.external_force_n.iter().enumerate() {
            r[6 * p..6 * p + 3].copy_from_slice(f);
            r[6 * p + 3..6 * p + 6].fill(0.0);
        }
        let strides = self.lattice.strides;
        for (d, p) in self.lattice.slots() {
            let q = p + strides[d];
            let f = self.pair_forces(dem, d, p);
            for x in 0..3 {
                r[6 * q + x] += f.force[x];
                r[6 * p + x] -= f.force[x];
                r[6 * q + 3 + x] += f.moment_upper[x] / rr;
                r[6 * p + 3 + x] += f.moment_lower[x] / rr;
            }
        }
    }

    /// The load in `q` units with the rigid-body part of every cluster and
    /// the held DOFs removed (the load the residual balances).
    fn projected_load(&self, dem: &Dem, out: &mut Vec<f64>) {
        out.clear();
        out.resize(6 * self.n, 0.0);
        for (p, f) in dem.particles.external_force_n.iter().enumerate() {
            out[6 * p..6 * p + 3].copy_from_slice(f);
        }
        self.project(dem, out, None, true);
        for (dof, v) in out.iter_mut().enumerate() {
            if self.held(dof) {
                *v = 0.0;
            }
        }
    }

    /// Total potential energy `Σ U_pair − load · q` \[J\] of the current
    /// state, and a scale of its round-off (the sum of magnitudes).
    fn energy(&self, dem: &Dem, load: &[f64]) -> (f64, f64) {
        let mut e = 0.0;
        let mut mag = 0.0;
        for (d, p) in self.lattice.slots() {
            let u = self.pair_forces(dem, d, p).energy;
            e += u;
            mag += u.abs();
        }
        let (u, th) = (&dem.particles.displacement_m, &self.theta);
        for p in 0..self.n {
            for k in 0..3 {
                let w = load[6 * p + k] * u[p][k]
                    + load[6 * p + 3 + k] * self.lattice.radius_m * th[p][k];
                e -= w;
                mag += w.abs();
            }
        }
        (e, mag)
    }

    /// Solve the Tresca problem of the current slip limits: Newton on the
    /// true (ungrounded) force laws from the current state, each step a
    /// PCG solve of the tangent preconditioned by `K0⁻¹`; `K0 := K` when
    /// PCG needs more than `refactor_after` iterations. With the slip
    /// limits frozen the laws are the gradient of a convex energy, so each
    /// step is cut back by an Armijo line search on it ([`Self::line_search`])
    /// and the iteration cannot cycle. With linear laws over a step this is
    /// PCG restarted from the true residual. The tolerance is the tight
    /// `SOLVE_TOLERANCE ‖F‖` or, if larger, `loose` \[N\] capped at
    /// `OUTER_CAP ‖F‖` (inexact outer iteration). Returns (reached that
    /// tolerance or the laws' round-off floor, the tolerance was the tight
    /// one).
    fn solve_round(&mut self, dem: &mut Dem, loose: f64) -> Result<(bool, bool), StaticError> {
        let mut nonlinear = self.linearise(dem);
        self.prepare(dem)?;
        // The force scale of the tolerances: this frame's load, or the
        // run's largest so far if larger — a dry frame (zero load) keeps
        // residual forces from its committed contact offsets, and a zero
        // tolerance would make every solve run to its caps.
        let fnorm = dem
            .particles
            .external_force_n
            .iter()
            .map(|f| dot(*f, *f))
            .sum::<f64>()
            .max(self.load_scale_sq)
            .sqrt();
        let tight = SOLVE_TOLERANCE * fnorm;
        let tol = tight.max(loose.min(OUTER_CAP * fnorm));
        let mut r = std::mem::take(&mut self.r);
        let mut r_start = std::mem::take(&mut self.r_start);
        let mut load = std::mem::take(&mut self.load_q);
        let mut x = std::mem::take(&mut self.x);
        let mut work = std::mem::take(&mut self.pcg);
        let mut last = self.true_residual(dem, &mut r);
        let mut result = Ok(());
        let mut stalls = 0;
        let mut solved = false;
        for _ in 0..MAX_NEWTON_STEPS {
            if last <= tol || last == 0.0 || !last.is_finite() {
                solved = true;
                break;
            }
            let exact = self.factored == self.codes && !nonlinear;
            let cap = if exact {
                20
            } else {
                self.refactor_after.max(1)
            };
            // Inexact Newton: the tangent solve need only be as accurate
            // as the step is far from the solution (superlinear forcing).
            let ptol = if nonlinear {
                tol.max(NEWTON_FORCING.min(last / fnorm) * last)
            } else {
                tol
            };
            x.fill(0.0);
            r_start.clone_from(&r);
            self.projected_load(dem, &mut load);
            let e0 = self.energy(dem, &load).0;
            let Some(mut factor) = self.factor.take() else {
                break;
            };
            let mut solves = 0u64;
            let mut scratch = Vec::new();
            let t = std::time::Instant::now();
            let out = pcg::solve(
                &mut x,
                &mut r,
                ptol,
                cap,
                &mut work,
                |v, o| self.apply_k(v, o),
                |v, o| {
                    o.copy_from_slice(v);
                    self.low_rank.solve(&mut factor, o, &mut scratch);
                    solves += 1;
                    for (dof, z) in o.iter_mut().enumerate() {
                        if self.held(dof) {
                            *z = 0.0;
                        }
                    }
                },
            );
            self.factor = Some(factor);
            self.counters.solve_time_s += t.elapsed().as_secs_f64();
            self.counters.solves += solves;
            self.counters.pcg_iterations += out.iterations;
            // Amortisation counts the iterations beyond the one or two an
            // exact preconditioner needs (the low-rank update is exact for
            // every code change; only slip-tangent drift costs more).
            self.since_factor += if self.low_rank_cap > 0 {
                out.iterations.saturating_sub(2)
            } else {
                out.iterations
            };
            self.apply_correction(dem, &x);
            let mut rn = self.true_residual(dem, &mut r);
            rn = self.line_search(dem, &x, &r_start, &mut r, rn, (e0, &load));
            if rn <= tol {
                solved = true;
                break;
            }
            // The tangent at the new state, for the next step.
            let was_nonlinear = nonlinear;
            nonlinear = self.linearise(dem);
            let relinearised = match self.prepare(dem) {
                Ok(changed) => changed,
                Err(e) => {
                    result = Err(e);
                    break;
                }
            };
            if !out.converged && !exact {
                // K0 is too far from K: make it K and go on from here.
                if let Err(e) = self.refactor(dem) {
                    result = Err(e);
                    break;
                }
            } else if rn >= 0.5 * last {
                // Round-off floor of the force laws — at once if the laws
                // were linear over the step, else after a few steps (a
                // Newton solve may progress slowly while states settle).
                stalls += 1;
                let linear = !was_nonlinear && !nonlinear && !relinearised;
                if (linear && rn <= ROUND_OFF_FLOOR * fnorm)
                    || (self.mu > 0.0 && stalls >= NEWTON_STALLS)
                {
                    solved = true;
                    break;
                }
            } else {
                stalls = 0;
            }
            last = rn;
        }
        // Amortisation: K0 drifted from K far enough that the iterations
        // it costs have paid for a factorisation of the current state.
        if result.is_ok()
            && self.since_factor > self.factor_cost
            && (self.factored != self.codes || nonlinear)
        {
            result = self.refactor(dem);
        }
        self.r = r;
        self.r_start = r_start;
        self.load_q = load;
        self.x = x;
        self.pcg = work;
        // A solve that slid a particle out of the linearised packing has
        // no answer to iterate on.
        result
            .and_then(|()| runaway(dem, self.lattice.radius_m))
            .map(|()| (solved, tol <= tight))
    }

    /// Backtrack the Newton step `x` (already applied; residual `r`) until
    /// the energy decreases by the Armijo fraction of the predicted
    /// `α x · r0` (within its round-off); quadratic interpolation, α cut
    /// to [0.1, 0.5] of the last. The laws are the energy's gradient, so a
    /// descent direction always has such an α and the solve cannot cycle.
    /// Returns the residual norm.
    fn line_search(
        &mut self,
        dem: &mut Dem,
        x: &[f64],
        r0: &[f64],
        r: &mut [f64],
        rn: f64,
        (e0, load): (f64, &[f64]),
    ) -> f64 {
        let d0 = pcg::dot(x, r0);
        if d0.is_nan() || d0 <= 0.0 {
            return rn;
        }
        let accept =
            |e: f64, mag: f64, alpha: f64| e <= e0 - ARMIJO * alpha * d0 + ENERGY_ROUNDOFF * mag;
        let (mut e, mag) = self.energy(dem, load);
        if accept(e, mag, 1.0) {
            return rn;
        }
        let mut alpha: f64 = 1.0;
        let mut step = vec![0.0; x.len()];

        for _ in 0..LINE_SEARCH_STEPS {
            // Minimiser of the quadratic through e0, slope −d0 and e(α).
            let q = alpha * alpha * d0 / (2.0 * (e - e0 + alpha * d0));
            let next = if q.is_finite() {
                q.clamp(0.1 * alpha, 0.5 * alpha)
            } else {
                0.5 * alpha
            };
            for (s, v) in step.iter_mut().zip(x) {
                *s = (next - alpha) * v;
            }
            self.apply_correction(dem, &step);
            alpha = next;
            self.counters.line_search_steps += 1;
            let (en, mag) = self.energy(dem, load);
            e = en;
            if accept(e, mag, alpha) {
                break;
            }
        }
        self.true_residual(dem, r)
    }

    /// The intact bond most over its strength: (ratio, d, p). Ratios within
    /// [`TIE_FRACTION`] of the largest are ties, broken to the lower bond id:
    /// the lattice is mirror-symmetric, so mirror bonds reach their
    /// strength together and only round-off (which differs between linear
    /// solver paths) would otherwise pick one.
    fn most_loaded_bond(&self, dem: &Dem) -> Option<(f64, usize, usize)> {
        let l = &dem.lattice;
        let mut over: Vec<(f64, u32, usize, usize)> = Vec::new();
        for (d, p) in l.slots() {
            if !dem.bonds.dirs[d].intact[p] {
                continue;
            }
            let Some((normal, shear)) = self.bond.ratios(&self.pair_load(dem, d, p)) else {
                continue;
            };
            let ratio = normal.max(shear);
            if ratio >= 1.0 {
                over.push((ratio, l.bond_id(d, p).unwrap_or(u32::MAX), d, p));
            }
        }
        let top = over.iter().map(|b| b.0).fold(f64::NEG_INFINITY, f64::max);
        over.into_iter()
            .filter(|b| b.0 >= top * (1.0 - TIE_FRACTION))
            .min_by_key(|b| b.1)
            .map(|(r, _, d, p)| (r, d, p))
    }

    /// The crack of bond `(d, p)` in the current state, computed by the
    /// dynamic engine's functions.
    fn crack(&self, dem: &Dem, d: usize, p: usize) -> Option<BreakEvent> {
        let c = self.bond.crack(&self.pair_load(dem, d, p))?;
        let q = p + self.lattice.strides[d];
        let u = &dem.particles.displacement_m;
        Some(BreakEvent {
            dir: d as u8,
            slot: p as u32,
            kind: c.0,
            normal_stress_pa: c.1,
            shear_stress_pa: c.2,
            mean_displacement_m: scale(add(u[p], u[q]), 0.5),
        })
    }

    /// The load of pair `(d, p)` the bond law ranks and checks.
    fn pair_load(&self, dem: &Dem, d: usize, p: usize) -> PairLoad {
        let f = self.pair_forces(dem, d, p);
        PairLoad {
            contact_normal_n: f.contact_normal,
            contact_shear_n: f.contact_shear,
            bond: f.counted(dem, d, p),
            n: AXES[d],
        }
    }

    fn relative_residual(&mut self, dem: &Dem) -> f64 {
        let mut r = std::mem::take(&mut self.r);
        self.net_forces(dem, &mut r);
        let mut num = 0.0;
        for (dof, v) in r.iter().enumerate() {
            if !self.held(dof) {
                num += v * v;
            }
        }
        self.r = r;
        let load = dem
            .particles
            .external_force_n
            .iter()
            .map(|f| dot(*f, *f))
            .sum::<f64>();
        // Relative to the largest load of the run so far, so that a frame
        // with no load (the dry state) measures its round-off against the
        // run's force scale instead of dividing by zero.
        self.load_scale_sq = self.load_scale_sq.max(load);
        let den = self.load_scale_sq;
        if num == 0.0 {
            0.0
        } else if den > 0.0 {
            (num / den).sqrt()
        } else {
            f64::INFINITY
        }
    }
}

/// The lattice's contact kinematics are linearised about the reference
/// packing. Elastic states under huge loads may stretch a bond past a
/// radius while a break cascade runs (a bond at 10⁴× its strength is
/// stretched ≈ 1 R), but a particle that moved [`RUNAWAY_RADII`] radii is
/// in a different packing altogether: a Tresca solve gets there only by
/// sliding along a mechanism whose frozen-limit energy falls without bound
/// (a part of the aggregate loaded past what its bonds and friction can
/// hold). The frame then has no quasi-static answer in this model, and
/// iterating on it only slides further (a 4×4×4 lattice at 10³× the bond
/// strength slid 35 m in 22 525 Tresca solves, 400 s, before this check).
fn runaway(dem: &Dem, radius: f64) -> Result<(), StaticError> {
    let (p, u) = dem.farthest_particle();
    if u > RUNAWAY_RADII * radius {
        return Err(StaticError::Runaway {
            limit_radii: RUNAWAY_RADII,
            particle: p,
            slid_m: u,
            radius_m: radius,
        });
    }
    Ok(())
}

impl Relaxation for StaticRelaxation {
    fn name(&self) -> &'static str {
        "static"
    }

    fn relax(
        &mut self,
        dem: &mut Dem,
        on_break: &mut dyn FnMut(u32, &BreakEvent, u64),
    ) -> RelaxOutcome {
        if !self.state.as_ref().is_some_and(|s| s.fits(dem)) {
            match dem.params.bond.with(NewSolver {
                dem,
                settings: &self.settings,
            }) {
                Ok(s) => self.state = Some(s),
                Err(e) => {
                    let mut out = failed_outcome(dem);
                    out.failure = Some(e);
                    return out;
                }
            }
        }
        let Some(s) = self.state.as_mut() else {
            return failed_outcome(dem);
        };
        s.relax(&self.settings, &self.stop, dem, on_break)
    }
}

/// The outcome of a frame that could not be solved.
fn failed_outcome(dem: &Dem) -> RelaxOutcome {
    RelaxOutcome {
        steps: 0,
        balance: Balance::Residual(f64::INFINITY),
        converged: false,
        kinetic_energy_j: 0.0,
        max_displacement_m: dem.max_displacement_m(),
        bonds_broken: 0,
        interrupted: false,
        failure: None,
    }
}

impl<B: BondLaw> FrameSolver for Solver<B> {
    fn fits(&self, dem: &Dem) -> bool {
        self.lattice == dem.lattice && B::of(&dem.params.bond).is_some()
    }

    fn counters(&self) -> StaticCounters {
        self.counters
    }

    fn factor_entries(&self) -> usize {
        self.factor.as_ref().map_or(0, Factor::len)
    }

    fn bond_load(&self, dem: &Dem, d: usize, p: usize) -> Option<(BondLoad, V3)> {
        if !B::ADDS_SPRINGS || !dem.bonds.dirs[d].intact[p] {
            return None;
        }
        Some((self.pair_forces(dem, d, p).bond_load(), AXES[d]))
    }

    fn contact_closed(&self, d: usize, p: usize) -> bool {
        self.pairs[d].closed[p]
    }

    fn particle_imbalance(&self, dem: &Dem) -> Vec<(V3, V3)> {
        let mut r = vec![0.0; 6 * dem.lattice.particle_count];
        self.net_forces(dem, &mut r);
        let rr = dem.lattice.radius_m;
        r.chunks_exact(6)
            .map(|c| ([c[0], c[1], c[2]], [c[3] * rr, c[4] * rr, c[5] * rr]))
            .collect()
    }

    fn clone_box(&self) -> Box<dyn FrameSolver> {
        Box::new(self.clone())
    }

    fn relax(
        &mut self,
        settings: &StaticSettings,
        stop: &StopRequest,
        dem: &mut Dem,
        on_break: &mut dyn FnMut(u32, &BreakEvent, u64),
    ) -> RelaxOutcome {
        let s = self;
        s.stop = *stop;
        // The strengths can change between frames (bonds are made with
        // unbreakable strengths; see `crate::bond_creation`).
        if let Some(b) = B::of(&dem.params.bond) {
            s.bond = *b;
        }
        for p in 0..s.n {
            s.held_u[p] = dem.particles.inverse_mass_kg[p] == 0.0;
            s.held_t[p] = !s.rotation || dem.particles.inverse_inertia[p] == 0.0;
        }
        let fmax = dem
            .particles
            .external_force_n
            .iter()
            .map(|f| norm(*f))
            .fold(0.0, f64::max);
        let tol = 1e-12 * fmax;
        // Elastic predictor: the frame's first solve lets every contact
        // stick (infinite limits); the Coulomb iteration then lowers them
        // to μ F_n. Starting from the last frame's limits instead would let
        // a contact that was open there close without friction, a sliding
        // mechanism until the next update.
        for pd in &mut s.pairs {
            pd.limit.fill(f64::INFINITY);
        }
        s.kink_n = KINK_FRACTION * fmax;
        let mut steps = 0u64;
        let mut broken = 0u32;
        let mut settled;
        let mut interrupted = false;
        let mut failure = None;
        // Inexact outer iteration: a Tresca solve whose limits are about to
        // move by Δ need only be solved to a fraction of Δ; the last one,
        // which decides `settled`, is solved to the tight tolerance.
        let forcing = settings.outer_forcing;
        let first_loose = if s.mu > 0.0 && forcing > 0.0 {
            f64::INFINITY
        } else {
            0.0
        };
        loop {
            settled = false;
            // A break makes the slip-limit map a different one.
            s.anderson.reset();
            let mut loose = first_loose;
            for _ in 0..settings.max_limit_iterations.max(1) {
                if stop.requested() {
                    interrupted = true;
                    break;
                }
                let (solved, tight) = match s.solve_round(dem, loose) {
                    Ok(v) => v,
                    Err(StaticError::Factor(FactorError::Interrupted)) => {
                        interrupted = true;
                        break;
                    }
                    Err(e) => {
                        let mut out = failed_outcome(dem);
                        out.failure = Some(e);
                        out.steps = steps;
                        out.bonds_broken = broken;
                        return out;
                    }
                };
                steps += 1;
                s.counters.tresca_solves += 1;
                let change = s.update_limits(dem, tol);
                if change <= tol {
                    if solved && tight {
                        settled = true;
                        break;
                    }
                    loose = 0.0;
                } else {
                    loose = forcing * change;
                }
            }
            if interrupted {
                break;
            }
            if !settled {
                // The cap left limits updated after the last solve: solve
                // them, so that the reported state and residual agree.
                s.counters.limit_iterations_capped += 1;
                match s.solve_round(dem, 0.0) {
                    Ok(_) => {}
                    Err(StaticError::Factor(FactorError::Interrupted)) => {
                        interrupted = true;
                        break;
                    }
                    Err(e) => failure = Some(e),
                }
            }
            let Some((_, d, p)) = s.most_loaded_bond(dem) else {
                break;
            };
            let Some(ev) = s.crack(dem, d, p) else {
                // Unreachable: the ranking used the same stresses.
                break;
            };
            dem.bonds.dirs[d].intact[p] = false;
            if let Some(id) = dem.lattice.bond_id(d, p) {
                on_break(id, &ev, broken as u64);
            }
            broken += 1;
        }
        s.counters.frames += 1;
        s.counters.breaks += broken as u64;
        s.commit(dem);
        let ratio = s.relative_residual(dem);
        RelaxOutcome {
            steps,
            balance: Balance::Residual(ratio),
            converged: settled && ratio < RESIDUAL_TOLERANCE,
            kinetic_energy_j: 0.0,
            max_displacement_m: dem.max_displacement_m(),
            bonds_broken: broken,
            interrupted,
            failure,
        }
    }
}
