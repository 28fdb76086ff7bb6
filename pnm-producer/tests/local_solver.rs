//! The approximate local vapour solver (`vapour.solver = "local"`): its
//! residual invariant, its error against the exact solver, and the laws
//! every solver must keep (mass balance, the boundary-layer formula,
//! determinism, refused bad input).

mod common;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha12Rng;

use common::{record, scene, without_timing};
use pnm_producer::network::Network;
use pnm_producer::phase::{Emptied, Phase};
use pnm_producer::scene::{GAS_CONSTANT_J_MOL_K, RegimeKind, SolverKind};
use pnm_producer::vapour::VapourField;
use pnm_producer::{Scene, Simulation};

fn local(mut s: Scene, tol: f64) -> Scene {
    s.vapour.solver = SolverKind::Local;
    s.vapour.local_correction_tolerance = tol;
    s
}

/// Meniscus fluxes of a field (every meniscus node), summed per node.
fn meniscus_fluxes(net: &Network, phase: &mut Phase, v: &VapourField) -> Vec<f64> {
    phase.refresh_fluxes(net, &v.u, v.u_far, true, &[]);
    phase
        .menisci
        .as_slice()
        .iter()
        .map(|&n| phase.node_flux_kg_s[n as usize])
        .collect()
}

/// Law: after every solve, every unknown i has |b − K u|_i ≤ τ_i =
/// tol·K_ii·u∞ (the residual recomputed from u, not the solver's own
/// copy), pockets and liquid stay at u = 0, and the meniscus fluxes are
/// within the a-posteriori bound Σ_m |F*_m − F_m| ≤ Σ_i |r_i| of the exact
/// (Cholesky) ones. The solver's running C equals Σ_i (1 − u_i/u∞) r_i
/// recomputed from u, and the corrected total F + C is second-order
/// accurate: off by at most twice the square of the uncorrected relative
/// error (measured ≈ 1×), and by under a tenth of it. Random emptying
/// orders make pockets, joins and splits.
#[test]
fn residual_invariant_holds_after_every_solve() {
    for (seed, p, tol) in [
        (1, [5, 5, 8], 1e-6),
        (2, [4, 6, 3], 1e-4),
        (3, [6, 6, 6], 1e-3),
    ] {
        let mut s = local(Scene::default(), tol);
        s.lattice.particles = p;
        let mut exact_s = s.clone();
        exact_s.vapour.solver = SolverKind::Cholesky;
        let net = Network::build(&s).unwrap();
        let mut phase = Phase::saturated(&net, s.water.density_kg_m3);
        let mut v = VapourField::new(&net, &s, &phase).unwrap();
        let mut exact = VapourField::new(&net, &exact_s, &phase).unwrap();
        let mut rng = ChaCha12Rng::seed_from_u64(seed);
        let mut order: Vec<usize> = (0..net.throat_count).collect();
        for i in (1..order.len()).rev() {
            order.swap(i, rng.random_range(0..=i));
        }
        let mut ch = Emptied::default();
        let (mut solves, mut worst_ratio) = (0, 0.0f64);
        let (mut raw_error, mut corrected_error) = (0.0, 0.0);
        for &t in &order {
            ch.clear();
            phase.empty_throat(&net, t, &mut ch);
            let solved = v.mark_dry(&net, &ch.newly_dry).unwrap();
            exact.mark_dry(&net, &ch.newly_dry).unwrap();
            if !solved {
                continue;
            }
            solves += 1;
            for &(i, r, scale) in &v.residuals(&net) {
                let tau = v.threshold(i).unwrap();
                assert!(
                    r.abs() <= tau + 1e-12 * scale,
                    "seed {seed}: node {i} residual {r:e} > τ {tau:e}"
                );
                worst_ratio = worst_ratio.max(r.abs() / tau);
            }
            for n in 0..net.node_count {
                if !v.active[n] {
                    assert_eq!(v.u[n], 0.0);
                }
            }
            let residuals = v.residuals(&net);
            let fresh: f64 = residuals
                .iter()
                .map(|&(i, r, _)| (1.0 - v.u[i] / v.u_far) * r)
                .sum();
            let abs_sum: f64 = residuals.iter().map(|e| e.1.abs()).sum();
            assert!(
                (v.pending_meniscus_flux() - fresh).abs() <= 1e-9 * abs_sum + 1e-30,
                "seed {seed}: running C {:e} vs recomputed {fresh:e}",
                v.pending_meniscus_flux()
            );
            if phase.liquid_throats > 0 {
                exact.fill(None);
                let bound = v.flux_error_bound(&net);
                let fa = meniscus_fluxes(&net, &mut phase, &v);
                let fe = meniscus_fluxes(&net, &mut phase, &exact);
                let l1: f64 = fa.iter().zip(&fe).map(|(a, b)| (a - b).abs()).sum();
                let total: f64 = fe.iter().sum();
                assert!(
                    l1 <= bound + 1e-12 * total,
                    "seed {seed}: flux L1 error {l1:e} above the bound {bound:e}"
                );
                let local_total: f64 = fa.iter().sum();
                raw_error += (total - local_total).abs() / total;
                corrected_error += (total - local_total - fresh).abs() / total;
            }
        }
        assert!(solves > 20);
        println!(
            "seed {seed} tol {tol:e}: {solves} solves, worst |r|/τ = {worst_ratio:.3}, mean relative total-flux error {:.2e} raw, {:.2e} corrected",
            raw_error / solves as f64,
            corrected_error / solves as f64
        );
        let (raw, corrected) = (raw_error / solves as f64, corrected_error / solves as f64);
        assert!(
            corrected <= 0.1 * raw && corrected <= 2.0 * raw * raw + 1e-12,
            "seed {seed}: corrected total-flux error {corrected:e} is not second order in the raw {raw:e}"
        );
    }
}

