//! Bonds made in the saturated equilibrium (`bond.created =
//! "saturated_equilibrium"`), against the laws they must satisfy, for both
//! engines. Each test names the law it checks.

mod common;

use common::*;
use dem_consumer::Dem;
use dem_consumer::bond_creation::create_in_saturated_equilibrium;
use dem_consumer::material::BondCreation;
use dem_consumer::relax::{DynamicRelaxation, Engine, Relaxation};
use dem_consumer::static_relax::{StaticRelaxation, StaticSettings};
use protocol::{DryingPeriod, ForceUpdate, Message};

const CREATED: &str = "bond.created=\"saturated_equilibrium\"";
/// The physical force scale `(2σ/r̄)·L²` of the paper's network \[N\].
const PHYSICAL_F_N: f64 = 2.0 * 0.07275 / 103e-9 * 500e-9 * 500e-9;
/// Table 1's bond strength \[Pa\].
const STRENGTH_PA: f64 = 1.6e4;

/// The two engines: dynamic relaxation held for `steps` (tolerance 0: it
/// never stops early) and the static solve.
fn engines(steps: u64) -> [(&'static str, Engine); 2] {
    [
        (
            "dynamic",
            Engine::Dynamic(DynamicRelaxation::new(0.0, steps, 10, 0)),
        ),
        (
            "static",
            Engine::Static(Box::new(StaticRelaxation::new(StaticSettings::default()))),
        ),
    ]
}

/// Table 1 aggregate under the saturated load of force scale `f`.
fn saturated(dims: [usize; 3], f: f64, overrides: &[&str]) -> Dem {
    let mut d = dem(dims, ALUMINA, overrides, f);
    d.particles
        .external_force_n
        .copy_from_slice(&capillary_forces(dims, f, &|_| 1.0));
    d.external_forces_changed();
    d
}

/// The largest stress that counts toward a bond's strength, over all
/// intact bonds, relative to σ̄_c (`ratio`), or in Pa per bond.
fn counted_stresses_pa(e: &Engine, d: &Dem) -> Vec<(f64, f64)> {
    d.lattice
        .slots()
        .filter_map(|(dir, p)| e.counted_bond_stresses_pa(d, dir, p))
        .collect()
}

fn largest_ratio(e: &Engine, d: &Dem) -> f64 {
    counted_stresses_pa(e, d)
        .into_iter()
        .map(|(s, t)| s.abs().max(t.abs()))
        .fold(0.0, f64::max)
        / STRENGTH_PA
}

#[test]
fn bonds_made_under_a_load_that_stays_carry_nothing_and_never_break() {
    // Law: a bond made stress-free in an equilibrium carries (toward its
    // strength) only what changes afterwards. Under the saturated load
    // held on — 2·10⁵ more steps, or a second static solve — nothing
    // breaks and no counted stress appears, at the paper scenes' f, at the
    // physical f (where bonds made unloaded break in the first frame: the
    // check is not vacuous) and at 3× that.
    let dims = [4, 4, 6];
    for f in [7e-8, PHYSICAL_F_N, 3.0 * PHYSICAL_F_N] {
        for (name, mut e) in engines(200_000) {
            let mut d = saturated(dims, f, &[CREATED]);
            let made = create_in_saturated_equilibrium(&mut d, &mut e);
            assert!(made.converged, "{name}, f = {f:e}: {made:?}");
            assert_eq!(made.bonds_broken, 0);
            let out = e.relax(&mut d, &mut |id, b, _| {
                panic!("{name}, f = {f:e}: bond {id} broke: {b:?}")
            });
            assert_eq!(out.bonds_broken, 0);
            let worst = largest_ratio(&e, &d);
            eprintln!(
                "{name}, f = {f:e}: made in {} steps; largest counted stress {worst:e} σ̄_c",
                made.steps
            );
            // The static solve is exact; the dynamic state goes on
            // creeping in the soft bond modes from its 10⁻¹³ residual
            // (measured 6·10⁻⁷ σ̄_c at f = 7·10⁻⁸ N, 3·10⁻⁶ at the physical
            // f), far from the ≥ 1 σ̄_c that breaks bonds made unloaded.
            let bound = if name == "static" { 1e-9 } else { 1e-4 };
            assert!(
                worst < bound,
                "{name}, f = {f:e}: bonds carry {worst:e} of σ̄_c"
            );
        }
    }
    // The same load breaks bonds made unloaded at the physical f.
    let mut d = saturated(dims, PHYSICAL_F_N, &[]);
    let mut e = DynamicRelaxation::new(1e-9, 200_000, 10, 0);
    let mut broke = 0;
    e.relax(&mut d, &mut |_, _, _| broke += 1);
    assert!(
        broke > 0,
        "bonds made unloaded should break at the physical f"
    );
}

/// A pair along x squeezed by `squeeze` [N] in frame 0, in which the bond
/// is made, then pulled apart by `pull` [N] net (loaded over 2·10⁴ steps
/// with the dynamic engine: no overshoot). Whether the bond broke, and the
/// tension that counts toward its strength \[N\] at the end (0 if broken).
fn squeezed_then_pulled(e: &mut Engine, squeeze: f64, pull: f64) -> (bool, f64) {
    let mut d = dem([2, 1, 1], ALUMINA, &[CREATED], 1.0);
    if let Engine::Dynamic(dy) = e {
        dy.load_ramp_steps = 20_000;
    }
    d.particles.external_force_n[0] = [squeeze, 0.0, 0.0];
    d.particles.external_force_n[1] = [-squeeze, 0.0, 0.0];
    d.external_forces_changed();
    assert!(create_in_saturated_equilibrium(&mut d, e).converged);
    d.particles.external_force_n[0] = [-pull, 0.0, 0.0];
    d.particles.external_force_n[1] = [pull, 0.0, 0.0];
    d.external_forces_changed();
    let mut broke = false;
    let out = e.relax(&mut d, &mut |_, _, _| broke = true);
    assert!(out.converged || broke, "{out:?}");
    let area = d.params.bond.parallel().unwrap().area_m2;
    // Along its axis the pair bends nothing: σ = −F_n/A.
    let tension = e
        .counted_bond_stresses_pa(&d, 0, 0)
        .map_or(0.0, |(sigma, _)| sigma * area);
    (broke, tension)
}

#[test]
fn a_bond_made_under_compression_breaks_at_its_strength_of_the_added_load() {
    // Law: the bond's strength is spent by the load added after it was
    // made. Squeezed by P, the pair's overlap δ₀ = P/(k_c + k_b) is shared
    // by the contact (k_c = k_n/2) and the bond (k_b = k̄_n A), which locks
    // in k_b δ₀. Pulled by T, the contact opens and the bond carries T
    // alone: the tension that counts is T + k_b δ₀, so it breaks at
    // T = σ̄_c A − k_b δ₀. Both engines, P = 5 σ̄_c A.
    let d = dem([2, 1, 1], ALUMINA, &[CREATED], 1.0);
    let pb = *d.params.bond.parallel().unwrap();
    let (kb, kc) = (pb.normal_n_m, d.params.contact.normal_stiffness_n_m);
    let strength = STRENGTH_PA * pb.area_m2;
    let p = 5.0 * strength;
    let locked = p * kb / (kb + kc);
    let pull_to_break = strength - locked;
    for (name, mut e) in engines(2_000_000) {
        if let Engine::Dynamic(dy) = &mut e {
            dy.tolerance = 1e-12;
        }
        let pull = 0.97 * pull_to_break;
        let (broke, tension) = squeezed_then_pulled(&mut e, p, pull);
        assert!(!broke, "{name}: broke below its strength");
        assert!(
            (tension - (pull + locked)).abs() < 1e-6 * strength,
            "{name}: counted tension {tension:e} vs T + k_b δ₀ = {:e}",
            pull + locked
        );
        let (broke, _) = squeezed_then_pulled(&mut e, p, 1.01 * pull_to_break);
        assert!(
            broke,
            "{name}: a pull just past σ̄_c A − k_b δ₀ must break it"
        );
    }
}

#[test]
fn both_engines_count_the_same_stresses_after_the_bonds_are_made() {
    // Law: both engines solve the same statics. Frictionless (a unique,
    // path-independent equilibrium) and with bonds too strong to break,
    // the aggregate is bonded in the saturated frame and then every
    // throat releases between none and half of its capillary force
    // (uneven, and every contact stays closed); the stresses that count toward the bonds' strength
    // agree between the converged dynamic engine and the static solve up
    // to the dynamic kernel's exact kinematics: the locked-in moments,
    // larger than the added ones, are taken off in a pair frame that turns
    // by O(u/R) in the dynamic engine only (measured 2.7·10⁻³ of the
    // largest counted stress at u/R = 1.1·10⁻⁴).
    let dims = [4, 4, 6];
    let f = 7e-8;
    let over = [CREATED, "contact.friction=0", "bond.strength_pa=1e30"];
    let dried = capillary_forces(dims, f, &|face| 0.5 + 0.5 * face_hash(face));
    let mut stresses = Vec::new();
    for (name, mut e) in engines(0) {
        if let Engine::Dynamic(dy) = &mut e {
            (dy.tolerance, dy.max_steps) = (1e-13, 2_000_000);
        }
        let mut d = saturated(dims, f, &over);
        assert!(create_in_saturated_equilibrium(&mut d, &mut e).converged);
        d.particles.external_force_n.copy_from_slice(&dried);
        d.external_forces_changed();
        let out = e.relax(&mut d, &mut |_, _, _| unreachable!("unbreakable"));
        assert!(out.converged, "{name}: {out:?}");
        stresses.push((counted_stresses_pa(&e, &d), d.max_displacement_m() / R));
    }
    let (dynamic, u_over_r) = &stresses[0];
    let (stat, _) = &stresses[1];
    let scale = stat
        .iter()
        .map(|(s, t)| s.abs().max(t.abs()))
        .fold(0.0, f64::max);
    assert!(
        scale > 1e-3 * STRENGTH_PA,
        "the dried half must load the bonds"
    );
    let diff = dynamic
        .iter()
        .zip(stat)
        .map(|(a, b)| (a.0 - b.0).abs().max((a.1 - b.1).abs()))
        .fold(0.0, f64::max)
        / scale;
    eprintln!("counted stresses: dynamic vs static {diff:e} at u/R = {u_over_r:e}");
    assert!(diff < 1e-2, "dynamic vs static {diff:e}");
}

#[test]
fn contact_bonds_are_made_unloaded_and_the_default_is_unchanged() {
    // The soft gel of Fig. 14 (contact bonds) is bonded unloaded, as the
    // paper states ("equilibrium with no capillary forces"); asking for the
    // saturated equilibrium there is refused by name. Without the key every
    // material starts unloaded.
    for text in [GEL, ALUMINA] {
        let m = source(text, &[]).resolve(R, 1e-8).unwrap();
        assert_eq!(m.bond_created, BondCreation::Unloaded);
    }
    let err = source(GEL, &[CREATED])
        .resolve(R, 1e-8)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("bond.created") && err.contains("parallel"),
        "{err}"
    );
}

