//! The DEM model of one material on one lattice: parameters, state,
//! scratch buffers and counters, and the single explicit step that every
//! dynamic engine is built from.

use crate::balance::unbalanced_ratio;
use crate::damping::ViscousTable;
use crate::effects::{Effects, Stopwatch};
use crate::error::DemError;
use crate::kernel::{self, BreakEvent, EffectSet, KernelParams, Scratch, StepSums};
use crate::lattice::{AXES, Lattice};
use crate::law::contact::ContactLaw;
use crate::law::parallel_bond::BondLoad;
use crate::law::{BondLaw, Springs, WithLaw};
use crate::material::Material;
use crate::rigid_body::RigidBodyHold;
use crate::state::{Bonds, Particles};
use crate::timestep::{BondSprings, TimeStepBound, critical_time_step};
use crate::vec3::{V3, add, dot, norm, scale, sub};

pub struct Dem {
    pub lattice: Lattice,
    pub material: Material,
    pub params: KernelParams,
    pub effect_set: EffectSet,
    pub particles: Particles,
    pub bonds: Bonds,
    pub effects: Effects,
    /// Particle mass after mass scaling \[kg\].
    pub mass_kg: f64,
    /// Moment of inertia 2/5 m R² after mass scaling [kg m²].
    pub inertia_kg_m2: f64,
    pub time_step_bound: TimeStepBound,
    /// Breaks of the last step, sorted by bond id.
    pub breaks: Vec<(u32, BreakEvent)>,
    /// Mean |external force| of the current frame \[N\].
    pub mean_external_force_n: f64,
    /// Intact bonds (the bond law's work per step).
    intact_bonds: u64,
    /// The bond law's counter in `effects.bond_laws`, found once.
    bond_effect: Option<usize>,
    hold: RigidBodyHold,
    scratch: Scratch,
    threads: usize,
    pool: Option<rayon::ThreadPool>,
}

impl std::fmt::Debug for Dem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Dem")
            .field("lattice", &self.lattice)
            .field("material", &self.material.name)
            .field("time_step_s", &self.params.time_step_s)
            .finish_non_exhaustive()
    }
}