/// One full drying: time, emptying order, and (time, saturation) per event.
fn dry(s: &Scene) -> (f64, Vec<u32>, Vec<(f64, f64)>, u64) {
    let mut sim = Simulation::new(s).unwrap();
    let mut order = Vec::new();
    let mut curve = vec![(0.0, 1.0)];
    while !sim.is_dry() {
        sim.step().unwrap();
        order.extend_from_slice(sim.emptied());
        curve.push((sim.time_s(), sim.saturation()));
    }
    (sim.time_s(), order, curve, sim.vapour.iterations())
}

/// Saturation at time t on a piecewise-linear curve.
fn saturation_at(curve: &[(f64, f64)], t: f64) -> f64 {
    match curve.iter().position(|p| p.0 >= t) {
        None => curve.last().unwrap().1,
        Some(0) => curve[0].1,
        Some(k) => {
            let (a, b) = (curve[k - 1], curve[k]);
            a.1 + (b.1 - a.1) * (t - a.0) / (b.0 - a.0)
        }
    }
}

/// Law: tolerance → 0 converges to the exact solver, at second order in
/// the drying time (the total-flux correction, `local.rs`). At 10×10×20,
/// both regimes, against the bordered Cholesky: the relative drying-time
/// difference, the largest saturation difference of the drying curves on a
/// 200-point time grid, and the fraction of throats emptied at a different
/// position of the invasion order all shrink with the tolerance; from 1e-4
/// to 1e-5 the drying-time error falls by more than 30× (first order would
/// be 10×; measured ≈ 100×), and at 1e-5 the three are below 1e-4, 1e-4 and
/// 5 %. Measured values: README, "Vapour solver".
#[test]
fn small_tolerance_converges_to_the_exact_solver() {
    for regime in [RegimeKind::Nonviscous, RegimeKind::Immobile] {
        let base = scene([10, 10, 20], regime);
        let (t_ex, order_ex, curve_ex, _) = dry(&base);
        let mut last = (f64::INFINITY, f64::INFINITY);
        for tol in [1e-4, 1e-5] {
            let (t, order, curve, relax) = dry(&local(base.clone(), tol));
            let dt = (t - t_ex).abs() / t_ex;
            let ds = (0..=200)
                .map(|k| {
                    let tk = t_ex * k as f64 / 200.0;
                    (saturation_at(&curve, tk) - saturation_at(&curve_ex, tk)).abs()
                })
                .fold(0.0, f64::max);
            assert_eq!(order.len(), order_ex.len());
            let moved = order.iter().zip(&order_ex).filter(|(a, b)| a != b).count() as f64
                / order.len() as f64;
            println!(
                "{regime:?} tol {tol:e}: drying time {dt:.2e}, max |ΔS| {ds:.2e}, order differs at {:.1} % of positions, {relax} relaxations",
                100.0 * moved
            );
            assert!(
                dt < last.0 * 1.2 + 1e-6 && ds < last.1 * 1.2 + 1e-6,
                "{regime:?} tol {tol:e}: error grew"
            );
            if tol == 1e-5 {
                assert!(
                    dt * 30.0 < last.0,
                    "{regime:?}: drying-time error {:e} → {dt:e} is not second order",
                    last.0
                );
                assert!(
                    dt < 1e-4 && ds < 1e-4 && moved < 0.05,
                    "{regime:?}: {dt:e} {ds:e} {moved}"
                );
            }
            last = (dt, ds);
        }
    }
}

