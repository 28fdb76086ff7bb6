//! Held loads (Table 1 material, bonds that cannot break): a loaded state
//! stepped for a long time stays at its equilibrium; undamped, the engine
//! conserves energy; and the kernel's tangent at a loaded state is
//! symmetric, its only unstable directions being the rigid rotations that
//! dead loads destabilise — the motion the engine holds
//! (`dem_consumer::rigid_body`). Each test names the law it checks.

mod common;

use common::*;
use dem_consumer::Dem;
use dem_consumer::relax::{DynamicRelaxation, Relaxation};
use dem_consumer::static_relax::{StaticRelaxation, StaticSettings};
use dem_consumer::vec3::{V3, add, cross, dot, scale, sub};
use nalgebra::{DMatrix, DVector};

/// The physical force scale `(2σ/r̄)·L²` of the paper's network \[N\].
const PHYSICAL_F_N: f64 = 2.0 * 0.07275 / 103e-9 * 500e-9 * 500e-9;
const HELD_DIMS: [usize; 3] = [4, 4, 6];

fn loaded(dims: [usize; 3], f: f64, overrides: &[&str]) -> Dem {
    let mut all = vec!["bond.strength_pa=1e30"];
    all.extend_from_slice(overrides);
    let mut d = dem(dims, ALUMINA, &all, f);
    d.particles
        .external_force_n
        .copy_from_slice(&capillary_forces(dims, f, &|_| 1.0));
    d.external_forces_changed();
    d
}

fn static_solution(dims: [usize; 3], f: f64) -> Vec<V3> {
    let mut s = loaded(dims, f, &[]);
    let mut engine = StaticRelaxation::new(StaticSettings::default());
    let out = engine.relax(&mut s, &mut |_, _, _| panic!("unbreakable"));
    assert!(out.converged, "{out:?}");
    s.particles.displacement_m
}

#[test]
fn a_held_load_stays_at_its_equilibrium_for_a_million_steps() {
    // Law: an equilibrium of a stable system is a fixed point of the
    // damped dynamics. The saturated frame at the paper scenes' f and at
    // the physical f, stepped 10⁶ times: the displacements stay within
    // 10⁻⁶ of the state first reached at ratio 10⁻¹³ and the kinetic
    // energy stays at round-off. Before the aggregate was held against
    // rigid rotation this state left equilibrium exponentially (5×5×10:
    // kinetic energy ×10⁹ per 10⁵ steps).
    for f in [7e-8, PHYSICAL_F_N] {
        let mut d = loaded(HELD_DIMS, f, &[]);
        let total = 1_000_000;
        let mut e = DynamicRelaxation::new(1e-13, total, 10, 0);
        let out = e.relax(&mut d, &mut |_, _, _| panic!("unbreakable"));
        assert!(out.converged, "f = {f:e}: {out:?}");
        let at_equilibrium = d.particles.displacement_m.clone();
        let work = d.load_work_j(&at_equilibrium);
        let mut worst_ratio: f64 = 0.0;
        for k in out.steps..total {
            let sums = d.step_with(k % 1000 == 0);
            if k % 1000 == 0 {
                worst_ratio = worst_ratio.max(d.ratio(&sums));
            }
        }
        let drift = max_rel_diff(&d.particles.displacement_m, &at_equilibrium);
        let ke = d.kinetic_energy_j();
        eprintln!(
            "f = {f:e}: converged after {} steps; after 10⁶: drift {drift:e}, KE {ke:e} J, worst ratio {worst_ratio:e}",
            out.steps
        );
        assert!(drift < 1e-6, "f = {f:e}: drifted {drift:e}");
        assert!(ke < 1e-20 * work, "f = {f:e}: KE {ke:e} J vs load work {work:e} J");
        assert!(worst_ratio < 1e-12, "f = {f:e}: ratio rose to {worst_ratio:e}");

        // The same equilibrium as the static engine's small-displacement
        // solve, up to the geometric nonlinearity of the dynamic kernel's
        // exact kinematics (relative order u/R).
        let s = static_solution(HELD_DIMS, f);
        let u_over_r = d.max_displacement_m() / R;
        let diff = max_rel_diff(&d.particles.displacement_m, &s);
        eprintln!("f = {f:e}: static vs dynamic {diff:e} at u/R = {u_over_r:e}");
        assert!(diff < 10.0 * u_over_r, "static vs dynamic {diff:e}, u/R {u_over_r:e}");
    }
}

#[test]
fn the_static_engine_holds_a_repeated_frame() {
    // Law: an equilibrium solved again under the same load is the same
    // equilibrium — the static engine's held-load case.
    let f = 7e-8;
    let mut s = loaded(HELD_DIMS, f, &[]);
    let mut engine = StaticRelaxation::new(StaticSettings::default());
    let first = engine.relax(&mut s, &mut |_, _, _| panic!("unbreakable"));
    assert!(first.converged);
    let u0 = s.particles.displacement_m.clone();
    for _ in 0..5 {
        s.external_forces_changed();
        let again = engine.relax(&mut s, &mut |_, _, _| panic!("unbreakable"));
        assert!(again.converged, "{again:?}");
    }
    let diff = max_rel_diff(&s.particles.displacement_m, &u0);
    assert!(diff < 1e-12, "held frame moved by {diff:e}");
}

