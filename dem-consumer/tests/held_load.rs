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
use dem_consumer::vec3::{add, cross, dot, scale, sub};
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

/// [`loaded`], relaxed by the dynamic engine to `tolerance` within
/// `max_steps` (it must converge, and nothing may break); the steps taken.
fn relaxed(
    dims: [usize; 3],
    f: f64,
    overrides: &[&str],
    tolerance: f64,
    max_steps: u64,
) -> (Dem, u64) {
    let mut d = loaded(dims, f, overrides);
    let mut e = DynamicRelaxation::new(tolerance, max_steps, 10, 0);
    let out = e.relax(&mut d, &mut |id, _, _| {
        panic!("unbreakable bond {id} broke")
    });
    assert!(out.converged, "f = {f:e}: {out:?}");
    (d, out.steps)
}

/// Mean reference position of the lattice \[m\].
fn centroid(d: &Dem) -> [f64; 3] {
    let n = d.lattice.particle_count;
    scale(
        (0..n).fold([0.0; 3], |c, p| add(c, d.lattice.position_m(p))),
        1.0 / n as f64,
    )
}

#[test]
fn a_held_load_stays_at_its_equilibrium_for_a_million_steps() {
    // Law: an equilibrium of a stable system is a fixed point of the
    // damped dynamics. The saturated frame at the paper scenes' f and at
    // the physical f, stepped 10⁶ times: the displacements stay within
    // 10⁻⁶ of the state first reached at ratio 10⁻¹³ and the kinetic
    // energy stays at round-off. Before the aggregate was held against
    // rigid rotation this state left equilibrium exponentially (5×5×10:
    // kinetic energy ×10⁹ per 10⁵ steps), and before the bonds' rotational
    // dashpots a 4×4×6 lattice kept ringing at a ratio of 10⁻⁸.
    for f in [7e-8, PHYSICAL_F_N] {
        let total = 1_000_000;
        let (mut d, steps) = relaxed(HELD_DIMS, f, &[], 1e-13, total);
        let at_equilibrium = d.particles.displacement_m.clone();
        let work = d.load_work_j(&at_equilibrium);
        let mut worst_ratio: f64 = 0.0;
        for k in steps..total {
            let sums = d.step_with(k % 1000 == 0);
            if k % 1000 == 0 {
                worst_ratio = worst_ratio.max(d.ratio(&sums));
            }
        }
        let drift = max_rel_diff(&d.particles.displacement_m, &at_equilibrium);
        let ke = d.kinetic_energy_j();
        eprintln!(
            "f = {f:e}: converged after {} steps; after 10⁶: drift {drift:e}, KE {ke:e} J, worst ratio {worst_ratio:e}",
            steps
        );
        assert!(drift < 1e-6, "f = {f:e}: drifted {drift:e}");
        assert!(
            ke < 1e-20 * work,
            "f = {f:e}: KE {ke:e} J vs load work {work:e} J"
        );
        assert!(
            worst_ratio < 1e-12,
            "f = {f:e}: ratio rose to {worst_ratio:e}"
        );
    }
}

#[test]
fn the_held_frictionless_equilibrium_is_the_static_one() {
    // Law: both engines solve the same statics. Without friction the
    // equilibrium is path independent, so the dynamic engine held at the
    // paper scenes' f equals the static engine's small-displacement solve
    // up to the dynamic kernel's exact kinematics (relative order u/R).
    // (With friction a contact's shear history starts when it closes,
    // which a static solve cannot know; the two then differ by a few %.)
    let f = 7e-8;
    let (d, _) = relaxed(HELD_DIMS, f, &["contact.friction=0"], 1e-13, 1_000_000);
    let mut s = loaded(HELD_DIMS, f, &["contact.friction=0"]);
    let mut engine = StaticRelaxation::new(StaticSettings::default());
    assert!(
        engine
            .relax(&mut s, &mut |_, _, _| unreachable!())
            .converged
    );
    let u_over_r = d.max_displacement_m() / R;
    let diff = max_rel_diff(&d.particles.displacement_m, &s.particles.displacement_m);
    eprintln!("static vs dynamic {diff:e} at u/R = {u_over_r:e}");
    assert!(
        diff < 10.0 * u_over_r,
        "static vs dynamic {diff:e}, u/R {u_over_r:e}"
    );
}

