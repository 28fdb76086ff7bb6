//! Static-engine benchmark (not a test): frames per second, factorisations,
//! PCG iterations and Tresca solves per frame, over a synthetic
//! drying (frictionless contacts: see the README on friction) and,
//! optionally, over producer recordings.
//!
//! `cargo bench -p dem-consumer --bench static` (add `-- --quick` for a
//! short run; `-- --dims 20x20x40` to add a lattice; `-- --recording
//! PATH.mcap` to replay a recording, repeatable; `-- --set key=value` to
//! override a material key for the recordings, e.g. `contact.friction=0`;
//! `-- --frames N` to replay only the first N frames (of a recording, and
//! of each synthetic drying); `-- --force-scale F` for the synthetic
//! drying's force scale in N (a small one breaks no bond: one frame is
//! then the linear algebra of the contact states alone);
//! `-- --low-rank N` to cap the low-rank update of the factor at N columns,
//! 0 = off; `-- --outer-forcing X` for the inexact Coulomb iteration's
//! forcing, 0 = every Tresca solve tight; `-- --no-synthetic` to replay
//! the recordings only).

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use common::*;
use dem_consumer::relax::Relaxation;
use dem_consumer::static_relax::{StaticRelaxation, StaticSettings};
use dem_consumer::{Dem, Lattice};
use protocol::{Message, MessageSource};

/// Capillary force scale [N] of the synthetic drying, as in the kernel
/// benchmark: ~10× the Table 1 bond strength σ̄_c A, so bonds break.
const FORCE_SCALE_N: f64 = 1e-8;

struct Run {
    label: String,
    dims: [usize; 3],
    frames: u64,
    wall_s: f64,
    breaks: u64,
    unconverged: u64,
    engine: StaticRelaxation,
}

fn relax_all(
    label: String,
    dims: [usize; 3],
    mut dem: Dem,
    msgs: &[Message],
    settings: StaticSettings,
) -> Run {
    let mut engine = StaticRelaxation::new(settings);
    let (mut frames, mut breaks, mut unconverged) = (0, 0, 0);
    let t = Instant::now();
    for msg in msgs {
        let Message::Forces(f) = msg else { continue };
        dem_consumer::frame::apply(f, &mut dem.particles.external_force_n).unwrap();
        dem.external_forces_changed();
        let out = engine.relax(&mut dem, &mut |_, _, _| breaks += 1);
        frames += 1;
        unconverged += (!out.converged) as u64;
    }
    Run {
        label,
        dims,
        frames,
        wall_s: t.elapsed().as_secs_f64(),
        breaks,
        unconverged,
        engine,
    }
}

fn synthetic(
    dims: [usize; 3],
    frames: u64,
    max_frames: usize,
    force_scale_n: f64,
    settings: StaticSettings,
) -> Run {
    let m = source(ALUMINA, &["relaxation.engine=static", "contact.friction=0"])
        .resolve(R, force_scale_n)
        .unwrap();
    let dem = Dem::new(Lattice::new(dims, R).unwrap(), m, 1).unwrap();
    let mut msgs = synthetic_drying(dims, force_scale_n, frames);
    msgs.truncate(max_frames);
    relax_all("synthetic, μ = 0".into(), dims, dem, &msgs, settings)
}

