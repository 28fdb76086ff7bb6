//! Hard cases stay numerically stable: each asserts a finite state,
//! bounded energy where that applies, and the expected outcome or a clear
//! refusal. Mechanics cases replay hand-made frames; drying cases run the
//! producer library.

use protocol::transport::MemorySink;
use protocol::{DryingEnd, EquilibriumReport, Message, RunSummary};
use tests::bins::workspace_root;
use tests::synthetic::{frame, header, index, inward_surface_forces};

fn alumina(overrides: &[&str]) -> dem_consumer::MaterialSource {
    shipped_material("stiff-alumina.toml", overrides)
}

/// Both relaxation engines: each mechanics hard case runs under each.
const ENGINES: [&str; 2] = [
    "relaxation.engine=\"dynamic\"",
    "relaxation.engine=\"static\"",
];

struct Run {
    summary: RunSummary,
    reports: Vec<EquilibriumReport>,
    breaks: usize,
}

fn replay(m: &dem_consumer::MaterialSource, msgs: Vec<Message>) -> Run {
    let mut sink = MemorySink::default();
    let summary = dem_consumer::replay::replay(msgs.into_iter().map(Ok), m, &mut sink, 1);
    let reports = sink
        .messages
        .iter()
        .filter_map(|m| match m {
            Message::Equilibrium(e) => Some(e.clone()),
            _ => None,
        })
        .collect();
    let breaks = sink
        .messages
        .iter()
        .filter(|m| matches!(m, Message::BondBreak(_)))
        .count();
    Run {
        summary,
        reports,
        breaks,
    }
}

fn assert_finite(run: &Run) {
    assert_eq!(run.summary.status, "complete", "{}", run.summary.status);
    for r in &run.reports {
        assert!(
            r.balance.value().is_finite()
                && r.kinetic_energy_j.is_finite()
                && r.max_displacement_m.is_finite(),
            "non-finite state in frame {}: {r:?}",
            r.frame_seq
        );
    }
}

/// Load the saturated pattern, then release it: the usual drying story.
fn load_and_release(lattice: [u32; 3], magnitude: f64) -> Vec<Message> {
    vec![
        Message::Header(header(lattice, magnitude)),
        frame(0, inward_surface_forces(lattice, magnitude)),
        frame(1, inward_surface_forces(lattice, magnitude * 0.5)),
        frame(
            2,
            vec![[0.0; 3]; (lattice[0] * lattice[1] * lattice[2]) as usize],
        ),
    ]
}

#[test]
fn bond_to_contact_stiffness_ratio_of_a_million_stays_finite() {
    // Parallel-bond stiffness k̄A = 1e6 × the contact stiffness k/2, and the
    // inverse: the critical time step must follow the stiffest spring.
    // The static engine factorises a stiffness with that spread.
    let a = std::f64::consts::PI * (0.5858f64 * 2.5e-7).powi(2);
    for (kbar, engine) in [1.5e4 * 1e6 / a, 1.5e4 * 1e-6 / a]
        .into_iter()
        .flat_map(|k| ENGINES.map(|e| (k, e)))
    {
        let m = alumina(&[
            &format!("bond.stiffness_n_m3={kbar:e}"),
            "bond.strength_pa=1e30",
            engine,
        ]);
        let run = replay(&m, load_and_release([4, 4, 4], 1e-9));
        assert_finite(&run);
        assert_eq!(run.breaks, 0, "{engine}: unbreakable bonds must not break");
        // Released to zero load the lattice returns toward rest: bounded.
        let last = run.reports.last().unwrap();
        assert!(last.max_displacement_m < 2.5e-7, "{engine}: {last:?}");
    }
}