impl Dem {
    /// Build the model. `threads` = kernel threads (results do not depend on it).
    pub fn new(lattice: Lattice, material: Material, threads: usize) -> Result<Self, DemError> {
        let r = lattice.radius_m;
        if (material.particle_radius_m - r).abs() > 1e-9 * r {
            return Err(DemError::Mismatch(format!(
                "material {} is for radius {} m, lattice has {} m",
                material.name, material.particle_radius_m, r
            )));
        }
        let volume = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        let mass = material.density_kg_m3 * volume * material.mass_scaling;
        let inertia = 0.4 * mass * r * r;
        let contact = ContactLaw::from_per_ball(
            material.normal_stiffness_n_m,
            material.shear_stiffness_n_m,
            material.friction,
        );
        let bond = material.bond;
        let effect_set = EffectSet {
            rotation: material.rotation,
            viscous: material.damping_kind.viscous() && material.damping_ratio > 0.0,
            local: material.damping_kind.local() && material.local_damping > 0.0,
        };
        let m_eff = mass / 2.0;
        let springs = bond.springs();
        let bond_k = springs.map_or((0.0, 0.0), |p| (p.normal_n_m, p.shear_n_m));
        let bond_rotation = springs.map_or((0.0, 0.0), |p| (p.bending_nm, p.twisting_nm));
        let viscous = if effect_set.viscous {
            ViscousTable::new(
                material.damping_ratio,
                m_eff,
                (contact.normal_stiffness_n_m, contact.shear_stiffness_n_m),
                bond_k,
                bond_rotation,
                inertia / 2.0,
            )
        } else {
            ViscousTable::default()
        };
        // Viscous state: contact spring on, and the bond's springs if it has any.
        let stiffest = if springs.is_some() { 3 } else { 1 };
        let springs = BondSprings {
            normal_n_m: contact.normal_stiffness_n_m + bond_k.0,
            shear_n_m: contact.shear_stiffness_n_m + bond_k.1,
            bending_nm: bond_rotation.0,
            twisting_nm: bond_rotation.1,
            normal_damping_n_s_m: viscous.normal_n_s_m[stiffest],
            shear_damping_n_s_m: viscous.shear_n_s_m[stiffest],
            bending_damping_nm_s: viscous.bending_nm_s,
            twisting_damping_nm_s: viscous.twisting_nm_s,
        };
        let bound = critical_time_step(&lattice, &springs, mass, inertia, effect_set.rotation);
        let dt = material.safety_factor * bound.critical_s;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(DemError::Geometry(format!(
                "no finite time step for material {} (critical {} s)",
                material.name, bound.critical_s
            )));
        }
        let params = KernelParams {
            radius_m: r,
            time_step_s: dt,
            contact,
            viscous,
            local_damping: material.local_damping,
            bond,
            dims: lattice.dims,
        };
        let n = lattice.particle_count;
        let threads = threads.max(1);
        let particles = Particles::new(n, mass, inertia);
        let bonds = Bonds::new(&lattice, bond.bonds());
        let intact = bonds.intact_count();
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| DemError::Usage(format!("cannot start {threads} threads: {e}")))?,
            )
        } else {
            None
        };
        // A rigid rotation costs no energy with spins, or with nothing that
        // carries shear (see `rigid_body`).
        let shear_free =
            !bond.bonds() && (contact.friction == 0.0 || contact.shear_stiffness_n_m == 0.0);
        let hold_rotation = effect_set.rotation || shear_free;
        let mut effects = Effects::default();
        effects.contacts.enabled = true;
        effects.integration.enabled = true;
        effects.friction.enabled = material.friction > 0.0;
        let bond_effect = bond.effect().and_then(|name| effects.bond_law_index(name));
        if let Some(i) = bond_effect {
            effects.bond_laws[i].1.enabled = true;
        }
        effects.viscous_damping.enabled = effect_set.viscous;
        effects.local_damping.enabled = effect_set.local;
        effects.rotation.enabled = effect_set.rotation;
        effects.snapshots.enabled = material.snapshot_every_frames > 0 || material.snapshot_last;
        Ok(Self {
            breaks: Vec::with_capacity(lattice.bond_count()),
            hold: RigidBodyHold::new(&lattice, hold_rotation, mass, inertia),
            scratch: Scratch::new(&lattice, threads),
            lattice,
            material,
            params,
            effect_set,
            particles,
            bonds,
            effects,
            mass_kg: mass,
            inertia_kg_m2: inertia,
            time_step_bound: bound,
            mean_external_force_n: 0.0,
            intact_bonds: intact,
            bond_effect,
            threads,
            pool,
        })
    }

    /// Override the time step (tests of the stability bound).
    pub fn set_time_step(&mut self, dt_s: f64) {
        self.params.time_step_s = dt_s;
    }

    pub fn time_step_s(&self) -> f64 {
        self.params.time_step_s
    }

    /// Recompute the mean external force after the forces changed.
    pub fn external_forces_changed(&mut self) {
        let n = self.particles.len().max(1) as f64;
        self.mean_external_force_n = self
            .particles
            .external_force_n
            .iter()
            .map(|&f| norm(f))
            .sum::<f64>()
            / n;
    }

    /// One explicit step (see [`kernel`]); this step's breaks are left in
    /// `self.breaks`.
    pub fn step(&mut self) -> StepSums {
        self.step_with(true)
    }

    /// One step; `measure` = also compute the sums of the convergence
    /// measure (a relaxation that checks every k-th step skips them between).
    pub fn step_with(&mut self, measure: bool) -> StepSums {
        let fx = self.effect_set;
        let Self {
            params,
            particles,
            bonds,
            scratch,
            effects,
            pool,
            hold,
            ..
        } = self;
        let sw = Stopwatch::start();
        match pool {
            Some(pool) => {
                pool.install(|| kernel::step(params, fx, particles, bonds, scratch, measure))
            }
            None => kernel::step(params, fx, particles, bonds, scratch, measure),
        }
        hold.after_step(particles, fx.rotation);
        sw.stop_into(&mut effects.contacts);
        self.breaks.clear();
        let sums = kernel::reduce(&self.scratch, &self.lattice, &mut self.breaks);
        let nb = self.lattice.bond_count() as u64;
        let np = self.lattice.particle_count as u64;
        let e = &mut self.effects;
        e.contacts.work += nb;
        e.friction.work += sums.friction_work;
        if let Some(i) = self.bond_effect {
            e.bond_laws[i].1.work += self.intact_bonds;
        }
        if fx.viscous {
            e.viscous_damping.work += nb;
        }
        e.integration.work += np;
        if fx.rotation {
            e.rotation.work += np;
        }
        if fx.local {
            e.local_damping.work += np;
        }
        self.intact_bonds -= sums.breaks;
        sums
    }

    /// The convergence measure of a step's sums (see [`unbalanced_ratio`]).
    pub fn ratio(&self, sums: &StepSums) -> f64 {
        unbalanced_ratio(
            self.hold.unsupported_force_sum_n(&self.particles),
            self.lattice.particle_count,
            sums.interaction_force_n,
            self.lattice.bond_count(),
            self.mean_external_force_n,
        )
    }

    /// Translational + rotational kinetic energy \[J\] (half-step velocities).
    pub fn kinetic_energy_j(&self) -> f64 {
        let p = &self.particles;
        let mut e = 0.0;
        for i in 0..p.len() {
            if p.inverse_mass_kg[i] > 0.0 {
                e += 0.5 * dot(p.velocity_m_s[i], p.velocity_m_s[i]) / p.inverse_mass_kg[i];
            }
            if self.effect_set.rotation && p.inverse_inertia[i] > 0.0 {
                let w = p.angular_velocity_rad_s[i];
                e += 0.5 * dot(w, w) / p.inverse_inertia[i];
            }
        }
        e
    }

    /// Largest particle displacement since the start \[m\].
    pub fn max_displacement_m(&self) -> f64 {
        self.farthest_particle().1
    }

    /// The particle farthest from its site and its distance \[m\] (the
    /// first of equals; `(0, 0)` without particles).
    pub fn farthest_particle(&self) -> (usize, f64) {
        self.particles
            .displacement_m
            .iter()
            .map(|&u| norm(u))
            .enumerate()
            .fold(
                (0, 0.0),
                |best, (p, u)| if u > best.1 { (p, u) } else { best },
            )
    }

    /// Current centre of particle `p`.
    pub fn position_m(&self, p: usize) -> V3 {
        add(self.lattice.position_m(p), self.particles.displacement_m[p])
    }

    /// Unit normal and overlap `2R − |d|` (positive = compressed) of the
    /// pair in slot `p` of direction `d` at displacements `displacement_m`.
    fn pair_geometry(&self, d: usize, p: usize, displacement_m: &[V3]) -> (V3, f64) {
        let q = p + self.lattice.strides[d];
        let du = sub(displacement_m[q], displacement_m[p]);
        let two_r = 2.0 * self.lattice.radius_m;
        let mut dv = du;
        dv[d] += two_r;
        let len = norm(dv);
        // 2R − |d| without cancellation: (4R²−|d|²)/(|d|+2R).
        let overlap = -(2.0 * two_r * du[d] + dot(du, du)) / (len + two_r);
        let n = if len > 0.0 {
            scale(dv, 1.0 / len)
        } else {
            AXES[d]
        };
        (n, overlap)
    }

    /// Elastic force of the pair in slot `p` of direction `d` (contact +
    /// bond, no dashpots) on its upper particle: the normal component
    /// (positive = compression) and the shear magnitude.
    pub fn bond_force_components(&self, d: usize, p: usize) -> (f64, f64) {
        let b = &self.bonds.dirs[d];
        if !b.exists[p] {
            return (0.0, 0.0);
        }
        let (_, overlap) = self.pair_geometry(d, p, &self.particles.displacement_m);
        let bonded = b.intact[p];
        let mut f_n = 0.0;
        let bond = &self.params.bond;
        let contact_active = overlap > 0.0 || (bonded && bond.grips_contact());
        if contact_active {
            f_n += self.params.contact.normal_stiffness_n_m * overlap;
        }
        if bonded && let Some(springs) = bond.springs() {
            f_n += springs.normal_n_m * overlap;
        }
        let shear = norm(add(b.contact_shear_n[p], b.bond_shear_n[p]));
        (f_n, shear)
    }

    /// The force and moment the intact bond of slot `p` of direction `d`
    /// carries with its own springs, with the normal it acts along (`None`
    /// without one, or for a law without springs of its own).
    pub fn bond_load(&self, d: usize, p: usize) -> Option<(BondLoad, V3)> {
        let b = &self.bonds.dirs[d];
        let springs: Springs = self.params.bond.springs()?;
        if !b.exists[p] || !b.intact[p] {
            return None;
        }
        let (n, overlap) = self.pair_geometry(d, p, &self.particles.displacement_m);
        let load = BondLoad {
            normal_n: springs.normal_n_m * overlap,
            shear_n: b.bond_shear_n[p],
            moment_nm: b.bond_moment_nm[p],
        };
        Some((load, n))
    }

    /// What the bond of slot `p` of direction `d` carried when it was made
    /// and does not count toward its strength (zero for bonds made unloaded).
    pub fn locked_load(&self, d: usize, p: usize) -> BondLoad {
        let b = &self.bonds.dirs[d];
        BondLoad {
            normal_n: b.locked_normal_n[p],
            shear_n: b.locked_shear_n[p],
            moment_nm: b.locked_moment_nm[p],
        }
    }

    /// Makes every intact parallel bond stress-free in the current state:
    /// `load(d, p)` is what it carries now, which stays locked in (see
    /// [`crate::bond_creation`]).
    pub fn lock_in_bond_loads(&mut self, load: impl Fn(&Dem, usize, usize) -> Option<BondLoad>) {
        for (d, p) in self.lattice.slots() {
            let l = load(self, d, p).unwrap_or_default();
            let b = &mut self.bonds.dirs[d];
            b.locked_normal_n[p] = l.normal_n;
            b.locked_shear_n[p] = l.shear_n;
            b.locked_moment_nm[p] = l.moment_nm;
        }
        self.bonds.locked_in = true;
    }

    /// Runs `f` with bonds that cannot break (their strengths infinite).
    pub fn with_unbreakable_bonds<T>(&mut self, f: impl FnOnce(&mut Dem) -> T) -> T {
        let strong = self.params.bond;
        self.params.bond = strong.unbreakable();
        let out = f(self);
        self.params.bond = strong;
        out
    }

    /// Elastic energy \[J\] stored in every contact and bond, with the
    /// overlaps taken at `displacement_m` and the shear forces and moments
    /// the slots hold (the kernel's incremental state after the step whose
    /// forces were evaluated at those displacements).
    pub fn elastic_energy_j(&self, displacement_m: &[V3]) -> f64 {
        self.params.bond.with(ElasticEnergy {
            dem: self,
            displacement_m,
        })
    }

    /// Work \[J\] of the current external forces over `displacement_m`
    /// (dead loads: `Σ F_p · u_p`).
    pub fn load_work_j(&self, displacement_m: &[V3]) -> f64 {
        self.particles
            .external_force_n
            .iter()
            .zip(displacement_m)
            .map(|(&f, &u)| dot(f, u))
            .sum()
    }

    pub fn kernel_threads(&self) -> usize {
        self.threads
    }

    /// Lets the kernel evaluate parallel-bond slots four at a time where the
    /// CPU has AVX2 (the default) or not. Both give bit-identical results;
    /// the switch exists to test exactly that.
    pub fn set_simd(&mut self, on: bool) {
        self.scratch.simd = on;
    }
}

/// [`Dem::elastic_energy_j`] for one bond law.
struct ElasticEnergy<'a> {
    dem: &'a Dem,
    displacement_m: &'a [V3],
}

impl WithLaw for ElasticEnergy<'_> {
    type Out = f64;
    fn run<B: BondLaw>(self, law: &B) -> f64 {
        let dem = self.dem;
        let mut e = 0.0;
        for (d, p) in dem.lattice.slots() {
            let b = &dem.bonds.dirs[d];
            let (n, overlap) = dem.pair_geometry(d, p, self.displacement_m);
            let bonded = b.intact[p];
            if overlap > 0.0 || (bonded && B::GRIPS_CONTACT) {
                e += dem.params.contact.energy_j(overlap, b.contact_shear_n[p]);
            }
            if bonded && B::ADDS_SPRINGS {
                e += law.energy_j(overlap, b.bond_shear_n[p], b.bond_moment_nm[p], n);
            }
        }
        e
    }
}
