//! Potyondy–Cundall (2004) parallel bond: a cemented disc of radius
//! `R̄ = λR` at the contact, with normal/shear stiffness per unit area
//! `k̄_n, k̄_s` [N/m³], carrying force *and* moment in parallel with the
//! contact. It breaks when the peak tensile stress
//! `σ = −F̄_n/A + |M̄_s| R̄/I` reaches `σ̄_c` (normal crack) or the peak shear
//! stress `τ = |F̄_s|/A + |M̄_n| R̄/J` reaches `τ̄_c` (shear crack), with
//! `A = πR̄²`, `I = πR̄⁴/4`, `J = πR̄⁴/2`. `F̄_n` is positive in compression.

#[cfg(target_arch = "x86_64")]
mod lanes;

use protocol::CrackKind;

use super::contact::ContactLaw;
use super::{
    Bond, BondKeys, BondLaw, BondPart, BondSlot, ContactPart, KeyError, LawInputs, PairLoad,
    PairMotion, Springs, non_negative, positive,
};
use crate::damping::ViscousTable;
use crate::lattice::AXES;
use crate::vec3::{V3, add, dot, norm, scale, sub};

/// A parallel bond's force and moment on its upper particle (the lower
/// one takes the opposite force and moment).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BondLoad {
    /// Normal force \[N\], positive in compression.
    pub normal_n: f64,
    pub shear_n: V3,
    pub moment_nm: V3,
}

