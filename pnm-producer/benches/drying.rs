//! Full-drying benchmark (`cargo bench -p pnm-producer`): both regimes at
//! several lattice sizes, each run in its own child process so its peak
//! memory (VmHWM) is its own. Frames go to a null sink: this measures the
//! physics, not I/O. Then the vapour solver strategies are compared: full
//! drying at 10×10×20, the first 10 % of an immobile drying at 20×20×40.
//!
//! The viscous regime follows: a drying from S = 1 until dry, or until a
//! CPU-time cap, at each size (its events/s beside the nonviscous rows),
//! with the meniscus iterations per event and the pressure-solver work.
//!
//! The approximate local solver (`vapour.solver = "local"`) follows: full
//! drying of both regimes at its own sizes, with the drying-time difference
//! against the exact (bordered Cholesky) run of the same size where the
//! first table has one.
//!
//! Environment: `PNM_BENCH_SIZES="5x5x10,10x10x20,20x20x40,25x25x50"`
//! (default; empty skips) picks the lattices of the exact table;
//! `PNM_BENCH_LOCAL_SIZES="5x5x10,10x10x20,20x20x40,30x30x60,40x40x80"`
//! (default; empty skips) and `PNM_BENCH_LOCAL_TOLERANCE=1e-5` the local
//! rows; `PNM_BENCH_SOLVERS=0` skips the solver
//! comparison; `PNM_BENCH_VISCOUS_SIZES="10x10x20,20x20x40"` (default; empty
//! skips) and `PNM_BENCH_VISCOUS_CAP_S=300` (CPU seconds per run) the
//! viscous rows.

use std::process::Command;
use std::time::Instant;

use pnm_producer::scene::{FramePolicyKind, RegimeKind, SolverKind};
use pnm_producer::{Scene, Silent, Simulation};
use protocol::transport::NullSink;

const DEFAULT_SIZES: &str = "5x5x10,10x10x20,20x20x40,25x25x50";

const TABLE_HEADER: &str = "| lattice | regime | throats | events | vapour solves | wall [s] | CPU [s] | vapour, wall [s] | events/s (CPU) | peak RSS [MiB] | drying time [s] |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|";

/// Wall-time cap of one solver-comparison run [s].
const CAP_S: f64 = 120.0;

const DEFAULT_LOCAL_SIZES: &str = "5x5x10,10x10x20,20x20x40,30x30x60,40x40x80";

const LOCAL_TABLE_HEADER: &str = "| lattice | regime | throats | events | vapour solves | relaxations / solve | wall [s] | CPU [s] | vapour, wall [s] | events/s (CPU) | peak RSS [MiB] | drying time [s] | vs exact |\n|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|";

fn scene(p: [u32; 3], regime: RegimeKind, solver: SolverKind, max_bordered: u32) -> Scene {
    let mut s = Scene::default();
    s.lattice.particles = p;
    s.liquid.regime = regime;
    s.vapour.solver = solver;
    s.vapour.max_bordered_nodes = max_bordered;
    s.frames.policy = FramePolicyKind::DeltaSaturation;
    s
}

fn peak_memory_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

