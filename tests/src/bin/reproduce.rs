//! Runs a case of Kharaghani, Metzger & Tsotsas (2011) end to end and
//! prints our numbers beside the paper's:
//!
//! `cargo run --release -p tests --bin reproduce -- <fig6|table2|fig11-12|table3|fig14|all>
//! [--set KEY=VALUE]… [--drying-set KEY=VALUE]… [--tag NAME]`
//!
//! `--set` overrides a material key of every replay (after the case's own
//! settings), `--drying-set` a scene key of every drying (e.g.
//! `forces.scale_n=3.53e-7`). Recordings, outputs and PNG plots go to
//! `out/reproduce/<case>/`, or `out/reproduce/<case>-<NAME>/` with `--tag`.

use std::process::ExitCode;

use inspect::plot::{Axis, Chart, Scale, Series, SeriesStyle, draw_chart, palette};
use protocol::{DryingPeriod, Message, RunSummary};
use tests::paper::{
    at_saturation, case_dir, consume, material_path, mean_std, produce, scene_path,
};
use tests::recording::{bond_breaks, read_all, unconverged_frames};

/// Saturation at which the paper's first drying period ends (Table 2 text).
const PAPER_FIRST_PERIOD_END: f64 = 0.75;

const SATURATIONS: [f64; 10] = [1.0, 0.95, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4, 0.3, 0.2];

/// The options after the case name.
#[derive(Default)]
struct Options {
    drying: Vec<String>,
    mechanics: Vec<String>,
    tag: Option<String>,
}

static OPTIONS: std::sync::OnceLock<Options> = std::sync::OnceLock::new();

fn options() -> &'static Options {
    OPTIONS.get_or_init(Options::default)
}

fn parse_options(args: &[String]) -> Result<Options, String> {
    let mut o = Options::default();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || it.next().cloned().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--set" => o.mechanics.push(value()?),
            "--drying-set" => o.drying.push(value()?),
            "--tag" => o.tag = Some(value()?),
            other => return Err(format!("unknown option {other:?}")),
        }
    }
    Ok(o)
}

/// The case's output directory (emptied), with the `--tag` suffix.
fn out_dir(case: &str) -> std::path::PathBuf {
    match &options().tag {
        Some(t) => case_dir(&format!("{case}-{t}")),
        None => case_dir(case),
    }
}

/// A case's scene overrides followed by the `--drying-set` ones.
fn drying(overrides: &[String]) -> Vec<String> {
    overrides.iter().chain(&options().drying).cloned().collect()
}

/// A case's consumer arguments followed by the `--set` ones.
fn mechanics(args: &[String]) -> Vec<String> {
    let mut v = args.to_vec();
    for s in &options().mechanics {
        v.push("--set".into());
        v.push(s.clone());
    }
    v
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let case = args.get(1).cloned().unwrap_or_default();
    match parse_options(args.get(2..).unwrap_or_default()) {
        Ok(o) => {
            let _ = OPTIONS.set(o);
        }
        Err(e) => {
            eprintln!("reproduce: {e}");
            return ExitCode::from(2);
        }
    }
    match case.as_str() {
        "fig6" => fig6(),
        "table2" => table2(),
        "fig11-12" => fig11_12(),
        "table3" => table3(),
        "fig14" => fig14(),
        "all" => {
            fig6();
            table2();
            fig11_12();
            table3();
            fig14();
        }
        other => {
            eprintln!(
                "reproduce: unknown case {other:?}; one of fig6, table2, fig11-12, table3, fig14, all"
            );
            return ExitCode::from(2);
        }
    }
    ExitCode::SUCCESS
}

