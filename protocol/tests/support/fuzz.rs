//! A small structured-mutation fuzzer for the decoders,
//! on the stable toolchain and without dependencies: a deterministic RNG
//! (SplitMix64), mutators over a seed corpus of real inputs, and a driver
//! that runs each case under `catch_unwind` with a watchdog. Included with
//! `#[path]` by the fuzz tests of `protocol`, `pnm-producer` and
//! `dem-consumer`, so that one file holds it.
//!
//! Mutations: bit flips, interesting bytes and integers (0, −1, 2³¹, …
//! written over length and count fields), truncation, splicing two inputs,
//! inserted random bytes and dictionary tokens, deleted and duplicated
//! ranges; several per case.
//!
//! Cases: `FUZZ_CASES` (default: the target's CI budget, ≲ 30 s on a
//! 2-vCPU machine); `FUZZ_SEED` picks another sequence (default 0). Case
//! `i` depends only on (seed, i), so a failure prints the two numbers and
//! `FUZZ_ONLY=i` reruns that case alone and saves its input under
//! `CARGO_TARGET_TMPDIR/fuzz-failures/` (where a failing case's input is
//! saved too). `FUZZ_SLOW_MS=n` lists the cases
//! that took n ms or more.
//!
//! A case fails on a panic, and on taking more than [`CASE_LIMIT`] of CPU
//! time; a case that has used [`HANG_LIMIT`] of CPU aborts the process
//! naming the case (a hang cannot be caught otherwise). CPU time of the
//! fuzzing thread (Linux `schedstat`), not wall time, so that a run under
//! `nice -n 19` on a busy machine does not fail for being starved; wall
//! time where `/proc` is missing.
#![allow(dead_code)]

use std::io::Write as _;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// The longest one case may take. Most take well under 10 ms; the worst
/// are inputs whose chunk header claims a decompressed size near the
/// reader's 1 GiB record limit, which the mcap parser reserves before it
/// finds the data missing (~1 s here; see `protocol/README.md`,
/// "Robustness"). Measured in CPU time (see the module doc).
pub const CASE_LIMIT: Duration = Duration::from_secs(5);
/// A case that has used this much CPU time is a hang: the watchdog aborts.
pub const HANG_LIMIT: Duration = Duration::from_secs(60);

/// SplitMix64: tiny, fast, and the same sequence on every platform.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }

    /// The generator of case `case` of run `seed`.
    pub fn for_case(seed: u64, case: u64) -> Self {
        let mut r = Rng(seed ^ 0x5851_f42d_4c95_7f2d);
        r.0 = r.0.wrapping_add(case.wrapping_mul(0x9e37_79b9_7f4a_7c15));
        r.next_u64();
        r
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    /// True with probability `1 / n`.
    pub fn one_in(&mut self, n: usize) -> bool {
        self.below(n) == 0
    }

    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }

    pub fn byte(&mut self) -> u8 {
        self.next_u64() as u8
    }
}

const INTERESTING_U8: [u8; 9] = [0, 1, 0x7f, 0x80, 0xff, b'0', b'"', b'\n', b'['];
const INTERESTING_U32: [u32; 8] = [
    0,
    1,
    0xff,
    0xffff,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_fffe,
    0xffff_ffff,
];
const INTERESTING_U64: [u64; 6] = [0, 1, 1 << 31, 1 << 40, u64::MAX / 2, u64::MAX];

/// Applies 1–4 random mutations to a copy of a random seed; `dictionary`
/// holds tokens of the format (JSON, TOML) worth inserting.
pub fn mutate(rng: &mut Rng, seeds: &[Vec<u8>], dictionary: &[&[u8]]) -> Vec<u8> {
    let mut data = rng.pick(seeds).clone();
    let rounds = 1 + rng.below(4);
    for _ in 0..rounds {
        mutate_once(rng, &mut data, seeds, dictionary);
    }
    data
}

