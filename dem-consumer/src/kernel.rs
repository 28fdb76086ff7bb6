//! One explicit DEM step, fused into a single pass over the lattice.
//!
//! Bonds live in slots by direction (`j = i + stride`, no index arrays).
//! The pass walks the z-layers in index order. For each layer it first
//! evaluates the layer's own slots, one direction at a time — contact law,
//! friction, contact/parallel bond, viscous damping, breakage — from the
//! *old* state (the layer is integrated after them, the layers above
//! later); then, row by row, every particle of the layer *gathers* the
//! outputs of its own slots and of the slots below it (evaluated earlier in
//! this pass) in a fixed order, applies local damping and is integrated
//! (leapfrog). Every slot writes only its own state and output.
//! Parallel-bond slots with rotation run four at a time where the CPU has
//! AVX2 ([`simd`]), bit-identical to the one-at-a-time code.
//!
//! Threads split the lattice into slabs of z-layers. The z-bonds crossing a
//! slab boundary are evaluated first (one layer of bonds), then every slab
//! runs the fused pass on its own particles; the boundary outputs are
//! read-only shared. The arithmetic of every slot and every particle is the
//! same for any slab split, and partial sums are kept per layer and reduced
//! in layer order, so results are bit-identical for any thread count. Which
//! effects run is chosen by const generics: a disabled effect's code is not
//! in the instantiated loop. Nothing here allocates (break lists are
//! reserved up front).

#[cfg(target_arch = "x86_64")]
mod simd;

use protocol::CrackKind;

use crate::contact::{ContactLaw, coulomb_cap};
use crate::contact_bond::ContactBond;
use crate::damping::{ViscousTable, local};
use crate::lattice::Lattice;
use crate::parallel_bond::ParallelBond;
use crate::state::{BondDir, Bonds, Particles};
use crate::vec3::{V3, add, cross, dot, norm, scale, sub};

pub const MODEL_NONE: u8 = 0;
pub const MODEL_CONTACT: u8 = 1;
pub const MODEL_PARALLEL: u8 = 2;

/// Constants of the step, derived once from material and lattice.
#[derive(Debug, Clone, Copy)]
pub struct KernelParams {
    pub radius_m: f64,
    pub time_step_s: f64,
    pub contact: ContactLaw,
    pub viscous: ViscousTable,
    pub local_damping: f64,
    pub parallel: Option<ParallelBond>,
    pub contact_bond: Option<ContactBond>,
    pub dims: [usize; 3],
}

/// A bond that broke during a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BreakEvent {
    pub dir: u8,
    pub slot: u32,
    pub kind: CrackKind,
    pub normal_stress_pa: f64,
    pub shear_stress_pa: f64,
    /// Mean displacement of the two particles at break \[m\].
    pub mean_displacement_m: V3,
}

/// Which effects a step runs; selects the instantiated kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EffectSet {
    pub model: u8,
    pub rotation: bool,
    pub viscous: bool,
    pub local: bool,
}

/// Per-layer partial sums of one step.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LayerSums {
    /// Σ|elastic interaction force| of the layer's slots, per direction.
    pub force_n: [f64; 3],
    /// Coulomb-cap evaluations.
    pub friction: u64,
}

/// Sums a step reports, reduced in layer order.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepSums {
    pub interaction_force_n: f64,
    pub friction_work: u64,
    pub breaks: u64,
}

/// Reusable buffers of the step (allocated once).
#[derive(Debug)]
pub struct Scratch {
    pub layers: Vec<LayerSums>,
    /// Sums of the boundary z-slots, per layer (only boundary layers used).
    pub boundary_layers: Vec<LayerSums>,
    /// First layer of each slab, and `Pz` at the end.
    pub slab_starts: Vec<usize>,
    /// Breaks per slab, and those of the boundary bonds (last entry).
    pub breaks: Vec<Vec<BreakEvent>>,
    /// Evaluate parallel-bond slots four at a time where the CPU has AVX2
    /// (bit-identical to the one-at-a-time path; off only to test that).
    pub simd: bool,
}

impl Scratch {
    pub fn new(lattice: &Lattice, threads: usize) -> Self {
        let pz = lattice.dims[2];
        let slabs = threads.clamp(1, pz);
        let slab_starts: Vec<usize> = (0..=slabs).map(|s| s * pz / slabs).collect();
        let nb = lattice.bond_count();
        Self {
            layers: vec![LayerSums::default(); pz],
            boundary_layers: vec![LayerSums::default(); pz],
            slab_starts,
            breaks: (0..=slabs).map(|_| Vec::with_capacity(nb)).collect(),
            simd: true,
        }
    }
}

// ---------------------------------------------------------------------------
// One slot

