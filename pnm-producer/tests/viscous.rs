//! The viscous regime (Eq. 2): conservation, the two viscosity
//! limits, the meniscus conditions at every event, water between the
//! limits, bad input.

mod common;

use common::{record, scene};
use pnm_producer::phase::NodeState;
use pnm_producer::regime::{Regime, RegimeError, Viscous};
use pnm_producer::scene::{RegimeKind, Scene};
use pnm_producer::{Error, Silent, Simulation};
use protocol::transport::MemorySink;
use protocol::{DryingStats, Message};

/// Water at 20 °C, ν = μ/ρ = 1.002e-3 Pa·s / 998.2 kg/m³ [m²/s].
const WATER_NU: f64 = 1.004e-6;

fn viscous(p: [u32; 3], nu: f64) -> Scene {
    let mut s = scene(p, RegimeKind::Viscous);
    s.water.kinematic_viscosity_m2_s = nu;
    s
}

/// Throats in the order they emptied, and the time each emptied [s] (an
/// empty throat never refills, so each empties once).
fn invasion(s: &Scene) -> (Vec<u32>, Vec<f64>, f64) {
    let mut sim = Simulation::new(s).unwrap();
    let mut order = Vec::new();
    let mut when = vec![f64::NAN; sim.net.throat_count];
    while !sim.is_dry() {
        sim.step().unwrap();
        for &t in sim.emptied() {
            order.push(t);
            when[t as usize] = sim.time_s();
        }
    }
    (order, when, sim.time_s())
}

/// Max over throats of |emptying time difference| / drying time of `b`.
fn time_distance(a: &[f64], b: &[f64], t_dry: f64) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / t_dry)
        .fold(0.0, f64::max)
}

/// Normalised rate of a recorded curve at saturation `s` (the rate of the
/// last frame at or above s: the rate is piecewise constant in time).
fn rate_at(stats: &[DryingStats], s: f64) -> f64 {
    stats
        .iter()
        .take_while(|f| f.saturation >= s)
        .last()
        .map_or(f64::NAN, |f| f.normalised_rate)
}

/// Max over a 0.005 grid of S ∈ (0,1) of |rate_a(S) − rate_b(S)|.
fn curve_distance(a: &[DryingStats], b: &[DryingStats]) -> f64 {
    (1..200)
        .map(|k| 1.0 - k as f64 / 200.0)
        .map(|s| (rate_at(a, s) - rate_at(b, s)).abs())
        .fold(0.0, f64::max)
}

/// Mean over a 0.001 grid of S ∈ (0,1) of |rate_a(S) − rate_b(S)| (an L1
/// norm: two near-simultaneous emptyings done in the other order shift one
/// step of the curve by a sliver of S, which this weighs by its width).
fn curve_l1(a: &[DryingStats], b: &[DryingStats]) -> f64 {
    (1..1000)
        .map(|k| 1.0 - k as f64 / 1000.0)
        .map(|s| (rate_at(a, s) - rate_at(b, s)).abs())
        .sum::<f64>()
        / 999.0
}

/// Liquid lost by each frame = ∫ rate dt up to that frame, to 1e-9 of the
/// mass lost, from the recorded drying curve alone (every event a frame),
/// for water, for a nearly inviscid and for a very viscous liquid; the
/// viscous regime refills throats, so saturation need not fall
/// monotonically per throat, but the network's does (evaporation only).
#[test]
fn mass_balance_at_every_frame() {
    for (p, nu) in [
        ([5, 5, 10], WATER_NU),
        ([7, 6, 9], WATER_NU),
        ([5, 5, 10], 1e-10),
        ([5, 5, 10], 1e-2),
    ] {
        let rec = record(&viscous(p, nu));
        let m0 = rec.header.initial_liquid_mass_kg;
        let st = &rec.stats;
        let mut integral = 0.0;
        let mut worst = 0.0f64;
        for k in 1..st.len() {
            integral += st[k - 1].evaporation_rate_kg_s * (st[k].time_s - st[k - 1].time_s);
            assert!(st[k].saturation <= st[k - 1].saturation, "saturation rose");
            let lost = m0 * (1.0 - st[k].saturation);
            let err = (lost - integral).abs();
            worst = worst.max(err / lost);
            assert!(
                err <= 1e-9 * lost + 1e-15 * m0,
                "{p:?} ν {nu}: frame {k}: lost {lost:e} vs ∫rate dt {integral:e}"
            );
        }
        println!("{p:?} ν = {nu}: worst relative mass-balance error {worst:e}");
        assert_eq!(rec.end.status, "dry");
        assert_eq!(st.last().unwrap().saturation, 0.0);
        assert!((integral - m0).abs() <= 1e-9 * m0);
    }
}