fn mutate_once(rng: &mut Rng, data: &mut Vec<u8>, seeds: &[Vec<u8>], dictionary: &[&[u8]]) {
    let len = data.len();
    if len == 0 {
        data.extend((0..1 + rng.below(16)).map(|_| rng.byte()));
        return;
    }
    match rng.below(11) {
        // Flip one bit.
        0 | 1 => {
            let i = rng.below(len);
            data[i] ^= 1 << rng.below(8);
        }
        // A random or an interesting byte.
        2 => {
            let i = rng.below(len);
            data[i] = if rng.one_in(2) {
                rng.byte()
            } else {
                *rng.pick(&INTERESTING_U8)
            };
        }
        // An interesting little-endian integer over a length or count field.
        3 => {
            let (bytes, width) = if rng.one_in(2) {
                (u64::from(*rng.pick(&INTERESTING_U32)).to_le_bytes(), 4)
            } else {
                (rng.pick(&INTERESTING_U64).to_le_bytes(), 8)
            };
            if len >= width {
                let i = rng.below(len - width + 1);
                data[i..i + width].copy_from_slice(&bytes[..width]);
            }
        }
        // Truncate.
        4 => data.truncate(rng.below(len)),
        // Splice: a prefix of this input and a suffix of another.
        5 => {
            let other = rng.pick(seeds);
            if !other.is_empty() {
                let cut = rng.below(len);
                let from = rng.below(other.len());
                data.truncate(cut);
                data.extend_from_slice(&other[from..]);
            }
        }
        // Insert random bytes.
        6 => {
            let i = rng.below(len + 1);
            let n = 1 + rng.below(8);
            let bytes: Vec<u8> = (0..n).map(|_| rng.byte()).collect();
            data.splice(i..i, bytes);
        }
        // Insert a dictionary token.
        7 => {
            if !dictionary.is_empty() {
                let i = rng.below(len + 1);
                let token = rng.pick(dictionary).to_vec();
                data.splice(i..i, token);
            }
        }
        // Delete a range.
        8 => {
            let i = rng.below(len);
            let n = 1 + rng.below((len - i).min(64));
            data.drain(i..i + n);
        }
        // Duplicate a range.
        9 => {
            let i = rng.below(len);
            let n = 1 + rng.below((len - i).min(64));
            let copy = data[i..i + n].to_vec();
            let at = rng.below(len + 1);
            data.splice(at..at, copy);
        }
        // Overwrite a range with a copy from elsewhere in a seed.
        _ => {
            let other = rng.pick(seeds);
            if !other.is_empty() {
                let n = 1 + rng.below(other.len().min(32));
                let from = rng.below(other.len() - n + 1);
                let to = rng.below(len);
                let end = (to + n).min(len);
                data[to..end].copy_from_slice(&other[from..from + (end - to)]);
            }
        }
    }
}

/// `FUZZ_CASES`, else `default`.
pub fn case_count(default: u64) -> u64 {
    env_u64("FUZZ_CASES").unwrap_or(default)
}

fn env_u64(name: &str) -> Option<u64> {
    let v = std::env::var(name).ok()?;
    let v = v.trim().replace('_', "");
    Some(
        v.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite() && *x >= 0.0)
            .map(|x| x as u64)
            .unwrap_or_else(|| panic!("{name}={v}: expected a case count such as 1000000 or 1e6")),
    )
}

/// What a fuzz run did, printed at its end.
#[derive(Debug)]
pub struct Report {
    pub target: String,
    pub cases: u64,
    pub elapsed: Duration,
    pub slowest: Duration,
}