#[test]
fn a_replay_makes_the_bonds_in_its_first_frame_only() {
    // Law: with the saturated frame held for three frames, a replay whose
    // bonds are made in it breaks nothing even at the physical force scale
    // (both engines), while bonds made unloaded break in frame 0; then a
    // drying frame loads the bonds made in frame 0 and breaks some.
    let dims = [4, 4, 5];
    let wet = capillary_forces(dims, PHYSICAL_F_N, &|_| 1.0);
    let dry = capillary_forces(dims, PHYSICAL_F_N, &|f| f64::from(f.corner[2] < 2));
    let frames = [&wet, &wet, &wet, &dry]
        .into_iter()
        .enumerate()
        .map(|(seq, load)| {
            Message::Forces(frame(
                seq as u64,
                DryingPeriod::First,
                ForceUpdate::Keyframe {
                    force_n: load.clone(),
                },
            ))
        });
    let header = header(dims.map(|v| v as u32), PHYSICAL_F_N);
    let msgs: Vec<Message> = std::iter::once(Message::Header(header))
        .chain(frames)
        .collect();
    let breaks_per_frame = |over: &[&str]| {
        let (out, summary) = run(msgs.clone(), &source(ALUMINA, over), 1);
        assert_eq!(summary.status, "complete", "{over:?}: {}", summary.status);
        let mut per = [0u32; 4];
        for m in &out {
            if let Message::BondBreak(b) = m {
                per[b.frame_seq as usize] += 1;
            }
        }
        let first = &equilibria(&out)[0];
        (per, first.converged)
    };
    for engine in [
        "relaxation.engine=\"dynamic\"",
        "relaxation.engine=\"static\"",
    ] {
        let (unloaded, _) = breaks_per_frame(&[engine]);
        assert!(unloaded[0] > 0, "{engine}: unloaded {unloaded:?}");
        let (made, converged) = breaks_per_frame(&[engine, CREATED]);
        assert!(converged, "{engine}: frame 0 must be an equilibrium");
        assert_eq!(made[..3], [0, 0, 0], "{engine}: {made:?}");
        assert!(
            made[3] > 0,
            "{engine}: the drying frame must load the bonds: {made:?}"
        );
    }
}