/// What a slot hands to its two particles.
struct SlotOut {
    /// Total force on the upper particle (−this on the lower).
    force: V3,
    /// Moments on the lower and the upper particle.
    moment_lower: V3,
    moment_upper: V3,
    elastic: f64,
    friction: u64,
    crack: Option<(CrackKind, f64, f64)>,
}

/// Mutable state of one slot.
struct SlotState<'a> {
    intact: &'a mut bool,
    contact_shear: &'a mut V3,
    bond_shear: &'a mut V3,
    bond_moment: &'a mut V3,
    locked_normal: &'a f64,
    locked_shear: &'a V3,
    locked_moment: &'a V3,
}

/// Constants hoisted out of the loops.
#[derive(Clone, Copy)]
struct Hot {
    r: f64,
    two_r: f64,
    dt: f64,
    law: ContactLaw,
    frictional: bool,
    viscous: ViscousTable,
    pb: ParallelBond,
    cb: ContactBond,
    alpha: f64,
    measure: bool,
    /// Bonds carry locked-in loads: their strength is checked against the
    /// load added since they were made.
    locked: bool,
    pb_shear_dt: f64,
    pb_bend_dt: f64,
    pb_twist_minus_bend_dt: f64,
    /// Twist minus bending dashpot [N m s].
    twist_minus_bend_damping: f64,
    #[cfg(target_arch = "x86_64")]
    lanes: Option<pulp::x86::V3>,
}

impl Hot {
    fn new(k: &KernelParams, measure: bool, simd: bool, locked: bool) -> Self {
        let pb = k.parallel.unwrap_or_default();
        let dt = k.time_step_s;
        Self {
            pb_shear_dt: pb.shear_n_m * dt,
            pb_bend_dt: pb.bending_nm * dt,
            pb_twist_minus_bend_dt: (pb.twisting_nm - pb.bending_nm) * dt,
            twist_minus_bend_damping: k.viscous.twisting_nm_s - k.viscous.bending_nm_s,
            r: k.radius_m,
            two_r: 2.0 * k.radius_m,
            dt: k.time_step_s,
            law: k.contact,
            frictional: k.contact.friction > 0.0,
            viscous: k.viscous,
            pb: k.parallel.unwrap_or_default(),
            cb: k.contact_bond.unwrap_or_default(),
            alpha: k.local_damping,
            measure,
            locked,
            #[cfg(target_arch = "x86_64")]
            lanes: if simd { pulp::x86::V3::try_new() } else { None },
        }
    }
}

/// Geometry of the pair `(i, j = i + stride_d)` from the old displacements:
/// unit normal and overlap. Its root and division form the longest
/// dependency chain of a slot; computed for a run of slots first (see
/// [`dir_run`]), the chains of several slots overlap.
#[inline(always)]
fn geometry(h: &Hot, d: usize, ui: V3, uj: V3) -> (V3, f64) {
    let du = sub(uj, ui);
    let mut dv = du;
    dv[d] += h.two_r;
    // A coincident pair (|d| = 0) would divide by zero: the floor (10⁻¹²
    // of a diameter) gives it a zero normal instead of NaN. Plain
    // comparison (one `maxsd`): a NaN length also gives the floor, as
    // `f64::max` did.
    let len = norm(dv);
    let floor = 1e-12 * h.two_r;
    let len = if len > floor { len } else { floor };
    // Overlap 2R − |d| without the cancellation of subtracting two nearly
    // equal lengths: |d|² − 4R² = 4R·du_d + |du|². One division gives both
    // 1/|d| and 1/(|d| + 2R).
    let inv = 1.0 / (len * (len + h.two_r));
    let n = scale(dv, (len + h.two_r) * inv);
    let overlap = -(2.0 * h.two_r * du[d] + dot(du, du)) * (len * inv);
    (n, overlap)
}

/// The interaction of the pair `(i, j = i + stride_d)` from their old state.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn slot<const MODEL: u8, const ROT: bool, const VISC: bool>(
    h: &Hot,
    d: usize,
    ui: V3,
    uj: V3,
    vi: V3,
    vj: V3,
    wi: V3,
    wj: V3,
    st: SlotState<'_>,
) -> SlotOut {
    let (n, overlap) = geometry(h, d, ui, uj);
    slot_forces::<MODEL, ROT, VISC>(h, n, overlap, vi, vj, wi, wj, st)
}