/// Law: liquid lost by each frame = ∫ rate dt to 1e-9 with the local
/// solver too (the rates applied are the rates integrated), both regimes.
#[test]
fn mass_balance_at_every_frame_with_the_local_solver() {
    for regime in [RegimeKind::Nonviscous, RegimeKind::Immobile] {
        for p in [[5, 5, 10], [7, 6, 9]] {
            let rec = record(&local(scene(p, regime), 1e-6));
            let m0 = rec.header.initial_liquid_mass_kg;
            let st = &rec.stats;
            let mut integral = 0.0;
            for k in 1..st.len() {
                integral += st[k - 1].evaporation_rate_kg_s * (st[k].time_s - st[k - 1].time_s);
                let lost = m0 * (1.0 - st[k].saturation);
                assert!(
                    (lost - integral).abs() <= 1e-9 * lost + 1e-15 * m0,
                    "{regime:?} {p:?} frame {k}: {lost:e} vs {integral:e}"
                );
            }
            assert_eq!(rec.end.status, "dry");
            assert_eq!(st.last().unwrap().saturation, 0.0);
            assert!(rec.effect("vapour_relaxation").work > 0);
        }
    }
}

/// Law: a fully wet surface evaporates at the 1-D boundary-layer rate, to
/// within the solver's own a-posteriori bound Σ|r| (and so to ~tol), and
/// with the total-flux correction C to a tenth of that error or better.
#[test]
fn wet_surface_matches_the_boundary_layer_rate_to_the_tolerance() {
    for (p, b, rh, tol) in [
        ([5, 5, 10], 5e-6, 0.0, 1e-6),
        ([10, 10, 20], 5e-6, 0.3, 1e-6),
        ([4, 7, 3], 4.3e-6, 0.6, 1e-8),
        ([3, 3, 3], 2e-7, 0.0, 1e-6),
    ] {
        let mut s = local(Scene::default(), tol);
        s.lattice.particles = p;
        s.boundary_layer.thickness_m = b;
        s.air.relative_humidity = rh;
        let net = Network::build(&s).unwrap();
        let mut phase = Phase::saturated(&net, s.water.density_kg_m3);
        let v = VapourField::new(&net, &s, &phase).unwrap();
        let rate = phase.refresh_fluxes(&net, &v.u, v.u_far, true, &[]);
        let l = net.pore_length_m;
        let a_top = (net.cells[0] * net.cells[1]) as f64 * l * l;
        let p_g = s.air.gas_pressure_pa;
        let expect = a_top * s.air.vapour_diffusivity_m2_s * p_g * s.air.vapour_molar_mass_kg_mol
            / (GAS_CONSTANT_J_MOL_K * s.air.temperature_k * b)
            * ((p_g - s.far_field_vapour_pressure_pa())
                / (p_g - s.water.saturation_vapour_pressure_pa))
                .ln();
        let bound = v.flux_error_bound(&net);
        let rel = (rate - expect).abs() / expect;
        let corrected = (rate + v.pending_meniscus_flux() - expect).abs() / expect;
        println!(
            "{p:?} tol {tol:e}: relative error {rel:.2e}, bound {:.2e}, corrected {corrected:.2e}",
            bound / expect
        );
        assert!(
            corrected <= 0.1 * rel + 1e-12,
            "{p:?}: corrected {corrected:e}"
        );
        assert!(
            (rate - expect).abs() <= bound + 1e-9 * expect,
            "{p:?}: {rel:e}"
        );
        assert!(rel <= 1e3 * tol, "{p:?}: {rel:e} at tol {tol:e}");
    }
}

