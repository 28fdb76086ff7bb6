//! Capillary forces (Eq. 11) and what is written when, and
//! that effects a scene does not ask for do no work.

mod common;

use std::f64::consts::SQRT_2;

use common::{record, replay_forces, scene};
use pnm_producer::forces::{Incidence, force_sum};
use pnm_producer::network::Network;
use pnm_producer::phase::Phase;
use pnm_producer::scene::{FramePolicyKind, RegimeKind};
use pnm_producer::{Scene, Simulation};
use protocol::{ForceUpdate, INCIDENCE_CONVENTION, PROTOCOL_VERSION};

#[test]
fn saturated_network_interior_is_force_free_and_surface_is_pushed_inward() {
    let s = Scene::default();
    let f = 3e-7;
    let net = Network::build(&s).unwrap();
    let phase = Phase::saturated(&net, 1000.0);
    let inc = Incidence::build(&net);
    let [px, py, pz] = net.particles.dims;
    let mut forces = Vec::new();
    for k in 0..pz {
        for j in 0..py {
            for i in 0..px {
                let p = net.particle_index([i, j, k]);
                let fp = inc.force(p, &phase, f);
                forces.push(fp);
                let inner = |v: usize, n: usize| v > 0 && v + 1 < n;
                if inner(i, px) && inner(j, py) && inner(k, pz) {
                    assert_eq!(fp, [0.0, 0.0, 0.0], "interior particle ({i},{j},{k})");
                }
                if inner(i, px) && inner(j, py) && k == pz - 1 {
                    assert_eq!(fp[0], 0.0);
                    assert_eq!(fp[1], 0.0);
                    assert!(
                        (fp[2] + f * 4.0 / SQRT_2).abs() <= 1e-15 * f,
                        "top ({i},{j}): {fp:?}"
                    );
                }
                // Side and bottom faces are walls (S = 0): pushed inward.
                if i == 0 && inner(j, py) && inner(k, pz) {
                    assert!(
                        fp[0] > 0.0 && fp[1] == 0.0 && fp[2] == 0.0,
                        "side x=0: {fp:?}"
                    );
                }
                if i == px - 1 && inner(j, py) && inner(k, pz) {
                    assert!(fp[0] < 0.0, "side x=max: {fp:?}");
                }
                if k == 0 && inner(i, px) && inner(j, py) {
                    assert!(fp[2] > 0.0 && fp[0] == 0.0, "bottom: {fp:?}");
                }
            }
        }
    }
    let (sum, tol) = force_sum(&forces, f);
    assert!(sum.iter().all(|c| c.abs() <= tol), "{sum:?}");
}

/// Replays every frame of a recording and checks, in every build: forces
/// sum to zero, equal Eq. 11 recomputed from a lock-step simulation
/// bitwise, sparse frames list exactly the changed particles, keyframes at
/// 0 and every K frames, and the last frame is the dry state (no force).
#[test]
fn every_frame_sums_to_zero_and_sparse_updates_list_exactly_the_changes() {
    for regime in [RegimeKind::Nonviscous, RegimeKind::Immobile] {
        let mut s = scene([5, 5, 10], regime);
        s.frames.keyframe_interval = 7;
        let rec = record(&s);
        let h = &rec.header;
        let f = h.force_scale_n;
        let replay = replay_forces(h.particle_count as usize, &rec.forces);
        let mut sim = Simulation::new(&s).unwrap();
        let inc = Incidence::build(&sim.net);
        for (k, frame) in rec.forces.iter().enumerate() {
            assert_eq!(frame.seq, k as u64);
            if k > 0 {
                sim.step().unwrap();
            }
            let expect: Vec<[f64; 3]> = (0..h.particle_count as usize)
                .map(|p| inc.force(p, &sim.phase, f))
                .collect();
            let (sum, tol) = force_sum(&replay[k], f);
            assert!(
                sum.iter().all(|c| c.abs() <= tol),
                "{regime:?} frame {k}: Σ F = {sum:?}"
            );
            for p in 0..expect.len() {
                assert_eq!(
                    replay[k][p].map(f64::to_bits),
                    expect[p].map(f64::to_bits),
                    "frame {k} particle {p}"
                );
            }
            match &frame.forces {
                ForceUpdate::Keyframe { .. } => assert_eq!(k % 7, 0, "keyframe at {k}"),
                ForceUpdate::Sparse { particle, .. } => {
                    assert_ne!(k % 7, 0, "frame {k} should be a keyframe");
                    let changed: Vec<u32> = (0..expect.len() as u32)
                        .filter(|&p| {
                            replay[k][p as usize].map(f64::to_bits)
                                != replay[k - 1][p as usize].map(f64::to_bits)
                        })
                        .collect();
                    assert_eq!(particle, &changed, "frame {k}: sparse list");
                }
            }
        }
        assert!(sim.is_dry());
        assert!(
            replay.last().unwrap().iter().all(|v| *v == [0.0; 3]),
            "dry state has no force"
        );
    }
}