/// The interaction of a pair with normal `n` and overlap `overlap`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn slot_forces<const MODEL: u8, const ROT: bool, const VISC: bool>(
    h: &Hot,
    n: V3,
    overlap: f64,
    vi: V3,
    vj: V3,
    wi: V3,
    wj: V3,
    st: SlotState<'_>,
) -> SlotOut {
    let mut vrel = sub(vj, vi);
    if ROT {
        // Velocity of j's contact point relative to i's: −R (ω_i + ω_j) × n.
        vrel = sub(vrel, cross(scale(add(wi, wj), h.r), n));
    }
    let vn = dot(vrel, n);
    let vs = sub(vrel, scale(n, vn));
    let bonded = MODEL != MODEL_NONE && *st.intact;
    let cb_holds = MODEL == MODEL_CONTACT && bonded;
    let touching = overlap > 0.0;
    let mut contact_active = touching || cb_holds;
    let mut friction = 0;
    let mut crack = None;

    // Contact spring (continued into tension while a contact bond holds).
    let mut f_n = 0.0;
    let mut f_s = [0.0; 3];
    if contact_active {
        f_n = h.law.normal_stiffness_n_m * overlap;
        f_s = h.law.shear_update(*st.contact_shear, n, vs, h.dt);
        if !cb_holds {
            if h.frictional {
                friction += 1;
                f_s = coulomb_cap(f_s, h.law.friction * f_n);
            } else {
                f_s = [0.0; 3];
            }
        }
    }
    if MODEL == MODEL_CONTACT && cb_holds {
        let shear = norm(f_s);
        if let Some(kind) = h.cb.crack(-f_n, shear) {
            *st.intact = false;
            crack = Some((kind, -f_n / h.cb.area_m2, shear / h.cb.area_m2));
            // From now on a frictional contact.
            if touching {
                friction += 1;
                f_s = coulomb_cap(f_s, h.law.friction * f_n);
            } else {
                f_n = 0.0;
                f_s = [0.0; 3];
                contact_active = false;
            }
        }
    }
    *st.contact_shear = f_s;

    // Parallel bond.
    let mut fb_n = 0.0;
    let mut fb_s = [0.0; 3];
    let mut mb = [0.0; 3];
    let mut pb_holds = false;
    let dw = if ROT { sub(wj, wi) } else { [0.0; 3] };
    if MODEL == MODEL_PARALLEL && bonded {
        let pb = &h.pb;
        // Normal force in total form: the bond was made at zero overlap.
        fb_n = pb.normal_n_m * overlap;
        let old = *st.bond_shear;
        fb_s = sub(sub(old, scale(n, dot(old, n))), scale(vs, h.pb_shear_dt));
        if ROT {
            // ΔM̄ = −Δt (k̄_n I Δω_s + k̄_s J Δω_n)
            //    = −Δt (k̄_n I Δω + (k̄_s J − k̄_n I)(Δω·n) n).
            let dwn = dot(dw, n);
            mb = sub(
                *st.bond_moment,
                add(
                    scale(dw, h.pb_bend_dt),
                    scale(n, h.pb_twist_minus_bend_dt * dwn),
                ),
            );
        }
        // What counts toward the strength.
        let (c_n, c_s, c_m) = if h.locked {
            (
                fb_n - *st.locked_normal,
                sub(fb_s, *st.locked_shear),
                sub(mb, *st.locked_moment),
            )
        } else {
            (fb_n, fb_s, mb)
        };
        let mut m_n = 0.0;
        let mut ms_sq = 0.0;
        if ROT {
            m_n = dot(c_m, n);
            ms_sq = dot(c_m, c_m) - m_n * m_n;
        }
        if let Some(c) = pb.check(c_n, dot(c_s, c_s), m_n, ms_sq) {
            *st.intact = false;
            crack = Some(c);
            fb_n = 0.0;
            fb_s = [0.0; 3];
            mb = [0.0; 3];
        } else {
            pb_holds = true;
        }
        *st.bond_shear = fb_s;
        *st.bond_moment = mb;
    }

    // Both shear parts lie in the contact plane, so |F|² = F_n² + |F_s|².
    let shear_elastic = add(f_s, fb_s);
    let normal_elastic = f_n + fb_n;
    // Only steps that check convergence pay for this root.
    let elastic_mag = if h.measure {
        (normal_elastic * normal_elastic + dot(shear_elastic, shear_elastic)).sqrt()
    } else {
        0.0
    };
    let mut normal_total = normal_elastic;
    let mut shear_total = shear_elastic;
    // Bond moment on the upper particle, with its dashpots.
    let mut bond_moment = mb;
    if VISC {
        let state = (contact_active as usize) | ((pb_holds as usize) << 1);
        normal_total -= h.viscous.normal_n_s_m[state] * vn;
        shear_total = sub(shear_total, scale(vs, h.viscous.shear_n_s_m[state]));
        if ROT && pb_holds {
            let dwn = dot(dw, n);
            bond_moment = sub(
                bond_moment,
                add(
                    scale(dw, h.viscous.bending_nm_s),
                    scale(n, h.twist_minus_bend_damping * dwn),
                ),
            );
        }
    }
    let force = add(scale(n, normal_total), shear_total);
    let (moment_lower, moment_upper) = if ROT {
        // The shear force acts at the contact point: −R n × F_s on both
        // balls; the bond moment acts +M̄ on the upper, −M̄ on the lower.
        let t = scale(cross(shear_total, n), h.r);
        (sub(t, bond_moment), add(t, bond_moment))
    } else {
        ([0.0; 3], [0.0; 3])
    };
    SlotOut {
        force,
        moment_lower,
        moment_upper,
        elastic: elastic_mag,
        friction,
        crack,
    }
}