/// Normalised drying rate vs network saturation for each liquid regime.
fn fig6() {
    let dir = out_dir("fig6");
    println!("\nFig. 6: normalised drying rate vs network saturation (5×5×10, 103 ± 1 nm)");
    let mut curves = Vec::new();
    for (regime, scene) in [
        ("nonviscous", "fig7-nonviscous"),
        ("water", "fig6-water-viscous"),
        ("immobile", "fig8-immobile"),
    ] {
        let stats = produce(
            &scene_path(scene),
            &drying(&[]),
            &dir.join(format!("{regime}.mcap")),
        );
        let first_end = stats
            .iter()
            .find(|s| s.period == DryingPeriod::Second)
            .map_or(f64::NAN, |s| s.saturation);
        let curve: Vec<(f64, f64)> = stats
            .iter()
            .map(|s| (s.saturation, s.normalised_rate))
            .collect();
        curves.push((
            regime,
            curve,
            first_end,
            stats.last().map_or(0.0, |s| s.time_s),
        ));
    }
    print!("{:>10}", "S");
    for (r, ..) in &curves {
        print!("{r:>17}");
    }
    println!();
    for s in SATURATIONS {
        print!("{s:>10.2}");
        for (_, c, ..) in &curves {
            match at_saturation(c, s) {
                Some(v) => print!("{v:>17.3}"),
                None => print!("{:>17}", "–"),
            }
        }
        println!();
    }
    for (r, _, first_end, t) in &curves {
        println!("{r}: first period ends at S = {first_end:.3}; drying time {t:.4e} s");
    }
    println!(
        "paper: nonviscous keeps a near-constant rate to S ≈ 0.75 (end of first period); \
         immobile falls from the start (surface throats empty first); water lies in between"
    );
    let series: Vec<Series> = curves
        .iter()
        .enumerate()
        .map(|(i, (r, c, ..))| Series::line(*r, c.clone(), palette(i)))
        .collect();
    let png = dir.join("fig6.png");
    draw_chart(
        &png,
        &Chart::new(
            "Normalised drying rate (Fig. 6)",
            Axis::new("network saturation S [-]").scale(Scale::Reversed),
            Axis::new("drying rate / initial rate [-]"),
        ),
        &series,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    println!("plot: {}", png.display());
}

fn counts_line(label: &str, ours: [u64; 4], paper: [u64; 4]) {
    print!("{label:<34}");
    for (o, p) in ours.iter().zip(paper) {
        print!("{:>8} ({p:>3})", o);
    }
    println!();
}

/// Strength of a sweep output from its set name `…bond.strength_pa=V`.
fn swept_value(s: &RunSummary) -> f64 {
    s.material
        .rsplit('=')
        .next()
        .and_then(|v| v.parse().ok())
        .unwrap_or(f64::NAN)
}

/// Cracks per period and kind for four bond strengths, nonviscous drying.
fn table2() {
    let dir = out_dir("table2");
    let rec = dir.join("drying.mcap");
    produce(&scene_path("table2-strength-sweep"), &drying(&[]), &rec);
    let mut runs: Vec<(std::path::PathBuf, RunSummary)> = consume(
        &rec,
        &mechanics(&[
            "--material".into(),
            material_path("stiff-alumina").display().to_string(),
            "--sweep".into(),
            "bond.strength_pa=4e3,8e3,1.6e4,2e4".into(),
        ]),
        &dir.join("runs"),
    )
    .into_iter()
    .collect();
    runs.sort_by(|a, b| swept_value(&a.1).total_cmp(&swept_value(&b.1)));
    // Cracks split at the paper's end of the first period (S = 0.75) as well
    // as by our period rule, since the two rules disagree on where it ends.
    let split: Vec<[u64; 2]> = runs
        .iter()
        .map(|(p, _)| {
            let mut c = [0, 0];
            for b in bond_breaks(&read_all(p)) {
                c[usize::from(b.saturation < PAPER_FIRST_PERIOD_END)] += 1;
            }
            c
        })
        .collect();
    let runs: Vec<RunSummary> = runs.into_iter().map(|(_, s)| s).collect();
    println!("\nTable 2: cracks of the stiff aggregate (5×5×10, nonviscous), ours (paper)");
    print!("{:<34}", "bond strength [1e4 N/m²]");
    for r in &runs {
        print!("{:>14.1}", swept_value(r) / 1e4);
    }
    println!();
    let pick = |f: &dyn Fn(&RunSummary) -> u64| -> [u64; 4] {
        let v: Vec<u64> = runs.iter().map(f).collect();
        [v[0], v[1], v[2], v[3]]
    };
    counts_line(
        "first period: shear",
        pick(&|r| r.first_period.shear),
        [52, 23, 13, 10],
    );
    counts_line(
        "first period: normal",
        pick(&|r| r.first_period.normal),
        [13, 14, 2, 0],
    );
    counts_line(
        "second period: shear",
        pick(&|r| r.second_period.shear),
        [290, 197, 53, 26],
    );
    counts_line(
        "second period: normal",
        pick(&|r| r.second_period.normal),
        [162, 90, 13, 3],
    );
    counts_line(
        "total",
        pick(&|r| r.cracks_normal + r.cracks_shear),
        [517, 324, 81, 39],
    );
    let col = |k: usize| [split[0][k], split[1][k], split[2][k], split[3][k]];
    counts_line("all kinds at S ≥ 0.75", col(0), [65, 37, 15, 10]);
    counts_line("all kinds at S < 0.75", col(1), [452, 287, 66, 29]);
    let series = vec![
        Series::line(
            "ours",
            runs.iter()
                .map(|r| (swept_value(r), (r.cracks_normal + r.cracks_shear) as f64))
                .collect(),
            palette(0),
        ),
        Series::new(
            "paper",
            vec![(4e3, 517.0), (8e3, 324.0), (1.6e4, 81.0), (2e4, 39.0)],
            palette(1),
            SeriesStyle::Dashed,
        ),
    ];
    let png = dir.join("table2.png");
    draw_chart(
        &png,
        &Chart::new(
            "Cracks vs bond strength (Table 2)",
            Axis::new("bond strength [N/m²]"),
            Axis::new("cracks at the end of drying"),
        ),
        &series,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    println!("plot: {}", png.display());
}

/// The 5×5×10 aggregate's cracks for nonviscous (Fig. 11) and immobile
/// (Fig. 12) drying, Table 1 material, with the paper's relaxation and
/// with exact equilibrium per frame; cumulative cracks vs saturation.
fn fig11_12() {
    let dir = out_dir("fig11-12");
    // Paper, Results text: 15 normal + 66 shear (Fig. 11), 12 + 42 (Fig. 12).
    let cases = [
        ("nonviscous", "fig7-nonviscous", [15u64, 66]),
        ("immobile", "fig8-immobile", [12, 42]),
    ];
    let engines = [
        ("dynamic, 500 steps (paper)", "dynamic"),
        ("static (exact equilibrium)", "static"),
    ];
    println!(
        "\nFig. 11 / 12: cracks of the stiff aggregate (5×5×10, Table 1 material), ours (paper)"
    );
    println!(
        "{:<12}{:<30}{:>14}{:>14}{:>14}{:>14}",
        "regime", "relaxation", "normal", "shear", "total", "unconverged"
    );
    let mut series = Vec::new();
    for (regime, scene, paper) in cases {
        let rec = dir.join(format!("{regime}.mcap"));
        produce(&scene_path(scene), &drying(&[]), &rec);
        for (label, engine) in engines {
            let (out, s) = consume(
                &rec,
                &mechanics(&[
                    "--material".into(),
                    material_path("stiff-alumina").display().to_string(),
                    "--set".into(),
                    format!("relaxation.engine=\"{engine}\""),
                ]),
                &dir.join(format!("{regime}-{engine}")),
            )
            .remove(0);
            let (n, sh) = (s.cracks_normal, s.cracks_shear);
            let msgs = read_all(&out);
            let unconverged = unconverged_frames(&msgs);
            println!(
                "{regime:<12}{label:<30}{:>8} ({:>3}){:>8} ({:>3}){:>8} ({:>3}){:>8} of {}",
                n,
                paper[0],
                sh,
                paper[1],
                n + sh,
                paper[0] + paper[1],
                unconverged,
                s.frames
            );
            let mut curve = vec![(1.0, 0.0)];
            for (i, b) in bond_breaks(&msgs).iter().enumerate() {
                curve.push((b.saturation, (i + 1) as f64));
            }
            curve.push((0.0, (n + sh) as f64));
            series.push(Series::line(
                format!("{regime}, {engine}"),
                curve,
                palette(series.len()),
            ));
        }
    }
    let png = dir.join("fig11-12.png");
    draw_chart(
        &png,
        &Chart::new(
            "Cracks during drying, 5×5×10 (Fig. 11 / 12)",
            Axis::new("network saturation").range(1.0, 0.0),
            Axis::new("cracks so far"),
        ),
        &series,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    println!("plot: {}", png.display());
}

/// Mean ± std of crack counts over 10 seeds, 10×10×20, both regimes.
fn table3() {
    // Through the study machinery (studies/table3.toml), locally: the same
    // tasks, names and table as `pnm-study run studies/table3.toml`, in this
    // case's (emptied) directory so that every number is computed afresh.
    let dir = out_dir("table3");
    println!("\nTable 3: cracks over 10 seeds, 10×10×20 (paper: mean ± std)");
    let paper = [
        (
            "nonviscous",
            [(1245.0, 57.0), (1660.0, 50.0), (2900.0, 36.0)],
        ),
        ("immobile", [(1490.0, 20.0), (1350.0, 29.0), (2850.0, 39.0)]),
    ];
    let study_file = tests::bins::workspace_root().join("studies/table3.toml");
    let fail = |e: study::StudyError| -> ! { panic!("table3 study: {e}") };
    let mut st = study::Study::load(&study_file).unwrap_or_else(|e| fail(e));
    st.out_dir = dir.clone();
    st.drying_set.extend(options().drying.iter().cloned());
    st.mechanics_set.extend(options().mechanics.iter().cloned());
    let binaries = study::Binaries::locate().unwrap_or_else(|e| fail(e));
    let plan = study::Plan::new(&st, &binaries).unwrap_or_else(|e| fail(e));
    eprintln!("  {}", plan.describe());
    let report = study::local::run(&plan, &binaries, 2, false);
    if let Err(e) = report.into_result(plan.tasks.len()) {
        fail(e)
    }
    let (table, written) = study::gather::write(&plan).unwrap_or_else(|e| fail(e));
    let mut rows = Vec::new();
    let mut series = Vec::new();
    for (regime, _) in &paper {
        let row = table
            .rows
            .iter()
            .find(|r| r.regime.as_str() == *regime)
            .unwrap_or_else(|| panic!("table3 study has no {regime} row"));
        let per_seed = |q: study::study_file::Quantity| -> Vec<f64> {
            row.samples
                .iter()
                .map(|s| q.of(&s.summary) as f64)
                .collect()
        };
        use study::study_file::Quantity as Q;
        let (normal, shear, total) = (per_seed(Q::Normal), per_seed(Q::Shear), per_seed(Q::Total));
        for s in &row.samples {
            eprintln!(
                "  {regime} seed {}: {} normal, {} shear",
                s.seed, s.summary.cracks_normal, s.summary.cracks_shear
            );
        }
        rows.push([mean_std(&normal), mean_std(&shear), mean_std(&total)]);
        for (kind, v) in [("normal", &normal), ("shear", &shear)] {
            let colour = palette(series.len());
            series.push(Series::line(
                format!("{regime} {kind}"),
                row.samples
                    .iter()
                    .zip(v.iter())
                    .map(|(s, c)| (s.seed as f64, *c))
                    .collect(),
                colour,
            ));
        }
    }
    println!(
        "{:<16}{:>24}{:>24}",
        "", "nonviscous ours (paper)", "immobile ours (paper)"
    );
    for (i, what) in ["normal cracks", "shear cracks", "total cracks"]
        .iter()
        .enumerate()
    {
        print!("{what:<16}");
        for (r, (_, p)) in rows.iter().zip(&paper) {
            print!(
                "{:>10.0} ± {:<4.0}({:.0} ± {:.0})",
                r[i].0, r[i].1, p[i].0, p[i].1
            );
        }
        println!();
    }
    let png = dir.join("table3.png");
    draw_chart(
        &png,
        &Chart::new(
            "Cracks per seed, 10×10×20 (Table 3)",
            Axis::new("network seed"),
            Axis::new("cracks at the end of drying"),
        ),
        &series,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    println!("plot: {}", png.display());
    println!("study table: {}", written.markdown.display());
}

/// Soft gel: full capillary forces at once, then released as the surface
/// dries: volume change over time, no cracks.
fn fig14() {
    let dir = out_dir("fig14");
    let rec = dir.join("drying.mcap");
    produce(&scene_path("fig14-soft-shrinkage"), &drying(&[]), &rec);
    let (out, s) = consume(
        &rec,
        &mechanics(&[
            "--material".into(),
            material_path("soft-gel").display().to_string(),
            "--set".into(),
            "outputs.snapshot_every_frames=1".into(),
        ]),
        &dir.join("runs"),
    )
    .remove(0);
    let msgs = read_all(&out);
    let header = msgs.iter().find_map(|m| match m {
        Message::Header(h) => Some(h.clone()),
        _ => None,
    });
    let h = header.expect("header");
    let [px, py, pz] = h.lattice.map(|n| n as usize);
    let r = h.particle_radius_m;
    let v0 = (px as f64 * 2.0 * r) * (py as f64 * 2.0 * r) * (pz as f64 * 2.0 * r);
    let mut curve = Vec::new();
    for m in &msgs {
        if let Message::ContactForces(c) = m {
            // Volume of the box through the outer particle centres, grown by
            // one radius on every side: each extent from the mean position of
            // the two opposite faces.
            let ext = |axis: usize, n: usize| -> f64 {
                let face = |k: usize| -> f64 {
                    let mut sum = 0.0;
                    let mut cnt = 0.0;
                    for i in 0..px {
                        for j in 0..py {
                            for kk in 0..pz {
                                let idx = [i, j, kk];
                                if idx[axis] == k {
                                    let p = i + px * (j + py * kk);
                                    sum += c.displacement_m[p][axis];
                                    cnt += 1.0;
                                }
                            }
                        }
                    }
                    sum / cnt
                };
                n as f64 * 2.0 * r + face(n - 1) - face(0)
            };
            let v = ext(0, px) * ext(1, py) * ext(2, pz);
            curve.push((c.time_s, v / v0 - 1.0));
        }
    }
    println!("\nFig. 14: soft gel (10×5×5, contact bonds, strength = 2 f)");
    println!("{:>14}{:>16}", "time [s]", "ΔV/V0 [-]");
    let step = (curve.len() / 12).max(1);
    for (t, dv) in curve.iter().step_by(step) {
        println!("{t:>14.4e}{dv:>16.4e}");
    }
    if let Some((t, dv)) = curve.last() {
        println!("{t:>14.4e}{dv:>16.4e}  (end)");
    }
    let min = curve.iter().map(|c| c.1).fold(f64::INFINITY, f64::min);
    println!(
        "largest shrinkage ΔV/V0 = {min:.3e}; cracks {} (paper: shrinkage then spring-back, no cracks)",
        s.cracks_normal + s.cracks_shear
    );
    let png = dir.join("fig14.png");
    draw_chart(
        &png,
        &Chart::new(
            "Soft gel: volume change (Fig. 14)",
            Axis::new("drying time [s]"),
            Axis::new("ΔV / V0 [-]"),
        ),
        &[Series::line("ΔV/V0", curve, palette(0))],
    )
    .unwrap_or_else(|e| panic!("{e}"));
    println!("plot: {}", png.display());
}
