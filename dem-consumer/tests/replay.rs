//! Replays of whole recordings (in memory): the records, their order,
//! determinism, effects, and bad input.

mod common;

use common::*;
use dem_consumer::{Dem, InputError, Lattice};
use protocol::{DryingPeriod, ForceUpdate, Message};

fn zero_frames(dims: [u32; 3], n: u64) -> Vec<Message> {
    let np = (dims[0] * dims[1] * dims[2]) as usize;
    let mut m = vec![Message::Header(header(dims, 1e-9))];
    for seq in 0..n {
        m.push(Message::Forces(frame(
            seq,
            DryingPeriod::First,
            ForceUpdate::Keyframe {
                force_n: vec![[0.0; 3]; np],
            },
        )));
    }
    m
}

#[test]
fn zero_forces_give_zero_displacement_and_no_cracks() {
    // Law: with no load an aggregate at rest stays at rest (no spurious
    // forces from the initial touching, zero-overlap state).
    let (out, summary) = run(zero_frames([4, 4, 6], 3), &source(ALUMINA, &[]), 1);
    assert_eq!(summary.status, "complete");
    assert_eq!(summary.cracks_normal + summary.cracks_shear, 0);
    let reports = equilibria(&out);
    assert_eq!(reports.len(), 3);
    for e in reports {
        assert_eq!(e.max_displacement_m, 0.0);
        assert_eq!(e.kinetic_energy_j, 0.0);
        assert!(e.converged);
        // The dynamic engine reports its own measure.
        assert_eq!(e.balance, protocol::Balance::UnbalancedRatio(0.0));
    }
}

#[test]
fn saturated_frame_compresses_mirror_symmetrically() {
    // Law (symmetry): the saturated frame's forces (Eq. 11, walls on sides
    // and bottom) are mirror-symmetric in x and y, so the displacements are
    // too, to round-off; the aggregate shrinks (surface pushed inwards).
    let dims = [5usize, 5, 10];
    let forces = capillary_forces(dims, 1e-11, &|_| 1.0);
    let mut d = dem(dims, ALUMINA, &[], 1e-11);
    d.particles.external_force_n.copy_from_slice(&forces);
    d.external_forces_changed();
    let mut e = dem_consumer::relax::DynamicRelaxation::new(1e-6, 20_000, 1, 0);
    let mut breaks = 0;
    dem_consumer::relax::Relaxation::relax(&mut e, &mut d, &mut |_, _, _| breaks += 1);
    assert_eq!(breaks, 0);
    let l = d.lattice.clone();
    let u = &d.particles.displacement_m;
    let umax = d.max_displacement_m();
    assert!(umax > 0.0);
    for p in 0..l.particle_count {
        let [i, j, k] = l.coords(p);
        let mx = l.index([dims[0] - 1 - i, j, k]);
        let my = l.index([i, dims[1] - 1 - j, k]);
        let tol = 1e-9 * umax;
        assert!((u[p][0] + u[mx][0]).abs() <= tol, "x-mirror of u_x at {p}");
        assert!((u[p][1] - u[mx][1]).abs() <= tol);
        assert!((u[p][2] - u[mx][2]).abs() <= tol);
        assert!((u[p][1] + u[my][1]).abs() <= tol, "y-mirror of u_y at {p}");
        assert!((u[p][0] - u[my][0]).abs() <= tol);
        assert!((u[p][2] - u[my][2]).abs() <= tol);
    }
    // Shrinkage: the x-faces move inwards, the top moves down relative to the bottom.
    let face_x0 = l.index([0, 2, 5]);
    assert!(u[face_x0][0] > 0.0 && u[l.index([4, 2, 5])][0] < 0.0);
    assert!(u[l.index([2, 2, 9])][2] < u[l.index([2, 2, 0])][2]);
}

fn drying_input(dims: [usize; 3], f: f64, frames: u64) -> Vec<Message> {
    let mut m = vec![Message::Header(header(dims.map(|v| v as u32), f))];
    m.extend(synthetic_drying(dims, f, frames));
    m
}

