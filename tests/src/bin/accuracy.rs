//! What accuracy costs in time: sweeps the knobs that trade one for the
//! other on a nonviscous drying and reports, for each setting, wall time
//! and the error against the most accurate setting of the sweep.
//!
//! `cargo run --release -p tests --bin accuracy -- [PX PY PZ]` (default
//! 10 10 20). Writes `out/reproduce/accuracy/accuracy.png` and prints the
//! table; `ACCURACY_REFERENCE=drying.mcap:run.mcap:wall_s` reuses a
//! reference row computed before (checked to come from the same recording).
//!
//! `… --bin accuracy -- static [PX PY PZ] [--frictionless]`: the static
//! engine against the dynamic one with step caps 100/500/2000 and a
//! tolerance-based "converged" run (tolerance 1e-6, cap 20000) on the same
//! nonviscous drying (see [`static_vs_dynamic`]).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use inspect::plot::{Axis, Chart, Series, SeriesStyle, draw_chart, palette};
use protocol::{CrackKind, Message};
use tests::paper::{case_dir, consume, material_path, produce, scene_path};
use tests::recording::{read_all, unconverged_frames};

/// One point of the sweep: drying-side and mechanics-side overrides.
struct Setting {
    knob: &'static str,
    label: String,
    scene: Vec<String>,
    material: Vec<String>,
}

fn setting(knob: &'static str, label: &str, scene: &[&str], material: &[&str]) -> Setting {
    Setting {
        knob,
        label: label.to_string(),
        scene: scene.iter().map(|s| s.to_string()).collect(),
        material: material.iter().map(|s| s.to_string()).collect(),
    }
}

/// What a run produced that the error measures look at.
struct Outcome {
    wall_s: f64,
    normal: u64,
    shear: u64,
    dem_steps: u64,
    /// Frames replayed, and those that ended before their tolerance.
    frames: usize,
    unconverged: usize,
    /// Saturation at which each broken bond broke, by bond id.
    break_saturation: BTreeMap<u32, (f64, CrackKind)>,
    final_displacement_m: Vec<[f64; 3]>,
    drying_time_s: f64,
}

fn outcome(path: &Path, wall_s: f64) -> Outcome {
    let msgs = read_all(path);
    let mut o = Outcome {
        wall_s,
        normal: 0,
        shear: 0,
        dem_steps: 0,
        frames: msgs
            .iter()
            .filter(|m| matches!(m, Message::Equilibrium(_)))
            .count(),
        unconverged: unconverged_frames(&msgs),
        break_saturation: BTreeMap::new(),
        final_displacement_m: Vec::new(),
        drying_time_s: 0.0,
    };
    for m in msgs {
        match m {
            Message::BondBreak(b) => {
                o.break_saturation.insert(b.bond, (b.saturation, b.kind));
            }
            Message::ContactForces(c) => o.final_displacement_m = c.displacement_m,
            Message::Summary(s) => {
                o.normal = s.cracks_normal;
                o.shear = s.cracks_shear;
                o.dem_steps = s.dem_steps_total;
            }
            Message::DryingEnd(d) => o.drying_time_s = d.time_s,
            _ => {}
        }
    }
    o
}

/// Bonds broken in one run and not the other, over the reference count.
fn crack_set_error(a: &Outcome, reference: &Outcome) -> f64 {
    let only_a = a
        .break_saturation
        .keys()
        .filter(|k| !reference.break_saturation.contains_key(k))
        .count();
    let only_r = reference
        .break_saturation
        .keys()
        .filter(|k| !a.break_saturation.contains_key(k))
        .count();
    (only_a + only_r) as f64 / reference.break_saturation.len().max(1) as f64
}

/// Mean |ΔS| of the break saturation over bonds broken in both runs.
fn break_saturation_error(a: &Outcome, reference: &Outcome) -> f64 {
    let d: Vec<f64> = a
        .break_saturation
        .iter()
        .filter_map(|(k, (s, _))| {
            reference
                .break_saturation
                .get(k)
                .map(|(r, _)| (s - r).abs())
        })
        .collect();
    if d.is_empty() {
        f64::NAN
    } else {
        d.iter().sum::<f64>() / d.len() as f64
    }
}

/// Relative L2 error of the final displacement field.
fn displacement_error(a: &Outcome, reference: &Outcome) -> f64 {
    let norm = |v: &[[f64; 3]]| v.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
    if a.final_displacement_m.len() != reference.final_displacement_m.len() {
        return f64::NAN;
    }
    let diff: Vec<[f64; 3]> = a
        .final_displacement_m
        .iter()
        .zip(&reference.final_displacement_m)
        .map(|(x, y)| [x[0] - y[0], x[1] - y[1], x[2] - y[2]])
        .collect();
    norm(&diff) / norm(&reference.final_displacement_m).max(f64::MIN_POSITIVE)
}

