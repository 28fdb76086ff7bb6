//! Validation of the mechanics against known laws. Each test names the law
//! it checks.

mod common;

use common::*;
use dem_consumer::Dem;
use dem_consumer::kernel::BreakEvent;
use dem_consumer::relax::{DynamicRelaxation, Relaxation};
use protocol::CrackKind;

/// Relax `dem` under its current external forces to a tight tolerance;
/// returns the breaks (bond id, event) that happened.
fn relax_tight(dem: &mut Dem, tolerance: f64, max_steps: u64) -> (bool, Vec<(u32, BreakEvent)>) {
    dem.external_forces_changed();
    let mut breaks = Vec::new();
    let mut e = DynamicRelaxation::new(tolerance, max_steps, 1, 0);
    let out = e.relax(dem, &mut |id, b, _| breaks.push((id, *b)));
    (out.converged, breaks)
}

fn pb_area() -> f64 {
    std::f64::consts::PI * (0.5858 * R).powi(2)
}

#[test]
fn parallel_bond_pulled_apart_breaks_as_normal_crack_at_sigma_c() {
    // Law (Potyondy & Cundall): an axially pulled parallel bond carries
    // F̄_n = F and breaks as a normal crack when F/A reaches σ̄_c.
    let mut dem = dem([2, 1, 1], ALUMINA, &[], 1.0);
    let sigma_c = 1.6e4;
    let f_break = sigma_c * pb_area();
    for frac in [0.5, 0.8, 0.9, 0.95, 0.98, 0.99, 0.995, 0.998] {
        let f = frac * f_break;
        dem.particles.external_force_n[0] = [-f, 0.0, 0.0];
        dem.particles.external_force_n[1] = [f, 0.0, 0.0];
        let (converged, breaks) = relax_tight(&mut dem, 1e-9, 200_000);
        assert!(converged, "did not reach equilibrium at {frac}·σ̄_c A");
        assert!(breaks.is_empty(), "broke early at {frac}·σ̄_c A");
        // Equilibrium: the bond carries the applied force (as tension).
        let (f_n, _) = dem.bond_force_components(0, 0);
        assert!((f_n + f).abs() < 1e-6 * f, "bond force {f_n} vs {f}");
    }
    let f = 1.002 * f_break;
    dem.particles.external_force_n[0] = [-f, 0.0, 0.0];
    dem.particles.external_force_n[1] = [f, 0.0, 0.0];
    let (_, breaks) = relax_tight(&mut dem, 1e-9, 200_000);
    assert_eq!(breaks.len(), 1);
    let b = breaks[0].1;
    assert_eq!(b.kind, CrackKind::Normal);
    assert!(
        (b.normal_stress_pa / sigma_c - 1.0).abs() < 3e-3,
        "stress at break {} vs σ̄_c {sigma_c}",
        b.normal_stress_pa
    );
}

#[test]
fn parallel_bond_sheared_breaks_as_shear_crack_at_tau_c_times_area() {
    // Law: a bond loaded in pure shear (no relative rotation: the lower
    // particle is clamped, the upper cannot turn) carries F̄_s = F and
    // breaks as a shear crack when F reaches τ̄_c A.
    let mut dem = dem([2, 1, 1], ALUMINA, &[], 1.0);
    dem.particles.inverse_mass_kg[0] = 0.0;
    dem.particles.inverse_inertia[0] = 0.0;
    dem.particles.inverse_inertia[1] = 0.0;
    let tau_c = 1.6e4;
    let f_break = tau_c * pb_area();
    for frac in [0.5, 0.9, 0.98, 0.995] {
        dem.particles.external_force_n[1] = [0.0, frac * f_break, 0.0];
        let (converged, breaks) = relax_tight(&mut dem, 1e-9, 200_000);
        assert!(converged, "no equilibrium at {frac}");
        assert!(breaks.is_empty(), "broke early at {frac}·τ̄_c A");
    }
    dem.particles.external_force_n[1] = [0.0, 1.002 * f_break, 0.0];
    let (_, breaks) = relax_tight(&mut dem, 1e-9, 200_000);
    assert_eq!(breaks.len(), 1);
    let b = breaks[0].1;
    assert_eq!(b.kind, CrackKind::Shear);
    assert!(
        (b.shear_stress_pa / tau_c - 1.0).abs() < 3e-3,
        "shear stress at break {} vs τ̄_c {tau_c}",
        b.shear_stress_pa
    );
}

