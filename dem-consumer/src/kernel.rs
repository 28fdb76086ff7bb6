//! One explicit DEM step, fused into a single pass over the lattice.
//!
//! Bonds live in slots by direction (`j = i + stride`, no index arrays).
//! The pass walks the z-layers in index order. For each layer it first
//! evaluates the layer's own slots, one direction at a time — the contact
//! spring with friction, then the bond law ([`crate::law`]: its forces,
//! moments and breakage), then viscous damping — from the *old* state (the layer is integrated after them, the layers above
//! later); then, row by row, every particle of the layer *gathers* the
//! outputs of its own slots and of the slots below it (evaluated earlier in
//! this pass) in a fixed order, applies local damping and is integrated
//! (leapfrog). Every slot writes only its own state and output.
//! A bond law with a four-lane path (`BondLaw::group`) runs four slots at a
//! time where the CPU has AVX2 ([`simd`]), bit-identical to the
//! one-at-a-time code.
//!
//! Threads split the lattice into slabs of z-layers. The z-bonds crossing a
//! slab boundary are evaluated first (one layer of bonds), then every slab
//! runs the fused pass on its own particles; the boundary outputs are
//! read-only shared. The arithmetic of every slot and every particle is the
//! same for any slab split, and partial sums are kept per layer and reduced
//! in layer order, so results are bit-identical for any thread count. The
//! bond law is a type parameter and the other effects are const generics:
//! the kernel is instantiated per law and effect set, and a disabled
//! effect's code is not in the instantiated loop. Nothing here allocates (break lists are
//! reserved up front).

#[cfg(target_arch = "x86_64")]
pub(crate) mod simd;

use protocol::CrackKind;

use crate::damping::{ViscousTable, local};
use crate::lattice::Lattice;
use crate::law::contact::ContactLaw;
use crate::law::{Bond, BondLaw, BondSlot, PairMotion, WithLaw};
use crate::state::{BondDir, Bonds, Particles};
use crate::vec3::{V3, add, cross, dot, norm, scale, sub};

/// Constants of the step, derived once from material and lattice.
#[derive(Debug, Clone, Copy)]
pub struct KernelParams {
    pub radius_m: f64,
    pub time_step_s: f64,
    pub contact: ContactLaw,
    pub viscous: ViscousTable,
    pub local_damping: f64,
    /// The bond law and its parameters.
    pub bond: Bond,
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

/// Which effects a step runs; with the bond law, selects the instantiated
/// kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EffectSet {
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

/// Mutable state of one slot: the contact's shear force and the bond's.
struct SlotState<'a> {
    contact_shear: &'a mut V3,
    bond: BondSlot<'a>,
}

/// Constants hoisted out of the loops.
#[derive(Clone, Copy)]
pub(crate) struct Hot<B: BondLaw> {
    pub r: f64,
    pub two_r: f64,
    pub dt: f64,
    pub law: ContactLaw,
    pub frictional: bool,
    pub viscous: ViscousTable,
    /// The bond law's constants of one step.
    pub bond: B::Step,
    alpha: f64,
    pub measure: bool,
    /// Bonds carry locked-in loads: their strength is checked against the
    /// load added since they were made.
    pub locked: bool,
    #[cfg(target_arch = "x86_64")]
    lanes: Option<pulp::x86::V3>,
}

