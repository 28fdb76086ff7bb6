//! Bonds made in the saturated equilibrium (`bond.created =
//! "saturated_equilibrium"`), against the laws they must satisfy. Each
//! test names the law it checks.

mod common;

use common::*;
use dem_consumer::Dem;
use dem_consumer::relax::{DynamicRelaxation, Relaxation};
use protocol::{ForceUpdate, Message};

const CREATED: &str = "bond.created=\"saturated_equilibrium\"";

/// The largest peak bond stress over all intact bonds, relative to σ̄_c.
fn largest_bond_stress(d: &Dem) -> f64 {
    let strength = d.params.parallel.expect("parallel bonds").normal_strength_pa;
    d.lattice
        .slots()
        .filter_map(|(dir, p)| d.bond_stresses_pa(dir, p))
        .map(|(sigma, tau)| sigma.abs().max(tau.abs()))
        .fold(0.0, f64::max)
        / strength
}

#[test]
fn bonds_made_under_a_load_that_stays_carry_nothing_and_never_break() {
    // Law: a bond made stress-free in an equilibrium carries only what
    // changes afterwards. Under the saturated load held for 2·10⁵ steps no
    // bond force appears and nothing breaks — at the paper scenes' f, at
    // the physical f (where bonds made unloaded break every one in the
    // first frame) and at 3× that.
    let dims = [4, 4, 6];
    let physical = 2.0 * 0.07275 / 103e-9 * 500e-9 * 500e-9;
    for f in [7e-8, physical, 3.0 * physical] {
        let mut d = dem(dims, ALUMINA, &[CREATED], f);
        d.particles
            .external_force_n
            .copy_from_slice(&capillary_forces(dims, f, &|_| 1.0));
        d.external_forces_changed();
        let made = d.create_bonds_in_equilibrium();
        assert!(made.converged, "f = {f:e}: {made:?}");
        let mut e = DynamicRelaxation::new(0.0, 200_000, 10, 0);
        let out = e.relax(&mut d, &mut |id, b, _| {
            panic!("f = {f:e}: bond {id} broke: {b:?}")
        });
        assert_eq!(out.bonds_broken, 0);
        let worst = largest_bond_stress(&d);
        eprintln!(
            "f = {f:e}: made after {} steps; largest bond stress {worst:e} of σ̄_c",
            made.steps
        );
        assert!(worst < 1e-3, "f = {f:e}: bonds carry {worst:e} of σ̄_c");
    }
}

/// A pair along x: `compress` pushes the two together in frame 0 (the
/// bond is made there), then frame 1 pulls with `pull` net (positive =
/// apart). Returns whether the bond broke, and the bond's normal force
/// (positive = compression) at the end.
fn pair_after(created: bool, compress: f64, pull: f64) -> (bool, f64) {
    let mut over = vec!["damping.ratio=0.7"];
    if created {
        over.push(CREATED);
    }
    let mut d = dem([2, 1, 1], ALUMINA, &over, 1.0);
    d.particles.external_force_n[0] = [compress, 0.0, 0.0];
    d.particles.external_force_n[1] = [-compress, 0.0, 0.0];
    d.external_forces_changed();
    if created {
        assert!(d.create_bonds_in_equilibrium().converged);
    } else {
        let mut e = DynamicRelaxation::new(1e-12, 2_000_000, 10, 0);
        assert!(e.relax(&mut d, &mut |_, _, _| {}).converged);
    }
    d.particles.external_force_n[0] = [-pull, 0.0, 0.0];
    d.particles.external_force_n[1] = [pull, 0.0, 0.0];
    d.external_forces_changed();
    let mut broke = false;
    let mut e = DynamicRelaxation::new(1e-12, 2_000_000, 10, 20_000);
    e.relax(&mut d, &mut |_, _, _| broke = true);
    // Bond normal force = −σ A for a pair pulled along its axis (no
    // moment), or 0 once broken.
    let pb = d.params.parallel.unwrap();
    let f_n = d.bond_stresses_pa(0, 0).map_or(0.0, |(sigma, _)| -sigma * pb.area_m2);
    (broke, f_n)
}

