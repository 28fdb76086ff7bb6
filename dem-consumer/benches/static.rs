//! Static-engine benchmark (not a test): frames per second over a synthetic
//! drying at 10×10×20 (and larger lattices if asked), the cost of one
//! factorisation against one triangular solve (the refactorise-vs-low-rank
//! decision), and the cost of a full 10×10×20 coupled run of ≈ 4 300 frames.
//!
//! `cargo bench -p dem-consumer --bench static` (add `-- --quick` for a short
//! run; `-- --dims 20x20x40` (or 40x40x80) to add a lattice).

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use common::*;
use dem_consumer::relax::Relaxation;
use dem_consumer::static_relax::{StaticRelaxation, StaticSettings};
use dem_consumer::{Dem, Lattice};
use protocol::{ForceUpdate, Message};

/// Capillary force scale [N], as in the kernel benchmark: ~10× the Table 1
/// bond strength σ̄_c A, so bonds break during the drying.
const FORCE_SCALE_N: f64 = 1e-8;

struct Result {
    frames: u64,
    wall_s: f64,
    breaks: u64,
    steps: u64,
    factorisations: u64,
    solves: u64,
    factor_s: f64,
    solve_s: f64,
    unconverged: u64,
}

fn drying(dims: [usize; 3], frames: u64, friction: &str) -> Result {
    let m = source(ALUMINA, &["relaxation.engine=static", friction])
        .resolve(R, FORCE_SCALE_N)
        .unwrap();
    let mut dem = Dem::new(Lattice::new(dims, R).unwrap(), m, 1).unwrap();
    let mut engine = StaticRelaxation::new(StaticSettings::default());
    let msgs = synthetic_drying(dims, FORCE_SCALE_N, frames);
    let mut breaks = 0;
    let mut steps = 0;
    let mut unconverged = 0;
    let t = Instant::now();
    for msg in &msgs {
        let Message::Forces(f) = msg else { continue };
        let ForceUpdate::Keyframe { force_n } = &f.forces else {
            continue;
        };
        dem.particles.external_force_n.copy_from_slice(force_n);
        dem.external_forces_changed();
        let out = engine.relax(&mut dem, &mut |_, _, _| breaks += 1);
        steps += out.steps;
        unconverged += (!out.converged) as u64;
    }
    let wall_s = t.elapsed().as_secs_f64();
    let c = engine.counters();
    Result {
        frames,
        wall_s,
        breaks,
        steps,
        factorisations: c.factorisations,
        solves: c.solves,
        factor_s: c.factor_time_s,
        solve_s: c.solve_time_s,
        unconverged,
    }
}

fn row(dims: [usize; 3], r: &Result) {
    let per_factor = r.factor_s / r.factorisations.max(1) as f64;
    let per_solve = r.solve_s / r.solves.max(1) as f64;
    println!(
        "| {}×{}×{} | {} | {:.3} | {:.1} | {} | {} | {} | {} | {:.1} ms | {:.2} ms | {} |",
        dims[0],
        dims[1],
        dims[2],
        r.frames,
        r.wall_s,
        r.frames as f64 / r.wall_s,
        r.breaks,
        r.steps,
        r.factorisations,
        r.solves,
        per_factor * 1e3,
        per_solve * 1e3,
        r.unconverged,
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let mut extra: Vec<[usize; 3]> = Vec::new();
    for w in args.windows(2) {
        if w[0] == "--dims" {
            let v: Vec<usize> = w[1].split('x').filter_map(|s| s.parse().ok()).collect();
            if v.len() == 3 {
                extra.push([v[0], v[1], v[2]]);
            }
        }
    }
    // Table 1's friction makes the active set chatter (README), so the
    // frame-rate rows use frictionless contacts; one short friction row shows the cost.
    let mu0 = "contact.friction=0";
    println!(
        "Static engine, Table 1 (parallel bonds, rotation; friction 0 unless marked), synthetic drying, force scale {FORCE_SCALE_N:e} N, 1 thread"
    );
    println!(
        "| lattice | frames | wall s | frames/s | breaks | iterations | factorisations | solves | per factorisation | per solve | unconverged frames |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let short = if quick { 50 } else { 200 };
    row([10, 10, 20], &drying([10, 10, 20], short, mu0));
    for d in extra {
        row(d, &drying(d, if quick { 5 } else { 20 }, mu0));
    }
    if !quick {
        // The full coupled drying: ≈ 4 300 frames (the producer's count at 10×10×20).
        row([10, 10, 20], &drying([10, 10, 20], 4300, mu0));
        println!("with friction 0.5:");
        row(
            [10, 10, 20],
            &drying([10, 10, 20], 3, "contact.friction=0.5"),
        );
    }
}