// ---------------------------------------------------------------------------
// Views

/// A direction's slot arrays over a slot range.
struct DirMut<'a> {
    intact: &'a mut [bool],
    contact_shear: &'a mut [V3],
    bond_shear: &'a mut [V3],
    bond_moment: &'a mut [V3],
    locked_normal: &'a [f64],
    locked_shear: &'a [V3],
    locked_moment: &'a [V3],
    force: &'a mut [V3],
    moment_lower: &'a mut [V3],
    moment_upper: &'a mut [V3],
}

impl<'a> DirMut<'a> {
    fn of(b: &'a mut BondDir) -> Self {
        Self {
            intact: &mut b.intact,
            contact_shear: &mut b.contact_shear_n,
            bond_shear: &mut b.bond_shear_n,
            bond_moment: &mut b.bond_moment_nm,
            locked_normal: &b.locked_normal_n,
            locked_shear: &b.locked_shear_n,
            locked_moment: &b.locked_moment_nm,
            force: &mut b.force_n,
            moment_lower: &mut b.moment_lower_nm,
            moment_upper: &mut b.moment_upper_nm,
        }
    }

    fn split(self, at: usize) -> (Self, Self) {
        let (a0, a1) = self.intact.split_at_mut(at);
        let (b0, b1) = self.contact_shear.split_at_mut(at);
        let (c0, c1) = self.bond_shear.split_at_mut(at);
        let (d0, d1) = self.bond_moment.split_at_mut(at);
        let (ln0, ln1) = self.locked_normal.split_at(at);
        let (ls0, ls1) = self.locked_shear.split_at(at);
        let (lm0, lm1) = self.locked_moment.split_at(at);
        let (e0, e1) = self.force.split_at_mut(at);
        let (f0, f1) = self.moment_lower.split_at_mut(at);
        let (g0, g1) = self.moment_upper.split_at_mut(at);
        (
            Self {
                intact: a0,
                contact_shear: b0,
                bond_shear: c0,
                bond_moment: d0,
                locked_normal: ln0,
                locked_shear: ls0,
                locked_moment: lm0,
                force: e0,
                moment_lower: f0,
                moment_upper: g0,
            },
            Self {
                intact: a1,
                contact_shear: b1,
                bond_shear: c1,
                bond_moment: d1,
                locked_normal: ln1,
                locked_shear: ls1,
                locked_moment: lm1,
                force: e1,
                moment_lower: f1,
                moment_upper: g1,
            },
        )
    }

    /// The slots `lo..lo + n`, every array sliced to exactly `n`.
    #[inline(always)]
    fn range(&mut self, lo: usize, n: usize) -> DirMut<'_> {
        DirMut {
            intact: &mut self.intact[lo..lo + n],
            contact_shear: &mut self.contact_shear[lo..lo + n],
            bond_shear: &mut self.bond_shear[lo..lo + n],
            bond_moment: &mut self.bond_moment[lo..lo + n],
            locked_normal: &self.locked_normal[lo..lo + n],
            locked_shear: &self.locked_shear[lo..lo + n],
            locked_moment: &self.locked_moment[lo..lo + n],
            force: &mut self.force[lo..lo + n],
            moment_lower: &mut self.moment_lower[lo..lo + n],
            moment_upper: &mut self.moment_upper[lo..lo + n],
        }
    }

    #[inline(always)]
    fn state(&mut self, s: usize) -> SlotState<'_> {
        SlotState {
            intact: &mut self.intact[s],
            contact_shear: &mut self.contact_shear[s],
            bond_shear: &mut self.bond_shear[s],
            bond_moment: &mut self.bond_moment[s],
            locked_normal: &self.locked_normal[s],
            locked_shear: &self.locked_shear[s],
            locked_moment: &self.locked_moment[s],
        }
    }

    #[inline(always)]
    fn put<const ROT: bool>(&mut self, s: usize, o: &SlotOut) {
        self.force[s] = o.force;
        if ROT {
            self.moment_lower[s] = o.moment_lower;
            self.moment_upper[s] = o.moment_upper;
        }
    }

    fn frozen(self) -> DirRead<'a> {
        DirRead {
            force: self.force,
            moment_lower: self.moment_lower,
            moment_upper: self.moment_upper,
        }
    }
}

/// Read-only outputs of one layer of boundary z-slots.
#[derive(Clone, Copy)]
struct DirRead<'a> {
    force: &'a [V3],
    moment_lower: &'a [V3],
    moment_upper: &'a [V3],
}