fn records(out: &[Message]) -> Vec<Message> {
    out.iter()
        .filter(|m| {
            matches!(
                m,
                Message::BondBreak(_)
                    | Message::Equilibrium(_)
                    | Message::CrackCounts(_)
                    | Message::ContactForces(_)
            )
        })
        .cloned()
        .collect()
}

#[test]
fn one_and_two_threads_give_bit_identical_records() {
    // Law (determinism): the gather formulation and the fixed-order
    // reductions make the result independent of the thread count. 10×10×20
    // has two kernel chunks, so two threads really split the work.
    let input = drying_input([10, 10, 20], 1e-8, 6);
    let mat = source(ALUMINA, &["outputs.snapshot_every_frames=3"]);
    let (a, sa) = run(input.clone(), &mat, 1);
    let (b, sb) = run(input.clone(), &mat, 2);
    assert!(
        sa.cracks_normal + sa.cracks_shear > 0,
        "the test needs cracks"
    );
    assert_eq!(records(&a), records(&b));
    assert_eq!(
        (sa.cracks_normal, sa.cracks_shear, sa.dem_steps_total),
        (sb.cracks_normal, sb.cracks_shear, sb.dem_steps_total)
    );
    // And a second run is identical to the first.
    let (c, _) = run(input, &mat, 1);
    assert_eq!(records(&a), records(&c));
}

#[test]
fn sparse_frames_replay_like_keyframes() {
    // Law (protocol): a sparse update applied onto the last state equals the
    // keyframe it stands for.
    let dims = [4usize, 4, 8];
    let key = drying_input(dims, 3e-9, 5);
    let mut sparse = vec![key[0].clone()];
    let mut last: Option<Vec<[f64; 3]>> = None;
    for m in &key[1..] {
        let Message::Forces(f) = m else {
            unreachable!()
        };
        let ForceUpdate::Keyframe { force_n } = &f.forces else {
            unreachable!()
        };
        let mut g = f.clone();
        if let Some(prev) = &last {
            let (mut ps, mut fs) = (Vec::new(), Vec::new());
            for (p, (a, b)) in force_n.iter().zip(prev).enumerate() {
                if a != b {
                    ps.push(p as u32);
                    fs.push(*a);
                }
            }
            g.forces = ForceUpdate::Sparse {
                particle: ps,
                force_n: fs,
            };
        }
        last = Some(force_n.clone());
        sparse.push(Message::Forces(g));
    }
    let mat = source(ALUMINA, &[]);
    let (a, _) = run(key, &mat, 1);
    let (b, _) = run(sparse, &mat, 1);
    assert_eq!(records(&a), records(&b));
}

#[test]
fn output_order_and_passthrough() {
    let dims = [4usize, 4, 8];
    let mut input = drying_input(dims, 3e-9, 4);
    input.insert(
        2,
        Message::Stats(protocol::DryingStats {
            seq: 0,
            time_s: 0.0,
            saturation: 1.0,
            evaporation_rate_kg_s: 1.0,
            normalised_rate: 1.0,
            cluster_count: 1,
            surface_wet_fraction: 1.0,
            period: DryingPeriod::First,
            events: 0,
        }),
    );
    let (out, summary) = run(input, &source(ALUMINA, &[]), 1);
    assert!(matches!(out[0], Message::Header(_)));
    assert!(matches!(out.last(), Some(Message::Summary(_))));
    assert!(out.iter().any(|m| matches!(m, Message::Stats(_))));
    // One report and one crack count per frame; the last frame snapshotted
    // (Table 1 asks for it), no others.
    let count = |f: fn(&Message) -> bool| out.iter().filter(|m| f(m)).count();
    assert_eq!(count(|m| matches!(m, Message::Equilibrium(_))), 4);
    assert_eq!(count(|m| matches!(m, Message::CrackCounts(_))), 4);
    assert_eq!(count(|m| matches!(m, Message::ContactForces(_))), 1);
    let breaks = count(|m| matches!(m, Message::BondBreak(_))) as u64;
    assert_eq!(breaks, summary.cracks_normal + summary.cracks_shear);
    assert_eq!(
        summary.first_period.total() + summary.second_period.total(),
        breaks
    );
    for m in &out {
        if let Message::BondBreak(b) = m {
            // Bond centre lies between its particles.
            let l = dem_consumer::Lattice::new(dims, R).unwrap();
            let (d, p) = l.bond_slot(b.bond).unwrap();
            assert_eq!(b.particles, l.bond_particles(d, p));
            let c = l.position_m(p);
            assert!((b.position_m[d] - (c[d] + R)).abs() < 0.01 * R);
        }
    }
    // Broken flags in the snapshot match the break records.
    let snap = out
        .iter()
        .find_map(|m| match m {
            Message::ContactForces(s) => Some(s),
            _ => None,
        })
        .unwrap();
    assert_eq!(snap.broken.iter().filter(|&&b| b).count() as u64, breaks);
}

