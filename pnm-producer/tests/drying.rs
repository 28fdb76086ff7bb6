//! The two liquid regimes end to end: conservation,
//! monotonicity, and the drying behaviour each regime must show.

mod common;

use std::f64::consts::PI;

use common::{record, scene};
use pnm_producer::Simulation;
use pnm_producer::phase::NodeState;
use pnm_producer::scene::{GAS_CONSTANT_J_MOL_K, RegimeKind};
use protocol::DryingPeriod;

/// Liquid lost by each frame = ∫ rate dt up to that frame, to 1e-9 of the
/// mass lost, from the recorded drying curve alone (every event a frame,
/// the rate of frame k holds until frame k+1).
#[test]
fn mass_balance_at_every_frame_and_monotone_saturation() {
    for regime in [RegimeKind::Nonviscous, RegimeKind::Immobile] {
        for p in [[5, 5, 10], [7, 6, 9]] {
            let rec = record(&scene(p, regime));
            let m0 = rec.header.initial_liquid_mass_kg;
            let st = &rec.stats;
            assert_eq!(st.len() as u64, rec.end.frames);
            assert_eq!(st.last().unwrap().events, rec.end.events);
            let mut integral = 0.0;
            let mut worst = 0.0f64;
            for k in 0..st.len() {
                if k > 0 {
                    integral += st[k - 1].evaporation_rate_kg_s * (st[k].time_s - st[k - 1].time_s);
                    assert!(
                        st[k].saturation <= st[k - 1].saturation,
                        "saturation rose at frame {k}"
                    );
                    assert!(
                        st[k].time_s > st[k - 1].time_s,
                        "time stood still at frame {k}"
                    );
                }
                let lost = m0 * (1.0 - st[k].saturation);
                if k > 0 {
                    worst = worst.max((lost - integral).abs() / lost);
                }
                assert!(
                    (lost - integral).abs() <= 1e-9 * lost.max(1e-300) + 1e-15 * m0,
                    "{regime:?} {p:?} frame {k}: lost {lost:e} vs ∫rate dt {integral:e}"
                );
            }
            println!("{regime:?} {p:?}: worst relative mass-balance error {worst:e}");
            assert_eq!(st.last().unwrap().saturation, 0.0, "last frame is dry");
            assert!((rec.end.evaporated_mass_kg - m0).abs() <= 1e-12 * m0);
            assert!((integral - m0).abs() <= 1e-9 * m0);
            assert_eq!(rec.end.status, "dry");
        }
    }
}

/// Nonviscous: capillary pumping keeps the surface wet and the rate close
/// to its initial value (first drying period); only once the surface has
/// (almost) dried does the rate fall below half. The paper puts the end of
/// the first period near S = 0.75.
#[test]
fn nonviscous_has_a_first_period_while_the_surface_is_wet() {
    for (p, s_min, s_max) in [([5, 5, 10], 0.55, 0.8), ([10, 10, 20], 0.65, 0.85)] {
        let rec = record(&scene(p, RegimeKind::Nonviscous));
        let mut end = None;
        for s in &rec.stats {
            if s.surface_wet_fraction >= 0.1 {
                assert!(
                    s.normalised_rate >= 0.8,
                    "{p:?}: rate {} at S {} with wet surface {}",
                    s.normalised_rate,
                    s.saturation,
                    s.surface_wet_fraction
                );
            }
            if s.period == DryingPeriod::Second && end.is_none() {
                end = Some(s.saturation);
                assert!(
                    s.surface_wet_fraction < 0.1,
                    "first period ended with a wet surface"
                );
            }
        }
        let end = end.expect("a second period");
        assert!(
            (s_min..=s_max).contains(&end),
            "{p:?}: first period ended at S = {end}"
        );
    }
}