/// CPU time of this process [s] (scheduler run time, so other processes on
/// a busy machine do not inflate it the way they inflate wall time).
fn cpu_time_s() -> f64 {
    std::fs::read_to_string("/proc/self/schedstat")
        .ok()
        .and_then(|s| {
            s.split_whitespace()
                .next()
                .and_then(|v| v.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |ns| ns * 1e-9)
}

fn parse_regime(s: &str) -> RegimeKind {
    match s {
        "immobile" => RegimeKind::Immobile,
        "viscous" => RegimeKind::Viscous,
        _ => RegimeKind::Nonviscous,
    }
}

fn parse_sizes(list: &str) -> Vec<[u32; 3]> {
    list.split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| {
            let v: Vec<u32> = s
                .split('x')
                .map(|x| x.trim().parse().expect("size"))
                .collect();
            [v[0], v[1], v[2]]
        })
        .collect()
}

/// Child: a viscous drying (water) until dry or `cap` CPU seconds; reports
/// saturation reached, events, CPU time, rate evaluations' meniscus
/// iterations, factorisations, CG iterations and their times, peak memory.
fn child_viscous(args: &[String]) {
    let p = [
        args[0].parse().unwrap(),
        args[1].parse().unwrap(),
        args[2].parse().unwrap(),
    ];
    let cap: f64 = args[3].parse().unwrap();
    let s = scene(p, RegimeKind::Viscous, SolverKind::Cholesky, 4096);
    let cpu0 = cpu_time_s();
    let t0 = Instant::now();
    let mut sim = Simulation::new(&s).expect("scene");
    while !sim.is_dry() && cpu_time_s() - cpu0 < cap {
        sim.step().expect("step");
    }
    let cpu = cpu_time_s() - cpu0;
    let effects = sim.regime_effects();
    let get = |name: &str| {
        effects
            .iter()
            .find(|e| e.name == name)
            .map_or((0, 0.0), |e| (e.work, e.time_s))
    };
    let (iters, iter_s) = get("meniscus_iteration");
    let (facts, fact_s) = get("liquid_pressure_factorisation");
    let (cg, cg_s) = get("liquid_pressure_cg");
    println!(
        "RESULT {} {} {cpu} {iters} {facts} {cg} {iter_s} {fact_s} {cg_s} {} {} {}",
        sim.phase.saturation(),
        sim.events(),
        t0.elapsed().as_secs_f64(),
        peak_memory_kib(),
        pnm_producer::network::throat_count(p)
    );
}

fn viscous_rows() {
    let sizes = parse_sizes(
        &std::env::var("PNM_BENCH_VISCOUS_SIZES").unwrap_or_else(|_| "10x10x20,20x20x40".into()),
    );
    if sizes.is_empty() {
        return;
    }
    let cap: f64 = std::env::var("PNM_BENCH_VISCOUS_CAP_S")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300.0);
    println!("\n## Viscous regime (water, Eq. 2): from S = 1 until dry or {cap} s of CPU time\n");
    println!(
        "| lattice | throats | reached S | events | CPU [s] | wall [s] | events/s (CPU) | meniscus iterations / evaluation | factorisations | CG iterations / solve | factorise [s] | CG [s] | peak RSS [MiB] |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for p in &sizes {
        let r = spawn(&[
            "--child-viscous".into(),
            p[0].to_string(),
            p[1].to_string(),
            p[2].to_string(),
            cap.to_string(),
        ]);
        let (sat, events, cpu, iters, facts, cg, _, fact_s, cg_s, wall, rss, throats) = (
            r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], r[9], r[10], r[11],
        );
        println!(
            "| {}×{}×{} | {throats} | {sat:.3} | {events} | {cpu:.2} | {wall:.2} | {:.0} | {:.3} | {facts} | {:.2} | {fact_s:.2} | {cg_s:.2} | {:.1} |",
            p[0],
            p[1],
            p[2],
            events / cpu,
            iters / (events + 1.0),
            cg / iters.max(1.0),
            rss / 1024.0
        );
    }
}

fn parse_solver(s: &str) -> SolverKind {
    match s {
        "cg" => SolverKind::Cg,
        "local" => SolverKind::Local,
        "refactor" => SolverKind::CholeskyRefactor,
        _ => SolverKind::Cholesky,
    }
}

/// Child: one full drying, one result line on stdout. Arguments: Px Py Pz
/// regime solver local_tolerance.
fn child_full(args: &[String]) {
    let p = [
        args[0].parse().unwrap(),
        args[1].parse().unwrap(),
        args[2].parse().unwrap(),
    ];
    let mut s = scene(p, parse_regime(&args[3]), parse_solver(&args[4]), 4096);
    s.vapour.local_correction_tolerance = args[5].parse().unwrap();
    let mut sink = NullSink::default();
    let t0 = Instant::now();
    let cpu0 = cpu_time_s();
    let end = pnm_producer::run(&s, &mut sink, &mut Silent).expect("run");
    let wall = t0.elapsed().as_secs_f64();
    let cpu = cpu_time_s() - cpu0;
    let vapour_s = end
        .effects
        .iter()
        .find(|e| e.name == "vapour_solve")
        .map_or(0.0, |e| e.time_s);
    let throats = pnm_producer::network::throat_count(p);
    let relaxations = end
        .effects
        .iter()
        .find(|e| e.name == "vapour_relaxation")
        .map_or(0, |e| e.work);
    println!(
        "RESULT {throats} {} {} {wall} {vapour_s} {} {} {} {cpu} {relaxations}",
        end.events,
        end.vapour_solves,
        peak_memory_kib(),
        end.time_s,
        sink.messages
    );
}

