//! Kernel benchmark (not a test): bond-steps/s and particle-steps/s of the
//! explicit step, 1 and 2 threads, at 5×5×10 … 40×40×80; heap allocations
//! inside the step loop (must be 0); relaxation steps per frame over a
//! synthetic drying and the cost of a full 10×10×20 coupled run.
//!
//! `cargo bench -p dem-consumer --bench kernel -- --help` lists the
//! options: `--quick`, the lattice sizes and thread counts to measure, a
//! real producer recording to replay against Table 1, the measure
//! interval, and a single long profiling run.

#[path = "../tests/common/mod.rs"]
mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use clap::Parser;
use common::*;
use dem_consumer::{Dem, Lattice};
use protocol::Message;

/// Counts heap allocations, to prove the step loop allocates nothing.
struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);

// A global allocator can only be written with `unsafe impl`; it delegates
// every call to the system allocator unchanged.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Capillary force scale for the benchmark loads [N]: ~10× the Table 1
/// bond strength σ̄_c A ≈ 1.1e-9 N, so that bonds break during the drying.
const FORCE_SCALE_N: f64 = 1e-8;

fn loaded(dims: [usize; 3], text: &str, threads: usize) -> Dem {
    let m = source(text, &[]).resolve(R, FORCE_SCALE_N).unwrap();
    let mut dem = Dem::new(Lattice::new(dims, R).unwrap(), m, threads).unwrap();
    // Saturated frame: surface particles pulled inwards.
    let f = capillary_forces(dims, FORCE_SCALE_N, &|_| 1.0);
    dem.particles.external_force_n.copy_from_slice(&f);
    dem.external_forces_changed();
    dem
}

struct Rate {
    bond_steps_s: f64,
    particle_steps_s: f64,
    /// Bond-steps per second of CPU time of the calling thread (meaningful
    /// for one thread; immune to other load on the machine).
    bond_steps_cpu_s: f64,
    allocs: u64,
}

/// CPU time of the calling thread [s] (Linux schedstat, ns resolution).
fn thread_cpu_s() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map_or(f64::NAN, |ns| ns * 1e-9)
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default()
}

fn measure(
    dims: [usize; 3],
    text: &str,
    threads: usize,
    budget_s: f64,
    measure_every: u64,
) -> Rate {
    let mut dem = loaded(dims, text, threads);
    let mut n = 0u64;
    let mut step = |dem: &mut Dem| {
        n += 1;
        dem.step_with(n.is_multiple_of(measure_every));
    };
    for _ in 0..20 {
        step(&mut dem);
    }
    let bonds = dem.lattice.bond_count() as f64;
    let particles = dem.lattice.particle_count as f64;
    // Calibrate the step count to the time budget.
    let t = Instant::now();
    let mut probe = 0u64;
    while t.elapsed().as_secs_f64() < budget_s * 0.1 {
        step(&mut dem);
        probe += 1;
    }
    let per_step = t.elapsed().as_secs_f64() / probe as f64;
    let steps = ((budget_s / per_step) as u64).max(5);
    let c0 = thread_cpu_s();
    let a0 = ALLOCS.load(Ordering::Relaxed);
    let t = Instant::now();
    for _ in 0..steps {
        step(&mut dem);
    }
    let el = t.elapsed().as_secs_f64();
    let allocs = ALLOCS.load(Ordering::Relaxed) - a0;
    let cpu = thread_cpu_s() - c0;
    Rate {
        bond_steps_s: bonds * steps as f64 / el,
        particle_steps_s: particles * steps as f64 / el,
        bond_steps_cpu_s: bonds * steps as f64 / cpu,
        allocs,
    }
}

/// Kernel benchmark of the DEM step (Table 1 material unless --set).
#[derive(Parser, Debug)]
#[command(name = "kernel-bench")]
struct Options {
    /// Short measurements (0.3 s per row instead of 1.5 s; 20 frames of
    /// synthetic drying instead of 100).
    #[arg(long)]
    quick: bool,
    /// Lattices to measure, e.g. `5x5x10,40x40x80`.
    #[arg(long, value_delimiter = ',', value_parser = parse_dims,
          default_value = "5x5x10,10x10x20,20x20x40,40x40x80")]
    sizes: Vec<[usize; 3]>,
    /// Thread counts per lattice; the speed-up column is against the first.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    threads: Vec<usize>,
    /// Also replay this producer recording against Table 1 (one thread).
    #[arg(long, value_name = "MCAP")]
    recording: Option<String>,
    /// Evaluate the balance sums every N steps (1: every step, the worst case).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    measure_every: u64,
    /// Only one 3-s measurement at 10x10x20, one thread (to profile the
    /// hot loop, e.g. under `perf record`).
    #[arg(long)]
    profile: bool,
    /// Material override for --profile, `KEY=VALUE` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE", requires = "profile")]
    overrides: Vec<String>,
    /// Passed by `cargo bench`; ignored.
    #[arg(long, hide = true)]
    bench: bool,
}

fn parse_dims(s: &str) -> Result<[usize; 3], String> {
    let v: Vec<usize> = s
        .split('x')
        .map(|n| n.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("{s:?}: {e}"))?;
    match v.as_slice() {
        &[a, b, c] if a > 0 && b > 0 && c > 0 => Ok([a, b, c]),
        _ => Err(format!(
            "{s:?}: expected three positive sizes like 10x10x20"
        )),
    }
}