#[test]
fn a_bond_made_under_compression_breaks_at_its_strength_of_the_added_pull() {
    // Law: the bond carries the load added after it was made. A pair
    // squeezed by P = 5 σ̄_c A, bonded there, then pulled apart (ramped,
    // so no overshoot): once the contact has opened the bond alone carries
    // the pull, and it breaks when the pull reaches σ̄_c A. Before that,
    // at a pull of 0.9 σ̄_c A, it holds and carries exactly that tension.
    let strength = 1.6e4 * std::f64::consts::PI * (0.5858f64 * 250e-9).powi(2);
    let p = 5.0 * strength;
    let (broke, f_n) = pair_after(true, p, 0.9 * strength);
    assert!(!broke);
    assert!(
        ((-f_n) - 0.9 * strength).abs() < 1e-6 * strength,
        "bond tension {} vs {}",
        -f_n,
        0.9 * strength
    );
    let (broke, _) = pair_after(true, p, 1.01 * strength);
    assert!(broke, "a pull of 1.01 σ̄_c A must break it");
}

#[test]
fn a_bond_made_under_load_holds_what_the_contacts_carried() {
    // Law: what the packing carried when the bonds were made stays in the
    // contacts. Squeezed by P, a pair bonded unloaded shares P between its
    // springs (the bond takes k̄A/(K + k̄A) of it); bonded in that state,
    // the bond carries nothing and the contact all of P.
    let p = 1e-9;
    let (_, unloaded) = pair_after(false, p, -p);
    let (_, created) = pair_after(true, p, -p);
    let pb = {
        let d = dem([2, 1, 1], ALUMINA, &[], 1.0);
        (d.params.parallel.unwrap().normal_n_m, d.params.contact.normal_stiffness_n_m)
    };
    let share = pb.0 / (pb.0 + pb.1);
    assert!((unloaded - share * p).abs() < 1e-6 * p, "{unloaded:e} vs {:e}", share * p);
    assert!(created.abs() < 1e-6 * p, "created bond carries {created:e}");
}

#[test]
fn the_creation_is_refused_where_it_does_not_apply() {
    // Contact bonds (the soft gel of Fig. 14) are made unloaded, as the
    // paper states; the key is refused for them and for the static engine.
    for (text, extra) in [
        (GEL, "relaxation.engine=\"dynamic\""),
        (ALUMINA, "relaxation.engine=\"static\""),
    ] {
        let s = source(text, &[CREATED, extra]);
        let err = s.resolve(R, 1e-8).unwrap_err().to_string();
        assert!(err.contains("bond.created"), "{err}");
    }
}

#[test]
fn a_replay_makes_the_bonds_in_the_first_frame_only() {
    // Law: with the saturated frame held, a replay with bonds made in it
    // breaks nothing even at the physical force scale, where bonds made
    // unloaded all break in frame 0.
    let dims = [4, 4, 5];
    let physical = 2.0 * 0.07275 / 103e-9 * 500e-9 * 500e-9;
    let load = capillary_forces(dims, physical, &|_| 1.0);
    let header = header(dims.map(|v| v as u32), physical);
    let frames = (0..3).map(|seq| {
        Message::Forces(frame(
            seq,
            protocol::DryingPeriod::First,
            ForceUpdate::Keyframe {
                force_n: load.clone(),
            },
        ))
    });
    let msgs: Vec<Message> = std::iter::once(Message::Header(header)).chain(frames).collect();
    let breaks = |over: &[&str]| {
        let (out, summary) = run(msgs.clone(), &source(ALUMINA, over), 1);
        assert_eq!(summary.status, "complete", "{over:?}: {}", summary.status);
        out.iter()
            .filter(|m| matches!(m, Message::BondBreak(_)))
            .count()
    };
    assert_eq!(breaks(&[CREATED]), 0);
    assert!(breaks(&[]) > 0, "bonds made unloaded must break at the physical f");
}
