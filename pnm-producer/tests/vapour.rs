//! Vapour transport: the boundary-layer formula, flux
//! balance at every unknown, and agreement of the solver strategies.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha12Rng;

use pnm_producer::Scene;
use pnm_producer::network::Network;
use pnm_producer::phase::{Emptied, NodeState, Phase};
use pnm_producer::scene::{GAS_CONSTANT_J_MOL_K, SolverKind};
use pnm_producer::vapour::VapourField;

fn one_d_rate(s: &Scene, net: &Network) -> f64 {
    let l = net.pore_length_m;
    let a_top = (net.cells[0] * net.cells[1]) as f64 * l * l;
    let p_g = s.air.gas_pressure_pa;
    a_top * s.air.vapour_diffusivity_m2_s * p_g * s.air.vapour_molar_mass_kg_mol
        / (GAS_CONSTANT_J_MOL_K * s.air.temperature_k * s.boundary_layer.thickness_m)
        * ((p_g - s.far_field_vapour_pressure_pa()) / (p_g - s.water.saturation_vapour_pressure_pa))
            .ln()
}

#[test]
fn wet_surface_evaporates_at_the_one_dimensional_boundary_layer_rate() {
    for (p, b, rh, solver) in [
        ([5, 5, 10], 5e-6, 0.0, SolverKind::Cholesky),
        ([5, 5, 10], 5e-6, 0.0, SolverKind::Cg),
        ([10, 10, 20], 5e-6, 0.3, SolverKind::Cholesky),
        ([4, 7, 3], 4.3e-6, 0.0, SolverKind::Cholesky),
        ([4, 7, 3], 4.3e-6, 0.6, SolverKind::Cg),
        ([3, 3, 3], 2e-7, 0.0, SolverKind::Cholesky),
        ([4, 4, 5], 5e-6, 0.2, SolverKind::CholeskyRefactor),
    ] {
        let mut s = Scene::default();
        s.lattice.particles = p;
        s.boundary_layer.thickness_m = b;
        s.air.relative_humidity = rh;
        s.vapour.solver = solver;
        let net = Network::build(&s).unwrap();
        let mut phase = Phase::saturated(&net, s.water.density_kg_m3);
        let vapour = VapourField::new(&net, &s, &phase).unwrap();
        let rate = phase.refresh_fluxes(&net, &vapour.u, vapour.u_far, true, &[]);
        let expect = one_d_rate(&s, &net);
        let rel = (rate - expect).abs() / expect;
        assert!(
            rel < 1e-9,
            "{p:?} b={b} rh={rh} {solver:?}: {rate} vs {expect} ({rel:e})"
        );
        let far = vapour.far_field_flux(&net);
        assert!((far - rate).abs() / expect < 1e-9);
    }
}