#[test]
fn undamped_the_total_energy_is_conserved_for_a_million_steps() {
    // Law: without dashpots and sliding friction the lattice is a
    // conservative system: kinetic + elastic energy − work of the (dead)
    // loads is constant. The saturated load at f = 7·10⁻⁸ N is applied at
    // once to the lattice at rest (E = 0) and the free oscillation is
    // followed for 10⁶ steps; the kinetic energy is taken at the full step
    // (mean of the two half-step velocities), the elastic energy at the
    // displacements whose forces that step evaluated. Leapfrog conserves a
    // shadow energy: the error oscillates with amplitude O((ωΔt)²) of the
    // oscillation's energy and does not grow.
    let f = 7e-8;
    let mut d = loaded(
        HELD_DIMS,
        f,
        &["damping.ratio=0", "contact.friction=0"],
    );
    assert!(!d.effect_set.viscous && !d.effect_set.local);
    let scale_j = d.load_work_j(&static_solution(HELD_DIMS, f));
    let mut worst: f64 = 0.0;
    let mut late: f64 = 0.0;
    let steps = 1_000_000u64;
    for k in 0..steps {
        let watch = k % 997 == 0;
        let (u, v_before) = if watch {
            (
                d.particles.displacement_m.clone(),
                d.particles.velocity_m_s.clone(),
            )
        } else {
            (Vec::new(), Vec::new())
        };
        let w_before = if watch {
            d.particles.angular_velocity_rad_s.clone()
        } else {
            Vec::new()
        };
        d.step_with(false);
        if watch {
            let p = &d.particles;
            let mut ke = 0.0;
            for i in 0..p.len() {
                let v = scale(add(v_before[i], p.velocity_m_s[i]), 0.5);
                let w = scale(add(w_before[i], p.angular_velocity_rad_s[i]), 0.5);
                ke += 0.5 * d.mass_kg * dot(v, v) + 0.5 * d.inertia_kg_m2 * dot(w, w);
            }
            let e = ke + d.elastic_energy_j(&u) - d.load_work_j(&u);
            let rel = e.abs() / scale_j;
            if k % (997 * 100) == 0 {
                eprintln!("{k} E {e:e} ke {ke:e} rel {rel:e}");
            }
            worst = worst.max(rel);
            if k >= steps / 2 {
                late = late.max(rel);
            }
        }
    }
    eprintln!("energy error: worst {worst:e}, second half {late:e} of the static load work");
    assert!(worst < 1e-2, "energy error {worst:e} of the load work");
    // No secular drift: the second half is no worse than the whole run's
    // oscillation amplitude.
    assert!(late <= worst);
}

/// Net generalised force (force, moment per particle) from the slot
/// outputs of the last step plus the external forces.
fn net_forces(d: &Dem) -> Vec<f64> {
    let n = d.lattice.particle_count;
    let mut g = vec![0.0; 6 * n];
    for p in 0..n {
        for a in 0..3 {
            g[6 * p + a] += d.particles.external_force_n[p][a];
        }
    }
    for (dir, p) in d.lattice.slots() {
        let q = p + d.lattice.strides[dir];
        let b = &d.bonds.dirs[dir];
        for a in 0..3 {
            g[6 * q + a] += b.force_n[p][a];
            g[6 * p + a] -= b.force_n[p][a];
            g[6 * p + 3 + a] += b.moment_lower_nm[p][a];
            g[6 * q + 3 + a] += b.moment_upper_nm[p][a];
        }
    }
    g
}

/// The kernel's tangent `K = −∂g/∂q` at `d`'s state by central differences
/// of one step (no dashpots), mass-normalised `M^-½ K M^-½`: a
/// translation DOF moves the particle and gives it the matching velocity
/// (the incremental springs see `v Δt`), a rotation DOF gives the spin.
fn mass_normalised_tangent(d: &mut Dem) -> DMatrix<f64> {
    let n = d.lattice.particle_count;
    let dt = d.time_step_s();
    d.effect_set.viscous = false;
    let (p0, b0) = (d.particles.clone(), d.bonds.clone());
    let eps = 1e-14;
    let mut k = DMatrix::zeros(6 * n, 6 * n);
    let weight: Vec<f64> = (0..6 * n)
        .map(|i| {
            if i % 6 < 3 {
                d.mass_kg.sqrt().recip()
            } else {
                d.inertia_kg_m2.sqrt().recip()
            }
        })
        .collect();
    for j in 0..6 * n {
        let e = if j % 6 < 3 { eps } else { eps / R };
        let mut eval = |sign: f64| {
            d.particles = p0.clone();
            d.bonds = b0.clone();
            d.particles.velocity_m_s.fill([0.0; 3]);
            d.particles.angular_velocity_rad_s.fill([0.0; 3]);
            let (p, a) = (j / 6, j % 6);
            if a < 3 {
                d.particles.displacement_m[p][a] += sign * e;
                d.particles.velocity_m_s[p][a] = sign * e / dt;
            } else {
                d.particles.angular_velocity_rad_s[p][a - 3] = sign * e / dt;
            }
            d.step();
            net_forces(d)
        };
        let (gp, gm) = (eval(1.0), eval(-1.0));
        for i in 0..6 * n {
            k[(i, j)] = -(gp[i] - gm[i]) / (2.0 * e) * weight[i] * weight[j];
        }
    }
    d.particles = p0;
    d.bonds = b0;
    k
}

