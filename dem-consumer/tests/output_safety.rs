//! The `dem-consumer` binary never loses a recording: an output
//! that is an input is refused, a run refused at set-up leaves an existing
//! output as it was, a write error (full device or disk, closed pipe,
//! closed stdout or stderr) is an error exit, never a success or a panic.

mod common;
#[path = "../../protocol/tests/support/exits.rs"]
mod exits;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

use exits::*;

use common::*;
use protocol::transport::McapSink;
use protocol::{Message, MessageSink};

const BIN: &str = env!("CARGO_BIN_EXE_dem-consumer");

/// Bytes the tests put in an existing output, to check it is untouched.
const OLD: &[u8] = b"an earlier recording that must survive";

fn material() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../materials/stiff-alumina.toml")
        .display()
        .to_string()
}

/// A scratch directory holding `in.mcap`, a two-frame synthetic drying.
fn dir(name: &str) -> PathBuf {
    dir_with(name, 2)
}

/// A scratch directory holding `in.mcap`, a synthetic drying of `frames`
/// frames.
fn dir_with(name: &str, frames: u64) -> PathBuf {
    let d = scratch(env!("CARGO_TARGET_TMPDIR"), "dem-output-safety", name);
    let f = 1e-8;
    let mut sink = McapSink::create_file(&d.join("in.mcap")).unwrap();
    sink.write(&Message::Header(header([5, 5, 10], f))).unwrap();
    for m in synthetic_drying([5, 5, 10], f, frames) {
        sink.write(&m).unwrap();
    }
    sink.finish().unwrap();
    d
}

fn consumer(args: &[&str], cwd: &Path) -> Command {
    let mut c = Command::new(BIN);
    c.args(["--material", &material(), "--quiet", "--threads", "1"])
        .args(args)
        .current_dir(cwd)
        .stdin(Stdio::null());
    c
}

fn run(args: &[&str], cwd: &Path) -> Output {
    consumer(args, cwd).output().unwrap()
}

/// Runs `script` with `sh -c`, the binary as `$0` and the material as `$1`.
fn sh(script: &str, cwd: &Path) -> Output {
    sh_in(BIN, &[&material()], script, cwd)
}

/// `--out` that is the input recording (the same name, `./`
/// against an absolute path, a symlink, a hard link, stdin), the material
/// file, or an `--out-dir` whose generated name is the input, is refused
/// before anything is opened, naming both, exit 2; the input is intact.
#[test]
fn an_output_that_is_an_input_is_refused() {
    let d = dir("same-file");
    let original = std::fs::read(d.join("in.mcap")).unwrap();
    std::os::unix::fs::symlink("in.mcap", d.join("link.mcap")).unwrap();
    std::fs::hard_link(d.join("in.mcap"), d.join("hard.mcap")).unwrap();
    let abs = d.join("in.mcap").display().to_string();
    for (input, output) in [
        ("in.mcap", "in.mcap"),
        ("./in.mcap", abs.as_str()),
        ("in.mcap", "link.mcap"),
        ("link.mcap", "hard.mcap"),
    ] {
        let o = run(&["--input", input, "--out", output], &d);
        fails(&o, 2, &["same file", input, output]);
        assert_eq!(std::fs::read(d.join("in.mcap")).unwrap(), original);
    }
    let m = material();
    fails(
        &run(&["--input", "in.mcap", "--out", &m], &d),
        2,
        &["same file", "stiff-alumina.toml"],
    );
    let o = consumer(&["--input", "-", "--out", "in.mcap"], &d)
        .stdin(std::fs::File::open(d.join("in.mcap")).unwrap())
        .output()
        .unwrap();
    fails(&o, 2, &["same file", "<stdin>", "in.mcap"]);
    // `--out-dir out` writes out/stiff-alumina.mcap (the material's name).
    std::fs::create_dir(d.join("out")).unwrap();
    std::fs::hard_link(d.join("in.mcap"), d.join("out/stiff-alumina.mcap")).unwrap();
    fails(
        &run(&["--input", "in.mcap", "--out-dir", "out"], &d),
        2,
        &["same file", "out/stiff-alumina.mcap", "in.mcap"],
    );
    assert_eq!(std::fs::read(d.join("in.mcap")).unwrap(), original);
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}

