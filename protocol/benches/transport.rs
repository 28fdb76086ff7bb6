//! Round trip of force frames through every transport: write + read of
//! 10 000 frames of 2 000 particles, printed as a table.
//!
//! Two workloads:
//! - `keyframes`: every frame a full keyframe (the bulk worst case);
//! - `K=25 sparse`: a keyframe every 25 frames, otherwise a sparse update of
//!   40 particles (2 %), about what a drying run emits when a few throats
//!   empty per frame.
//!
//! Force values mimic capillary forces (`f Σ S_j û_j` with most throats
//! full or empty): multiples of f/√2 for 90 % of the particles, arbitrary
//! doubles for the rest. That matters for the zstd sizes; random mantissas
//! everywhere would be the incompressible bound.
//!
//! The MCAP file is written twice: with the default chunking (a chunk per
//! frame, as the binaries write; every message here is a frame) and with
//! chunks closed by size only (1 MiB), the compression a killed run's file
//! would trade for losing up to 1 MiB of frames.
//!
//! "MB/s" counts encoded message bodies (bincode bytes) per second of the
//! whole round trip; for the in-process channel, which moves Rust values
//! and encodes nothing, the same byte count is used so rows compare.
//!
//! Arguments: `[FRAMES] [PARTICLES]` (default 10000 2000).

use std::io::{BufReader, BufWriter, Cursor};
use std::time::{Duration, Instant};

use protocol::transport::{Chunking, McapSink, McapSource, channel};
use protocol::*;

struct Workload {
    name: &'static str,
    /// Distinct frames, written cyclically (keeps memory small).
    pool: Vec<Message>,
    frames: usize,
}

impl Workload {
    fn payload_bytes(&self) -> u64 {
        (0..self.frames)
            .map(|i| {
                codec::encode(&self.pool[i % self.pool.len()])
                    .unwrap()
                    .len() as u64
            })
            .sum()
    }
}

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        self.0 >> 11
    }
    fn force(&mut self) -> [f64; 3] {
        const F: f64 = 3.5e-7;
        if self.next().is_multiple_of(10) {
            std::array::from_fn(|_| (self.next() as f64 / (1u64 << 53) as f64 - 0.5) * F)
        } else {
            std::array::from_fn(|_| (self.next() % 5) as f64 - 2.0).map(|k| k * F / 2f64.sqrt())
        }
    }
}

fn frame(seq: u64, forces: ForceUpdate) -> Message {
    Message::Forces(ForceFrame {
        seq,
        time_s: seq as f64 * 0.1,
        saturation: 1.0 - seq as f64 * 1e-4,
        evaporation_rate_kg_s: 1e-12,
        normalised_rate: 0.9,
        surface_wet_fraction: 0.8,
        period: DryingPeriod::First,
        forces,
    })
}

fn workloads(frames: usize, particles: u32) -> Vec<Workload> {
    let mut rng = Lcg(42);
    let keyframe = |rng: &mut Lcg, seq| {
        frame(
            seq,
            ForceUpdate::Keyframe {
                force_n: (0..particles).map(|_| rng.force()).collect(),
            },
        )
    };
    let key_pool: Vec<Message> = (0..8).map(|s| keyframe(&mut rng, s)).collect();
    const K: u64 = 25;
    let sparse_pool: Vec<Message> = (0..2 * K)
        .map(|seq| {
            if seq.is_multiple_of(K) {
                keyframe(&mut rng, seq)
            } else {
                let changed = (particles / 50).max(1);
                let particle: Vec<u32> = (0..changed)
                    .map(|_| (rng.next() % u64::from(particles)) as u32)
                    .collect();
                let force_n = particle.iter().map(|_| rng.force()).collect();
                frame(seq, ForceUpdate::Sparse { particle, force_n })
            }
        })
        .collect();
    vec![
        Workload {
            name: "keyframes",
            pool: key_pool,
            frames,
        },
        Workload {
            name: "K=25 sparse",
            pool: sparse_pool,
            frames,
        },
    ]
}

fn write_frames(sink: &mut dyn MessageSink, w: &Workload) {
    for i in 0..w.frames {
        sink.write(&w.pool[i % w.pool.len()]).unwrap();
        // Each message is a frame, as the binaries mark them.
        sink.checkpoint().unwrap();
    }
    sink.finish().unwrap();
}