#[test]
fn near_zero_particle_mass_stays_finite() {
    // ρ = 1e-9 kg/m³: masses of ~1e-28 kg; the time step shrinks with √m
    // and nothing may overflow or divide by zero.
    let m = alumina(&["density_kg_m3=1e-9"]);
    let run = replay(&m, load_and_release([3, 3, 3], 1e-10));
    assert_finite(&run);
    // Law: a static equilibrium does not depend on mass — the static
    // engine gives the same reports at ρ = 1e-9 and at the material's ρ.
    let statically = |density: &str| {
        let m = alumina(&[density, ENGINES[1]]);
        let run = replay(&m, load_and_release([3, 3, 3], 1e-10));
        assert_finite(&run);
        run.reports
    };
    assert_eq!(
        statically("density_kg_m3=1e-9"),
        statically("density_kg_m3=3230")
    );
}

#[test]
fn forces_a_thousand_times_the_bond_strength_break_everything_cleanly() {
    // σ̄_c A ≈ 1.08 nN; push opposite halves apart with 1e3 × that.
    let lattice = [4, 4, 4];
    let strength_n = 1.6e4 * std::f64::consts::PI * (0.5858f64 * 2.5e-7).powi(2);
    let mut f = vec![[0.0; 3]; 64];
    for k in 0..4 {
        for j in 0..4 {
            for i in 0..4 {
                let s = if i < 2 { -1.0 } else { 1.0 };
                f[index(lattice, i, j, k)] = [s * 1e3 * strength_n, 0.0, 0.0];
            }
        }
    }
    let msgs = vec![
        Message::Header(header(lattice, strength_n)),
        frame(0, f.clone()),
        frame(1, f),
    ];
    let frictionless = [ENGINES[1], "contact.friction=0"];
    for set in [&[ENGINES[0]][..], &frictionless, &[ENGINES[1]]] {
        let run = replay(&alumina(set), msgs.clone());
        if run.summary.status != "complete" {
            // The static engine may find no quasi-static answer (loaded
            // mechanisms of the broken lattice): a clear refusal naming
            // the frame, not an endless slide (176 m in 11 min before the
            // check) or NaN.
            assert_ne!(set[0], ENGINES[0], "{}", run.summary.status);
            assert!(
                run.summary.status.as_str().starts_with("frame 0: ")
                    && run
                        .summary
                        .status
                        .as_str()
                        .contains("no quasi-static equilibrium"),
                "{}",
                run.summary.status
            );
            continue;
        }
        assert_finite(&run);
        // Every bond crossing the mid-plane (4×4 x-bonds) fails; flying
        // particles (dynamic) and free clusters (static: their rigid
        // modes held) are allowed, NaN is not.
        assert!(run.breaks >= 16, "{set:?}: only {} bonds broke", run.breaks);
        if set[0] == ENGINES[1] {
            // A static answer is one of the linearised packing: no
            // particle further than ten radii from its site.
            for r in &run.reports {
                assert!(r.max_displacement_m <= 10.0 * 2.5e-7, "{set:?}: {r:?}");
            }
        }
        assert_eq!(
            run.summary.cracks_normal + run.summary.cracks_shear,
            run.breaks as u64
        );
    }
}

#[test]
fn a_pull_at_exactly_the_strength_is_decided_deterministically() {
    // Two particles pulled apart by exactly σ̄_c·A: the static stress equals
    // the threshold; the damped approach overshoots it, so the bond breaks
    // as a normal crack, and always the same way.
    let lattice = [2, 1, 1];
    let strength_n = 1.6e4 * std::f64::consts::PI * (0.5858f64 * 2.5e-7).powi(2);
    let msgs = || {
        vec![
            Message::Header(header(lattice, strength_n)),
            frame(0, vec![[-strength_n, 0.0, 0.0], [strength_n, 0.0, 0.0]]),
        ]
    };
    let a = replay(&alumina(&[]), msgs());
    let b = replay(&alumina(&[]), msgs());
    assert_finite(&a);
    assert_eq!(a.summary.cracks_normal, 1);
    assert_eq!(a.summary.cracks_shear, 0);
    assert_eq!(
        a.summary,
        RunSummary {
            wall_time_s: a.summary.wall_time_s,
            effects: a.summary.effects.clone(),
            ..b.summary
        }
    );
}