/// A run refused at set-up (missing input, bad material value,
/// input is a directory, unknown key) exits 2, as the README says, and
/// leaves an existing `--out` byte-identical with no temporary behind.
#[test]
fn setup_failures_leave_the_old_output_untouched() {
    let d = dir("setup");
    std::fs::create_dir(d.join("a-directory")).unwrap();
    std::fs::write(d.join("old.mcap"), OLD).unwrap();
    for (args, needles) in [
        (vec!["--input", "missing.mcap"], &["missing.mcap"][..]),
        (
            vec!["--input", "in.mcap", "--set", "bond.strength_pa=-1"],
            &["stiff-alumina.toml", "= -1"],
        ),
        (
            vec!["--input", "in.mcap", "--set", "relaxation.max_steps=0"],
            &["relaxation.max_steps"],
        ),
        (
            vec!["--input", "in.mcap", "--sweep", "damping.ratio=0.5,-2"],
            &["damping.ratio = -2"],
        ),
        (
            vec!["--input", "a-directory"],
            &["a-directory", "is a directory"],
        ),
        (
            vec!["--input", "in.mcap", "--set", "bond.strenght_pa=1"],
            &["strenght_pa"],
        ),
        // A set that does not fit the recording is refused once its header
        // is read, before any output is opened.
        (
            vec!["--input", "in.mcap", "--set", "particle_radius_m=3e-7"],
            &["particle_radius_m = 3e-7", "the recording has 2.5e-7"],
        ),
    ] {
        let mut all = args.clone();
        let out = if args.contains(&"--sweep") {
            ["--out-dir", "sweep"]
        } else {
            ["--out", "old.mcap"]
        };
        all.extend(out);
        fails(&run(&all, &d), 2, needles);
        assert_eq!(std::fs::read(d.join("old.mcap")).unwrap(), OLD, "{args:?}");
    }
    assert!(!d.join("sweep").exists(), "no --out-dir for a refused run");
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}

/// Rows 1 and 5b: a full device or disk during the run is exit 1, never
/// 0, naming the output. /dev/full is written in place; a regular file
/// that hits the file-size limit (as a full disk would) stays as it was,
/// and the message names where the part written is kept. A finished run
/// replaces the old file and leaves no temporary behind.
#[test]
fn write_errors_fail_and_keep_the_old_output() {
    let d = dir("write-errors");
    fails(
        &run(&["--input", "in.mcap", "--out", "/dev/full"], &d),
        1,
        &["/dev/full", "No space left"],
    );
    std::fs::write(d.join("old.mcap"), OLD).unwrap();
    // Ignored SIGXFSZ turns the limit into EFBIG on write; 2 blocks of
    // 512 bytes (dash) or 1 KiB (bash) are far below the output.
    let o = sh(
        "trap '' XFSZ; ulimit -f 2; exec \"$0\" --input in.mcap --material \"$1\" --out old.mcap",
        &d,
    );
    fails(&o, 1, &["old.mcap", "left as it was", ".old.mcap.partial-"]);
    assert_eq!(std::fs::read(d.join("old.mcap")).unwrap(), OLD);
    for p in partials(&d) {
        std::fs::remove_file(d.join(p)).unwrap();
    }
    let o = run(&["--input", "in.mcap", "--out", "old.mcap"], &d);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_ne!(std::fs::read(d.join("old.mcap")).unwrap(), OLD);
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}