/// Child: a drying down to saturation `stop` (or until `cap` seconds of
/// wall time) with one solver strategy; reports the saturation reached,
/// events, solves, factorisations, CG iterations and time.
fn child_solver(args: &[String]) {
    let p = [
        args[0].parse().unwrap(),
        args[1].parse().unwrap(),
        args[2].parse().unwrap(),
    ];
    let regime = parse_regime(&args[5]);
    let stop: f64 = args[6].parse().unwrap();
    let cap: f64 = args[7].parse().unwrap();
    let s = scene(p, regime, parse_solver(&args[3]), args[4].parse().unwrap());
    let t0 = Instant::now();
    let mut sim = Simulation::new(&s).expect("scene");
    while !sim.is_dry() && sim.saturation() > stop && t0.elapsed().as_secs_f64() < cap {
        sim.step().expect("step");
    }
    println!(
        "RESULT {} {} {} {} {} {} {}",
        sim.saturation(),
        sim.events(),
        sim.vapour.solves,
        sim.vapour.factorisations(),
        sim.vapour.iterations(),
        sim.vapour.solve_time_s,
        t0.elapsed().as_secs_f64()
    );
}

fn spawn(args: &[String]) -> Vec<f64> {
    let exe = std::env::current_exe().expect("own path");
    let out = Command::new(exe).args(args).output().expect("child");
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find(|l| l.starts_with("RESULT "))
        .unwrap_or_else(|| {
            panic!(
                "child {args:?} failed: {}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    line.split_whitespace()
        .skip(1)
        .map(|v| v.parse().unwrap())
        .collect()
}

fn fit_exponent(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0.ln(), a.1 + p.1.ln()));
    let (mx, my) = (sx / n, sy / n);
    let (num, den) = points.iter().fold((0.0, 0.0), |a, p| {
        let dx = p.0.ln() - mx;
        (a.0 + dx * (p.1.ln() - my), a.1 + dx * dx)
    });
    num / den
}

/// One full-drying table: every size × regime in a child process, one row
/// each (`row` formats it from the child's figures), then the CPU-time
/// exponent per regime; returns (lattice, regime, drying time) of every run.
fn drying_table(
    header: &str,
    label: &str,
    solver: &str,
    tol: &str,
    sizes: &[[u32; 3]],
    row: impl Fn(&[f64], [u32; 3], &str) -> String,
) -> Vec<([u32; 3], &'static str, f64)> {
    let mut times = Vec::new();
    println!("{header}");
    for regime in ["nonviscous", "immobile"] {
        let mut points = Vec::new();
        for p in sizes {
            let r = spawn(&[
                "--child-full".into(),
                p[0].to_string(),
                p[1].to_string(),
                p[2].to_string(),
                regime.into(),
                solver.into(),
                tol.into(),
            ]);
            let (throats, t, cpu) = (r[0], r[6], r[8]);
            times.push((*p, regime, t));
            println!("{}", row(&r, *p, regime));
            if throats >= 4000.0 {
                points.push((throats, cpu));
            }
        }
        if points.len() >= 2 {
            println!(
                "\n{regime}{label}: CPU time ∝ N^{:.2} in the number of throats N (fit over the sizes with N ≥ 4000)\n",
                fit_exponent(&points)
            );
            if regime == "nonviscous" {
                println!("{header}");
            }
        }
    }
    times
}

/// The exact (bordered Cholesky) table; returns the drying time of every
/// (lattice, regime) it ran.
fn exact_rows(sizes: &[[u32; 3]]) -> Vec<([u32; 3], &'static str, f64)> {
    if sizes.is_empty() {
        return Vec::new();
    }
    println!("## Full drying (Cholesky with bordering, frames to a null sink)\n");
    drying_table(
        TABLE_HEADER,
        "",
        "cholesky",
        "1e-4",
        sizes,
        |r, p, regime| {
            let (throats, events, solves, wall, vap, rss, t, cpu) =
                (r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[8]);
            format!(
                "| {}×{}×{} | {regime} | {throats} | {events} | {solves} | {wall:.3} | {cpu:.3} | {vap:.3} | {:.0} | {:.1} | {t:.6} |",
                p[0],
                p[1],
                p[2],
                events / cpu,
                rss / 1024.0
            )
        },
    )
}

/// The local-solver table: full drying at `PNM_BENCH_LOCAL_SIZES`, the
/// relative drying-time difference against `exact` where it has the size.
fn local_rows(exact: &[([u32; 3], &'static str, f64)]) {
    let sizes = parse_sizes(
        &std::env::var("PNM_BENCH_LOCAL_SIZES").unwrap_or_else(|_| DEFAULT_LOCAL_SIZES.into()),
    );
    if sizes.is_empty() {
        return;
    }
    let tol = std::env::var("PNM_BENCH_LOCAL_TOLERANCE").unwrap_or_else(|_| "1e-5".into());
    println!(
        "\n## Full drying, local solver (`vapour.solver = \"local\"`, local_correction_tolerance = {tol})\n"
    );
    drying_table(
        LOCAL_TABLE_HEADER,
        ", local",
        "local",
        &tol,
        &sizes,
        |r, p, regime| {
            let (throats, events, solves, wall, vap, rss, t, cpu, relax) =
                (r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[8], r[9]);
            let versus = exact
                .iter()
                .find(|e| e.0 == p && e.1 == regime)
                .map_or("–".to_string(), |e| format!("{:+.1e}", (t - e.2) / e.2));
            format!(
                "| {}×{}×{} | {regime} | {throats} | {events} | {solves} | {:.1} | {wall:.3} | {cpu:.3} | {vap:.3} | {:.0} | {:.1} | {t:.6} | {versus} |",
                p[0],
                p[1],
                p[2],
                relax / solves.max(1.0),
                events / cpu,
                rss / 1024.0
            )
        },
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(i) = args.iter().position(|a| a == "--child-full") {
        return child_full(&args[i + 1..]);
    }
    if let Some(i) = args.iter().position(|a| a == "--child-solver") {
        return child_solver(&args[i + 1..]);
    }
    if let Some(i) = args.iter().position(|a| a == "--child-viscous") {
        return child_viscous(&args[i + 1..]);
    }
    let sizes =
        parse_sizes(&std::env::var("PNM_BENCH_SIZES").unwrap_or_else(|_| DEFAULT_SIZES.into()));

    let exact = exact_rows(&sizes);
    local_rows(&exact);

    viscous_rows();

    if std::env::var("PNM_BENCH_SOLVERS").as_deref() == Ok("0") {
        return;
    }
    println!(
        "\n## Vapour solver strategies\n\n10×10×20: full drying, nonviscous. 20×20×40: immobile, from S = 1 to 0.9 \
         (front moving down, unknowns growing from 3.6k), or {CAP_S} s of wall time, whichever comes first.\n"
    );
    println!(
        "| lattice | strategy | reached S | solves | factorisations | CG iterations | vapour [s] | per solve [ms] |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|");
    for (p, regime, stop) in [
        ([10u32, 10, 20], "nonviscous", 0.0),
        ([20, 20, 40], "immobile", 0.9),
    ] {
        let mut best: Option<(String, f64)> = None;
        for (name, solver, mb) in [
            ("Cholesky, bordered (default)", "cholesky", 4096u32),
            (
                "Cholesky, refactorised every solve, symbolic cached",
                "refactor",
                0,
            ),
            (
                "Cholesky, refactorised every solve, active set only",
                "cholesky",
                0,
            ),
            ("CG, Jacobi, warm-started, tol 1e-12", "cg", 0),
        ] {
            let r = spawn(&[
                "--child-solver".into(),
                p[0].to_string(),
                p[1].to_string(),
                p[2].to_string(),
                solver.into(),
                mb.to_string(),
                regime.into(),
                stop.to_string(),
                CAP_S.to_string(),
            ]);
            let (sat, solves, fact, iters, vap) = (r[0], r[2], r[3], r[4], r[5]);
            let per = vap / solves.max(1.0);
            println!(
                "| {}×{}×{} | {name} | {sat:.3} | {solves} | {fact} | {iters} | {vap:.3} | {:.3} |",
                p[0],
                p[1],
                p[2],
                1e3 * per
            );
            if best.as_ref().is_none_or(|b| per < b.1) {
                best = Some((name.to_string(), per));
            }
        }
        if let Some((name, _)) = best {
            println!(
                "| {}×{}×{} | **fastest per solve: {name}** | | | | | | |",
                p[0], p[1], p[2]
            );
        }
    }
}