fn shipped_material(file: &str, overrides: &[&str]) -> dem_consumer::MaterialSource {
    let mut m =
        dem_consumer::MaterialSource::read(&workspace_root().join("materials").join(file)).unwrap();
    for o in overrides {
        m.set(o).unwrap_or_else(|e| panic!("{o}: {e}"));
    }
    m
}

#[test]
fn a_held_load_stays_at_equilibrium_for_every_shipped_material_and_engine() {
    // Law: an equilibrium is a fixed point. The saturated pattern held for
    // three frames of 10⁵ steps each (a tolerance no frame can reach) on
    // unbreakable bonds: every frame reports the first frame's state (max
    // displacement to 10⁻⁶), the dynamic ratio stays at round-off and the
    // kinetic energy does not grow. Table 1 at the paper scenes' f and at
    // the physical f; Table 4 at a load that deforms it by ~10⁻³ R.
    let physical = 2.0 * 0.07275 / 103e-9 * 500e-9 * 500e-9;
    let cases: [(&str, &str, f64); 3] = [
        ("stiff-alumina.toml", "bond.strength_pa=1e30", 7e-8),
        ("stiff-alumina.toml", "bond.strength_pa=1e30", physical),
        ("soft-gel.toml", "bond.strength_over_force_scale=1e9", 1e-9),
    ];
    let lattice = [4, 4, 5];
    for (file, unbreakable, f) in cases {
        for engine in ENGINES {
            let m = shipped_material(
                file,
                &[
                    unbreakable,
                    engine,
                    "relaxation.tolerance=1e-30",
                    "relaxation.max_steps=100000",
                ],
            );
            let load = inward_surface_forces(lattice, f);
            let msgs = vec![
                Message::Header(header(lattice, f)),
                frame(0, load.clone()),
                frame(1, load.clone()),
                frame(2, load),
            ];
            let run = replay(&m, msgs);
            assert_finite(&run);
            assert_eq!(run.breaks, 0, "{file} {engine} f={f:e}");
            let first = &run.reports[0];
            for r in &run.reports[1..] {
                let moved = (r.max_displacement_m - first.max_displacement_m).abs()
                    / first.max_displacement_m;
                assert!(
                    moved < 1e-6,
                    "{file} {engine} f={f:e}: moved {moved:e}: {r:?}"
                );
                assert!(
                    r.kinetic_energy_j <= first.kinetic_energy_j.max(1e-40),
                    "{file} {engine} f={f:e}: kinetic energy grew: {r:?}"
                );
                if let protocol::Balance::UnbalancedRatio(x) = r.balance {
                    assert!(x < 1e-10, "{file} {engine} f={f:e}: ratio {x:e}");
                }
            }
        }
    }
}

#[test]
fn undamped_run_keeps_bounded_energy() {
    // No damping at all: a loaded lattice oscillates forever, but its kinetic
    // energy can never exceed the work the loads could do over the largest
    // displacement reached (energy conservation of the explicit scheme).
    let lattice = [4, 4, 4];
    let f = 1e-10;
    let m = alumina(&["damping.ratio=0", "relaxation.max_steps=20000"]);
    let run = replay(&m, load_and_release(lattice, f));
    assert_finite(&run);
    let total_load: f64 = inward_surface_forces(lattice, f)
        .iter()
        .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
        .sum();
    for r in &run.reports {
        assert!(
            r.kinetic_energy_j <= 2.0 * total_load * r.max_displacement_m + 1e-30,
            "energy grew without bound: {r:?}"
        );
    }
}

