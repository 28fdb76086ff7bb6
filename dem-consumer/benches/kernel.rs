//! Kernel benchmark (not a test): bond-steps/s and particle-steps/s of the
//! explicit step, 1 and 2 threads, at 5×5×10 … 40×40×80; heap allocations
//! inside the step loop (must be 0); relaxation steps per frame over a
//! synthetic drying and the cost of a full 10×10×20 coupled run.
//!
//! `cargo bench -p dem-consumer --bench kernel` (add `-- --quick` for a
//! short run). Set `DEM_BENCH_RECORDING=path.mcap` to also replay a real
//! producer recording against Table 1.

#[path = "../tests/common/mod.rs"]
mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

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

fn measure(dims: [usize; 3], text: &str, threads: usize, budget_s: f64) -> Rate {
    let mut dem = loaded(dims, text, threads);
    let measure_every = std::env::var("DEM_BENCH_MEASURE_EVERY")
        .ok()
        .and_then(|v| v.parse::<u64>().ok())
        .unwrap_or(1);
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

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let budget = if quick { 0.3 } else { 1.5 };
    if std::env::var("DEM_BENCH_PROFILE").is_ok() {
        // One long measurement to profile the hot loop (perf record …).
        let extra: Vec<String> = std::env::var("DEM_BENCH_SET")
            .map(|v| v.split(';').map(String::from).collect())
            .unwrap_or_default();
        let mut src = source(ALUMINA, &[]);
        for e in &extra {
            src.set(e).unwrap();
        }
        let text = toml::to_string(&src.table).unwrap();
        let r = measure([10, 10, 20], &text, 1, 3.0);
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
    for dims in [[5, 5, 10], [10, 10, 20], [20, 20, 40], [40, 40, 80]] {
        let bonds = Lattice::new(dims, R).unwrap().bond_count();
        let one = measure(dims, ALUMINA, 1, budget);
        let two = measure(dims, ALUMINA, 2, budget);
        for (t, r) in [(1, &one), (2, &two)] {
            let cpu = if t == 1 {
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
                r.bond_steps_s / one.bond_steps_s,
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
        let r = measure([10, 10, 20], text, 1, budget);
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

    if let Ok(path) = std::env::var("DEM_BENCH_RECORDING") {
        println!("\n## Full coupled run: {path} against Table 1, 1 thread\n");
        let mut src = protocol::transport::open_source(&path).expect("open the recording");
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