/// Everything one slab of layers `[k0, k1)` may touch.
struct Slab<'a> {
    k0: usize,
    k1: usize,
    u: &'a mut [V3],
    v: &'a mut [V3],
    w: &'a mut [V3],
    net: &'a mut [V3],
    f_ext: &'a [V3],
    inv_m: &'a [f64],
    inv_i: &'a [f64],
    x: DirMut<'a>,
    y: DirMut<'a>,
    /// z-slots of the layers `[k0, k1 - 1)`, plus `k1 - 1` if it is the top.
    z: DirMut<'a>,
    /// Boundary z-slots below the slab (layer `k0 - 1`), evaluated already.
    z_below: Option<DirRead<'a>>,
    /// Boundary z-slots of the slab's last layer, evaluated already.
    z_top: Option<DirRead<'a>>,
    layers: &'a mut [LayerSums],
    breaks: &'a mut [Vec<BreakEvent>],
}

#[inline(always)]
fn slot_break(d: usize, slot: usize, c: (CrackKind, f64, f64), ui: V3, uj: V3) -> BreakEvent {
    BreakEvent {
        dir: d as u8,
        slot: slot as u32,
        kind: c.0,
        normal_stress_pa: c.1,
        shear_stress_pa: c.2,
        mean_displacement_m: scale(add(ui, uj), 0.5),
    }
}

/// One direction's slots over a run, every array sliced to exactly the
/// run's length (no bounds checks, no lengths kept live).
struct Run<'a> {
    ui: &'a [V3],
    uj: &'a [V3],
    vi: &'a [V3],
    vj: &'a [V3],
    wi: &'a [V3],
    wj: &'a [V3],
    slots: DirMut<'a>,
}

/// What a run adds up, in slot order, and where its breaks go.
struct Acc<'a> {
    d: usize,
    /// Slot id of the run's first slot.
    first: usize,
    elastic: f64,
    friction: u64,
    breaks: &'a mut Vec<BreakEvent>,
}

/// The slots of one direction whose lower particles are `lo..lo + n`
/// (upper = lower + `stride`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn dir_run<const MODEL: u8, const ROT: bool, const VISC: bool>(
    h: &Hot,
    d: usize,
    lo: usize,
    n: usize,
    stride: usize,
    u: &[V3],
    v: &[V3],
    w: &[V3],
    dm: &mut DirMut<'_>,
    breaks: &mut Vec<BreakEvent>,
    base: usize,
    sums: &mut LayerSums,
) {
    let hi = lo + stride;
    let mut run = Run {
        ui: &u[lo..lo + n],
        uj: &u[hi..hi + n],
        vi: &v[lo..lo + n],
        vj: &v[hi..hi + n],
        wi: &w[lo..lo + n],
        wj: &w[hi..hi + n],
        slots: dm.range(lo, n),
    };
    // Same summation order as adding every slot to the layer sum directly.
    let mut acc = Acc {
        d,
        first: base + lo,
        elastic: sums.force_n[d],
        friction: sums.friction,
        breaks,
    };
    #[allow(unused_mut)]
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if MODEL == MODEL_PARALLEL
        && ROT
        && let Some(lanes) = h.lanes
    {
        done = simd::parallel_run::<VISC>(lanes, h, &mut run, &mut acc);
    }
    scalar_range::<MODEL, ROT, VISC>(h, &mut run, &mut acc, done, n);
    sums.force_n[d] = acc.elastic;
    sums.friction = acc.friction;
}

/// Slots `from..to` of a run, one at a time.
#[inline(always)]
fn scalar_range<const MODEL: u8, const ROT: bool, const VISC: bool>(
    h: &Hot,
    r: &mut Run<'_>,
    acc: &mut Acc<'_>,
    from: usize,
    to: usize,
) {
    let d = acc.d;
    // Geometry of a chunk of slots first, then their forces.
    const CHUNK: usize = 8;
    let mut start = from;
    while start < to {
        let m = (to - start).min(CHUNK);
        let mut normal = [[0.0; 3]; CHUNK];
        let mut overlap = [0.0; CHUNK];
        for c in 0..m {
            (normal[c], overlap[c]) = geometry(h, d, r.ui[start + c], r.uj[start + c]);
        }
        for c in 0..m {
            let ix = start + c;
            let o = slot_forces::<MODEL, ROT, VISC>(
                h,
                normal[c],
                overlap[c],
                r.vi[ix],
                r.vj[ix],
                r.wi[ix],
                r.wj[ix],
                r.slots.state(ix),
            );
            if let Some(cr) = o.crack {
                acc.breaks
                    .push(slot_break(d, acc.first + ix, cr, r.ui[ix], r.uj[ix]));
            }
            r.slots.put::<ROT>(ix, &o);
            acc.elastic += o.elastic;
            acc.friction += o.friction;
        }
        start += m;
    }
}