#[test]
fn bent_bond_carries_kn_i_theta_and_twisted_bond_ks_j_theta() {
    // Law: a relative rotation θ about an axis ⊥ to the bond gives the
    // bending moment M̄ = k̄_n I θ; about the bond axis, M̄ = k̄_s J θ.
    // Equal and opposite spins produce no shear at the contact point.
    for (axis, stiffness_n_m3, inertia) in [
        (
            1usize,
            8e14,
            std::f64::consts::PI * (0.5858 * R).powi(4) / 4.0,
        ),
        (
            0usize,
            8e14,
            std::f64::consts::PI * (0.5858 * R).powi(4) / 2.0,
        ),
    ] {
        let mut dem = dem([2, 1, 1], ALUMINA, &["damping.kind=none"], 1.0);
        let dt = dem.time_step_s();
        let theta = 1e-6;
        let mut w = [0.0; 3];
        w[axis] = theta / (2.0 * dt);
        dem.particles.angular_velocity_rad_s[1] = w;
        dem.particles.angular_velocity_rad_s[0] = [-w[0], -w[1], -w[2]];
        dem.step();
        let m = dem.bonds.dirs[0].bond_moment_nm[0];
        let expected = stiffness_n_m3 * inertia * theta;
        assert!(
            (m[axis] + expected).abs() < 1e-9 * expected,
            "moment {m:?}, expected −{expected} on axis {axis}"
        );
        let others: f64 = (0..3).filter(|&a| a != axis).map(|a| m[a].abs()).sum();
        assert!(others < 1e-12 * expected);
        // No shear at the contact point for opposite spins.
        let fs = dem.bonds.dirs[0].bond_shear_n[0];
        assert!(fs.iter().all(|c| c.abs() < 1e-20), "{fs:?}");
    }
}

/// Uniaxial compression of a `dims` lattice by ±F on top and bottom layers;
/// returns the measured Young's modulus.
fn young_modulus(dims: [usize; 3], text: &str, overrides: &[&str]) -> f64 {
    let mut dem = dem(dims, text, overrides, 1.0);
    let f = 1e-9;
    let l = dem.lattice.clone();
    for p in 0..l.particle_count {
        let k = l.coords(p)[2];
        if k == 0 {
            dem.particles.external_force_n[p] = [0.0, 0.0, f];
        } else if k + 1 == dims[2] {
            dem.particles.external_force_n[p] = [0.0, 0.0, -f];
        }
    }
    let (converged, breaks) = relax_tight(&mut dem, 1e-10, 2_000_000);
    assert!(converged);
    assert!(breaks.is_empty());
    let layer_mean = |k: usize| {
        let ps: Vec<usize> = (0..l.particle_count)
            .filter(|&p| l.coords(p)[2] == k)
            .collect();
        ps.iter()
            .map(|&p| dem.particles.displacement_m[p][2])
            .sum::<f64>()
            / ps.len() as f64
    };
    let shortening = layer_mean(0) - layer_mean(dims[2] - 1);
    let length = (dims[2] - 1) as f64 * 2.0 * R;
    let strain = shortening / length;
    let stress = f / (2.0 * R * 2.0 * R);
    stress / strain
}

#[test]
fn cubic_contact_lattice_has_youngs_modulus_kn_over_4r() {
    // Law (paper, micro–macro relation for a cubic array): E = k_n/(4R)
    // with k_n the per-ball stiffness (contact stiffness k_n/2).
    let e = young_modulus([3, 3, 6], CONTACTS, &[]);
    let expected = 10.0 / (4.0 * R);
    assert!(
        (e / expected - 1.0).abs() < 0.01,
        "E = {e}, expected {expected}"
    );
}

