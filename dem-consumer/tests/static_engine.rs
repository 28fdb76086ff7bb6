//! The static (implicit) engine against the laws it must satisfy and
//! against the dynamic engine. Each test names the law it checks.

mod common;

use common::*;
use dem_consumer::Dem;
use dem_consumer::kernel::BreakEvent;
use dem_consumer::relax::{DynamicRelaxation, RelaxOutcome, Relaxation};
use dem_consumer::static_relax::{StaticCounters, StaticRelaxation, StaticSettings};
use dem_consumer::vec3::{V3, norm};
use protocol::{CrackKind, Message};

fn solve_static(
    dem: &mut Dem,
    engine: &mut StaticRelaxation,
) -> (RelaxOutcome, Vec<(u32, BreakEvent, u64)>) {
    dem.external_forces_changed();
    let mut breaks = Vec::new();
    let out = engine.relax(dem, &mut |id, b, k| breaks.push((id, *b, k)));
    assert!(out.failure.is_none(), "{:?}", out.failure);
    (out, breaks)
}

/// Lattice of the engine-path equivalence tests (large enough to break
/// tens of bonds, small enough for a tight reference run).
const PATHS_DIMS: [usize; 3] = [4, 4, 6];
/// Table 1's parallel-bond strength \[Pa\], the scale of the stress checks.
const PATHS_STRENGTH_PA: f64 = 1.6e4;

/// The breaking case of the engine-path equivalence tests: a drying load
/// at force scale 10⁻⁷ N, scaled by each of `factors` in turn (one frame
/// each, every one must converge), on the Table 1 lattice with
/// `overrides`. The breaks of all frames in order and the engine's
/// counters; `each` sees the state after every frame.
fn breaks_under_loads(
    overrides: &[&str],
    settings: StaticSettings,
    factors: &[f64],
    mut each: impl FnMut(&Dem),
) -> (Vec<(u32, BreakEvent, u64)>, StaticCounters) {
    let fs = 1e-7;
    let load = drying_load(PATHS_DIMS, fs);
    let mut s = dem(PATHS_DIMS, ALUMINA, overrides, fs);
    let mut engine = StaticRelaxation::new(settings);
    let mut all = Vec::new();
    for &factor in factors {
        for (f, l0) in s.particles.external_force_n.iter_mut().zip(&load) {
            *f = l0.map(|v| v * factor);
        }
        let (out, breaks) = solve_static(&mut s, &mut engine);
        assert!(out.converged, "load ×{factor}: {out:?}");
        all.extend(breaks);
        each(&s);
    }
    (all, engine.counters())
}

/// Two engine paths reached the same equilibria: the same breaks (bond,
/// kind, order in the frame) at the same stresses, to 10⁻⁹ of `strength`.
fn assert_same_breaks(a: &[(u32, BreakEvent, u64)], b: &[(u32, BreakEvent, u64)], strength: f64) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert_eq!((x.0, x.1.kind, x.2), (y.0, y.1.kind, y.2));
        for (u, v) in [
            (x.1.normal_stress_pa, y.1.normal_stress_pa),
            (x.1.shear_stress_pa, y.1.shear_stress_pa),
        ] {
            assert!((u - v).abs() < 1e-9 * strength, "{x:?} vs {y:?}");
        }
    }
}

fn solve_dynamic(dem: &mut Dem, tolerance: f64, max_steps: u64) -> RelaxOutcome {
    dem.external_forces_changed();
    let mut e = DynamicRelaxation::new(tolerance, max_steps, 1, 0);
    e.relax(dem, &mut |_, _, _| panic!("no bond may break here"))
}