#[test]
fn disabled_effects_do_zero_work() {
    // Effects: only what the material names runs. Contacts only, viscous
    // damping: no rotation, no bonds, no local damping, no snapshots.
    let input = drying_input([4, 4, 8], 3e-9, 3);
    let (_, s) = run(input.clone(), &source(CONTACTS, &[]), 1);
    let get = |s: &protocol::RunSummary, n: &str| {
        s.effects
            .iter()
            .find(|e| e.name == n)
            .unwrap_or_else(|| panic!("no counter {n}"))
            .clone()
    };
    for name in [
        "rotation",
        "contact_bonds",
        "parallel_bonds",
        "local_damping",
        "snapshots",
    ] {
        let c = get(&s, name);
        assert!(!c.enabled, "{name} should be disabled");
        assert_eq!(c.work, 0, "{name} did work");
        assert_eq!(c.time_s, 0.0);
    }
    for name in ["contacts", "integration", "viscous_damping", "friction"] {
        assert!(get(&s, name).work > 0, "{name} did no work");
    }
    // Table 1 turns rotation and parallel bonds on; contact bonds stay off.
    let (_, s) = run(input.clone(), &source(ALUMINA, &[]), 1);
    assert!(get(&s, "rotation").work > 0 && get(&s, "parallel_bonds").work > 0);
    assert_eq!(get(&s, "contact_bonds").work, 0);
    assert_eq!(get(&s, "snapshots").work, 1);
    // Table 4: contact bonds, no rotation; local damping only when asked.
    let (_, s) = run(input.clone(), &source(GEL, &[]), 1);
    assert_eq!(get(&s, "rotation").work, 0);
    assert_eq!(get(&s, "parallel_bonds").work, 0);
    assert!(get(&s, "contact_bonds").work > 0);
    let (_, s) = run(input, &source(GEL, &["damping.kind=local"]), 1);
    assert!(get(&s, "local_damping").work > 0);
    assert_eq!(get(&s, "viscous_damping").work, 0);
}