fn dry(overrides: &[&str]) -> (DryingEnd, Vec<Message>) {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let scene = pnm_producer::Scene::load(None, &o).unwrap_or_else(|e| panic!("{o:?}: {e}"));
    let mut sink = MemorySink::default();
    let end = pnm_producer::run(&scene, &mut sink, &mut pnm_producer::Silent)
        .unwrap_or_else(|e| panic!("{o:?}: {e}"));
    (end, sink.messages)
}

fn assert_dried_consistently(end: &DryingEnd, msgs: &[Message]) {
    assert_eq!(end.status, "dry");
    assert!(end.time_s.is_finite() && end.time_s > 0.0);
    let rel =
        (end.evaporated_mass_kg - end.initial_liquid_mass_kg).abs() / end.initial_liquid_mass_kg;
    assert!(rel < 1e-9, "mass balance off by {rel:e}");
    let mut last_t = -1.0;
    for m in msgs {
        if let Message::Stats(s) = m {
            assert!(
                s.time_s.is_finite()
                    && s.saturation.is_finite()
                    && s.evaporation_rate_kg_s.is_finite()
            );
            assert!(s.time_s > last_t, "time did not advance at frame {}", s.seq);
            last_t = s.time_s;
        }
    }
}

#[test]
fn identical_throat_radii_dry_deterministically() {
    for regime in ["nonviscous", "immobile"] {
        let set = [
            "network.throat_radius_std_m=0.0",
            &format!("liquid.regime=\"{regime}\""),
        ];
        let (a, ma) = dry(&set);
        let (b, mb) = dry(&set);
        assert_dried_consistently(&a, &ma);
        // Everything but the wall-clock timings of the end record.
        let physics = |m: &[Message]| m[..m.len() - 1].to_vec();
        assert!(
            physics(&ma) == physics(&mb),
            "{regime}: same scene, different recording"
        );
        assert_eq!(a.events, b.events);
    }
}

#[test]
fn smallest_lattice_and_one_cell_slab_dry_and_relax() {
    for lattice in ["[2, 2, 2]", "[6, 6, 2]"] {
        let (end, msgs) = dry(&[
            &format!("lattice.particles={lattice}"),
            "forces.scale_n=1e-9",
        ]);
        assert_dried_consistently(&end, &msgs);
        for engine in ENGINES {
            let run = replay(&alumina(&[engine]), msgs.clone());
            assert_finite(&run);
        }
    }
}

#[test]
fn humidity_close_to_saturation_dries_slowly_without_losing_time_resolution() {
    // RH = 0.9999: the driving force ln((p_g − p_v∞)/(p_g − p_v*)) is ~1e-4
    // of dry air's; drying takes ~1e4 times longer and every event time
    // must still be distinct.
    let (dry_air, _) = dry(&[]);
    let (humid, msgs) = dry(&["air.relative_humidity=0.9999"]);
    assert_dried_consistently(&humid, &msgs);
    let ratio = humid.time_s / dry_air.time_s;
    assert!(ratio > 5e3 && ratio < 5e4, "drying time ratio {ratio:e}");
}

#[test]
fn throat_radii_spanning_four_orders_of_magnitude() {
    // Log-uniform radii 1e-11 … 1e-7 m from a file: conductances span 8
    // orders; mass balance and finiteness must survive.
    let dir = tests::bins::scratch_dir("radii4");
    let (end0, msgs0) = dry(&[]);
    let throats = match msgs0.first() {
        Some(Message::Header(h)) => h.throat_count as usize,
        _ => panic!("no header"),
    };
    let mut text = String::new();
    let mut x: u64 = 12345;
    for _ in 0..throats {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let u = (x >> 11) as f64 / (1u64 << 53) as f64;
        text.push_str(&format!("{:e}\n", 10f64.powf(-11.0 + 4.0 * u)));
    }
    let file = dir.join("radii.txt");
    std::fs::write(&file, text).unwrap();
    let (end, msgs) = dry(&[&format!("network.radii_file=\"{}\"", file.display())]);
    assert_dried_consistently(&end, &msgs);
    assert!(end.events >= end0.events / 2);
}