/// Static vs dynamic on a compressed lattice (every contact closed, bonds
/// unbreakable). The load is tiny (force scale 10⁻¹² N, displacements
/// ~10⁻⁹ R) so that the dynamic engine's exact geometry (current normals,
/// exact overlap) differs from linear statics by ≪ 10⁻⁶.
fn static_vs_dynamic(dims: [usize; 3], text: &str, overrides: &[&str], tolerance: f64) {
    let fs = 1e-12;
    let load = capillary_forces(dims, fs, &|_| 1.0);
    let mut d = dem(dims, text, overrides, fs);
    d.particles.external_force_n.copy_from_slice(&load);
    let out = solve_dynamic(&mut d, tolerance, 6_000_000);
    assert!(out.converged, "dynamic did not converge: {out:?}");
    let mut s = dem(dims, text, overrides, fs);
    s.particles.external_force_n.copy_from_slice(&load);
    let mut engine = StaticRelaxation::new(StaticSettings::default());
    let (sout, breaks) = solve_static(&mut s, &mut engine);
    assert!(breaks.is_empty());
    assert!(sout.converged, "{sout:?}");
    // The premise: every contact is closed (compressed) in both solutions.
    let l = s.lattice.clone();
    for dir in 0..3 {
        for p in 0..l.particle_count {
            if l.slot_has_bond(dir, p) {
                assert!(
                    engine.contact_closed(dir, p).unwrap(),
                    "pair {dir}/{p} open"
                );
                let (f_n, _) = d.bond_force_components(dir, p);
                assert!(f_n > 0.0, "dynamic pair {dir}/{p} not compressed");
            }
        }
    }
    let diff = max_rel_diff(&s.particles.displacement_m, &d.particles.displacement_m);
    eprintln!(
        "static vs dynamic: {diff:e} after {} dynamic steps",
        out.steps
    );
    assert!(
        diff < 1e-6,
        "static vs dynamic displacements differ by {diff:e}"
    );
}

#[test]
fn static_equals_dynamic_for_parallel_bonds_and_contacts() {
    // Law: linear statics of the parallel-bond lattice (normal, shear,
    // bending, twist springs k̄A, k̄I, k̄J plus compressed contacts K = k/2)
    // is the limit the damped dynamics relaxes to. Frictionless contacts:
    // a frictional contact's shear history starts at the step it closes,
    // which a static solve cannot know.
    static_vs_dynamic(
        [3, 3, 4],
        ALUMINA,
        &["bond.strength_pa=1e12", "contact.friction=0"],
        1e-13,
    );
}

#[test]
fn static_equals_dynamic_for_contact_bonds() {
    // Law: contact bonds are the contact springs K_n, K_s = k/2 in both
    // signs (no rotation for Table 4), and the static solve is their
    // equilibrium.
    static_vs_dynamic(
        [3, 3, 4],
        GEL,
        &["bond.strength_over_force_scale=1e9"],
        1e-10,
    );
}

/// A drying-like, non-uniform load: half the faces wet.
fn drying_load(dims: [usize; 3], fs: f64) -> Vec<V3> {
    capillary_forces(dims, fs, &|f| if face_hash(f) < 0.5 { 1.0 } else { 0.0 })
}

#[test]
fn static_solution_balances_force_and_moment_at_every_particle() {
    // Law: static equilibrium — at every particle, capillary force + Σ pair
    // forces = 0 and Σ pair moments = 0 (Table 1 with friction: contacts
    // open, stick and slip in the active set), to round-off.
    let dims = [4, 4, 6];
    let fs = 1e-9;
    let mut s = dem(
        dims,
        ALUMINA,
        &["bond.strength_pa=1e12", "contact.friction=0"],
        fs,
    );
    s.particles
        .external_force_n
        .copy_from_slice(&drying_load(dims, fs));
    let mut engine = StaticRelaxation::new(StaticSettings::default());
    let (out, _) = solve_static(&mut s, &mut engine);
    assert!(out.converged, "{out:?}");
    assert!(out.balance.value() < 1e-12, "{out:?}");
    assert_eq!(out.kinetic_energy_j, 0.0);
    let fmax = s
        .particles
        .external_force_n
        .iter()
        .map(|&f| norm(f))
        .fold(0.0, f64::max);
    let imbalance = engine.particle_imbalance(&s).unwrap();
    for (p, (f, m)) in imbalance.iter().enumerate() {
        assert!(norm(*f) < 1e-12 * fmax, "particle {p}: net force {f:?}");
        assert!(
            norm(*m) < 1e-12 * fmax * R,
            "particle {p}: net moment {m:?}"
        );
    }
    // Law: Coulomb — no contact carries more shear than μ F_n (the committed
    // contact shear is stored in the shared state).
    let l = s.lattice.clone();
    for dir in 0..3 {
        for p in 0..l.particle_count {
            if !l.slot_has_bond(dir, p) {
                continue;
            }
            let fs_c = norm(s.bonds.dirs[dir].contact_shear_n[p]);
            let q = p + l.strides[dir];
            let overlap =
                -(s.particles.displacement_m[q][dir] - s.particles.displacement_m[p][dir]);
            let fn_c = 1.5e4 * overlap.max(0.0);
            assert!(fs_c <= 0.5 * fn_c * (1.0 + 1e-9) + 1e-30, "pair {dir}/{p}");
        }
    }
}