/// The fused pass over one slab.
fn run_slab<const MODEL: u8, const ROT: bool, const VISC: bool, const LOCAL: bool>(
    h: &Hot,
    dims: [usize; 3],
    s: &mut Slab<'_>,
) {
    let [px, py, _] = dims;
    let layer = px * py;
    let base = s.k0 * layer;
    let breaks = &mut s.breaks[0];
    breaks.clear();
    let zero_row: &[V3] = &[];
    for k in s.k0..s.k1 {
        let lk = k - s.k0;
        let mut sums = LayerSums::default();
        // z-slots of this layer: computed here, or already (boundary).
        let z_here = k + 1 < dims[2] && (k + 1 < s.k1 || s.z_top.is_none());
        // The layer's own slots, one direction at a time (small loop
        // bodies spill less); they read only the old state: the layer is
        // integrated after them, the layers above later. A direction's
        // y- and z-slots are one contiguous run over the layer (long runs
        // keep the 4-lane path busy); an x-run ends with its row.
        let first = lk * layer;
        for iy in 0..py {
            dir_run::<MODEL, ROT, VISC>(
                h,
                0,
                first + iy * px,
                px - 1,
                1,
                s.u,
                s.v,
                s.w,
                &mut s.x,
                breaks,
                base,
                &mut sums,
            );
        }
        dir_run::<MODEL, ROT, VISC>(
            h,
            1,
            first,
            layer - px,
            px,
            s.u,
            s.v,
            s.w,
            &mut s.y,
            breaks,
            base,
            &mut sums,
        );
        if z_here {
            dir_run::<MODEL, ROT, VISC>(
                h, 2, first, layer, layer, s.u, s.v, s.w, &mut s.z, breaks, base, &mut sums,
            );
        }
        for iy in 0..py {
            let row = first + iy * px;
            // The row's inputs, each sliced to exactly `px` (no bounds
            // checks in the particle loop). Gather order per particle:
            // external; below z, y, x; own x, y, z.
            let has_below_z = k > 0;
            let (bz_f, bz_m): (&[V3], &[V3]) = if !has_below_z {
                (zero_row, zero_row)
            } else if lk > 0 {
                let q = row - layer;
                (&s.z.force[q..q + px], &s.z.moment_upper[q..q + px])
            } else {
                let zb = s.z_below.as_ref().expect("boundary below a slab");
                (&zb.force[row..row + px], &zb.moment_upper[row..row + px])
            };
            let has_below_y = iy > 0;
            let (by_f, by_m): (&[V3], &[V3]) = if has_below_y {
                let q = row - px;
                (&s.y.force[q..q + px], &s.y.moment_upper[q..q + px])
            } else {
                (zero_row, zero_row)
            };
            let has_own_y = iy + 1 < py;
            let (oy_f, oy_m): (&[V3], &[V3]) = if has_own_y {
                (&s.y.force[row..row + px], &s.y.moment_lower[row..row + px])
            } else {
                (zero_row, zero_row)
            };
            let has_own_z = k + 1 < dims[2];
            let (oz_f, oz_m): (&[V3], &[V3]) = if !has_own_z {
                (zero_row, zero_row)
            } else if z_here {
                (&s.z.force[row..row + px], &s.z.moment_lower[row..row + px])
            } else {
                let zt = s.z_top.as_ref().expect("boundary on top of a slab");
                let q = row - lk * layer;
                (&zt.force[q..q + px], &zt.moment_lower[q..q + px])
            };
            let x_f = &s.x.force[row..row + px];
            let x_ml = &s.x.moment_lower[row..row + px];
            let x_mu = &s.x.moment_upper[row..row + px];
            let u = &mut s.u[row..row + px];
            let v = &mut s.v[row..row + px];
            let w = &mut s.w[row..row + px];
            let net = &mut s.net[row..row + px];
            let f_ext = &s.f_ext[row..row + px];
            let inv_m_s = &s.inv_m[row..row + px];
            let inv_i_s = &s.inv_i[row..row + px];
            for ix in 0..px {
                let (ui, vi, wi) = (u[ix], v[ix], w[ix]);
                let mut f = f_ext[ix];
                let mut m = [0.0; 3];
                if has_below_z {
                    f = add(f, bz_f[ix]);
                    if ROT {
                        m = add(m, bz_m[ix]);
                    }
                }
                if has_below_y {
                    f = add(f, by_f[ix]);
                    if ROT {
                        m = add(m, by_m[ix]);
                    }
                }
                if ix > 0 {
                    f = add(f, x_f[ix - 1]);
                    if ROT {
                        m = add(m, x_mu[ix - 1]);
                    }
                }
                if ix + 1 < px {
                    f = sub(f, x_f[ix]);
                    if ROT {
                        m = add(m, x_ml[ix]);
                    }
                }
                if has_own_y {
                    f = sub(f, oy_f[ix]);
                    if ROT {
                        m = add(m, oy_m[ix]);
                    }
                }
                if has_own_z {
                    f = sub(f, oz_f[ix]);
                    if ROT {
                        m = add(m, oz_m[ix]);
                    }
                }

                // Integrate (leapfrog). A fixed particle (inverse mass 0,
                // tests only) is held by its support: its net force is a
                // reaction, not an imbalance.
                let inv_m = inv_m_s[ix];
                if h.measure {
                    net[ix] = if inv_m > 0.0 { f } else { [0.0; 3] };
                }
                let mut vn = vi;
                if LOCAL {
                    f = local(f, vn, h.alpha);
                }
                vn = add(vn, scale(f, inv_m * h.dt));
                v[ix] = vn;
                u[ix] = add(ui, scale(vn, h.dt));
                if ROT {
                    let mut wn = wi;
                    if LOCAL {
                        m = local(m, wn, h.alpha);
                    }
                    wn = add(wn, scale(m, inv_i_s[ix] * h.dt));
                    w[ix] = wn;
                }
            }
        }
        s.layers[lk] = sums;
    }
}