#[test]
fn parallel_bonds_add_their_stiffness_to_the_modulus() {
    // Law: contacts and parallel bonds act in parallel:
    // E = (k_n/2 + k̄_n A)/(2R). k̄_n is chosen so that k̄_n A = k_n/2, to
    // make the bond's share as large as the contact's.
    let area = std::f64::consts::PI * (0.5858 * R).powi(2);
    let kbar = 1.5e4 / area;
    let set = format!("bond.stiffness_n_m3={kbar:e}");
    let e = young_modulus([3, 3, 6], ALUMINA, &[&set, "bond.strength_pa=1e12"]);
    let expected = (1.5e4 + kbar * area) / (2.0 * R);
    assert!(
        (e / expected - 1.0).abs() < 0.01,
        "E = {e}, expected {expected}"
    );
}

#[test]
fn undamped_oscillator_keeps_its_period_and_energy() {
    // Law: two masses m on a spring K (a contact bond: K = k_n/2) oscillate
    // with period 2π√(m_eff/K), m_eff = m/2, and conserve energy; leapfrog
    // keeps both to O((ωΔt)²).
    let mut dem = dem(
        [2, 1, 1],
        GEL,
        &["damping.kind=none", "bond.strength_over_force_scale=1e9"],
        1.0,
    );
    let m = dem.mass_kg;
    let k = 5.0;
    let omega = (k / (m / 2.0)).sqrt();
    let period = 2.0 * std::f64::consts::PI / omega;
    let dt = period / 4000.0;
    dem.set_time_step(dt);
    let a = 1e-12;
    // Start at x = a (stretched) with v(−Δt/2) of the exact solution.
    dem.particles.displacement_m[1] = [a, 0.0, 0.0];
    let v_half = a * omega * (omega * dt / 2.0).sin() / 2.0;
    dem.particles.velocity_m_s[1] = [v_half, 0.0, 0.0];
    dem.particles.velocity_m_s[0] = [-v_half, 0.0, 0.0];
    let e0 = 0.5 * k * a * a;
    let mut max_err: f64 = 0.0;
    let mut crossings = Vec::new();
    let mut prev_x = a;
    let mut prev_v = [v_half, -v_half];
    let steps = 1000 * 4000 + 10;
    for n in 0..steps {
        // x_n before the step; the step gives v_{n+½}.
        let x = dem.particles.displacement_m[1][0] - dem.particles.displacement_m[0][0];
        dem.step();
        let v1 = dem.particles.velocity_m_s[1][0];
        let v0 = dem.particles.velocity_m_s[0][0];
        let (s1, s0) = (0.5 * (v1 + prev_v[0]), 0.5 * (v0 + prev_v[1]));
        let e = 0.5 * k * x * x + 0.5 * m * (s1 * s1 + s0 * s0);
        max_err = max_err.max((e / e0 - 1.0).abs());
        prev_v = [v1, v0];
        if prev_x < 0.0 && x >= 0.0 {
            let t = (n as f64 - 1.0 + prev_x / (prev_x - x)) * dt;
            crossings.push(t);
        }
        prev_x = x;
    }
    assert!(crossings.len() >= 1000, "{} crossings", crossings.len());
    let measured = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    assert!(
        (measured / period - 1.0).abs() < 1e-6,
        "period {measured} vs {period}"
    );
    assert!(max_err < 1e-6, "energy drift {max_err}");
}