/// Law (Coulomb friction, compression-only contacts, exactly): every
/// closed contact is in compression with `|F_s| ≤ μ F_n`, every open one
/// has no overlap and no friction (to the slip iteration's tolerance,
/// 10⁻¹² of `load_n`, the largest load). Returns how many contacts are at
/// the limit (slipping). `F_n` uses the linear overlap the static engine
/// solves for (the exact overlap differs by `|δ_s|²/4R`).
fn coulomb_admissible(s: &Dem, engine: &StaticRelaxation, load_n: f64) -> usize {
    let (kn, mu) = (
        s.params.contact.normal_stiffness_n_m,
        s.params.contact.friction,
    );
    let l = &s.lattice;
    let mut at_limit = 0;
    for dir in 0..3 {
        for p in 0..l.particle_count {
            if !l.slot_has_bond(dir, p) {
                continue;
            }
            let q = p + l.strides[dir];
            let overlap =
                -(s.particles.displacement_m[q][dir] - s.particles.displacement_m[p][dir]);
            let f_s = norm(s.bonds.dirs[dir].contact_shear_n[p]);
            if engine.contact_closed(dir, p).unwrap() {
                let limit = mu * kn * overlap;
                assert!(overlap >= 0.0, "closed contact {dir}/{p} in tension");
                assert!(
                    f_s <= limit * (1.0 + 1e-9) + 1e-12 * load_n,
                    "pair {dir}/{p}: |F_s| {f_s} > μ F_n {limit}"
                );
                if limit > 1e-6 * load_n && f_s >= limit * (1.0 - 1e-9) {
                    at_limit += 1;
                }
            } else {
                assert!(overlap <= 0.0, "open contact {dir}/{p} overlaps");
                assert!(f_s <= 1e-12 * load_n, "open contact {dir}/{p}: |F_s| {f_s}");
            }
        }
    }
    at_limit
}

#[test]
fn frictional_contacts_slip_at_mu_fn_and_open_in_tension() {
    // Law: Coulomb friction and compression-only contacts, exactly —
    // every closed contact has |F_s| ≤ μ F_n (some at the limit: slip),
    // every contact in tension is open and carries nothing; the free
    // particles are in equilibrium. Unbonded frictional lattice on a held
    // base, pressed down and pushed sideways.
    let dims = [3, 3, 3];
    let mut s = dem(dims, CONTACTS, &[], 1.0);
    let l = s.lattice.clone();
    for p in 0..l.particle_count {
        let c = l.coords(p);
        if c[2] == 0 {
            s.particles.inverse_mass_kg[p] = 0.0;
        }
        if c[2] == 2 {
            // Down 1, sideways 0.8 (> μ = 0.5): the top layer must slide on
            // the middle one unless the others hold it.
            s.particles.external_force_n[p] = [0.8e-9, 0.0, -1e-9 * (1.0 + c[0] as f64)];
        }
    }
    let mut engine = StaticRelaxation::new(StaticSettings::default());
    let (out, _) = solve_static(&mut s, &mut engine);
    assert!(out.converged, "{out:?}");
    assert!(out.steps > 1, "the slip limits must iterate: {out:?}");
    let imbalance = engine.particle_imbalance(&s).unwrap();
    for (p, (f, _)) in imbalance.iter().enumerate() {
        if s.particles.inverse_mass_kg[p] > 0.0 {
            assert!(norm(*f) < 1e-11 * 3e-9, "particle {p}: net force {f:?}");
        }
    }
    let at_limit = coulomb_admissible(&s, &engine, 3e-9);
    assert!(at_limit > 0, "the load was meant to make contacts slip");
}