/// At every event of a water run, the warm-started incremental solution
/// satisfies Eq. 2 and the meniscus conditions, and equals a cold-started
/// solution from scratch (the conditions determine the rates uniquely):
/// - every liquid cell balances its flows to 1e-9 of the largest flow into it
///   or 1e-10 of the total rate (the solve stops at 1e-11 of it);
/// - stationary menisci: p_c = p_g − p_m ≤ 2σ/r (+1e-9 relative);
/// - moving full menisci: liquid supply f ≤ E (the meniscus recedes);
/// - the rates of a fresh regime built on the same state agree to 1e-7
///   of the total rate.
#[test]
fn meniscus_conditions_hold_and_rates_are_unique_at_every_event() {
    let s = viscous([5, 5, 10], WATER_NU);
    let sigma = s.water.surface_tension_n_m;
    let mut sim = Simulation::new(&s).unwrap();
    let mut checked = 0;
    let mut refills = 0;
    let mut several_moving = 0;
    let mut correction = 0.0f64;
    while !sim.is_dry() {
        let net = &sim.net;
        let phase = &sim.phase;
        let mut fresh = Viscous::new(&s, net, phase);
        let mut rates = Vec::new();
        fresh
            .rates(
                net,
                phase,
                pnm_producer::regime::FluxChange::All,
                &mut rates,
            )
            .expect("a cold-started solve converges");
        let total: f64 = phase
            .menisci
            .as_slice()
            .iter()
            .map(|&n| phase.node_flux_kg_s[n as usize])
            .sum();
        let mut got: Vec<(u32, f64)> = sim.rates().to_vec();
        got.sort_by_key(|r| r.0);
        rates.sort_by_key(|r| r.0);
        let diff = |a: &[(u32, f64)], b: &[(u32, f64)]| -> f64 {
            let mut d = 0.0f64;
            for &(t, q) in a {
                let o = b.iter().find(|r| r.0 == t).map_or(0.0, |r| r.1);
                d = d.max((q - o).abs());
            }
            d
        };
        let d = diff(&got, &rates).max(diff(&rates, &got));
        assert!(
            d <= 1e-7 * total,
            "event {}: incremental and fresh rates differ by {d:e} (total {total:e})",
            sim.events()
        );
        correction = correction.max(fresh.max_correction);
        let moving = fresh.moving_menisci();
        // Eq. 2 at every liquid cell, with the meniscus flows of its states.
        for c in 0..net.cell_count {
            if phase.state[c] != NodeState::Liquid {
                continue;
            }
            let pc = fresh.liquid_pressure_pa(c);
            let (mut sum, mut scale) = (0.0f64, 0.0f64);
            for k in net.neighbours(c) {
                let t = net.adj_throat[k] as usize;
                let j = net.adj_node[k] as usize;
                let r = net.throat_radius_m[t];
                let e = phase.throat_flux(net, t);
                let f = if phase.state[j] == NodeState::Liquid {
                    fresh.conductance(t) * (pc - fresh.liquid_pressure_pa(j))
                } else if moving.contains(&(t as u32)) {
                    let fill = phase.saturation_of(t).max(1e-6);
                    let f = fresh.conductance(t) / fill * (pc + 2.0 * sigma / r);
                    if phase.mass_kg[t] == phase.full_mass_kg[t] {
                        assert!(
                            f <= e * (1.0 + 1e-9) + 1e-9 * total,
                            "event {}: moving meniscus {t} is supplied {f:e} > E {e:e}",
                            sim.events()
                        );
                    }
                    f
                } else {
                    // Stationary: supplies E; its capillary pressure must hold.
                    let p_m = pc - e / fresh.conductance(t);
                    assert!(
                        -p_m <= 2.0 * sigma / r * (1.0 + 1e-9),
                        "event {}: stationary meniscus {t} at p_c {:e} > 2σ/r {:e}",
                        sim.events(),
                        -p_m,
                        2.0 * sigma / r
                    );
                    e
                };
                sum += f;
                scale = scale.max(f.abs());
            }
            assert!(
                sum.abs() <= 1e-9 * scale + 1e-10 * total,
                "event {}: cell {c} imbalance {sum:e} (largest flow {scale:e})",
                sim.events()
            );
        }
        refills += got.iter().filter(|r| r.1 < 0.0).count();
        if moving.len() > sim.cluster_count() as usize {
            several_moving += 1;
        }
        checked += 1;
        sim.step().unwrap();
    }
    println!(
        "{checked} events checked; {refills} refilling rates; {several_moving} events with more \
         moving menisci than clusters; largest mass correction {correction:e} of a cluster's rate"
    );
    assert!(correction <= 1e-9, "mass correction {correction:e}");
    assert!(checked > 300);
    assert!(
        several_moving > 0,
        "water should move several menisci per cluster"
    );
}