#[test]
fn bad_input_ends_the_run_with_a_clear_status_and_keeps_the_records() {
    let mat = source(ALUMINA, &[]);
    // Wrong particle count in frame 2.
    let mut input = zero_frames([3, 3, 3], 4);
    if let Message::Forces(f) = &mut input[3] {
        f.forces = ForceUpdate::Keyframe {
            force_n: vec![[0.0; 3]; 5],
        };
    }
    let (out, s) = run(input, &mat, 1);
    assert!(
        s.status.as_str().contains("frame 2") && s.status.as_str().contains("27 particles"),
        "{}",
        s.status
    );
    assert_eq!(s.frames, 2);
    assert_eq!(
        out.iter()
            .filter(|m| matches!(m, Message::Equilibrium(_)))
            .count(),
        2
    );
    assert!(matches!(out.last(), Some(Message::Summary(_))));
    // NaN force: names frame and particle.
    let mut input = zero_frames([3, 3, 3], 2);
    if let Message::Forces(f) = &mut input[2]
        && let ForceUpdate::Keyframe { force_n } = &mut f.forces
    {
        force_n[13] = [0.0, f64::INFINITY, 0.0];
    }
    let (_, s) = run(input, &mat, 1);
    assert!(
        s.status.as_str().contains("frame 1") && s.status.as_str().contains("particle 13"),
        "{}",
        s.status
    );
    // Truncated recording: what is complete is processed, then the reason.
    let mut items: Vec<Result<Message, InputError>> =
        zero_frames([3, 3, 3], 3).into_iter().map(Ok).collect();
    items.push(Err(protocol::ProtocolError::Truncated {
        path: "recording.mcap".into(),
        after: 4,
        reason: "the last chunk is incomplete".into(),
    }
    .into()));
    let (_, s) = run_items(items, &mat, 1);
    assert_eq!(s.frames, 3);
    assert!(s.status.as_str().contains("truncated"), "{}", s.status);
    // Radius in material ≠ header.
    let mut input = zero_frames([3, 3, 3], 1);
    if let Message::Header(h) = &mut input[0] {
        h.particle_radius_m = 300e-9;
    }
    let (out, s) = run(input, &mat, 1);
    assert!(
        s.status.as_str().contains("particle_radius_m"),
        "{}",
        s.status
    );
    assert!(matches!(out[0], Message::Header(_)));
    // Lattice inconsistent with the header's particle count.
    let mut input = zero_frames([3, 3, 3], 1);
    if let Message::Header(h) = &mut input[0] {
        h.particle_count = 26;
    }
    let (_, s) = run(input, &mat, 1);
    assert!(s.status.as_str().contains("26 particles"), "{}", s.status);
    // Frames out of order, frames before a header, no header at all.
    let mut input = zero_frames([3, 3, 3], 3);
    input.remove(2);
    let (_, s) = run(input, &mat, 1);
    assert!(
        s.status.as_str().contains("frame 2") && s.status.as_str().contains("missing"),
        "{}",
        s.status
    );
    let mut input = zero_frames([3, 3, 3], 1);
    input.remove(0);
    let (_, s) = run(input, &mat, 1);
    assert!(
        s.status.as_str().contains("before the recording header"),
        "{}",
        s.status
    );
    let (_, s) = run(Vec::new(), &mat, 1);
    assert!(s.status.as_str().contains("no header"), "{}", s.status);
}