#[test]
fn frictional_bonded_lattice_breaks_into_a_coulomb_equilibrium() {
    // Law: Coulomb friction with breaking parallel bonds (Table 1 as is,
    // μ = 0.5): after every frame — a load that breaks bonds, a larger
    // one, then half of it (unloading: slip is path-dependent) — each free
    // particle is in force balance to round-off, every closed contact has
    // |F_s| ≤ μ F_n with some exactly at the limit (slipping), and no
    // contact carries tension. (This is the case whose slip fixed point
    // never converged: every break round hit the old active set's cap.)
    let dims = [4, 4, 6];
    let fs = 1e-7;
    let load = drying_load(dims, fs);
    let mut s = dem(dims, ALUMINA, &[], fs);
    assert_eq!(s.params.contact.friction, 0.5, "Table 1 friction");
    let mut engine = StaticRelaxation::new(StaticSettings::default());
    let mut total_breaks = 0;
    let mut at_limit = 0;
    for factor in [1.0, 1.5, 0.5] {
        for (f, l0) in s.particles.external_force_n.iter_mut().zip(&load) {
            *f = l0.map(|v| v * factor);
        }
        let (out, breaks) = solve_static(&mut s, &mut engine);
        total_breaks += breaks.len();
        assert!(out.converged, "load ×{factor}: {out:?}");
        let fmax = s
            .particles
            .external_force_n
            .iter()
            .map(|f| norm(*f))
            .fold(0.0, f64::max);
        let imbalance = engine.particle_imbalance(&s).unwrap();
        for (p, (f, _)) in imbalance.iter().enumerate() {
            assert!(
                norm(*f) < 1e-10 * fmax,
                "load ×{factor}, particle {p}: net force {f:?}"
            );
        }
        at_limit += coulomb_admissible(&s, &engine, fmax);
    }
    assert!(total_breaks > 0, "the load was meant to break bonds");
    assert!(at_limit > 0, "the load was meant to make contacts slip");
    eprintln!("{total_breaks} breaks, {at_limit} contacts at the limit");
}

#[test]
fn inexact_coulomb_iteration_gives_the_tight_solution() {
    // Law: the Coulomb fixed point has one solution whatever the accuracy
    // of its intermediate Tresca solves, as long as the last one is
    // tight. With friction (Table 1, μ = 0.5) and breaking bonds, solving
    // every intermediate Tresca problem only to 0.1 of the next slip-limit
    // change gives the same breaks in the same order at the same stresses
    // (10⁻⁹ of the strength) and every frame converged, for fewer
    // preconditioner applications than solving each one to 10⁻¹⁴.
    let run = |forcing: f64| {
        let settings = StaticSettings {
            outer_forcing: forcing,
            ..Default::default()
        };
        breaks_under_loads(&[], settings, &[1.0, 1.5, 0.5], |_| {})
    };
    let (tight_breaks, tight) = run(0.0);
    let (loose_breaks, loose) = run(StaticSettings::default().outer_forcing);
    assert!(tight_breaks.len() > 5, "the load was meant to break bonds");
    assert_same_breaks(&tight_breaks, &loose_breaks, PATHS_STRENGTH_PA);
    eprintln!("tight {tight:?}\nloose {loose:?}");
    assert!(
        loose.solves < tight.solves,
        "loose {loose:?} vs tight {tight:?}"
    );
}