/// ν → 0: the pressure in a cluster becomes uniform, only the widest
/// meniscus moves, and the run converges to the nonviscous regime. Law, for
/// ν = ν_water·10⁻ᵏ, k = 1…6: the largest difference of any throat's
/// emptying time (relative to the drying time) does not grow with k, and at
/// k = 6 the invasion order is identical and emptying times, drying curve
/// (normalised rate vs S, max norm on a 0.005 grid of S) and drying time
/// agree to 1e-6.
#[test]
fn low_viscosity_limit_is_the_nonviscous_regime() {
    for p in [[5, 5, 10], [6, 6, 12]] {
        let (nv_order, nv_when, nv_t) = invasion(&scene(p, RegimeKind::Nonviscous));
        let nv_rec = record(&scene(p, RegimeKind::Nonviscous));
        let mut last = f64::INFINITY;
        for k in 1..=6 {
            let nu = WATER_NU * 10f64.powi(-k);
            let (order, when, t) = invasion(&viscous(p, nu));
            let mismatches = order.iter().zip(&nv_order).filter(|(a, b)| a != b).count()
                + order.len().abs_diff(nv_order.len());
            let times = time_distance(&when, &nv_when, nv_t);
            let dist = curve_distance(&record(&viscous(p, nu)).stats, &nv_rec.stats);
            let dt = (t / nv_t - 1.0).abs();
            println!(
                "{p:?} ν = {nu:.1e}: {mismatches} order mismatches, emptying times {times:.1e}, \
                 curve {dist:.1e}, drying time {dt:.1e}"
            );
            assert!(
                times <= last * 1.01 + 1e-12,
                "{p:?} ν = {nu:e}: times diverge"
            );
            last = times;
            if k == 6 {
                assert_eq!(mismatches, 0, "{p:?}: invasion order at ν = {nu:e}");
                assert!(times <= 1e-6, "{p:?}: emptying times {times:e}");
                assert!(dist <= 1e-6, "{p:?}: curve distance {dist:e}");
                assert!(dt <= 1e-6, "{p:?}: drying time differs by {dt:e}");
            }
        }
    }
}

