//! The dynamic engine's load ramp (`relaxation.load_ramp_steps`): each
//! frame's forces blended in from the previous frame's. Each test names
//! the law it checks.

mod common;

use common::*;
use dem_consumer::Dem;
use dem_consumer::relax::{DynamicRelaxation, Relaxation};
use dem_consumer::vec3::{V3, sub};

/// Relaxes `dem` under its current external forces; returns the number of
/// bonds broken and whether the frame converged.
fn relax(dem: &mut Dem, engine: &mut DynamicRelaxation) -> (u32, bool) {
    dem.external_forces_changed();
    let out = engine.relax(dem, &mut |_, _, _| {});
    (out.bonds_broken, out.converged)
}

/// A 2-particle lattice pulled apart by ±F along x, lightly damped.
fn pulled_pair(f: f64, damping_ratio: f64) -> Dem {
    let ratio = format!("damping.ratio={damping_ratio}");
    let mut d = dem([2, 1, 1], ALUMINA, &[&ratio], 1.0);
    d.particles.external_force_n[0] = [-f, 0.0, 0.0];
    d.particles.external_force_n[1] = [f, 0.0, 0.0];
    d
}

#[test]
fn a_sudden_load_overshoots_and_a_slow_ramp_does_not() {
    // Law (dynamic amplification of a damped oscillator): a step load F
    // drives the bond to a peak of (1 + exp(−πζ/√(1−ζ²)))·F, 1.85·F at
    // ζ = 0.05; a load ramped over many periods follows the static path
    // (peak F). With F = σ̄_c A / 1.4 the step breaks the bond, the ramp
    // does not, and the ramped pair settles at the same equilibrium an
    // unbreakable bond reaches under the step.
    let area = std::f64::consts::PI * (0.5858 * R).powi(2);
    let f = 1.6e4 * area / 1.4;
    let (broken, _) = relax(
        &mut pulled_pair(f, 0.05),
        &mut DynamicRelaxation::new(1e-12, 200_000, 1, 0),
    );
    assert_eq!(broken, 1, "the step load must break the bond by overshoot");

    let mut ramped = pulled_pair(f, 0.05);
    let (broken, converged) = relax(
        &mut ramped,
        &mut DynamicRelaxation::new(1e-12, 200_000, 1, 20_000),
    );
    assert_eq!(broken, 0, "the ramped load stays below σ̄_c A");
    assert!(converged);
    // The full load is on, bit for bit, once the ramp is over.
    assert_eq!(ramped.particles.external_force_n[1], [f, 0.0, 0.0]);

    let ratio = "damping.ratio=0.05";
    let mut strong = dem([2, 1, 1], ALUMINA, &[ratio, "bond.strength_pa=1e12"], 1.0);
    strong.particles.external_force_n[0] = [-f, 0.0, 0.0];
    strong.particles.external_force_n[1] = [f, 0.0, 0.0];
    let (_, converged) = relax(
        &mut strong,
        &mut DynamicRelaxation::new(1e-12, 200_000, 1, 0),
    );
    assert!(converged);
    let stretch = |d: &Dem| d.particles.displacement_m[1][0] - d.particles.displacement_m[0][0];
    let (a, b) = (stretch(&ramped), stretch(&strong));
    assert!(a > 0.0 && ((a - b) / b).abs() < 1e-8, "stretch {a} vs {b}");
}

#[test]
fn without_breakage_the_equilibrium_does_not_depend_on_the_ramp() {
    // Law: a linear elastic lattice (Table 4: contact bonds, springs in
    // both signs, no friction while bonded) has one equilibrium per load:
    // the loading path cannot change it. Two frames in sequence check that
    // the second ramps from the first frame's forces. The load is tiny
    // (10⁻¹³ N): the incremental shear springs turn with the pair, which is
    // path dependent at second order (5·10⁻⁵ relative at 10⁻⁹ N).
    let dims = [3, 3, 4];
    let sets = ["bond.strength_over_force_scale=1e9", "contact.friction=0"];
    let load = |wet: f64| capillary_forces(dims, 1e-13, &|f| f64::from(face_hash(f) < wet));
    let run = |ramp: u64| {
        let mut d = dem(dims, GEL, &sets, 1e-13);
        let mut e = DynamicRelaxation::new(1e-13, 3_000_000, 10, ramp);
        for wet in [1.0, 0.5] {
            d.particles.external_force_n.copy_from_slice(&load(wet));
            let (broken, converged) = relax(&mut d, &mut e);
            assert!(converged && broken == 0, "ramp {ramp}, wet {wet}");
        }
        // Rigid-body translation is free (the forces sum to zero): compare
        // displacements relative to the mean.
        let u = &d.particles.displacement_m;
        let n = u.len() as f64;
        let mean = u
            .iter()
            .fold([0.0; 3], |m, x| dem_consumer::vec3::add(m, *x));
        let mean = dem_consumer::vec3::scale(mean, 1.0 / n);
        u.iter().map(|&x| sub(x, mean)).collect::<Vec<V3>>()
    };
    let (sudden, ramped) = (run(0), run(3_000));
    let diff = max_rel_diff(&ramped, &sudden);
    assert!(
        diff < 1e-6,
        "ramped vs sudden equilibrium differ by {diff:e}"
    );
}