#[test]
fn low_rank_update_gives_the_refactorised_solution() {
    // Law (Woodbury identity): after bonds break and contacts open, K0⁻¹
    // updated by the low-rank columns is the exact inverse of the current
    // stiffness, so the engine with the update reaches the same equilibria
    // as with refactorisation and PCG alone: the same breaks in the same
    // order (ties within 10⁻⁹ go to the lower id, so round-off cannot
    // reorder mirror bonds) at the same stresses (10⁻⁹ of the strength),
    // the same displacements (10⁻⁹) while no particle is loose — with
    // fewer factorisations and PCG iterations. (Once bonds around a particle are gone, a
    // frictionless contact lets it slide freely: its displacement along
    // that mechanism is not unique, its forces are.)
    let run = |columns: usize| {
        let settings = StaticSettings {
            low_rank_columns: columns,
            ..Default::default()
        };
        let mut first_disp = Vec::new();
        let (breaks, counters) = breaks_under_loads(
            &["contact.friction=0"],
            settings,
            &[1.0, 1.5, 0.5, 2.0],
            |s| {
                if first_disp.is_empty() {
                    first_disp = s.particles.displacement_m.clone();
                }
            },
        );
        (breaks, first_disp, counters)
    };
    let (plain_breaks, plain_disp, plain) = run(0);
    let (lr_breaks, lr_disp, lr) = run(StaticSettings::default().low_rank_columns);
    assert!(plain_breaks.len() > 10, "the load was meant to break bonds");
    assert_same_breaks(&plain_breaks, &lr_breaks, PATHS_STRENGTH_PA);
    let diff = max_rel_diff(&lr_disp, &plain_disp);
    assert!(diff < 1e-9, "displacements differ by {diff:e}");
    assert_eq!(plain.low_rank_columns, 0);
    assert!(lr.low_rank_columns > 0);
    // The updated factor is the exact inverse: PCG needs ≈ 1 iteration
    // per Newton step instead of ≈ rank(K − K0) + 1 (measured 112 vs 851).
    assert!(
        lr.factorisations < plain.factorisations && 4 * lr.pcg_iterations < plain.pcg_iterations,
        "low rank {lr:?} vs plain {plain:?}"
    );
}

#[test]
fn grounding_spring_does_not_change_the_displacements() {
    // Law (zero-mode treatment): the weak grounding spring ε k removes the
    // six rigid-body modes from the factorisation only; refinement against
    // the ungrounded law and rigid-mode projection remove its effect:
    // ε = 1e-10 and ε = 1e-8 agree to < 1e-9 relative.
    let dims = [4, 4, 6];
    let fs = 1e-9;
    let load = drying_load(dims, fs);
    let run = |eps: f64| {
        let mut s = dem(
            dims,
            ALUMINA,
            &["bond.strength_pa=1e12", "contact.friction=0"],
            fs,
        );
        s.particles.external_force_n.copy_from_slice(&load);
        let mut engine = StaticRelaxation::new(StaticSettings {
            grounding: eps,
            ..Default::default()
        });
        let (out, _) = solve_static(&mut s, &mut engine);
        assert!(out.converged);
        s.particles.displacement_m
    };
    let a = run(1e-10);
    let b = run(1e-8);
    let diff = max_rel_diff(&a, &b);
    assert!(diff < 1e-9, "grounding changes displacements by {diff:e}");
    // The rigid-body part is removed: zero mean displacement.
    let mean: V3 = a
        .iter()
        .fold([0.0; 3], |m, u| dem_consumer::vec3::add(m, *u));
    let scale = a.iter().map(|&u| norm(u)).fold(0.0, f64::max);
    assert!(norm(mean) < 1e-9 * scale * a.len() as f64);
}

/// Whether the bond of a 2-particle lattice breaks under an axial pull F.
fn pull_breaks(f: f64) -> Option<BreakEvent> {
    let mut s = dem([2, 1, 1], ALUMINA, &[], 1.0);
    s.particles.external_force_n[0] = [-f, 0.0, 0.0];
    s.particles.external_force_n[1] = [f, 0.0, 0.0];
    let mut engine = StaticRelaxation::new(StaticSettings::default());
    let (_, breaks) = solve_static(&mut s, &mut engine);
    breaks.first().map(|b| b.1)
}