/// Rows 11 and 12: `--out -` with stdout closed is refused (exit 2); a
/// stream into a pipe whose reader has gone is exit 1; a summary that
/// cannot be written to stderr, or help that cannot be written to
/// stdout, is exit 1. Never a panic.
#[test]
fn closed_or_full_stdout_and_stderr_are_errors_not_panics() {
    let d = dir("stdio");
    let o = sh(
        "exec \"$0\" --input in.mcap --material \"$1\" --out - >&-",
        &d,
    );
    fails(&o, 2, &["<stdout>", "closed"]);
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = consumer(&["--input", "in.mcap", "--out", "-"], &d)
        .stdout(writer)
        .output()
        .unwrap();
    fails(&o, 1, &["<stdout>", "Broken pipe"]);
    let o = sh(
        "exec \"$0\" --input in.mcap --material \"$1\" --out x.mcap 2> /dev/full",
        &d,
    );
    assert_eq!(o.status.code(), Some(1));
    let o = sh("exec \"$0\" --help > /dev/full", &d);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
}

/// Frames the replay has finished in `m` (one crack-count record each).
fn frames_done(m: &[Message]) -> usize {
    m.iter()
        .filter(|m| matches!(m, Message::CrackCounts(_)))
        .count()
}

/// A replay killed with SIGKILL (or by the OOM killer) leaves its
/// output under the temporary name, readable up to the last frame it
/// finished: the header, then every frame's records in order, then an
/// error saying the file is a killed run's, cut after them.
#[test]
fn a_killed_replay_leaves_every_finished_frame_readable() {
    let d = dir_with("killed", 2000);
    let mut child = consumer(&["--input", "in.mcap", "--out", "out.mcap"], &d)
        .spawn()
        .unwrap();
    let partial = d.join(format!(".out.mcap.partial-{}", child.id()));
    wait_for_messages(&partial, 3, frames_done, Duration::from_secs(30), "frames");
    kill("-KILL", child.id());
    child.wait().unwrap();
    assert!(
        !d.join("out.mcap").exists(),
        "never finished, never renamed"
    );
    let (msgs, err) = read_back(&partial);
    assert!(matches!(msgs[0], Message::Header(_)));
    let frames: Vec<u64> = msgs
        .iter()
        .filter_map(|m| match m {
            Message::CrackCounts(c) => Some(c.frame_seq),
            _ => None,
        })
        .collect();
    assert!(frames.len() >= 3, "{frames:?}");
    assert_eq!(frames, (0..frames.len() as u64).collect::<Vec<_>>());
    // Nothing of a frame after the last complete one: it was in the open chunk.
    let last = *frames.last().unwrap();
    assert!(
        msgs.iter().all(|m| match m {
            Message::Equilibrium(e) => e.frame_seq <= last,
            _ => true,
        }),
        "a frame's records are kept whole or not at all"
    );
    let err = err.expect("a killed run's file has no end").to_string();
    assert!(
        err.contains(&format!("truncated after message {}", msgs.len())) && err.contains("killed"),
        "{err}"
    );
}

/// Two SIGTERMs at once (what `timeout` sends: to the child and to
/// its process group) still end the replay cleanly: exit 143, the
/// finished output (status "interrupted …") in place, no temporary left.
#[test]
fn two_signals_at_once_finish_the_output() {
    let d = dir_with("two-signals", 2000);
    let mut child = consumer(&["--input", "in.mcap", "--out", "out.mcap"], &d)
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let partial = d.join(format!(".out.mcap.partial-{}", child.id()));
    wait_for_messages(&partial, 1, frames_done, Duration::from_secs(30), "frames");
    kill("-TERM", child.id());
    kill("-TERM", child.id());
    assert_eq!(child.wait().unwrap().code(), Some(143));
    let (msgs, err) = read_back(&d.join("out.mcap"));
    assert!(err.is_none(), "{err:?}");
    match msgs.last() {
        Some(Message::Summary(s)) => {
            assert!(s.status.as_str().starts_with("interrupted"), "{}", s.status)
        }
        other => panic!("the output does not end with a summary: {other:?}"),
    }
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}