impl<B: BondLaw> Hot<B> {
    fn new(k: &KernelParams, bond: &B, measure: bool, simd: bool, locked: bool) -> Self {
        Self {
            bond: bond.step_constants(k.time_step_s, &k.viscous),
            r: k.radius_m,
            two_r: 2.0 * k.radius_m,
            dt: k.time_step_s,
            law: k.contact,
            frictional: k.contact.friction > 0.0,
            viscous: k.viscous,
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
fn geometry<B: BondLaw>(h: &Hot<B>, d: usize, ui: V3, uj: V3) -> (V3, f64) {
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
fn slot<B: BondLaw, const ROT: bool, const VISC: bool>(
    h: &Hot<B>,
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
    slot_forces::<B, ROT, VISC>(h, n, overlap, vi, vj, wi, wj, st)
}

/// The interaction of a pair with normal `n` and overlap `overlap`: the
/// contact spring, then the bond law, then the dashpots.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn slot_forces<B: BondLaw, const ROT: bool, const VISC: bool>(
    h: &Hot<B>,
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
    let m = PairMotion {
        n,
        overlap,
        vs: sub(vrel, scale(n, vn)),
        dw: if ROT { sub(wj, wi) } else { [0.0; 3] },
    };
    let gripped = B::GRIPS_CONTACT && B::BONDS && *st.bond.intact;
    let mut c = h
        .law
        .part(&m, *st.contact_shear, h.dt, h.frictional, gripped);
    let bond = B::slot::<ROT, VISC>(&h.bond, &h.law, &h.viscous, &m, &mut c, st.bond, h.locked);
    *st.contact_shear = c.f_s;

    // Both shear parts lie in the contact plane, so |F|² = F_n² + |F_s|².
    let shear_elastic = add(c.f_s, bond.shear_n);
    let normal_elastic = c.f_n + bond.normal_n;
    // Only steps that check convergence pay for this root.
    let elastic_mag = if h.measure {
        (normal_elastic * normal_elastic + dot(shear_elastic, shear_elastic)).sqrt()
    } else {
        0.0
    };
    let mut normal_total = normal_elastic;
    let mut shear_total = shear_elastic;
    if VISC {
        let state = (c.active as usize) | ((bond.holds as usize) << 1);
        normal_total -= h.viscous.normal_n_s_m[state] * vn;
        shear_total = sub(shear_total, scale(m.vs, h.viscous.shear_n_s_m[state]));
    }
    let force = add(scale(n, normal_total), shear_total);
    let (moment_lower, moment_upper) = if ROT {
        // The shear force acts at the contact point: −R n × F_s on both
        // balls; the bond moment acts +M̄ on the upper, −M̄ on the lower.
        let t = scale(cross(shear_total, n), h.r);
        (sub(t, bond.moment_nm), add(t, bond.moment_nm))
    } else {
        ([0.0; 3], [0.0; 3])
    };
    SlotOut {
        force,
        moment_lower,
        moment_upper,
        elastic: elastic_mag,
        friction: c.friction,
        crack: bond.crack,
    }
}

// ---------------------------------------------------------------------------
// Views

/// A direction's slot arrays over a slot range.
pub(crate) struct DirMut<'a> {
    pub intact: &'a mut [bool],
    pub contact_shear: &'a mut [V3],
    pub bond_shear: &'a mut [V3],
    pub bond_moment: &'a mut [V3],
    pub locked_normal: &'a [f64],
    pub locked_shear: &'a [V3],
    pub locked_moment: &'a [V3],
    pub force: &'a mut [V3],
    pub moment_lower: &'a mut [V3],
    pub moment_upper: &'a mut [V3],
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
            contact_shear: &mut self.contact_shear[s],
            bond: BondSlot {
                intact: &mut self.intact[s],
                shear_n: &mut self.bond_shear[s],
                moment_nm: &mut self.bond_moment[s],
                locked_normal_n: &self.locked_normal[s],
                locked_shear_n: &self.locked_shear[s],
                locked_moment_nm: &self.locked_moment[s],
            },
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
pub(crate) struct Run<'a> {
    pub ui: &'a [V3],
    pub uj: &'a [V3],
    pub vi: &'a [V3],
    pub vj: &'a [V3],
    pub wi: &'a [V3],
    pub wj: &'a [V3],
    pub slots: DirMut<'a>,
}

/// What a run adds up, in slot order, and where its breaks go.
pub(crate) struct Acc<'a> {
    pub d: usize,
    /// Slot id of the run's first slot.
    first: usize,
    pub elastic: f64,
    pub friction: u64,
    breaks: &'a mut Vec<BreakEvent>,
}

/// The slots of one direction whose lower particles are `lo..lo + n`
/// (upper = lower + `stride`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn dir_run<B: BondLaw, const ROT: bool, const VISC: bool>(
    h: &Hot<B>,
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
    if B::LANES
        && let Some(lanes) = h.lanes
    {
        done = simd::run::<B, ROT, VISC>(lanes, h, &mut run, &mut acc);
    }
    scalar_range::<B, ROT, VISC>(h, &mut run, &mut acc, done, n);
    sums.force_n[d] = acc.elastic;
    sums.friction = acc.friction;
}