fn run_slabs<const MODEL: u8, const ROT: bool, const VISC: bool, const LOCAL: bool>(
    h: &Hot,
    dims: [usize; 3],
    starts: &[usize],
    mut s: Slab<'_>,
) {
    let slabs = starts.len() - 1;
    if slabs <= 1 {
        run_slab::<MODEL, ROT, VISC, LOCAL>(h, dims, &mut s);
        return;
    }
    let mid = slabs / 2;
    let kb = starts[mid];
    let (a, b) = split_slab(s, kb, dims, mid);
    rayon::join(
        || run_slabs::<MODEL, ROT, VISC, LOCAL>(h, dims, &starts[..=mid], a),
        || run_slabs::<MODEL, ROT, VISC, LOCAL>(h, dims, &starts[mid..], b),
    );
}

/// Split a slab at boundary layer `kb` (the boundary z-slots of layer
/// `kb - 1` become shared read-only outputs); `mid` slabs go left.
fn split_slab<'a>(s: Slab<'a>, kb: usize, dims: [usize; 3], mid: usize) -> (Slab<'a>, Slab<'a>) {
    let layer = dims[0] * dims[1];
    let at = (kb - s.k0) * layer;
    let (u0, u1) = s.u.split_at_mut(at);
    let (v0, v1) = s.v.split_at_mut(at);
    let (w0, w1) = s.w.split_at_mut(at);
    let (n0, n1) = s.net.split_at_mut(at);
    let (fe0, fe1) = s.f_ext.split_at(at);
    let (im0, im1) = s.inv_m.split_at(at);
    let (ii0, ii1) = s.inv_i.split_at(at);
    let (x0, x1) = s.x.split(at);
    let (y0, y1) = s.y.split(at);
    let (z0, rest) = s.z.split(at - layer);
    let (zb, z1) = rest.split(layer);
    let boundary = zb.frozen();
    let (l0, l1) = s.layers.split_at_mut(kb - s.k0);
    let (b0, b1) = s.breaks.split_at_mut(mid);
    (
        Slab {
            k0: s.k0,
            k1: kb,
            u: u0,
            v: v0,
            w: w0,
            net: n0,
            f_ext: fe0,
            inv_m: im0,
            inv_i: ii0,
            x: x0,
            y: y0,
            z: z0,
            z_below: s.z_below,
            z_top: Some(boundary),
            layers: l0,
            breaks: b0,
        },
        Slab {
            k0: kb,
            k1: s.k1,
            u: u1,
            v: v1,
            w: w1,
            net: n1,
            f_ext: fe1,
            inv_m: im1,
            inv_i: ii1,
            x: x1,
            y: y1,
            z: z1,
            z_below: Some(boundary),
            z_top: s.z_top,
            layers: l1,
            breaks: b1,
        },
    )
}

/// Evaluate the z-slots crossing the slab boundaries (layers `kb - 1`)
/// before the slabs run; their layer sums get the z part.
fn boundaries<const MODEL: u8, const ROT: bool, const VISC: bool>(
    h: &Hot,
    dims: [usize; 3],
    starts: &[usize],
    p: &Particles,
    z: &mut BondDir,
    layers: &mut [LayerSums],
    breaks: &mut Vec<BreakEvent>,
) {
    let layer = dims[0] * dims[1];
    breaks.clear();
    let mut zm = DirMut::of(z);
    for &kb in &starts[1..starts.len() - 1] {
        let k = kb - 1;
        let mut sum = 0.0;
        let mut friction = 0;
        for i in k * layer..kb * layer {
            let j = i + layer;
            let (ui, uj) = (p.displacement_m[i], p.displacement_m[j]);
            let o = slot::<MODEL, ROT, VISC>(
                h,
                2,
                ui,
                uj,
                p.velocity_m_s[i],
                p.velocity_m_s[j],
                p.angular_velocity_rad_s[i],
                p.angular_velocity_rad_s[j],
                zm.state(i),
            );
            if let Some(c) = o.crack {
                breaks.push(slot_break(2, i, c, ui, uj));
            }
            zm.put::<ROT>(i, &o);
            sum += o.elastic;
            friction += o.friction;
        }
        // Stored in the layer's slot before its slab runs; the slab then
        // leaves the z part alone (see `run_slab`'s `z_here`).
        layers[k].force_n[2] = sum;
        layers[k].friction = friction;
    }
}