#[test]
fn header_comes_first_and_describes_the_recording() {
    let mut s = scene([5, 5, 10], RegimeKind::Immobile);
    s.network.seed = 9;
    let rec = record(&s);
    assert!(matches!(rec.messages[0], protocol::Message::Header(_)));
    assert!(matches!(
        rec.messages.last(),
        Some(protocol::Message::DryingEnd(_))
    ));
    let h = &rec.header;
    assert_eq!(h.protocol, PROTOCOL_VERSION);
    assert!(h.producer.starts_with("pnm-producer "));
    assert_eq!(h.units, "SI");
    assert_eq!(h.lattice, [5, 5, 10]);
    assert_eq!(h.particle_radius_m, 2.5e-7);
    assert_eq!(h.pore_length_m, 5e-7);
    assert_eq!(
        (h.particle_count, h.bond_count, h.pore_node_count),
        (250, 625, 144)
    );
    assert_eq!((h.throat_count, h.surface_throat_count), (360, 16));
    assert_eq!(h.incidence_convention, INCIDENCE_CONVENTION);
    assert!(
        (h.force_scale_n - 0.353e-6).abs() < 0.002e-6,
        "default f = {}",
        h.force_scale_n
    );
    assert_eq!(h.regime, protocol::LiquidRegime::Immobile);
    assert_eq!(h.seed, 9);
    assert_eq!(h.keyframe_interval, 50);
    assert!(h.initial_liquid_mass_kg > 5e-15 && h.initial_liquid_mass_kg < 7e-15);
    assert_eq!(Scene::from_toml_str(&h.scene_toml, "header").unwrap(), s);
    // Forces and stats come in pairs with the same seq, the drying curve in stats.
    let mut seq = 0;
    for m in &rec.messages[1..rec.messages.len() - 1] {
        match m {
            protocol::Message::Forces(f) => assert_eq!(f.seq, seq),
            protocol::Message::Stats(st) => {
                assert_eq!(st.seq, seq);
                seq += 1;
            }
            other => panic!("unexpected {other:?}"),
        }
    }
    assert_eq!(seq, rec.end.frames);
}

#[test]
fn delta_saturation_policy_spaces_frames_by_at_least_delta() {
    let mut s = scene([6, 6, 10], RegimeKind::Nonviscous);
    s.frames.policy = FramePolicyKind::DeltaSaturation;
    s.frames.delta_saturation = 0.05;
    let rec = record(&s);
    let st = &rec.stats;
    assert_eq!(st[0].saturation, 1.0);
    assert_eq!(st.last().unwrap().saturation, 0.0);
    for w in st[..st.len() - 1].windows(2) {
        assert!(
            w[0].saturation - w[1].saturation >= 0.05 * (1.0 - 1e-9),
            "{} → {}",
            w[0].saturation,
            w[1].saturation
        );
    }
    assert!(
        (18..=22).contains(&st.len()),
        "{} frames for ΔS = 0.05",
        st.len()
    );
}

#[test]
fn force_change_policy_emits_when_a_force_moved_more_than_the_tolerance() {
    let mut s = scene([5, 5, 10], RegimeKind::Immobile);
    let all = record(&s);
    s.frames.policy = FramePolicyKind::ForceChange;
    s.frames.force_change_n = 0.3 * s.default_force_scale_n(103e-9);
    let rec = record(&s);
    assert!(
        rec.forces.len() > 3 && rec.forces.len() < all.forces.len() / 2,
        "{} of {}",
        rec.forces.len(),
        all.forces.len()
    );
    let replay = replay_forces(250, &rec.forces);
    for k in 1..replay.len() - 1 {
        let max = (0..250)
            .map(|p| {
                let (a, b) = (replay[k][p], replay[k - 1][p]);
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
            })
            .fold(0.0, f64::max);
        assert!(
            max > s.frames.force_change_n,
            "frame {k}: max change {max:e}"
        );
    }
}

/// Effects a scene does not ask for do no work.
#[test]
fn disabled_effects_do_zero_work() {
    let imm = record(&scene([5, 5, 10], RegimeKind::Immobile));
    let c = imm.effect("cluster_labelling");
    assert!(!c.enabled && c.work == 0 && c.time_s == 0.0, "{c:?}");
    assert!(imm.stats.iter().all(|s| s.cluster_count == 0));
    let nv = record(&scene([5, 5, 10], RegimeKind::Nonviscous));
    let c = nv.effect("cluster_labelling");
    assert!(c.enabled && c.work > 0, "{c:?}");
    for rec in [&imm, &nv] {
        let v = rec.effect("vapour_solve");
        assert!(v.enabled && v.work == rec.end.vapour_solves && v.work > 0);
        let f = rec.effect("force_frames");
        assert!(f.enabled && f.work > 0);
    }
    let mut s = scene([5, 5, 10], RegimeKind::Nonviscous);
    s.output.forces = false;
    let no_forces = record(&s);
    assert!(no_forces.forces.is_empty());
    let f = no_forces.effect("force_frames");
    assert!(!f.enabled && f.work == 0 && f.time_s == 0.0, "{f:?}");
    // Switching an output off does not change the physics.
    assert_eq!(no_forces.stats, nv.stats);
    s.output.stats = false;
    s.output.forces = true;
    let no_stats = record(&s);
    assert!(no_stats.stats.is_empty());
    assert_eq!(no_stats.forces, nv.forces);
}