/// Slots `from..to` of a run, one at a time.
#[inline(always)]
pub(crate) fn scalar_range<B: BondLaw, const ROT: bool, const VISC: bool>(
    h: &Hot<B>,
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
            let o = slot_forces::<B, ROT, VISC>(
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
fn run_slab<B: BondLaw, const ROT: bool, const VISC: bool, const LOCAL: bool>(
    h: &Hot<B>,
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
            dir_run::<B, ROT, VISC>(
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
        dir_run::<B, ROT, VISC>(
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
            dir_run::<B, ROT, VISC>(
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

fn run_slabs<B: BondLaw, const ROT: bool, const VISC: bool, const LOCAL: bool>(
    h: &Hot<B>,
    dims: [usize; 3],
    starts: &[usize],
    mut s: Slab<'_>,
) {
    let slabs = starts.len() - 1;
    if slabs <= 1 {
        run_slab::<B, ROT, VISC, LOCAL>(h, dims, &mut s);
        return;
    }
    let mid = slabs / 2;
    let kb = starts[mid];
    let (a, b) = split_slab(s, kb, dims, mid);
    rayon::join(
        || run_slabs::<B, ROT, VISC, LOCAL>(h, dims, &starts[..=mid], a),
        || run_slabs::<B, ROT, VISC, LOCAL>(h, dims, &starts[mid..], b),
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
fn boundaries<B: BondLaw, const ROT: bool, const VISC: bool>(
    h: &Hot<B>,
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
            let o = slot::<B, ROT, VISC>(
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

fn step_generic<B: BondLaw, const ROT: bool, const VISC: bool, const LOCAL: bool>(
    k: &KernelParams,
    bond: &B,
    particles: &mut Particles,
    bonds: &mut Bonds,
    scratch: &mut Scratch,
    measure: bool,
) {
    let h = Hot::new(k, bond, measure, scratch.simd, bonds.locked_in);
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
    boundaries::<B, ROT, VISC>(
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
    run_slabs::<B, ROT, VISC, LOCAL>(&h, dims, starts, slab);
    // Merge the boundary layers' z part (the slab left it at zero).
    for &kb in &starts[1..nslabs] {
        let k = kb - 1;
        layers[k].force_n[2] = boundary_layers[k].force_n[2];
        layers[k].friction += boundary_layers[k].friction;
    }
}

/// One explicit step with the kernel instantiated for the bond law and
/// `fx`. With `measure`, the step also sums the force magnitudes of the
/// convergence measure (otherwise those sums are zero).
pub fn step(
    k: &KernelParams,
    fx: EffectSet,
    particles: &mut Particles,
    bonds: &mut Bonds,
    scratch: &mut Scratch,
    measure: bool,
) {
    k.bond.with(Step {
        k,
        fx,
        particles,
        bonds,
        scratch,
        measure,
    })
}

/// [`step`] for one bond law.
struct Step<'a> {
    k: &'a KernelParams,
    fx: EffectSet,
    particles: &'a mut Particles,
    bonds: &'a mut Bonds,
    scratch: &'a mut Scratch,
    measure: bool,
}

impl WithLaw for Step<'_> {
    type Out = ();
    fn run<B: BondLaw>(self, bond: &B) {
        let Step {
            k,
            fx,
            particles,
            bonds,
            scratch,
            measure,
        } = self;
        macro_rules! go {
            ($r:expr, $v:expr, $l:expr) => {
                step_generic::<B, $r, $v, $l>(k, bond, particles, bonds, scratch, measure)
            };
        }
        match (fx.rotation, fx.viscous, fx.local) {
            (false, false, false) => go!(false, false, false),
            (false, false, true) => go!(false, false, true),
            (false, true, false) => go!(false, true, false),
            (false, true, true) => go!(false, true, true),
            (true, false, false) => go!(true, false, false),
            (true, false, true) => go!(true, false, true),
            (true, true, false) => go!(true, true, false),
            (true, true, true) => go!(true, true, true),
        }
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