/// A frame interrupted before the dynamic engine first measured
/// its balance (here it never would: the check interval is 10⁹ steps) is
/// an interruption, not "a non-finite unbalanced_ratio (inf)".
#[test]
fn an_interrupt_is_reported_as_an_interrupt() {
    let d = dir("interrupt-report");
    let child = consumer(&["--input", "in.mcap", "--out", "out.mcap"], &d)
        .args(["--set", "relaxation.max_steps=2000000000"])
        .args(["--set", "relaxation.check_interval=1000000000"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    kill("-INT", child.id());
    kill("-INT", child.id());
    let o = child.wait_with_output().unwrap();
    fails(&o, 130, &["interrupted by signal during frame 0"]);
    assert!(!stderr(&o).contains("non-finite"), "{}", stderr(&o));
    let (msgs, err) = read_back(&d.join("out.mcap"));
    assert!(err.is_none(), "{err:?}");
    match msgs.last() {
        Some(Message::Summary(s)) => {
            assert!(
                s.status
                    .as_str()
                    .starts_with("interrupted by signal during frame 0"),
                "{}",
                s.status
            );
        }
        other => panic!("the output does not end with a summary: {other:?}"),
    }
}

/// Item 3: a stop is honoured inside the static engine's factorisation
/// too. One factorisation is a single call into faer (≥ 12 min at
/// 40×40×80); SIGTERM sent while it runs on a 20×20×40 lattice ends the
/// run within 2 s, reported as an interrupt, with a readable output.
#[test]
fn the_static_engine_stops_during_a_factorisation() {
    let d = scratch(
        env!("CARGO_TARGET_TMPDIR"),
        "dem-output-safety",
        "static-stop",
    );
    let f = 1e-8;
    let dims = [20, 20, 40];
    let mut sink = McapSink::create_file(&d.join("in.mcap")).unwrap();
    sink.write(&Message::Header(header(dims.map(|x| x as u32), f)))
        .unwrap();
    for m in synthetic_drying(dims, f, 1) {
        sink.write(&m).unwrap();
    }
    sink.finish().unwrap();
    let mut child = consumer(&["--input", "in.mcap", "--out", "out.mcap"], &d)
        .args(["--set", "relaxation.engine=static"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The factorisation runs on a thread of its own name.
    let factorising = |pid: u32| {
        std::fs::read_dir(format!("/proc/{pid}/task"))
            .into_iter()
            .flatten()
            .flatten()
            .any(|t| {
                std::fs::read_to_string(t.path().join("comm"))
                    .is_ok_and(|c| c.trim() == "static-factoris")
            })
    };
    let t_start = std::time::Instant::now();
    while !factorising(child.id()) {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the replay ended before its first factorisation"
        );
        assert!(t_start.elapsed() < Duration::from_secs(120));
        std::thread::sleep(Duration::from_millis(10));
    }
    let t0 = std::time::Instant::now();
    kill("-TERM", child.id());
    let o = child.wait_with_output().unwrap();
    let latency = t0.elapsed();
    fails(&o, 143, &["interrupted by signal during frame 0"]);
    assert!(
        latency < Duration::from_secs(2),
        "stopped {latency:?} after the signal"
    );
    let (msgs, err) = read_back(&d.join("out.mcap"));
    assert!(err.is_none(), "{err:?}");
    assert!(matches!(msgs.last(), Some(Message::Summary(_))));
}

/// `--input` or `--out` a FIFO that nobody opens from the other
/// end waits, but SIGTERM ends the wait: exit 143 at once, naming it.
#[test]
fn a_fifo_without_partner_is_interruptible() {
    let d = dir("fifo");
    assert!(
        Command::new("mkfifo")
            .arg(d.join("x.fifo"))
            .status()
            .unwrap()
            .success()
    );
    for (args, partner) in [
        (["--input", "x.fifo", "--out", "out.mcap"], "writer"),
        (["--input", "in.mcap", "--out", "x.fifo"], "reader"),
    ] {
        let child = consumer(&args, &d).stderr(Stdio::piped()).spawn().unwrap();
        std::thread::sleep(Duration::from_millis(300));
        let t0 = std::time::Instant::now();
        kill("-TERM", child.id());
        let o = child.wait_with_output().unwrap();
        assert!(t0.elapsed() < Duration::from_secs(5));
        fails(
            &o,
            143,
            &["x.fifo", "interrupted", &format!("waiting for a {partner}")],
        );
        assert!(!d.join("out.mcap").exists());
    }
}

/// A material file is read with a size cap: `/dev/zero` is refused
/// at once (exit 2) naming the file and the limit.
#[test]
fn material_files_are_read_with_a_size_cap() {
    let d = dir("size-cap");
    let t0 = std::time::Instant::now();
    let o = Command::new(BIN)
        .args([
            "--material",
            "/dev/zero",
            "--input",
            "in.mcap",
            "--out",
            "x.mcap",
        ])
        .current_dir(&d)
        .output()
        .unwrap();
    fails(&o, 2, &["/dev/zero", "1.0 MiB limit of a material file"]);
    assert!(t0.elapsed() < Duration::from_secs(5));
    assert!(!d.join("x.mcap").exists());
}

/// A header whose lattice cannot be replayed in the memory the
/// process may use (a forged 1000³ lattice) is refused before anything is
/// allocated, with the need and the limit: the run ends with that status
/// in a complete output, never an allocation abort.
#[test]
fn a_header_too_large_for_memory_is_refused_with_the_figures() {
    let d = dir("memory");
    let mut sink = McapSink::create_file(&d.join("forged.mcap")).unwrap();
    let mut h = header([5, 5, 10], 1e-8);
    h.lattice = [1000, 1000, 1000];
    h.particle_count = 1_000_000_000;
    h.bond_count = 2_997_000_000;
    sink.write(&Message::Header(h)).unwrap();
    sink.finish().unwrap();
    let o = sh(
        "ulimit -v 4000000; exec \"$0\" --input forged.mcap --material \"$1\" --out out.mcap",
        &d,
    );
    let needles = [
        "header: replaying a 1000×1000×1000 lattice with the dynamic engine",
        "476.8 GiB",
        "ulimit -v",
    ];
    fails(&o, 1, &needles);
    let (msgs, err) = read_back(&d.join("out.mcap"));
    assert!(err.is_none(), "{err:?}");
    match msgs.last() {
        Some(Message::Summary(s)) => {
            assert!(s.status.as_str().contains(needles[0]), "{}", s.status)
        }
        other => panic!("the output does not end with a summary: {other:?}"),
    }
}

/// `--threads` is capped at 8 per available core; more (or 0) is
/// refused at once (exit 2) naming the value and the allowed range.
#[test]
fn threads_are_capped_at_a_multiple_of_the_cores() {
    let d = dir("threads");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let max = (8 * cores).to_string();
    // Not `consumer`: it fixes --threads.
    let with_threads = |n: &str, extra: &[&str]| {
        Command::new(BIN)
            .args([
                "--material",
                &material(),
                "--input",
                "in.mcap",
                "--out",
                "x.mcap",
            ])
            .args(["--threads", n])
            .args(extra)
            .current_dir(&d)
            .output()
            .unwrap()
    };
    for n in ["100000", "0", &(8 * cores + 1).to_string()] {
        let t0 = std::time::Instant::now();
        let o = with_threads(n, &[]);
        fails(&o, 2, &[&format!("--threads {n}"), &format!("1 to {max}")]);
        assert!(t0.elapsed() < Duration::from_secs(5));
        assert!(!d.join("x.mcap").exists());
    }
    let o = with_threads(&max, &["--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
}