fn read_frames(source: &mut dyn MessageSource, w: &Workload) {
    let mut n = 0;
    while let Some(m) = source.next_message() {
        let m = m.unwrap();
        if n < w.pool.len() {
            assert_eq!(m, w.pool[n], "frame {n} read back differently");
        }
        n += 1;
    }
    assert_eq!(n, w.frames);
}

/// (round-trip time, bytes of the recording if any)
fn file_per_frame(w: &Workload) -> (Duration, Option<u64>) {
    file(w, Chunking::PER_FRAME)
}

fn file_by_size(w: &Workload) -> (Duration, Option<u64>) {
    file(w, Chunking::by_size(Chunking::DEFAULT_MAX_BYTES))
}

fn file(w: &Workload, chunking: Chunking) -> (Duration, Option<u64>) {
    let path = std::env::temp_dir().join(format!("protocol-bench-{}.mcap", std::process::id()));
    let t = Instant::now();
    let mut sink = McapSink::create_file_with(&path, chunking).unwrap();
    write_frames(&mut sink, w);
    drop(sink);
    let mut source = McapSource::open_file(&path).unwrap();
    read_frames(&mut source, w);
    let elapsed = t.elapsed();
    let size = std::fs::metadata(&path).unwrap().len();
    std::fs::remove_file(&path).ok();
    (elapsed, Some(size))
}

fn pipe(w: &Workload) -> (Duration, Option<u64>) {
    let (r, wr) = std::io::pipe().unwrap();
    let t = Instant::now();
    std::thread::scope(|s| {
        s.spawn(move || {
            let mut sink =
                McapSink::stream(Box::new(BufWriter::with_capacity(1 << 20, wr)), "<pipe>")
                    .unwrap();
            write_frames(&mut sink, w);
        });
        let mut source =
            McapSource::from_reader(Box::new(BufReader::with_capacity(1 << 20, r)), "<pipe>");
        read_frames(&mut source, w);
    });
    (t.elapsed(), None)
}

fn captured_stream(w: &Workload) -> (Duration, Option<u64>) {
    #[derive(Clone, Default)]
    struct Shared(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);
    impl std::io::Write for Shared {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().unwrap().extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let buf = Shared::default();
    let t = Instant::now();
    let mut sink = McapSink::stream(Box::new(buf.clone()), "<vec>").unwrap();
    write_frames(&mut sink, w);
    drop(sink);
    let bytes = std::mem::take(&mut *buf.0.lock().unwrap());
    let size = bytes.len() as u64;
    let mut source = McapSource::from_reader(Box::new(Cursor::new(bytes)), "<vec>");
    read_frames(&mut source, w);
    (t.elapsed(), Some(size))
}

fn in_process(w: &Workload) -> (Duration, Option<u64>) {
    let (mut sink, mut source) = channel(64);
    let t = Instant::now();
    std::thread::scope(|s| {
        s.spawn(move || write_frames(&mut sink, w));
        read_frames(&mut source, w);
    });
    (t.elapsed(), None)
}

fn main() {
    // `cargo bench` passes `--bench`; ignore flags.
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let frames = args.first().copied().unwrap_or(10_000);
    let particles = args.get(1).copied().unwrap_or(2_000) as u32;
    println!("round trip (write + read) of {frames} force frames, {particles} particles");
    println!(
        "| workload    | transport                     | MB/s   | frames/s | payload MB | recording MB |"
    );
    println!(
        "|-------------|-------------------------------|--------|----------|------------|--------------|"
    );
    type Run = fn(&Workload) -> (Duration, Option<u64>);
    let transports: [(&str, Run); 5] = [
        ("MCAP file, chunk per frame", file_per_frame),
        ("MCAP file, 1 MiB chunks", file_by_size),
        ("MCAP stream, OS pipe", pipe),
        ("MCAP stream, captured", captured_stream),
        ("crossbeam channel (64)", in_process),
    ];
    for w in workloads(frames, particles) {
        let payload = w.payload_bytes();
        for (name, run) in transports {
            let (time, size) = run(&w);
            let s = time.as_secs_f64();
            println!(
                "| {:<11} | {:<29} | {:>6.0} | {:>8.0} | {:>10.1} | {:>12} |",
                w.name,
                name,
                payload as f64 / 1e6 / s,
                w.frames as f64 / s,
                payload as f64 / 1e6,
                size.map_or("-".to_string(), |b| format!("{:.1}", b as f64 / 1e6)),
            );
        }
    }
}