#[test]
fn an_uneven_frame_converges_with_the_support_taking_the_dead_loads_moment() {
    // Law: moment balance of the held aggregate. The capillary forces are
    // dead vectors with zero moment in the reference configuration; in
    // the deformed one an uneven frame's moment Σ u_p × F_p is not zero,
    // and the support (which holds the rigid rotation) must supply it.
    // At the converged state the particles' net forces are that reaction:
    // their moment Σ r_p × F_net,p equals Σ u_p × F_p, and with it
    // removed the ratio reaches 10⁻¹³. Frictionless they agree to 2 %,
    // not to u/R: the bonds' incremental shear springs are not turned with
    // the pair, so the internal forces' moment is not exactly zero; with
    // friction the contacts' shear springs add to that (46 %), and only
    // the convergence is checked.
    // Before the measure took the reaction out, this frame stalled at a
    // ratio of 10⁻⁷ with the particles at rest, with and without friction.
    let f = 7e-8;
    for over in [&["contact.friction=0"][..], &[]] {
        let mut d = loaded(HELD_DIMS, f, over);
        d.particles
            .external_force_n
            .copy_from_slice(&capillary_forces(HELD_DIMS, f, &|face| {
                0.5 + 0.5 * face_hash(face)
            }));
        d.external_forces_changed();
        let out = DynamicRelaxation::new(1e-13, 1_000_000, 10, 0)
            .relax(&mut d, &mut |_, _, _| panic!("unbreakable"));
        assert!(out.converged, "{over:?}: {out:?}");
        d.step_with(true);
        let c = centroid(&d);
        let (mut reaction, mut dead) = ([0.0; 3], [0.0; 3]);
        for p in 0..d.lattice.particle_count {
            let r = sub(d.lattice.position_m(p), c);
            let u = d.particles.displacement_m[p];
            reaction = add(reaction, cross(r, d.particles.net_force_n[p]));
            dead = add(dead, cross(u, d.particles.external_force_n[p]));
        }
        let size = dot(dead, dead).sqrt();
        let miss = dot(sub(reaction, dead), sub(reaction, dead)).sqrt();
        eprintln!(
            "{over:?}: {} steps; dead-load moment {size:e} N m, support − dead {miss:e}",
            out.steps
        );
        if !over.is_empty() {
            assert!(miss < 0.05 * size, "{over:?}: {miss:e} vs {size:e}");
        }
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
    // Re-solved from its own answer: the same state to the solver's
    // tolerance (PCG stops at 10⁻¹⁰ of the load, far below 10⁻⁶).
    let diff = max_rel_diff(&s.particles.displacement_m, &u0);
    assert!(diff < 1e-9, "held frame moved by {diff:e}");
}

#[test]
fn undamped_the_total_energy_is_conserved_for_a_million_steps() {
    // Law: without dashpots and sliding friction the lattice is a
    // conservative system: kinetic + elastic energy − work of the (dead)
    // loads is constant. The loaded equilibrium at f = 7·10⁻⁸ N (every
    // contact closed) is given a deterministic velocity pattern and
    // followed undamped for 10⁶ steps; the kinetic energy is taken at the
    // full step (mean of the two half-step velocities), the elastic energy
    // at the displacements whose forces that step evaluated. Leapfrog
    // conserves a shadow energy: the error oscillates with an amplitude of
    // O((ωΔt)²) of the oscillation's energy and does not grow.
    let f = 7e-8;
    let (mut d, _) = relaxed(HELD_DIMS, f, &["contact.friction=0"], 1e-13, 1_000_000);
    d.effect_set.viscous = false;
    let amplitude = 1e-5; // m/s; the oscillation stays ~10⁻⁴ of the static deformation
    for (p, v) in d.particles.velocity_m_s.iter_mut().enumerate() {
        *v = [
            amplitude * ((p * 7 % 5) as f64 - 2.0),
            amplitude * ((p * 3 % 7) as f64 - 3.0),
            amplitude * ((p * 5 % 3) as f64 - 1.0),
        ];
    }
    for (p, w) in d.particles.angular_velocity_rad_s.iter_mut().enumerate() {
        *w = [0.0, 0.0, amplitude / R * ((p % 3) as f64 - 1.0)];
    }
    let steps = 1_000_000u64;
    let mut e0 = None;
    let mut oscillation_j = 0.0;
    let (mut early, mut late): (f64, f64) = (0.0, 0.0);
    for k in 0..steps {
        let watch = k % 997 == 0;
        let saved = watch.then(|| {
            (
                d.particles.displacement_m.clone(),
                d.particles.velocity_m_s.clone(),
                d.particles.angular_velocity_rad_s.clone(),
            )
        });
        d.step_with(false);
        if let Some((u, v_before, w_before)) = saved {
            let p = &d.particles;
            let mut ke = 0.0;
            for i in 0..p.len() {
                let v = scale(add(v_before[i], p.velocity_m_s[i]), 0.5);
                let w = scale(add(w_before[i], p.angular_velocity_rad_s[i]), 0.5);
                ke += 0.5 * d.mass_kg * dot(v, v) + 0.5 * d.inertia_kg_m2 * dot(w, w);
            }
            let total = ke + d.elastic_energy_j(&u) - d.load_work_j(&u);
            let &mut e0 = e0.get_or_insert(total);
            if k == 0 {
                oscillation_j = ke;
            }
            let err = (total - e0).abs();
            if k < steps / 2 {
                early = early.max(err);
            } else {
                late = late.max(err);
            }
        }
    }
    let (early, late) = (early / oscillation_j, late / oscillation_j);
    eprintln!("energy error / oscillation energy: first half {early:e}, second half {late:e}");
    assert!(
        early < 0.1 && late < 0.1,
        "energy error {early:e} / {late:e}"
    );
    // No secular drift.
    assert!(late < 2.0 * early, "energy drifts: {early:e} → {late:e}");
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
    let c = centroid(d);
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
        let (mut d, _) = relaxed(dims, f, &["contact.friction=0"], 1e-14, 2_000_000);
        let k = mass_normalised_tangent(&mut d);
        let sym = (&k + k.transpose()) * 0.5;
        let anti = (&k - k.transpose()) * 0.5;
        (d, sym, anti.norm() / k.norm())
    };
    let (_, _, unloaded) = asymmetry(1e-30);
    let (_, _, physical) = asymmetry(PHYSICAL_F_N);
    let (d, sym, paper) = asymmetry(7e-8);
    eprintln!(
        "antisymmetric/whole: unloaded {unloaded:e}, f = 7e-8 {paper:e}, physical f {physical:e}"
    );
    assert!(
        unloaded < 1e-14,
        "unloaded tangent not symmetric: {unloaded:e}"
    );
    // Loaded: the incremental shear springs' second-order terms, of the
    // order of the load over the contact stiffness times 2R (≈ 10⁻⁸–10⁻⁷).
    for a in [paper, physical] {
        assert!(a < 1e-6, "loaded tangent asymmetry {a:e}");
    }

    let eig = sym.clone().symmetric_eigen();
    let negative: Vec<usize> = (0..eig.eigenvalues.len())
        .filter(|&i| eig.eigenvalues[i] < -1e-9 * eig.eigenvalues.amax())
        .collect();
    assert_eq!(negative.len(), 3, "{:?}", eig.eigenvalues.as_slice());
    let rotations = rigid_rotations(&d);
    let n = d.lattice.particle_count;
    let c = centroid(&d);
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
        assert!(captured > 1.0 - 1e-4, "axis {axis}: {captured}");
    }
}