/// ν → ∞: liquid flow stops and every meniscus drains its own flux (the
/// immobile regime). Law, for ν = ν_water·10ᵏ, k = 2, 4, 6: the largest
/// emptying-time difference falls with k; at k = 6 emptying times, drying
/// curve (L1 norm over S, see `curve_l1`) and drying time agree to 1e-4, and the invasion orders differ only
/// by swaps of throats that empty within 1e-4 of the drying time of each
/// other in the immobile run (symmetric near-ties, ordered by round-off).
#[test]
fn high_viscosity_limit_is_the_immobile_regime() {
    for p in [[5, 5, 10], [6, 6, 12]] {
        let (im_order, im_when, im_t) = invasion(&scene(p, RegimeKind::Immobile));
        let im_rec = record(&scene(p, RegimeKind::Immobile));
        let mut last = f64::INFINITY;
        for k in [2, 4, 6] {
            let nu = WATER_NU * 10f64.powi(k);
            let (order, when, t) = invasion(&viscous(p, nu));
            let times = time_distance(&when, &im_when, im_t);
            let dist = curve_l1(&record(&viscous(p, nu)).stats, &im_rec.stats);
            let dt = (t / im_t - 1.0).abs();
            let mut swaps = 0;
            let mut worst_swap = 0.0f64;
            for (a, b) in order.iter().zip(&im_order) {
                if a != b {
                    swaps += 1;
                    worst_swap =
                        worst_swap.max((im_when[*a as usize] - im_when[*b as usize]).abs() / im_t);
                }
            }
            println!(
                "{p:?} ν = {nu:.1e}: emptying times {times:.1e}, curve {dist:.1e}, drying time {dt:.1e}, \
                 {swaps} order swaps (immobile time gap ≤ {worst_swap:.1e})"
            );
            assert!(
                times < last,
                "{p:?}: emptying times did not converge at ν = {nu:e}"
            );
            last = times;
            if k == 6 {
                assert_eq!(order.len(), im_order.len());
                assert!(times <= 1e-4, "{p:?}: emptying times {times:e}");
                assert!(dist <= 1e-4, "{p:?}: curve distance {dist:e}");
                assert!(dt <= 1e-4, "{p:?}: drying time differs by {dt:e}");
                assert!(
                    worst_swap <= 1e-4,
                    "{p:?}: swapped throats {worst_swap:e} apart"
                );
            }
        }
    }
}

/// Fig. 6: with water at 20 °C the drying curve lies between the limits:
/// at every saturation of a 0.05 grid from 0.95 to 0.1, immobile − 0.02 ≤
/// water ≤ nonviscous + 0.02 (the margin covers the step structure of the
/// curves), the water curve is strictly inside somewhere, and the drying
/// times are ordered nonviscous ≤ water ≤ immobile.
#[test]
fn water_lies_between_the_limits() {
    let p = [5, 5, 10];
    let nv = record(&scene(p, RegimeKind::Nonviscous));
    let im = record(&scene(p, RegimeKind::Immobile));
    let w = record(&viscous(p, WATER_NU));
    let mut inside = 0;
    for k in 2..=19 {
        let s = 1.0 - 0.05 * k as f64;
        let (a, b, c) = (
            rate_at(&nv.stats, s),
            rate_at(&w.stats, s),
            rate_at(&im.stats, s),
        );
        println!("S = {s:.2}: nonviscous {a:.3}  water {b:.3}  immobile {c:.3}");
        assert!(
            b <= a.max(c) + 0.02 && b >= a.min(c) - 0.02,
            "S = {s}: water {b} outside [{c}, {a}]"
        );
        if b < a - 0.01 && b > c + 0.01 {
            inside += 1;
        }
    }
    assert!(inside > 0, "the water curve coincides with a limit");
    assert!(nv.end.time_s <= w.end.time_s && w.end.time_s <= im.end.time_s);
}

#[test]
fn same_seed_same_recording_and_zero_std_dries() {
    let mut s = viscous([5, 5, 8], WATER_NU);
    let a = common::without_timing(record(&s).messages);
    let b = common::without_timing(record(&s).messages);
    assert_eq!(a, b, "same seed, same recording");
    s.network.seed = 2;
    assert_ne!(a, common::without_timing(record(&s).messages));
    s.network.throat_radius_std_m = 0.0;
    let z1 = record(&s);
    let z2 = record(&s);
    assert_eq!(z1.stats, z2.stats);
    assert_eq!(z1.end.status, "dry");
}

/// The regime reports its work: meniscus iterations ≥ one per rate
/// evaluation, factorisations and CG iterations, cluster labelling on.
#[test]
fn effects_report_the_meniscus_iteration() {
    let rec = record(&viscous([5, 5, 10], WATER_NU));
    let it = rec.effect("meniscus_iteration");
    assert!(it.enabled && it.work > rec.end.events);
    println!(
        "{:.3} meniscus iterations per event",
        it.work as f64 / (rec.end.events + 1) as f64
    );
    assert!(rec.effect("liquid_pressure_factorisation").work >= 1);
    assert!(rec.effect("cluster_labelling").enabled);
    assert_eq!(rec.header.regime, protocol::LiquidRegime::Viscous);
}