#[test]
fn block_on_a_contact_starts_to_slip_at_mu_fn() {
    // Law (Coulomb): a tangential load below μF_n is carried by the contact
    // (stick, displacement F_t/K_s); above μF_n the shear force stays at
    // μF_n and the block slides.
    let f_n = 1e-9;
    let k_s = 5.0;
    let k_n = 5.0;
    // Stick.
    let mut d = dem([1, 1, 2], CONTACTS, &[], 1.0);
    d.particles.inverse_mass_kg[0] = 0.0;
    let f_t = 0.95 * 0.5 * f_n;
    d.particles.external_force_n[1] = [f_t, 0.0, -f_n];
    let (converged, _) = relax_tight(&mut d, 1e-9, 100_000);
    assert!(converged);
    let shear = d.bonds.dirs[2].contact_shear_n[0];
    // To first order: the normal turns by u_x/2R ≈ 2·10⁻⁴, which moves
    // that fraction of F_n into x.
    assert!((shear[0] + f_t).abs() < 1e-3 * f_t, "{shear:?}");
    let ux = d.particles.displacement_m[1][0];
    assert!((ux / (f_t / k_s) - 1.0).abs() < 1e-3, "{ux}");
    // Slip: step until the block has slid 20× the elastic stick distance;
    // the contact's shear force never exceeds μF_n and sits at it.
    let mut d = dem([1, 1, 2], CONTACTS, &[], 1.0);
    d.particles.inverse_mass_kg[0] = 0.0;
    let f_t = 1.05 * 0.5 * f_n;
    d.particles.external_force_n[1] = [f_t, 0.0, -f_n];
    d.external_forces_changed();
    let stick = f_t / k_s;
    let mut slid = false;
    for _ in 0..1_000_000 {
        let u = d.particles.displacement_m[1];
        let dz = [u[0], u[1], 2.0 * R + u[2]];
        let overlap = 2.0 * R - (dz[0] * dz[0] + dz[1] * dz[1] + dz[2] * dz[2]).sqrt();
        d.step();
        let s = d.bonds.dirs[2].contact_shear_n[0];
        let fs = (s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt();
        let mu_fn = 0.5 * k_n * overlap.max(0.0);
        assert!(fs <= mu_fn * (1.0 + 1e-12), "shear {fs} above μF_n {mu_fn}");
        if d.particles.displacement_m[1][0] > 20.0 * stick {
            assert!(overlap > 0.0, "contact lost while sliding");
            assert!((fs / mu_fn - 1.0).abs() < 1e-9, "{fs} vs {mu_fn}");
            slid = true;
            break;
        }
    }
    assert!(slid, "the block did not slide above μF_n");
}

#[test]
fn critical_time_step_survives_spin_with_contact_damping() {
    // Law (stability of central differences with damping): the step must
    // respect 2/(c/2 + √(ω² + c²/4)) for the stiffest mode, which with
    // rotation (I = 2/5 mR², lever R) and ζ = 0.7 on the rotational
    // relative velocity lies below 0.2√(m/k). Measured: 0.2√(m/k)
    // blows up, half of it is stable. Check both, and that the automatic
    // step is stable.
    let spin = |dt_factor: Option<f64>| {
        let mut dem = dem(
            [3, 3, 3],
            GEL,
            &[
                "effects.rotation=true",
                "bond.strength_over_force_scale=1e9",
            ],
            1.0,
        );
        let m = dem.mass_kg;
        let k = 10.0;
        if let Some(f) = dt_factor {
            dem.set_time_step(f * (m / k).sqrt());
        }
        let w0 = 1e3;
        for p in 0..dem.lattice.particle_count {
            let h = (p as f64 * 0.7).sin();
            dem.particles.angular_velocity_rad_s[p] = [w0 * h, -w0 * h * 0.5, w0 * (1.0 - h)];
        }
        let e0 = dem.kinetic_energy_j();
        for _ in 0..3000 {
            dem.step();
        }
        (
            dem.kinetic_energy_j() / e0,
            dem.time_step_s() / (m / k).sqrt(),
        )
    };
    let (blow, _) = spin(Some(0.2));
    assert!(
        blow.is_nan() || blow >= 1e3,
        "0.2√(m/k) should blow up (energy ratio {blow})"
    );
    let (half, _) = spin(Some(0.1));
    assert!(half < 1.0, "0.1√(m/k) should be stable ({half})");
    let (auto, factor) = spin(None);
    assert!(
        auto < 1.0,
        "automatic step {factor}√(m/k) unstable ({auto})"
    );
    assert!(factor < 0.2);
}