/// Law: same scene and seed → bit-identical recording (no timing or
/// address enters the relaxation order).
#[test]
fn local_solver_is_deterministic() {
    for regime in [RegimeKind::Nonviscous, RegimeKind::Immobile] {
        let s = local(scene([6, 5, 8], regime), 1e-5);
        let a = without_timing(record(&s).messages);
        let b = without_timing(record(&s).messages);
        assert!(a == b, "{regime:?}: recordings differ");
    }
}

/// Law: a tolerance outside [1e-12, 1e-2], NaN or ∞ is refused before any
/// work, naming the key and the range.
#[test]
fn bad_local_tolerance_is_refused_naming_the_key() {
    for v in ["0.0", "-1e-6", "nan", "inf", "0.5", "1e-13"] {
        let set = format!("vapour.local_correction_tolerance={v}");
        let err = Scene::load(None, &[set.clone(), "vapour.solver=local".into()])
            .expect_err(&set)
            .to_string();
        assert!(
            err.contains("vapour.local_correction_tolerance")
                && err.contains("1e-12 ≤ tolerance ≤ 1e-2"),
            "{set}: {err}"
        );
    }
    let ok = Scene::load(None, &["vapour.solver=local".into()]).unwrap();
    assert_eq!(ok.vapour.solver, SolverKind::Local);
}

/// `vapour.solver = "auto"` (the default) runs the exact bordered Cholesky
/// below 80 000 throats and the local solver from there on (not in the
/// viscous regime, which cannot apply its correction); an explicit
/// choice is kept at any size. 26×26×52 has 93 075 throats, 5×5×10 has 360.
#[test]
fn auto_solver_picks_by_network_size() {
    let n = SolverKind::AUTO_LOCAL_MIN_THROATS;
    let (nv, vis) = (RegimeKind::Nonviscous, RegimeKind::Viscous);
    assert_eq!(SolverKind::Auto.resolve(n - 1, nv), SolverKind::Cholesky);
    assert_eq!(SolverKind::Auto.resolve(n, nv), SolverKind::Local);
    assert_eq!(
        SolverKind::Auto.resolve(n, RegimeKind::Immobile),
        SolverKind::Local
    );
    // The viscous regime cannot apply the total-flux correction.
    assert_eq!(SolverKind::Auto.resolve(10 * n, vis), SolverKind::Cholesky);
    for k in [SolverKind::Cholesky, SolverKind::Cg, SolverKind::Local] {
        assert_eq!(k.resolve(n, nv), k);
        assert_eq!(k.resolve(10, vis), k);
    }
    assert_eq!(Scene::default().vapour.solver, SolverKind::Auto);
    for (p, expect) in [
        ([5, 5, 10], SolverKind::Cholesky),
        ([26, 26, 52], SolverKind::Local),
    ] {
        let mut s = Scene::default();
        s.lattice.particles = p;
        let net = Network::build(&s).unwrap();
        let phase = Phase::saturated(&net, s.water.density_kg_m3);
        let v = VapourField::new(&net, &s, &phase).unwrap();
        assert_eq!(v.kind, expect, "{p:?}: {} throats", net.throat_count);
    }
}