#[test]
fn single_bond_pull_breaks_at_exactly_sigma_c_times_area() {
    // Law (Potyondy–Cundall, linear statics): an axially pulled parallel
    // bond carries F̄_n = −F exactly and breaks as a normal crack at
    // F = σ̄_c A. Bisection on the load finds the threshold to round-off.
    let area = std::f64::consts::PI * (0.5858 * R).powi(2);
    let f_c = 1.6e4 * area;
    assert!(
        pull_breaks(f_c * (1.0 - 1e-9)).is_none(),
        "broke just below"
    );
    let b = pull_breaks(f_c * (1.0 + 1e-9)).expect("no break just above σ̄_c A");
    assert_eq!(b.kind, CrackKind::Normal);
    assert!((b.normal_stress_pa / 1.6e4 - 1.0).abs() < 1e-8);
    let (mut lo, mut hi) = (0.5 * f_c, 2.0 * f_c);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if pull_breaks(mid).is_some() {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    assert!(
        (hi / f_c - 1.0).abs() < 1e-12,
        "threshold {hi} vs σ̄_c A = {f_c}"
    );
}

fn drying_run(threads: usize) -> Vec<Message> {
    let dims = [5, 5, 10];
    let fs = 1e-7;
    let mut msgs = vec![Message::Header(header([5, 5, 10], fs))];
    // Frictionless contacts: Table 1's friction makes the active set chatter
    // (see the README), which would only slow this test down.
    msgs.extend(synthetic_drying(dims, fs, 12));
    let src = source(ALUMINA, &["relaxation.engine=static", "contact.friction=0"]);
    let (out, summary) = run(msgs, &src, threads);
    assert_eq!(summary.status, "complete");
    out
}

#[test]
fn break_and_resolve_order_is_deterministic() {
    // Law (sequential break-and-resolve): the largest over-strength bond
    // breaks first, then the lattice is re-solved; the sequence is a
    // function of the input only — two runs, and 1 vs 2 threads, give
    // identical records; within a frame `step_in_frame` counts 0, 1, 2, ….
    let a = drying_run(1);
    let b = drying_run(1);
    let c = drying_run(2);
    let breaks = |m: &[Message]| -> Vec<protocol::BondBreak> {
        m.iter()
            .filter_map(|x| match x {
                Message::BondBreak(b) => Some(b.clone()),
                _ => None,
            })
            .collect()
    };
    let (ba, bb, bc) = (breaks(&a), breaks(&b), breaks(&c));
    assert!(!ba.is_empty(), "the force scale should break bonds");
    assert_eq!(ba, bb);
    assert_eq!(ba, bc);
    let mut last: Option<(u64, u64)> = None;
    for b in &ba {
        let expected = match last {
            Some((f, k)) if f == b.frame_seq => k + 1,
            _ => 0,
        };
        assert_eq!(b.step_in_frame, expected, "{b:?}");
        last = Some((b.frame_seq, b.step_in_frame));
    }
    // Every frame reaches equilibrium (a free cluster would show here).
    for m in &a {
        if let Message::Equilibrium(e) = m {
            assert_eq!(e.kinetic_energy_j, 0.0);
            assert!(e.steps >= 1);
        }
    }
    // The stresses at break exceed the strength, as the dynamic check requires.
    for b in &ba {
        let s = if b.kind == CrackKind::Normal {
            b.normal_stress_pa
        } else {
            b.shear_stress_pa
        };
        assert!(s >= 1.6e4 * (1.0 - 1e-12), "{b:?}");
    }
}

#[test]
fn unloaded_frame_after_a_loaded_one_reports_a_finite_residual() {
    // Law: with no load the equilibrium is the unloaded state; its residual
    // is measured against the run's largest load (‖F‖ = 0 would divide by
    // zero). The dry frame at the end of every drying is such a frame; at
    // 10×10×20 its round-off residual used to be reported as ∞, which the
    // JSON report cannot hold, and the run failed there.
    // A load that breaks bonds, so that the unloaded solve starts from a
    // displaced state with open contacts and ends at round-off, not 0.
    let dims = [4, 4, 6];
    let fs = 1e-7;
    let load = drying_load(dims, fs);
    let mut s = dem(dims, ALUMINA, &["contact.friction=0"], fs);
    let mut engine = StaticRelaxation::new(StaticSettings::default());
    s.particles.external_force_n.copy_from_slice(&load);
    let (loaded, breaks) = solve_static(&mut s, &mut engine);
    assert!(loaded.balance.value().is_finite() && !breaks.is_empty());
    for f in s.particles.external_force_n.iter_mut() {
        *f = [0.0; 3];
    }
    let (dry, _) = solve_static(&mut s, &mut engine);
    assert!(
        dry.balance.value().is_finite() && dry.balance.value() < 1e-9,
        "{dry:?}"
    );
    assert!(dry.converged, "{dry:?}");
}