fn main() {
    let o = Options::parse();
    if o.threads.contains(&0) {
        eprintln!("kernel-bench: --threads: every count must be at least 1");
        std::process::exit(2);
    }
    let quick = o.quick;
    let budget = if quick { 0.3 } else { 1.5 };
    let every = o.measure_every;
    if o.profile {
        let mut src = source(ALUMINA, &[]);
        for e in &o.overrides {
            if let Err(err) = src.set(e) {
                eprintln!("kernel-bench: --set {e}: {err}");
                std::process::exit(2);
            }
        }
        let text = toml::to_string(&src.table).unwrap();
        let r = measure([10, 10, 20], &text, 1, 3.0, every);
        println!("{:.3e} bond-steps per CPU-s", r.bond_steps_cpu_s);
        return;
    }
    println!(
        "## Kernel throughput (Table 1 material: parallel bonds with moments, friction, viscous damping, rotation)\n"
    );
    println!("load average at start: {}\n", load_average());
    println!(
        "| lattice | bonds | threads | bond-steps/s | particle-steps/s | bond-steps per CPU-s (1 thread) | speed-up | allocations in step loop |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    for &dims in &o.sizes {
        let bonds = Lattice::new(dims, R).unwrap().bond_count();
        let rates: Vec<(usize, Rate)> = o
            .threads
            .iter()
            .map(|&t| (t, measure(dims, ALUMINA, t, budget, every)))
            .collect();
        let first = rates[0].1.bond_steps_s;
        for (t, r) in &rates {
            let cpu = if *t == 1 {
                format!("{:.3e}", r.bond_steps_cpu_s)
            } else {
                "–".into()
            };
            println!(
                "| {}×{}×{} | {} | {} | {:.3e} | {:.3e} | {} | {:.2} | {} |",
                dims[0],
                dims[1],
                dims[2],
                bonds,
                t,
                r.bond_steps_s,
                r.particle_steps_s,
                cpu,
                r.bond_steps_s / first,
                r.allocs
            );
        }
    }
    println!("\n## Other bond models at 10×10×20, 1 thread\n");
    println!("| material | bond-steps/s | bond-steps per CPU-s | particle-steps/s |");
    println!("|---|---:|---:|---:|");
    for (name, text) in [
        ("soft-gel (contact bonds, no rotation)", GEL),
        ("contacts only", CONTACTS),
    ] {
        let r = measure([10, 10, 20], text, 1, budget, every);
        println!(
            "| {name} | {:.3e} | {:.3e} | {:.3e} |",
            r.bond_steps_s, r.bond_steps_cpu_s, r.particle_steps_s
        );
    }

    // Relaxation over a synthetic drying.
    let dims = [10, 10, 20];
    let frames = if quick { 20 } else { 100 };
    let msgs = {
        let mut m = vec![Message::Header(header([10, 10, 20], FORCE_SCALE_N))];
        m.extend(synthetic_drying(dims, FORCE_SCALE_N, frames));
        m
    };
    println!(
        "\n## Relaxation over a synthetic drying (10×10×20, Table 1, force scale {FORCE_SCALE_N:e} N, {frames} keyframes, 1 thread)\n"
    );
    let t = Instant::now();
    let (out, summary) = run(msgs, &source(ALUMINA, &[]), 1);
    let wall = t.elapsed().as_secs_f64();
    report_relaxation(&out, &summary, wall, true);

    if let Some(path) = &o.recording {
        println!("\n## Full coupled run: {path} against Table 1, 1 thread\n");
        let mut src = match protocol::transport::open_source(path) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("kernel-bench: --recording {path}: {e}");
                std::process::exit(2);
            }
        };
        let mut sink = protocol::transport::MemorySink::default();
        let t = Instant::now();
        let summary = dem_consumer::replay::replay(
            dem_consumer::replay::source_items(src.as_mut()),
            &source(ALUMINA, &[]),
            &mut sink,
            1,
        );
        let wall = t.elapsed().as_secs_f64();
        report_relaxation(&sink.messages, &summary, wall, false);
    }
}

fn report_relaxation(
    out: &[Message],
    summary: &protocol::RunSummary,
    wall: f64,
    extrapolate: bool,
) {
    let mut steps: Vec<u64> = out
        .iter()
        .filter_map(|m| match m {
            Message::Equilibrium(e) => Some(e.steps),
            _ => None,
        })
        .collect();
    let converged = out
        .iter()
        .filter(|m| matches!(m, Message::Equilibrium(e) if e.converged))
        .count();
    let n = steps.len().max(1);
    steps.sort_unstable();
    let mean = steps.iter().sum::<u64>() as f64 / n as f64;
    println!(
        "| frames | steps/frame mean | median | max | converged | cracks (n+s) | wall s | s/frame |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|");
    println!(
        "| {} | {:.0} | {} | {} | {} | {}+{} | {:.2} | {:.4} |",
        steps.len(),
        mean,
        steps.get(n / 2).copied().unwrap_or(0),
        steps.last().copied().unwrap_or(0),
        converged,
        summary.cracks_normal,
        summary.cracks_shear,
        wall,
        wall / n as f64
    );
    let bonds = summary.bonds_total as f64;
    println!(
        "\nDEM steps {} in {:.2} s: {:.3e} bond-steps/s including records.",
        summary.dem_steps_total,
        wall,
        bonds * summary.dem_steps_total as f64 / wall,
    );
    if extrapolate {
        println!(
            "A full 10×10×20 drying has ≈ 4 300 frames: at {:.4} s/frame (500-step cap) that is ≈ {:.0} s of mechanics on one core.",
            wall / n as f64,
            4300.0 * wall / n as f64
        );
    }
    println!("status: {}", summary.status);
}