/// Empties throats in random order (not a physical sequence: it makes
/// pockets, splits and joins of every kind) and after each step checks the
/// vapour field against Eq. 1 at every unknown node.
fn random_emptying_check(
    solver: SolverKind,
    max_bordered: u32,
    seed: u64,
    p: [u32; 3],
) -> Vec<f64> {
    let mut s = Scene::default();
    s.lattice.particles = p;
    s.vapour.solver = solver;
    s.vapour.max_bordered_nodes = max_bordered;
    s.vapour.cg_tolerance = 1e-13;
    // A direct solve balances every node to round-off; CG meets its
    // tolerance relative to the global flux scale, not node by node.
    let cg = solver == SolverKind::Cg;
    let net = Network::build(&s).unwrap();
    let mut phase = Phase::saturated(&net, s.water.density_kg_m3);
    let mut vapour = VapourField::new(&net, &s, &phase).unwrap();
    let mut rng = ChaCha12Rng::seed_from_u64(seed);
    let mut order: Vec<usize> = (0..net.throat_count).collect();
    for i in (1..order.len()).rev() {
        let j = rng.random_range(0..=i);
        order.swap(i, j);
    }
    let mut ch = Emptied::default();
    let mut checks = 0;
    for (k, &t) in order.iter().enumerate() {
        ch.clear();
        phase.empty_throat(&net, t, &mut ch);
        let solved = vapour.mark_dry(&net, &ch.newly_dry).unwrap();
        if solved || k % 17 == 0 {
            vapour.fill(None);
            let res = vapour.residuals(&net);
            let global = res.iter().map(|e| e.2).fold(0.0, f64::max);
            for &(i, r, scale) in &res {
                let bound = if cg { 1e-11 * global } else { 1e-12 * scale };
                assert!(
                    r.abs() <= bound,
                    "{solver:?}/{max_bordered} step {k}: node {i} residual {r:e} of {scale:e} ({} unknowns)",
                    res.len()
                );
            }
            // Global balance: evaporation at the menisci = flux to the far field.
            let total = phase.refresh_fluxes(&net, &vapour.u, vapour.u_far, true, &[]);
            if phase.liquid_throats > 0 {
                let far = vapour.far_field_flux(&net);
                assert!(
                    (far - total).abs() <= 1e-10 * far,
                    "step {k}: {far} vs {total}"
                );
            }
            // Pockets and liquid nodes stay exactly at Φ* (u = 0).
            for n in 0..net.node_count {
                if !vapour.active[n] {
                    assert_eq!(vapour.u[n], 0.0);
                }
                if vapour.active[n] {
                    assert_eq!(phase.state[n], NodeState::Dry);
                    assert!(vapour.u[n] >= -1e-15 && vapour.u[n] <= vapour.u_far * (1.0 + 1e-12));
                }
            }
            checks += 1;
        }
    }
    assert!(checks >= net.throat_count / 17);
    vapour.u.clone()
}

#[test]
fn flux_balances_at_every_unknown_node_bordered_cholesky() {
    random_emptying_check(SolverKind::Cholesky, 4096, 1, [5, 5, 8]);
    random_emptying_check(SolverKind::Cholesky, 4096, 2, [4, 6, 3]);
}

#[test]
fn flux_balances_at_every_unknown_node_refactorised_cholesky_and_cg() {
    random_emptying_check(SolverKind::Cholesky, 0, 3, [5, 5, 8]);
    random_emptying_check(SolverKind::CholeskyRefactor, 0, 3, [5, 5, 8]);
    random_emptying_check(SolverKind::Cg, 0, 3, [5, 5, 8]);
}

#[test]
fn bordering_matches_refactorisation_during_a_real_drying() {
    use pnm_producer::Simulation;
    let mut fields = Vec::new();
    for (solver, mb) in [
        (SolverKind::Cholesky, 4096),
        (SolverKind::Cholesky, 0),
        (SolverKind::CholeskyRefactor, 0),
        (SolverKind::Cg, 0),
    ] {
        let mut s = Scene::default();
        s.lattice.particles = [6, 6, 10];
        s.vapour.solver = solver;
        s.vapour.max_bordered_nodes = mb;
        s.vapour.cg_tolerance = 1e-13;
        let mut sim = Simulation::new(&s).unwrap();
        let mut snaps = Vec::new();
        while !sim.is_dry() {
            sim.step().unwrap();
            if sim.events().is_multiple_of(50) {
                sim.vapour.fill(None);
                snaps.push((sim.events(), sim.time_s(), sim.vapour.u.clone()));
            }
        }
        fields.push(snaps);
    }
    for other in &fields[1..] {
        assert_eq!(other.len(), fields[0].len());
        for (a, b) in fields[0].iter().zip(other) {
            assert_eq!(a.0, b.0);
            assert!(
                (a.1 - b.1).abs() <= 1e-9 * a.1,
                "drying times {} vs {}",
                a.1,
                b.1
            );
            let umax = a.2.iter().cloned().fold(0.0, f64::max);
            for (x, y) in a.2.iter().zip(&b.2) {
                assert!((x - y).abs() <= 1e-9 * umax);
            }
        }
    }
}