#[test]
fn non_positive_or_nan_viscosity_is_refused_naming_the_key() {
    for nu in [0.0, -1e-6, f64::NAN, f64::INFINITY] {
        let s = viscous([5, 5, 10], nu);
        let mut sink = MemorySink::default();
        let err = pnm_producer::run(&s, &mut sink, &mut Silent).unwrap_err();
        match &err {
            Error::InvalidValue { key, .. } => assert_eq!(key, "water.kinematic_viscosity_m2_s"),
            other => panic!("ν = {nu}: {other}"),
        }
        assert!(err.to_string().contains("water.kinematic_viscosity_m2_s"));
        assert!(sink.messages.is_empty(), "bad input wrote output");
    }
    let err = Scene::load(None, &["water.kinematic_viscosity_m2_s=0".into()]).unwrap_err();
    assert!(
        err.to_string().contains("water.kinematic_viscosity_m2_s"),
        "{err}"
    );
}

/// Delegates to a viscous regime whose meniscus iteration is capped at one
/// iteration from the 20th rate evaluation on: the first later event whose
/// states change cannot converge.
struct CappedLater {
    inner: Viscous,
    calls: u32,
}

impl Regime for CappedLater {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn rates(
        &mut self,
        net: &pnm_producer::network::Network,
        phase: &pnm_producer::phase::Phase,
        changed: pnm_producer::regime::FluxChange<'_>,
        out: &mut Vec<(u32, f64)>,
    ) -> Result<(), RegimeError> {
        self.calls += 1;
        if self.calls == 20 {
            self.inner.set_max_iterations(1);
        }
        self.inner.rates(net, phase, changed, out)
    }
    fn on_emptied(
        &mut self,
        net: &pnm_producer::network::Network,
        phase: &pnm_producer::phase::Phase,
        t: usize,
        changed: &pnm_producer::phase::Emptied,
    ) {
        self.inner.on_emptied(net, phase, t, changed);
    }
    fn cluster_count(&self) -> u32 {
        self.inner.cluster_count()
    }
    fn effects(&self) -> Vec<protocol::EffectCounter> {
        self.inner.effects()
    }
}

/// A meniscus iteration that does not converge stops the run with an error
/// naming the event and the menisci, after the frames so far and an end
/// record with the reason have been written and the sink closed.
#[test]
fn non_converging_iteration_stops_cleanly_with_the_output_finalised() {
    let s = viscous([5, 5, 10], WATER_NU);
    let sim = Simulation::with_regime(&s, |scene, net, phase| {
        Box::new(CappedLater {
            inner: Viscous::new(scene, net, phase),
            calls: 0,
        })
    })
    .unwrap();
    let mut sink = MemorySink::default();
    let err = pnm_producer::run::run_simulation(
        &s,
        sim,
        std::time::Instant::now(),
        &mut sink,
        &mut Silent,
    )
    .unwrap_err();
    let msg = err.to_string();
    println!("{msg}");
    assert!(msg.contains("meniscus iteration did not converge"), "{msg}");
    assert!(msg.contains("throat ids"), "{msg}");
    let Error::Stalled { event, .. } = err else {
        panic!("{msg}")
    };
    assert!(event >= 19, "failed at event {event}");
    assert!(msg.contains(&format!("event {event}")), "{msg}");
    assert!(sink.finished, "sink not finished");
    let frames = sink
        .messages
        .iter()
        .filter(|m| matches!(m, Message::Stats(_)))
        .count() as u64;
    // Frames of the saturated state and of the states after events
    // 1..event−1; the state after the failing event has no rates (its
    // saturation is in the end record).
    assert_eq!(frames, event, "one frame per completed event");
    match sink.messages.last() {
        Some(Message::DryingEnd(e)) => {
            assert!(e.status.as_str().starts_with("failed:"), "{}", e.status);
            assert!(
                e.status.as_str().contains("meniscus iteration"),
                "{}",
                e.status
            );
            assert_eq!(e.events, event);
        }
        other => panic!("last message {other:?}"),
    }
}