/// Crack counts by kind and period and wall time, static
/// engine vs dynamic engine with step caps, on one recording (Table 2
/// scene, force scale 7e-8 N, Table 1 material).
fn static_vs_dynamic(lattice: [u32; 3], frictionless: bool) {
    let dir = case_dir("accuracy-static");
    let scene = vec![format!(
        "lattice.particles=[{}, {}, {}]",
        lattice[0], lattice[1], lattice[2]
    )];
    let rec = dir.join("drying.mcap");
    produce(&scene_path("table2-strength-sweep"), &scene, &rec);
    let mut rows: Vec<(&str, Vec<&str>)> = vec![("static", vec!["relaxation.engine=static"])];
    for (label, cap) in [
        ("dynamic cap 100", "relaxation.max_steps=100"),
        ("dynamic cap 500", "relaxation.max_steps=500"),
        ("dynamic cap 2000", "relaxation.max_steps=2000"),
    ] {
        rows.push((label, vec![cap]));
    }
    rows.push((
        "dynamic tol 1e-6, cap 20000",
        vec!["relaxation.tolerance=1e-6", "relaxation.max_steps=20000"],
    ));
    // The same with each frame's load blended in over 2 000 steps (≈ one
    // bond period): the quasi-static path, no ringing transient.
    rows.push((
        "dynamic ramp 2000, tol 1e-6, cap 20000",
        vec![
            "relaxation.load_ramp_steps=2000",
            "relaxation.tolerance=1e-6",
            "relaxation.max_steps=20000",
        ],
    ));
    println!(
        "Static vs dynamic, {}×{}×{} nonviscous, Table 1 material{}",
        lattice[0],
        lattice[1],
        lattice[2],
        if frictionless { ", friction 0" } else { "" }
    );
    println!(
        "| engine | wall s | normal 1st | shear 1st | normal 2nd | shear 2nd | total | unconverged frames | steps |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (i, (label, sets)) in rows.into_iter().enumerate() {
        let mut args = vec![
            "--material".to_string(),
            material_path("stiff-alumina").display().to_string(),
            "--threads".into(),
            "1".into(),
        ];
        let mut all: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        if frictionless {
            all.push("contact.friction=0".into());
        }
        for m in all {
            args.push("--set".into());
            args.push(m);
        }
        let t0 = Instant::now();
        let (path, s) = consume(&rec, &args, &dir.join(format!("run-{i}"))).remove(0);
        let wall = t0.elapsed().as_secs_f64();
        let unconverged = unconverged_frames(&read_all(&path));
        println!(
            "| {label} | {wall:.1} | {} | {} | {} | {} | {} | {unconverged} | {} |",
            s.first_period.normal,
            s.first_period.shear,
            s.second_period.normal,
            s.second_period.shear,
            s.cracks_normal + s.cracks_shear,
            s.dem_steps_total,
        );
    }
}