fn recording(path: &str, sets: &[String], max_frames: usize, settings: StaticSettings) -> Run {
    let mut src = protocol::transport::mcap::McapSource::open_file(std::path::Path::new(path))
        .unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut msgs = Vec::new();
    let mut frames = 0;
    while let Some(m) = src.next_message() {
        let m = m.unwrap();
        if matches!(m, Message::Forces(_)) {
            if frames == max_frames {
                break;
            }
            frames += 1;
        }
        msgs.push(m);
    }
    let Some(Message::Header(h)) = msgs.first() else {
        panic!("{path}: no header")
    };
    let mut overrides = vec!["relaxation.engine=static"];
    overrides.extend(sets.iter().map(String::as_str));
    let m = source(ALUMINA, &overrides)
        .resolve(h.particle_radius_m, h.force_scale_n)
        .unwrap();
    let dims = h.lattice.map(|v| v as usize);
    let dem = Dem::new(dem_consumer::frame::lattice_from_header(h).unwrap(), m, 1).unwrap();
    let name = std::path::Path::new(path)
        .file_name()
        .map_or(path.into(), |n| n.to_string_lossy().into_owned());
    let label = if sets.is_empty() {
        name
    } else {
        format!("{name} {}", sets.join(" "))
    };
    relax_all(label, dims, dem, &msgs, settings)
}

fn row(r: &Run) {
    let c = r.engine.counters();
    let f = r.frames.max(1) as f64;
    println!(
        "| {}×{}×{} | {} | {} | {:.2} | {:.2} | {} | {} | {:.1} | {:.1} | {:.0} ms | {:.2} ms | {} | {} | {} | {:.1e} |",
        r.dims[0],
        r.dims[1],
        r.dims[2],
        r.label,
        r.frames,
        r.wall_s,
        r.frames as f64 / r.wall_s,
        r.breaks,
        c.factorisations,
        c.pcg_iterations as f64 / f,
        c.tresca_solves as f64 / f,
        c.factor_time_s / c.factorisations.max(1) as f64 * 1e3,
        c.solve_time_s / c.solves.max(1) as f64 * 1e3,
        r.unconverged,
        c.line_search_steps,
        c.low_rank_columns,
        r.engine.factor_entries() as f64,
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let mut extra: Vec<[usize; 3]> = Vec::new();
    let mut recordings: Vec<String> = Vec::new();
    let mut sets: Vec<String> = Vec::new();
    let mut max_frames = usize::MAX;
    let mut force_scale_n = FORCE_SCALE_N;
    let mut settings = StaticSettings::default();
    for w in args.windows(2) {
        match w[0].as_str() {
            "--dims" => {
                let v: Vec<usize> = w[1].split('x').filter_map(|s| s.parse().ok()).collect();
                if v.len() == 3 {
                    extra.push([v[0], v[1], v[2]]);
                }
            }
            "--recording" => recordings.push(w[1].clone()),
            "--set" => sets.push(w[1].clone()),
            "--frames" => max_frames = w[1].parse().unwrap_or(usize::MAX),
            "--force-scale" => force_scale_n = w[1].parse().unwrap_or(force_scale_n),
            "--low-rank" => {
                settings.low_rank_columns = w[1].parse().unwrap_or(settings.low_rank_columns)
            }
            "--outer-forcing" => {
                settings.outer_forcing = w[1].parse().unwrap_or(settings.outer_forcing)
            }
            _ => {}
        }
    }
    println!(
        "Static engine, Table 1 material (parallel bonds, rotation), 1 thread; synthetic drying at force scale {force_scale_n:e} N; low-rank update capped at {} columns; outer forcing {}",
        settings.low_rank_columns, settings.outer_forcing
    );
    println!(
        "| lattice | input | frames | wall s | frames/s | breaks | factorisations | PCG its/frame | Tresca solves/frame | per factorisation | per solve | unconverged frames | line-search steps | low-rank columns | entries of L |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    if !args.iter().any(|a| a == "--no-synthetic") {
        row(&synthetic(
            [5, 5, 10],
            if quick { 50 } else { 200 },
            max_frames,
            force_scale_n,
            settings,
        ));
        row(&synthetic(
            [10, 10, 20],
            if quick { 20 } else { 100 },
            max_frames,
            force_scale_n,
            settings,
        ));
        for d in extra {
            row(&synthetic(
                d,
                if quick { 3 } else { 10 },
                max_frames,
                force_scale_n,
                settings,
            ));
        }
    }
    for r in &recordings {
        row(&recording(r, &sets, max_frames, settings));
    }
}