#[test]
fn soft_gel_shrinks_and_springs_back_without_cracks() {
    // Paper Fig. 14 (qualitative): the full capillary load applied at once
    // shrinks the soft aggregate, releasing it lets it spring back, and a
    // contact-bond strength of 2f leaves every bond intact.
    let dims = [10usize, 5, 5];
    let f = 1e-9;
    let np = 250;
    let loaded = capillary_forces(dims, f, &|_| 1.0);
    let mut input = vec![Message::Header(header([10, 5, 5], f))];
    input.push(Message::Forces(frame(
        0,
        DryingPeriod::First,
        ForceUpdate::Keyframe { force_n: loaded },
    )));
    input.push(Message::Forces(frame(
        1,
        DryingPeriod::Second,
        ForceUpdate::Keyframe {
            force_n: vec![[0.0; 3]; np],
        },
    )));
    let mat = source(
        GEL,
        &["relaxation.max_steps=20000", "relaxation.tolerance=1e-6"],
    );
    let (out, s) = run(input, &mat, 1);
    assert_eq!(s.status, "complete");
    assert_eq!(s.cracks_normal + s.cracks_shear, 0);
    let reports = equilibria(&out);
    let snap = out
        .iter()
        .find_map(|m| match m {
            Message::ContactForces(s) => Some(s.clone()),
            _ => None,
        })
        .unwrap();
    assert!(reports[0].max_displacement_m > 1e-12);
    // Released: back to the start (elastic), to the relaxation tolerance.
    let back = snap
        .displacement_m
        .iter()
        .map(|u| (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt())
        .fold(0.0, f64::max);
    assert!(
        back < 1e-2 * reports[0].max_displacement_m,
        "{back} vs {}",
        reports[0].max_displacement_m
    );
}

#[test]
fn forces_far_above_the_strength_break_everything_and_stay_finite() {
    // Hard case: capillary forces 10³× the bond strength σ̄_c A. Every bond
    // may break and particles fly apart; the state must stay finite and the
    // run must end cleanly.
    let f = 1e3 * 1.6e4 * std::f64::consts::PI * (0.5858 * R).powi(2);
    let input = drying_input([4, 4, 8], f, 4);
    let (out, s) = run(input, &source(ALUMINA, &[]), 1);
    assert_eq!(s.status, "complete");
    assert!(s.broken_fraction > 0.5, "{}", s.broken_fraction);
    for m in &out {
        match m {
            Message::Equilibrium(e) => {
                assert!(e.balance.value().is_finite() && e.kinetic_energy_j.is_finite());
                assert!(e.max_displacement_m.is_finite());
            }
            Message::ContactForces(c) => {
                assert!(c.displacement_m.iter().flatten().all(|x| x.is_finite()));
                assert!(c.normal_force_n.iter().all(|x| x.is_finite()));
            }
            Message::BondBreak(b) => {
                assert!(b.normal_stress_pa.is_finite() && b.shear_stress_pa.is_finite());
            }
            _ => {}
        }
    }
}

#[test]
fn four_lane_and_scalar_kernels_are_bit_identical() {
    // Law (determinism): the AVX2 slot path of every bond law does each
    // lane's arithmetic in the scalar order, so state and breaks match bit
    // for bit — also through breaks, contact and friction (surface pulled
    // well past the bonds' strength), with and without rotation, with and
    // without dashpots, and with 5×5×10's short rows (scalar tails).
    let cases: [(&str, &str, &[&str], f64); 7] = [
        ("parallel", ALUMINA, &[], 1e-7),
        (
            "parallel, no rotation",
            ALUMINA,
            &["effects.rotation=false"],
            3e-7,
        ),
        ("contact bond", GEL, &[], 4e-7),
        (
            "contact bond, rotation",
            GEL,
            &["effects.rotation=true"],
            4e-7,
        ),
        ("contact bond, undamped", GEL, &["damping.kind=none"], 4e-7),
        ("none", CONTACTS, &[], 4e-7),
        ("none, rotation", CONTACTS, &["effects.rotation=true"], 4e-7),
    ];
    for (name, text, set, f) in cases {
        for dims in [[10, 10, 20], [5, 5, 10]] {
            let m = source(text, set).resolve(R, 1e-7).unwrap();
            let bonded = m.bond.bonds();
            let run = |simd: bool| {
                let mut dem = Dem::new(Lattice::new(dims, R).unwrap(), m.clone(), 1).unwrap();
                dem.set_simd(simd);
                let forces = capillary_forces(dims, f, &|_| 1.0);
                dem.particles.external_force_n.copy_from_slice(&forces);
                dem.external_forces_changed();
                let mut breaks = Vec::new();
                let mut sums = Vec::new();
                for n in 0..2000u64 {
                    sums.push(format!("{:?}", dem.step_with(n % 3 == 0)));
                    breaks.extend(dem.breaks.iter().map(|b| format!("{b:?}")));
                }
                let bits = |v: &[[f64; 3]]| -> Vec<u64> {
                    v.iter().flatten().map(|x| x.to_bits()).collect()
                };
                let p = &dem.particles;
                let mut state = vec![
                    bits(&p.displacement_m),
                    bits(&p.velocity_m_s),
                    bits(&p.angular_velocity_rad_s),
                ];
                for b in &dem.bonds.dirs {
                    for a in [
                        &b.contact_shear_n,
                        &b.bond_shear_n,
                        &b.bond_moment_nm,
                        &b.force_n,
                        &b.moment_lower_nm,
                        &b.moment_upper_nm,
                    ] {
                        state.push(bits(a));
                    }
                }
                (state, breaks, sums, dem.bonds.intact_count())
            };
            let (a, b) = (run(true), run(false));
            if bonded {
                assert!(
                    !a.1.is_empty(),
                    "{name}: the test needs breaks ({} intact)",
                    a.3
                );
                assert!(a.3 > 0, "{name}: and bonds left intact");
            }
            assert!(
                a == b,
                "{name} {dims:?}: the 4-lane path differs from the scalar one"
            );
        }
    }
}