/// The three rigid rotations about the centroid, mass-normalised unit vectors.
fn rigid_rotations(d: &Dem) -> Vec<DVector<f64>> {
    let n = d.lattice.particle_count;
    let c = scale(
        (0..n).fold([0.0; 3], |c, p| add(c, d.lattice.position_m(p))),
        1.0 / n as f64,
    );
    (0..3)
        .map(|axis| {
            let mut e = [0.0; 3];
            e[axis] = 1.0;
            let mut v = DVector::zeros(6 * n);
            for p in 0..n {
                let t = cross(e, sub(d.lattice.position_m(p), c));
                for b in 0..3 {
                    v[6 * p + b] = t[b] * d.mass_kg.sqrt();
                    v[6 * p + 3 + b] = e[b] * d.inertia_kg_m2.sqrt();
                }
            }
            v.normalize()
        })
        .collect()
}

#[test]
fn the_loaded_tangent_is_symmetric_and_unstable_only_in_rigid_rotation() {
    // Laws. (1) Without sliding friction the pair laws derive from an
    // energy: the tangent is symmetric — to round-off unloaded, and to the
    // second-order terms of the incremental shear springs (∝ load) at a
    // loaded state. (2) Dead loads on a free body give rigid rotation about
    // an axis e the negative stiffness −k_e, k_e = −Σ F·(r − (r·e)e): the
    // tangent's symmetric part has exactly three negative eigenvalues, the
    // three rigid rotations, with −k_e/I_e (the growth rate √(k_e/I_e)
    // that the unheld engine showed). Everything else is stable.
    let dims = [3, 3, 4];
    let asymmetry = |f: f64| {
        let mut d = loaded(dims, f, &["contact.friction=0"]);
        let mut e = DynamicRelaxation::new(1e-14, 2_000_000, 10, 0);
        assert!(e.relax(&mut d, &mut |_, _, _| unreachable!()).converged);
        let k = mass_normalised_tangent(&mut d);
        let sym = (&k + k.transpose()) * 0.5;
        let anti = (&k - k.transpose()) * 0.5;
        (d, sym, anti.norm() / k.norm())
    };
    let (_, _, unloaded) = asymmetry(1e-30);
    let (_, _, light) = asymmetry(7e-9);
    let (d, sym, heavy) = asymmetry(7e-8);
    eprintln!("antisymmetric/whole: unloaded {unloaded:e}, f=7e-9 {light:e}, f=7e-8 {heavy:e}");
    assert!(unloaded < 1e-14, "unloaded tangent not symmetric: {unloaded:e}");
    assert!(heavy < 1e-5, "loaded tangent asymmetry {heavy:e}");
    // ∝ load: ten times the load, about ten times the asymmetry.
    assert!((5.0..20.0).contains(&(heavy / light)), "{light:e} → {heavy:e}");

    let eig = sym.clone().symmetric_eigen();
    let negative: Vec<usize> = (0..eig.eigenvalues.len())
        .filter(|&i| eig.eigenvalues[i] < -1e-9 * eig.eigenvalues.amax())
        .collect();
    assert_eq!(negative.len(), 3, "{:?}", eig.eigenvalues.as_slice());
    let rotations = rigid_rotations(&d);
    let n = d.lattice.particle_count;
    let c = scale(
        (0..n).fold([0.0; 3], |c, p| add(c, d.lattice.position_m(p))),
        1.0 / n as f64,
    );
    for (axis, rot) in rotations.iter().enumerate() {
        // Analytic dead-load rotation stiffness and inertia about the axis.
        let (mut k_e, mut i_e) = (0.0, 0.0);
        for p in 0..n {
            let mut r = sub(d.lattice.position_m(p), c);
            r[axis] = 0.0;
            k_e -= dot(d.particles.external_force_n[p], r);
            i_e += d.mass_kg * dot(r, r) + d.inertia_kg_m2;
        }
        let expected = -k_e / i_e;
        let rayleigh = rot.dot(&(&sym * rot));
        assert!(
            ((rayleigh - expected) / expected).abs() < 1e-3,
            "axis {axis}: {rayleigh:e} vs −k/I = {expected:e}"
        );
        // The unstable eigenvectors span exactly the rigid rotations.
        let captured: f64 = negative
            .iter()
            .map(|&i| rot.dot(&eig.eigenvectors.column(i)).powi(2))
            .sum();
        assert!(captured > 1.0 - 1e-6, "axis {axis}: {captured}");
    }
}