/// Immobile: a sharp front recedes from the surface; once it is a few
/// layers deep the rate follows diffusion through the dry layer in series
/// with the boundary layer: rate·(b + d·L²/(π r̄²)) = A δ p_g M_v/(R T)·ln(...)
/// where d is the vapour path length inside the body (surface throat plus
/// the vertical throats down to the front). The L²/(π r̄²) factor is the
/// dry layer's reduced area: a column of area L² conducts through one
/// throat of area π r².
#[test]
fn immobile_has_a_sharp_front_and_dry_layer_diffusion() {
    let s = scene([10, 10, 20], RegimeKind::Immobile);
    let mut sim = Simulation::new(&s).unwrap();
    let net_l = sim.net.pore_length_m;
    let top = sim.net.cells[2] - 1;
    let r_mean = sim.net.mean_radius_m();
    let b = s.boundary_layer.thickness_m;
    let a_top = (sim.net.cells[0] * sim.net.cells[1]) as f64 * net_l * net_l;
    let p_g = s.air.gas_pressure_pa;
    let k1 = a_top * s.air.vapour_diffusivity_m2_s * p_g * s.air.vapour_molar_mass_kg_mol
        / (GAS_CONSTANT_J_MOL_K * s.air.temperature_k)
        * (p_g / (p_g - s.water.saturation_vapour_pressure_pa)).ln();
    let mut checked = 0;
    let mut worst_spread = 0usize;
    let mut worst_law = 0.0f64;
    while !sim.is_dry() {
        sim.step().unwrap();
        if !sim.events().is_multiple_of(25) || sim.is_dry() {
            continue;
        }
        let depths: Vec<usize> = sim
            .phase
            .menisci
            .as_slice()
            .iter()
            .filter(|&&n| !sim.net.is_bl_node(n as usize))
            .map(|&n| top - sim.net.cell_coords(n as usize)[2])
            .collect();
        if depths.is_empty() {
            continue;
        }
        let (lo, hi) = (*depths.iter().min().unwrap(), *depths.iter().max().unwrap());
        // Sharp front: above it everything is dry, below it everything liquid.
        for n in 0..sim.net.cell_count {
            let d = top - sim.net.cell_coords(n)[2];
            if d < lo {
                assert_eq!(
                    sim.phase.state[n],
                    NodeState::Dry,
                    "node {n} above the front is not dry"
                );
            }
            if d > hi {
                assert_eq!(
                    sim.phase.state[n],
                    NodeState::Liquid,
                    "node {n} below the front is not liquid"
                );
            }
        }
        worst_spread = worst_spread.max(hi - lo);
        let mean = depths.iter().sum::<usize>() as f64 / depths.len() as f64;
        if lo >= 3 && hi + 2 < sim.net.cells[2] {
            let d = (mean + 1.0) * net_l;
            let k = sim.rate_kg_s() * (b + d * net_l * net_l / (PI * r_mean * r_mean));
            assert!(
                (k / k1 - 1.0).abs() < 0.07,
                "event {}: front at {mean:.2} layers, rate·(b + d_eff) = {:.3} of the 1-D value",
                sim.events(),
                k / k1
            );
            worst_law = worst_law.max((k / k1 - 1.0).abs());
            checked += 1;
        }
    }
    println!(
        "front spread ≤ {worst_spread} layers; diffusion law within {:.2} %",
        100.0 * worst_law
    );
    assert!(
        worst_spread <= 3,
        "the front spread over {worst_spread} layers"
    );
    assert!(checked > 20);
}

#[test]
fn same_seed_same_recording_other_seed_different() {
    for regime in [RegimeKind::Nonviscous, RegimeKind::Immobile] {
        let mut s = scene([5, 5, 8], regime);
        let a = common::without_timing(record(&s).messages);
        let b = common::without_timing(record(&s).messages);
        assert_eq!(a, b, "{regime:?}: same seed, same recording");
        s.network.seed = 2;
        let c = common::without_timing(record(&s).messages);
        assert_ne!(a, c, "{regime:?}: other seed, other recording");
    }
}

/// Identical radii (std = 0): every tie is broken by throat index, so the
/// run is still deterministic, and it dries completely.
#[test]
fn zero_std_is_deterministic_and_dries() {
    for regime in [RegimeKind::Nonviscous, RegimeKind::Immobile] {
        let mut s = scene([6, 6, 8], regime);
        s.network.throat_radius_std_m = 0.0;
        let a = record(&s);
        let b = record(&s);
        assert_eq!(a.stats, b.stats);
        assert_eq!(a.forces, b.forces);
        assert_eq!(a.end.status, "dry");
        assert_eq!(a.stats.last().unwrap().saturation, 0.0);
        // Simultaneous emptyings are merged into one event.
        assert!(a.end.events <= a.header.throat_count as u64);
    }
}

/// The nonviscous regime's incremental bookkeeping (cluster sums by deltas,
/// invasion throats from heaps) equals a from-scratch evaluation at every
/// event: full relabel, sum of meniscus shares per cluster, widest
/// gas-touching throat (lowest index on ties).
#[test]
fn nonviscous_rates_equal_a_from_scratch_evaluation_at_every_event() {
    use pnm_producer::clusters::brute_force_labels;
    use std::collections::BTreeMap;
    for std in [1e-9, 0.0] {
        let mut s = scene([6, 5, 9], RegimeKind::Nonviscous);
        s.network.throat_radius_std_m = std;
        let mut sim = Simulation::new(&s).unwrap();
        while !sim.is_dry() {
            let labels = brute_force_labels(&sim.net, &sim.phase);
            let mut per: BTreeMap<u32, (f64, u32)> = BTreeMap::new();
            for &t in sim.phase.meniscus_throats.as_slice() {
                let q = sim.phase.throat_flux(&sim.net, t as usize);
                let e = per.entry(labels[t as usize]).or_insert((0.0, t));
                e.0 += q;
                let (rb, rt) = (
                    sim.net.throat_radius_m[e.1 as usize],
                    sim.net.throat_radius_m[t as usize],
                );
                if rt > rb || (rt == rb && t < e.1) {
                    e.1 = t;
                }
            }
            let expect: BTreeMap<u32, f64> = per
                .values()
                .filter(|v| v.0 > 0.0)
                .map(|v| (v.1, v.0))
                .collect();
            let got: BTreeMap<u32, f64> = sim.rates().iter().copied().collect();
            assert_eq!(
                got.keys().collect::<Vec<_>>(),
                expect.keys().collect::<Vec<_>>(),
                "event {}: invasion throats",
                sim.events()
            );
            for (t, q) in &expect {
                assert!(
                    (got[t] - q).abs() <= 1e-12 * q,
                    "event {}: throat {t} rate {} vs {q}",
                    sim.events(),
                    got[t]
                );
            }
            let distinct: std::collections::BTreeSet<u32> =
                labels.iter().copied().filter(|&l| l != u32::MAX).collect();
            assert_eq!(
                sim.cluster_count() as usize,
                distinct.len(),
                "cluster count"
            );
            sim.step().unwrap();
        }
    }
}