fn step_generic<const MODEL: u8, const ROT: bool, const VISC: bool, const LOCAL: bool>(
    k: &KernelParams,
    particles: &mut Particles,
    bonds: &mut Bonds,
    scratch: &mut Scratch,
    measure: bool,
) {
    let h = Hot::new(k, measure, scratch.simd, bonds.locked_in);
    let dims = k.dims;
    let Scratch {
        layers,
        boundary_layers,
        slab_starts: starts,
        breaks,
        simd: _,
    } = scratch;
    let nslabs = starts.len() - 1;
    let (slab_breaks, boundary_breaks) = breaks.split_at_mut(nslabs);
    boundaries::<MODEL, ROT, VISC>(
        &h,
        dims,
        starts,
        particles,
        &mut bonds.dirs[2],
        boundary_layers,
        &mut boundary_breaks[0],
    );
    let [bx, by, bz] = &mut bonds.dirs;
    let slab = Slab {
        k0: 0,
        k1: dims[2],
        u: &mut particles.displacement_m,
        v: &mut particles.velocity_m_s,
        w: &mut particles.angular_velocity_rad_s,
        net: &mut particles.net_force_n,
        f_ext: &particles.external_force_n,
        inv_m: &particles.inverse_mass_kg,
        inv_i: &particles.inverse_inertia,
        x: DirMut::of(bx),
        y: DirMut::of(by),
        z: DirMut::of(bz),
        z_below: None,
        z_top: None,
        layers,
        breaks: slab_breaks,
    };
    run_slabs::<MODEL, ROT, VISC, LOCAL>(&h, dims, starts, slab);
    // Merge the boundary layers' z part (the slab left it at zero).
    for &kb in &starts[1..nslabs] {
        let k = kb - 1;
        layers[k].force_n[2] = boundary_layers[k].force_n[2];
        layers[k].friction += boundary_layers[k].friction;
    }
}

/// One explicit step with the kernel instantiated for `fx`. With
/// `measure`, the step also sums the force magnitudes of the convergence
/// measure (otherwise those sums are zero).
pub fn step(
    k: &KernelParams,
    fx: EffectSet,
    particles: &mut Particles,
    bonds: &mut Bonds,
    scratch: &mut Scratch,
    measure: bool,
) {
    macro_rules! go {
        ($m:expr, $r:expr, $v:expr, $l:expr) => {
            step_generic::<$m, $r, $v, $l>(k, particles, bonds, scratch, measure)
        };
    }
    macro_rules! by_model {
        ($r:expr, $v:expr, $l:expr) => {
            match fx.model {
                MODEL_NONE => go!(MODEL_NONE, $r, $v, $l),
                MODEL_CONTACT => go!(MODEL_CONTACT, $r, $v, $l),
                _ => go!(MODEL_PARALLEL, $r, $v, $l),
            }
        };
    }
    match (fx.rotation, fx.viscous, fx.local) {
        (false, false, false) => by_model!(false, false, false),
        (false, false, true) => by_model!(false, false, true),
        (false, true, false) => by_model!(false, true, false),
        (false, true, true) => by_model!(false, true, true),
        (true, false, false) => by_model!(true, false, false),
        (true, false, true) => by_model!(true, false, true),
        (true, true, false) => by_model!(true, true, false),
        (true, true, true) => by_model!(true, true, true),
    }
}

/// Reduce the per-layer partials in layer order, and move this step's
/// breaks into `out` sorted by bond id.
pub fn reduce(scratch: &Scratch, lattice: &Lattice, out: &mut Vec<(u32, BreakEvent)>) -> StepSums {
    let mut s = StepSums::default();
    for l in &scratch.layers {
        s.interaction_force_n += (l.force_n[0] + l.force_n[1]) + l.force_n[2];
        s.friction_work += l.friction;
    }
    let start = out.len();
    for list in &scratch.breaks {
        for b in list {
            let id = lattice
                .bond_id(b.dir as usize, b.slot as usize)
                .expect("a break is always on an existing bond");
            out.push((id, *b));
        }
    }
    out[start..].sort_unstable_by_key(|(id, _)| *id);
    s.breaks = (out.len() - start) as u64;
    s
}