impl BondLoad {
    /// The load added since `earlier`.
    pub fn since(&self, earlier: &BondLoad) -> BondLoad {
        BondLoad {
            normal_n: self.normal_n - earlier.normal_n,
            shear_n: sub(self.shear_n, earlier.shear_n),
            moment_nm: sub(self.moment_nm, earlier.moment_nm),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ParallelBond {
    pub radius_m: f64,
    pub area_m2: f64,
    pub inertia_m4: f64,
    pub polar_m4: f64,
    /// `k̄_n A` [N/m]: normal force per unit overlap.
    pub normal_n_m: f64,
    /// `k̄_s A` [N/m].
    pub shear_n_m: f64,
    /// `k̄_n I` [N·m/rad]: bending moment per unit relative rotation.
    pub bending_nm: f64,
    /// `k̄_s J` [N·m/rad]: twisting moment per unit relative rotation.
    pub twisting_nm: f64,
    pub normal_strength_pa: f64,
    pub shear_strength_pa: f64,
    /// 1/A, R̄/I, R̄/J: precomputed for the hot check.
    pub inv_area_m2: f64,
    pub radius_over_inertia: f64,
    pub radius_over_polar: f64,
}

impl ParallelBond {
    pub fn new(
        particle_radius_m: f64,
        radius_ratio: f64,
        normal_stiffness_n_m3: f64,
        shear_stiffness_n_m3: f64,
        normal_strength_pa: f64,
        shear_strength_pa: f64,
    ) -> Self {
        let r = radius_ratio * particle_radius_m;
        let area = std::f64::consts::PI * r * r;
        let inertia = std::f64::consts::PI * r.powi(4) / 4.0;
        let polar = 2.0 * inertia;
        Self {
            radius_m: r,
            area_m2: area,
            inertia_m4: inertia,
            polar_m4: polar,
            normal_n_m: normal_stiffness_n_m3 * area,
            shear_n_m: shear_stiffness_n_m3 * area,
            bending_nm: normal_stiffness_n_m3 * inertia,
            twisting_nm: shear_stiffness_n_m3 * polar,
            normal_strength_pa,
            shear_strength_pa,
            inv_area_m2: 1.0 / area,
            radius_over_inertia: r / inertia,
            radius_over_polar: r / polar,
        }
    }

    /// Peak tensile and shear stress in the disc for bond force normal
    /// component `f_n` (compression positive), shear force `f_s` and moment
    /// `m` (on the upper particle), with `n` the current bond normal.
    #[inline(always)]
    pub fn stresses(&self, f_n: f64, f_s: V3, m: V3, n: V3) -> (f64, f64) {
        let m_n = dot(m, n);
        let m_s = norm(sub(m, scale(n, m_n)));
        let sigma = -f_n / self.area_m2 + m_s * self.radius_m / self.inertia_m4;
        let tau = norm(f_s) / self.area_m2 + m_n.abs() * self.radius_m / self.polar_m4;
        (sigma, tau)
    }

    /// [`Self::stresses`] of a [`BondLoad`].
    pub fn stresses_of(&self, l: &BondLoad, n: V3) -> (f64, f64) {
        self.stresses(l.normal_n, l.shear_n, l.moment_nm, n)
    }

    /// Elastic energy \[J\] of the bond's four springs: normal `½ k̄_n A U_n²`,
    /// shear `|F̄_s|²/(2 k̄_s A)`, bending `|M̄_s|²/(2 k̄_n I)` and twist
    /// `M̄_n²/(2 k̄_s J)`, with `n` the current bond normal.
    pub fn energy_j(&self, overlap: f64, shear: V3, moment: V3, n: V3) -> f64 {
        let m_n = dot(moment, n);
        let ms_sq = dot(moment, moment) - m_n * m_n;
        let share = |x: f64, k: f64| if k > 0.0 { 0.5 * x / k } else { 0.0 };
        0.5 * self.normal_n_m * overlap * overlap
            + share(dot(shear, shear), self.shear_n_m)
            + share(ms_sq, self.bending_nm)
            + share(m_n * m_n, self.twisting_nm)
    }

    /// The crack the state causes, if any, with the stresses `(σ, τ)`:
    /// normal force `f_n`, squared shear force `fs_sq`, twisting moment
    /// `m_n`, squared bending moment `ms_sq`. No root or division unless the
    /// bond breaks: `σ ≥ σ̄_c ⇔ |M_s| R̄/I ≥ σ̄_c + F_n/A`, compared squared
    /// (same for τ). This is the hot path of the kernel.
    #[inline(always)]
    pub fn check(
        &self,
        f_n: f64,
        fs_sq: f64,
        m_n: f64,
        ms_sq: f64,
    ) -> Option<(CrackKind, f64, f64)> {
        let k_i = self.radius_over_inertia;
        let k_j = self.radius_over_polar;
        let inv_a = self.inv_area_m2;
        let sigma_room = self.normal_strength_pa + f_n * inv_a;
        let normal = sigma_room <= 0.0 || ms_sq * (k_i * k_i) >= sigma_room * sigma_room;
        let tau_room = self.shear_strength_pa - m_n.abs() * k_j;
        let shear = tau_room <= 0.0 || fs_sq * (inv_a * inv_a) >= tau_room * tau_room;
        if normal || shear {
            let m_s = ms_sq.max(0.0).sqrt();
            let sigma = -f_n * inv_a + m_s * k_i;
            let tau = fs_sq.sqrt() * inv_a + m_n.abs() * k_j;
            self.crack(sigma, tau).map(|k| (k, sigma, tau))
        } else {
            None
        }
    }

    /// The crack a stress state causes, if any. When both limits are
    /// reached in the same step, the one exceeded by the larger ratio wins
    /// (normal on a tie).
    #[inline(always)]
    pub fn crack(&self, sigma: f64, tau: f64) -> Option<CrackKind> {
        let (normal, shear) = self.ratios(sigma, tau);
        super::crack::from_ratios(normal, shear)
    }

    /// Stress-to-strength ratios `(σ/σ̄_c, τ/τ̄_c)`.
    #[inline(always)]
    pub fn ratios(&self, sigma: f64, tau: f64) -> (f64, f64) {
        (
            sigma / self.normal_strength_pa,
            tau / self.shear_strength_pa,
        )
    }
}

/// Constants of one kernel step.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ParallelStep {
    pub pb: ParallelBond,
    /// `k̄_s A Δt`, `k̄_n I Δt`, `(k̄_s J − k̄_n I) Δt`.
    pub shear_dt: f64,
    pub bend_dt: f64,
    pub twist_minus_bend_dt: f64,
    /// Bending dashpot and twist minus bending dashpot [N m s].
    pub bending_damping: f64,
    pub twist_minus_bend_damping: f64,
}

impl BondLaw for ParallelBond {
    const MODEL: &'static str = "parallel";
    const EFFECT: Option<&'static str> = Some("parallel_bonds");
    const KEYS: &'static [&'static str] = &[
        "normal_stiffness_n_m3",
        "shear_stiffness_n_m3",
        "stiffness_n_m3",
        "normal_strength_pa",
        "shear_strength_pa",
        "strength_pa",
        "radius_ratio",
    ];
    const BONDS: bool = true;
    const MOMENTS: bool = true;
    const GRIPS_CONTACT: bool = false;
    const ADDS_SPRINGS: bool = true;
    const LANES: bool = true;
    type Step = ParallelStep;

    fn from_keys(keys: &BondKeys<'_>, at: &LawInputs) -> Result<Self, KeyError> {
        let (kn, ks) = keys.pair(
            "stiffness_n_m3",
            "normal_stiffness_n_m3",
            "shear_stiffness_n_m3",
        )?;
        let (sn, ss) = keys.pair("strength_pa", "normal_strength_pa", "shear_strength_pa")?;
        let lambda = keys
            .number("radius_ratio")?
            .ok_or_else(|| KeyError::Required {
                key: "radius_ratio".into(),
                law: "parallel bonds".into(),
            })?;
        if !(lambda > 0.0 && lambda <= 1.0) {
            return Err(KeyError::OutOfRange {
                key: "bond.radius_ratio".into(),
                value: lambda,
                allowed: "in (0, 1]",
            });
        }
        Ok(ParallelBond::new(
            at.particle_radius_m,
            lambda,
            non_negative("bond normal stiffness", kn)?,
            non_negative("bond shear stiffness", ks)?,
            positive("bond normal strength", sn)?,
            positive("bond shear strength", ss)?,
        ))
    }

    fn of(bond: &Bond) -> Option<&Self> {
        match bond {
            Bond::Parallel(b) => Some(b),
            _ => None,
        }
    }

    fn unbreakable(&self) -> Self {
        Self {
            normal_strength_pa: f64::INFINITY,
            shear_strength_pa: f64::INFINITY,
            ..*self
        }
    }

    fn springs(&self) -> Springs {
        Springs {
            normal_n_m: self.normal_n_m,
            shear_n_m: self.shear_n_m,
            bending_nm: self.bending_nm,
            twisting_nm: self.twisting_nm,
        }
    }

    fn step_constants(&self, dt: f64, viscous: &ViscousTable) -> ParallelStep {
        ParallelStep {
            pb: *self,
            shear_dt: self.shear_n_m * dt,
            bend_dt: self.bending_nm * dt,
            twist_minus_bend_dt: (self.twisting_nm - self.bending_nm) * dt,
            bending_damping: viscous.bending_nm_s,
            twist_minus_bend_damping: viscous.twisting_nm_s - viscous.bending_nm_s,
        }
    }

    /// Normal force in total form (the bond was made at zero overlap),
    /// incremental shear force and moment; the strength is checked against
    /// what counts (all of it, or what was added since a locked-in load).
    #[inline(always)]
    fn slot<const ROT: bool, const VISC: bool>(
        h: &ParallelStep,
        _: &ContactLaw,
        _: &ViscousTable,
        m: &PairMotion,
        _: &mut ContactPart,
        st: BondSlot<'_>,
        locked: bool,
    ) -> BondPart {
        let mut part = BondPart::default();
        if !*st.intact {
            return part;
        }
        let pb = &h.pb;
        let n = m.n;
        let dw = m.dw;
        let mut fb_n = pb.normal_n_m * m.overlap;
        let old = *st.shear_n;
        let mut fb_s = sub(sub(old, scale(n, dot(old, n))), scale(m.vs, h.shear_dt));
        let mut mb = [0.0; 3];
        if ROT {
            // ΔM̄ = −Δt (k̄_n I Δω_s + k̄_s J Δω_n)
            //    = −Δt (k̄_n I Δω + (k̄_s J − k̄_n I)(Δω·n) n).
            let dwn = dot(dw, n);
            mb = sub(
                *st.moment_nm,
                add(scale(dw, h.bend_dt), scale(n, h.twist_minus_bend_dt * dwn)),
            );
        }
        let (c_n, c_s, c_m) = if locked {
            (
                fb_n - *st.locked_normal_n,
                sub(fb_s, *st.locked_shear_n),
                sub(mb, *st.locked_moment_nm),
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
            part.crack = Some(c);
            fb_n = 0.0;
            fb_s = [0.0; 3];
            mb = [0.0; 3];
        } else {
            part.holds = true;
        }
        *st.shear_n = fb_s;
        *st.moment_nm = mb;
        part.normal_n = fb_n;
        part.shear_n = fb_s;
        part.moment_nm = mb;
        if VISC && ROT && part.holds {
            // Rotational dashpots on the relative spin.
            let dwn = dot(dw, n);
            part.moment_nm = sub(
                part.moment_nm,
                add(
                    scale(dw, h.bending_damping),
                    scale(n, h.twist_minus_bend_damping * dwn),
                ),
            );
        }
        part
    }

    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn group<const ROT: bool, const VISC: bool>(
        s: pulp::x86::V3,
        h: &crate::kernel::Hot<Self>,
        r: &mut crate::kernel::Run<'_>,
        acc: &mut crate::kernel::Acc<'_>,
        at: usize,
    ) -> bool {
        lanes::group::<ROT, VISC>(s, h, r, acc, at)
    }

    fn static_load(
        &self,
        d: usize,
        overlap: f64,
        ds: V3,
        phi: Option<V3>,
        energy: &mut f64,
    ) -> BondLoad {
        let e = AXES[d];
        let mut load = BondLoad {
            normal_n: self.normal_n_m * overlap,
            shear_n: scale(ds, -self.shear_n_m),
            moment_nm: [0.0; 3],
        };
        *energy += 0.5 * (self.normal_n_m * overlap * overlap + self.shear_n_m * dot(ds, ds));
        if let Some(phi) = phi {
            let pn = phi[d];
            let mut ps = phi;
            ps[d] = 0.0;
            load.moment_nm = scale(
                add(scale(e, self.twisting_nm * pn), scale(ps, self.bending_nm)),
                -1.0,
            );
            *energy += 0.5 * (self.twisting_nm * pn * pn + self.bending_nm * dot(ps, ps));
        }
        load
    }

    fn ratios(&self, l: &PairLoad) -> Option<(f64, f64)> {
        let (s, t) = self.stresses_of(&l.bond, l.n);
        Some(ParallelBond::ratios(self, s, t))
    }

    fn crack(&self, l: &PairLoad) -> Option<(CrackKind, f64, f64)> {
        let b = &l.bond;
        let m_n = dot(b.moment_nm, l.n);
        let ms_sq = dot(b.moment_nm, b.moment_nm) - m_n * m_n;
        // The kernel's check; its squared comparison can disagree with the
        // ranking's ratio ≥ 1 by round-off, then the plain stresses decide.
        self.check(b.normal_n, dot(b.shear_n, b.shear_n), m_n, ms_sq)
            .or_else(|| {
                let (sg, tu) = self.stresses_of(b, l.n);
                ParallelBond::crack(self, sg, tu).map(|k| (k, sg, tu))
            })
    }

    fn energy_j(&self, overlap: f64, shear: V3, moment: V3, n: V3) -> f64 {
        ParallelBond::energy_j(self, overlap, shear, moment, n)
    }
}