/// Runs `cases` cases of `target`: `make` builds case `i`'s input from its
/// generator, `check` runs the decoder on it and asserts the properties
/// (a panic inside is a failure, as is a case slower than [`CASE_LIMIT`]).
/// Prints a report line to stderr (fd 2, shown even for a passing test).
pub fn run<T>(
    target: &str,
    default_cases: u64,
    mut make: impl FnMut(&mut Rng) -> T,
    mut check: impl FnMut(&T),
    save: impl Fn(&T) -> Vec<u8>,
) -> Report {
    let seed = env_u64("FUZZ_SEED").unwrap_or(0);
    let only = env_u64("FUZZ_ONLY");
    let slow_ms = env_u64("FUZZ_SLOW_MS");
    let cases = case_count(default_cases);
    let range = match only {
        Some(i) => i..i + 1,
        None => 0..cases,
    };
    // The watchdog: aborts when one case has used HANG_LIMIT of CPU.
    let cpu = ThreadCpu::of_current_thread();
    let current = Arc::new(AtomicU64::new(u64::MAX));
    let done = Arc::new(AtomicBool::new(false));
    let t0 = Instant::now();
    let watchdog = {
        let (current, done, cpu) = (current.clone(), done.clone(), cpu.clone());
        let target = target.to_string();
        std::thread::spawn(move || {
            let mut seen = (u64::MAX, Duration::ZERO);
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(200));
                let case = current.load(Ordering::Relaxed);
                let now = cpu.now();
                if case != seen.0 {
                    seen = (case, now);
                    continue;
                }
                let used = now.saturating_sub(seen.1);
                if case != u64::MAX && used > HANG_LIMIT {
                    let msg = format!(
                        "\nfuzz {target}: case {case} (FUZZ_SEED={seed} FUZZ_ONLY={case}) has used \
                         {used:?} ({}): a hang; aborting\n",
                        cpu.kind()
                    );
                    let _ = std::io::stderr().write_all(msg.as_bytes());
                    std::process::abort();
                }
            }
        })
    };
    let mut slowest = Duration::ZERO;
    let mut ran = 0;
    for case in range {
        let mut rng = Rng::for_case(seed, case);
        let input = make(&mut rng);
        if only.is_some() {
            let path = save_failure(target, seed, case, &save(&input));
            let line = format!(
                "fuzz {target}: case {case} input saved to {}\n",
                path.display()
            );
            let _ = std::io::stderr().write_all(line.as_bytes());
        }
        current.store(case, Ordering::Relaxed);
        let start = Instant::now();
        let outcome = catch_unwind(AssertUnwindSafe(|| check(&input)));
        let took = start.elapsed();
        current.store(u64::MAX, Ordering::Relaxed);
        slowest = slowest.max(took);
        ran += 1;
        if slow_ms.is_some_and(|ms| took.as_millis() as u64 >= ms) {
            let line = format!("fuzz {target}: case {case} took {took:?}\n");
            let _ = std::io::stderr().write_all(line.as_bytes());
        }
        let failure = match outcome {
            Err(panic) => Some(format!(
                "panicked: {}",
                panic
                    .downcast_ref::<String>()
                    .map(String::as_str)
                    .or_else(|| panic.downcast_ref::<&str>().copied())
                    .unwrap_or("(no message)")
            )),
            // Slow by the clock: run it again and judge it by its CPU time
            // (the case is a function of its input alone).
            Ok(()) if took > CASE_LIMIT => {
                let before = cpu.now();
                let again = catch_unwind(AssertUnwindSafe(|| check(&input)));
                let used = cpu.now().saturating_sub(before);
                match again {
                    Err(_) => Some("panicked when run again".to_string()),
                    Ok(()) if used > CASE_LIMIT => Some(format!(
                        "took {used:?} ({}), more than the {CASE_LIMIT:?} a case may take",
                        cpu.kind()
                    )),
                    Ok(()) => None,
                }
            }
            Ok(()) => None,
        };
        if let Some(why) = failure {
            done.store(true, Ordering::Relaxed);
            let path = save_failure(target, seed, case, &save(&input));
            panic!(
                "fuzz {target}: case {case} {why}\n  input saved to {}\n  rerun: \
                 FUZZ_SEED={seed} FUZZ_ONLY={case} cargo test --release --test <this test>",
                path.display()
            );
        }
    }
    done.store(true, Ordering::Relaxed);
    let _ = watchdog.join();
    let report = Report {
        target: target.into(),
        cases: ran,
        elapsed: t0.elapsed(),
        slowest,
    };
    let line = format!(
        "fuzz {}: {} cases, 0 crashes, {:.1} s (slowest case {:.1} ms wall), FUZZ_SEED={seed}\n",
        report.target,
        report.cases,
        report.elapsed.as_secs_f64(),
        report.slowest.as_secs_f64() * 1e3
    );
    let _ = std::io::stderr().write_all(line.as_bytes());
    report
}

/// CPU time of one thread: `/proc/<pid>/task/<tid>/schedstat` (ns on the
/// CPU), read from any thread; wall time where it cannot be read.
#[derive(Clone, Debug)]
struct ThreadCpu {
    schedstat: Option<PathBuf>,
    t0: Instant,
}

impl ThreadCpu {
    fn of_current_thread() -> Self {
        let schedstat = std::fs::read_link("/proc/thread-self")
            .ok()
            .map(|p| PathBuf::from("/proc").join(p).join("schedstat"))
            .filter(|p| std::fs::read_to_string(p).is_ok());
        ThreadCpu {
            schedstat,
            t0: Instant::now(),
        }
    }

    fn now(&self) -> Duration {
        let ns = self.schedstat.as_ref().and_then(|p| {
            std::fs::read_to_string(p)
                .ok()?
                .split_whitespace()
                .next()?
                .parse::<u64>()
                .ok()
        });
        match ns {
            Some(ns) => Duration::from_nanos(ns),
            None => self.t0.elapsed(),
        }
    }

    fn kind(&self) -> &'static str {
        if self.schedstat.is_some() {
            "CPU time"
        } else {
            "wall time"
        }
    }
}

fn save_failure(target: &str, seed: u64, case: u64, bytes: &[u8]) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fuzz-failures");
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join(format!("{target}-seed{seed}-case{case}.bin"));
    let _ = std::fs::write(&path, bytes);
    path
}