fn main() {
    let raw: Vec<String> = std::env::args().skip(1).collect();
    let v: Vec<u32> = raw.iter().filter_map(|a| a.parse().ok()).collect();
    let lattice = if v.len() == 3 {
        [v[0], v[1], v[2]]
    } else {
        [10, 10, 20]
    };
    if raw.first().is_some_and(|a| a == "static") {
        static_vs_dynamic(lattice, raw.iter().any(|a| a == "--frictionless"));
        return;
    }
    let dir = case_dir("accuracy");
    let lattice_set = format!(
        "lattice.particles=[{}, {}, {}]",
        lattice[0], lattice[1], lattice[2]
    );
    // The reference: frames every 0.5 % of saturation, relaxed to a tight
    // tolerance with a generous step cap and a conservative time step.
    let reference_scene = ["frames.delta_saturation=0.005"];
    let reference_material = [
        "relaxation.tolerance=1e-6",
        "relaxation.max_steps=20000",
        "relaxation.safety_factor=0.5",
    ];
    let mut settings = vec![setting(
        "reference",
        "ΔS 0.005, tol 1e-6, cap 20000, safety 0.5",
        &reference_scene,
        &reference_material,
    )];
    for cap in ["100", "500", "2000", "5000"] {
        settings.push(setting(
            "step cap",
            &format!("cap {cap}"),
            &[],
            &[&format!("relaxation.max_steps={cap}")],
        ));
    }
    for tol in ["1e-2", "1e-3", "1e-5"] {
        settings.push(setting(
            "tolerance",
            &format!("tol {tol}, cap 5000"),
            &[],
            &[
                &format!("relaxation.tolerance={tol}"),
                "relaxation.max_steps=5000",
            ],
        ));
    }
    for sf in ["0.3", "0.95"] {
        settings.push(setting(
            "safety factor",
            &format!("safety {sf}"),
            &[],
            &[&format!("relaxation.safety_factor={sf}")],
        ));
    }
    // Uniform mass scaling leaves the step sequence unchanged (dem-consumer
    // README): one row shows it.
    settings.push(setting(
        "mass scaling",
        "mass ×100",
        &[],
        &["relaxation.mass_scaling=100"],
    ));
    for ds in ["0.05", "0.02"] {
        settings.push(setting(
            "frame policy",
            &format!("ΔS {ds}"),
            &[&format!("frames.delta_saturation={ds}")],
            &[],
        ));
    }
    settings.push(setting(
        "frame policy",
        "force change 2e-8 N",
        &[
            "frames.policy=\"force_change\"",
            "frames.force_change_n=2e-8",
        ],
        &[],
    ));

    // ACCURACY_REFERENCE="drying.mcap:run.mcap:wall_s" reuses a reference row.
    let reuse: Option<(String, String, f64)> = std::env::var("ACCURACY_REFERENCE").ok().map(|v| {
        let parts: Vec<&str> = v.split(':').collect();
        match parts.as_slice() {
            [d, r, w] => (
                d.to_string(),
                r.to_string(),
                w.parse().expect("ACCURACY_REFERENCE wall time [s]"),
            ),
            _ => panic!("ACCURACY_REFERENCE must be drying.mcap:run.mcap:wall_s, not {v}"),
        }
    });
    let mut results: Vec<(Setting, Outcome)> = Vec::new();
    for (i, s) in settings.into_iter().enumerate() {
        let mut scene = vec![lattice_set.clone()];
        scene.extend(s.scene.iter().cloned());
        let rec = dir.join(format!("drying-{i}.mcap"));
        produce(&scene_path("table2-strength-sweep"), &scene, &rec);
        let out = dir.join(format!("run-{i}"));
        let mut args = vec![
            "--material".to_string(),
            material_path("stiff-alumina").display().to_string(),
            "--threads".into(),
            "1".into(),
        ];
        for m in &s.material {
            args.push("--set".into());
            args.push(m.clone());
        }
        let (path, wall) = match (i, &reuse) {
            // The reference is by far the most expensive row (35 min at
            // 10×10×20): a finished one can be reused, if it was made from
            // this very recording.
            (0, Some((drying, run, wall))) => {
                // Same force frames (the end record's wall times differ).
                let frames = |p: &Path| {
                    read_all(p)
                        .into_iter()
                        .filter(|m| matches!(m, Message::Forces(_)))
                        .collect::<Vec<_>>()
                };
                let same = frames(Path::new(drying)) == frames(&rec);
                assert!(same, "{drying} is not this sweep's reference recording");
                (std::path::PathBuf::from(run), *wall)
            }
            _ => {
                let t0 = Instant::now();
                let (path, _) = consume(&rec, &args, &out).remove(0);
                (path, t0.elapsed().as_secs_f64())
            }
        };
        eprintln!("  {:<14} {:<44} {:>8.1} s", s.knob, s.label, wall);
        let o = outcome(&path, wall);
        results.push((s, o));
    }

    let reference = &results[0].1;
    println!(
        "\nAccuracy vs time, {}×{}×{} nonviscous, Table 1 material (reference = first row)",
        lattice[0], lattice[1], lattice[2]
    );
    println!(
        "{:<14} {:<44} {:>8} {:>10} {:>11} {:>7} {:>7} {:>10} {:>10} {:>10}",
        "knob",
        "setting",
        "wall s",
        "DEM steps",
        "unconverged",
        "normal",
        "shear",
        "crack set",
        "|ΔS| brk",
        "disp L2"
    );
    let mut points = Vec::new();
    for (s, o) in &results {
        let set_err = crack_set_error(o, reference);
        println!(
            "{:<14} {:<44} {:>8.1} {:>10} {:>11} {:>7} {:>7} {:>10.3} {:>10.4} {:>10.3e}",
            s.knob,
            s.label,
            o.wall_s,
            o.dem_steps,
            format!("{}/{}", o.unconverged, o.frames),
            o.normal,
            o.shear,
            set_err,
            break_saturation_error(o, reference),
            displacement_error(o, reference),
        );
        points.push((o.wall_s.log10(), set_err));
        assert_eq!(
            o.drying_time_s, reference.drying_time_s,
            "frame policy must not change drying"
        );
    }
    println!(
        "(unconverged = frames that ended at the step cap, not at the tolerance, / frames; \
         crack set = bonds broken in one run but not the other / reference cracks; \
         |ΔS| brk = mean difference of the saturation at break; disp L2 = relative L2 \
         error of the final displacement field; drying time is {:.4e} s in every row)",
        reference.drying_time_s
    );
    let mut by_knob: BTreeMap<&str, Vec<(f64, f64)>> = BTreeMap::new();
    for ((s, _), p) in results.iter().zip(points) {
        by_knob.entry(s.knob).or_default().push(p);
    }
    // A line through each knob's settings, and markers so that one-setting
    // knobs show too.
    let series: Vec<Series> = by_knob
        .into_iter()
        .enumerate()
        .flat_map(|(i, (k, mut v))| {
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
            [
                Series::line("", v.clone(), palette(i)),
                Series::new(k, v, palette(i), SeriesStyle::Markers),
            ]
        })
        .collect();
    let png = dir.join("accuracy.png");
    draw_chart(
        &png,
        &Chart::new(
            "What accuracy costs in time",
            Axis::new("log10 of wall time [s]"),
            Axis::new("crack-set error vs reference [-]"),
        ),
        &series,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    println!("plot: {}", png.display());
}
