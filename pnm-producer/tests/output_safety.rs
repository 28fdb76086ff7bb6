//! The `pnm-producer` binary never loses a recording: an output
//! that is an input is refused, a run refused at set-up leaves an existing
//! output as it was, a write error (full device, closed pipe, closed
//! stdout) is an error exit, never a success or a panic.

#[path = "../../protocol/tests/support/exits.rs"]
mod exits;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use exits::*;
use std::time::{Duration, Instant};

use pnm_producer::scene::DEFAULT_SCENE_TOML;
use protocol::transport::McapSource;
use protocol::{Message, MessageSource};

const BIN: &str = env!("CARGO_BIN_EXE_pnm-producer");

/// Bytes the tests put in an existing output, to check it is untouched.
const OLD: &[u8] = b"an earlier recording that must survive";

fn dir(name: &str) -> PathBuf {
    scratch(env!("CARGO_TARGET_TMPDIR"), "pnm-output-safety", name)
}

fn run(args: &[&str], cwd: &Path) -> Output {
    run_in(BIN, args, cwd)
}

/// Runs `script` with `sh -c`, the binary as `$0`.
fn sh(script: &str, cwd: &Path) -> Output {
    sh_in(BIN, &[], script, cwd)
}

/// `--out` naming the scene file, however spelled (the same name,
/// `./` against an absolute path, a symlink, a hard link), or the radii
/// file, is refused before anything is opened, naming both, exit 2; the
/// inputs are intact.
#[test]
fn an_output_that_is_the_scene_is_refused() {
    let d = dir("same-file");
    let scene = d.join("scene.toml");
    std::fs::write(&scene, DEFAULT_SCENE_TOML).unwrap();
    std::os::unix::fs::symlink("scene.toml", d.join("link.toml")).unwrap();
    std::fs::hard_link(&scene, d.join("hard.toml")).unwrap();
    let abs = scene.display().to_string();
    for (input, output) in [
        ("scene.toml", "scene.toml"),
        ("./scene.toml", abs.as_str()),
        ("scene.toml", "link.toml"),
        ("scene.toml", "hard.toml"),
    ] {
        let o = run(&["--scene", input, "--out", output, "--quiet"], &d);
        fails(&o, 2, &["same file", input, output]);
        assert_eq!(std::fs::read_to_string(&scene).unwrap(), DEFAULT_SCENE_TOML);
    }
    // The radii file the scene names is an input too.
    let scene = pnm_producer::Scene::default();
    let count = pnm_producer::network::throat_count(scene.lattice.particles);
    let radii = format!("{}\n", scene.network.throat_radius_mean_m).repeat(count);
    std::fs::write(d.join("radii.txt"), &radii).unwrap();
    let o = run(
        &[
            "--set",
            "network.radii_file=radii.txt",
            "--out",
            "radii.txt",
        ],
        &d,
    );
    fails(&o, 2, &["same file", "radii.txt"]);
    assert_eq!(std::fs::read_to_string(d.join("radii.txt")).unwrap(), radii);
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}

/// A run refused at set-up (missing scene, bad value, scene is a
/// directory) exits 2 and leaves an existing `--out` byte-identical, with
/// no temporary file left behind.
#[test]
fn setup_failures_leave_the_old_output_untouched() {
    let d = dir("setup");
    std::fs::create_dir(d.join("a-directory")).unwrap();
    std::fs::write(d.join("old.mcap"), OLD).unwrap();
    for (args, needle) in [
        (vec!["--scene", "missing.toml"], "missing.toml"),
        (
            vec!["--set", "lattice.particle_radius_m=-1"],
            "lattice.particle_radius_m",
        ),
        (vec!["--scene", "a-directory"], "a-directory"),
        (vec!["--set", "lattice.colour=red"], "lattice.colour"),
    ] {
        let mut all = args.clone();
        all.extend(["--out", "old.mcap", "--quiet"]);
        fails(&run(&all, &d), 2, &[needle]);
        assert_eq!(std::fs::read(d.join("old.mcap")).unwrap(), OLD, "{args:?}");
    }
    // An output in a directory that does not exist: also set-up, exit 2.
    fails(
        &run(&["--out", "no/such/dir/x.mcap", "--quiet"], &d),
        2,
        &["no/such/dir/x.mcap"],
    );
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}

/// Rows 1 and 5b: a write error is a non-zero exit naming the output. On
/// /dev/full (written in place, a device); on a regular file that hits
/// the file-size limit (as a full disk would) the old file stays as it
/// was and the message names where the part written is kept. A finished
/// run replaces the old file and leaves no temporary behind.
#[test]
fn write_errors_fail_and_keep_the_old_output() {
    let d = dir("write-errors");
    fails(
        &run(&["--out", "/dev/full", "--quiet"], &d),
        1,
        &["/dev/full", "No space left"],
    );
    std::fs::write(d.join("old.mcap"), OLD).unwrap();
    // Ignored SIGXFSZ turns the limit into EFBIG on write; 8 blocks of
    // 512 bytes (dash) or 1 KiB (bash) are far below the recording.
    let o = sh(
        "trap '' XFSZ; ulimit -f 8; exec \"$0\" --out old.mcap --quiet",
        &d,
    );
    fails(&o, 1, &["old.mcap", "left as it was", ".old.mcap.partial-"]);
    assert_eq!(std::fs::read(d.join("old.mcap")).unwrap(), OLD);
    for p in partials(&d) {
        std::fs::remove_file(d.join(p)).unwrap();
    }
    let o = run(&["--out", "old.mcap", "--quiet"], &d);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_ne!(std::fs::read(d.join("old.mcap")).unwrap(), OLD);
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}

/// Printing the scene to a closed pipe or a full device is an
/// error exit (1, with a message), never a panic (101); so is a summary
/// that cannot be written to stderr.
#[test]
fn printing_to_a_closed_or_full_stdout_is_an_error_not_a_panic() {
    let d = dir("printing");
    for args in [&["--print-default-scene"][..], &["--print-scene"]] {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let o = Command::new(BIN)
            .args(args)
            .stdout(writer)
            .output()
            .unwrap();
        fails(&o, 1, &["<stdout>", "Broken pipe"]);
        let o = Command::new(BIN)
            .args(args)
            .stdout(std::fs::File::create("/dev/full").unwrap())
            .output()
            .unwrap();
        fails(&o, 1, &["<stdout>", "No space left"]);
    }
    let o = sh("exec \"$0\" --help > /dev/full", &d);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let o = sh("exec \"$0\" --out run.mcap 2> /dev/full", &d);
    assert_eq!(o.status.code(), Some(1));
}

/// `--out -` with stdout closed is refused (exit 2, naming
/// stdout) instead of writing the recording nowhere; a stream into a pipe
/// whose reader has gone is exit 1, not a panic; `/dev/null` opened for
/// writing (`> /dev/null`) still takes a stream.
#[test]
fn a_stream_to_a_closed_stdout_is_an_error() {
    let d = dir("closed-stdout");
    let o = sh("exec \"$0\" --out - --quiet >&-", &d);
    fails(&o, 2, &["<stdout>", "closed"]);
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = Command::new(BIN)
        .args(["--out", "-", "--quiet"])
        .stdout(writer)
        .output()
        .unwrap();
    fails(&o, 1, &["<stdout>", "Broken pipe"]);
    let o = sh("exec \"$0\" --out - --quiet > /dev/null", &d);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// While a run writes, an existing `--out` keeps its content (the
/// recording grows in `.NAME.partial-<pid>`); an interrupted run ends
/// cleanly, so its finished recording (status "interrupted") replaces the
/// old file, with exit 130 and no temporary left.
#[test]
fn an_interrupted_run_moves_its_finished_recording_into_place() {
    let d = dir("interrupted");
    std::fs::write(d.join("old.mcap"), OLD).unwrap();
    // About 20 s of drying: far longer than the test waits.
    let mut child = Command::new(BIN)
        .args(["--quiet", "--set", "lattice.particles=[20,20,40]"])
        .args(["--out", "old.mcap"])
        .current_dir(&d)
        .stdin(Stdio::null())
        .spawn()
        .unwrap();
    let partial = d.join(format!(".old.mcap.partial-{}", child.id()));
    let t0 = Instant::now();
    while !partial.exists() {
        assert!(t0.elapsed() < Duration::from_secs(20), "no partial file");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(std::fs::read(d.join("old.mcap")).unwrap(), OLD);
    let pid = child.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-INT", &pid])
            .status()
            .unwrap()
            .success()
    );
    assert_eq!(child.wait().unwrap().code(), Some(130));
    let mut src = McapSource::open_file(&d.join("old.mcap")).unwrap();
    let mut last = None;
    while let Some(m) = src.next_message() {
        last = Some(m.expect("a finished recording"));
    }
    match last {
        Some(Message::DryingEnd(end)) => assert_eq!(end.status, "interrupted"),
        other => panic!("the recording does not end with DryingEnd: {other:?}"),
    }
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}

/// Force frames the producer has written in `m`.
fn frames_written(m: &[Message]) -> usize {
    m.iter().filter(|m| matches!(m, Message::Forces(_))).count()
}

/// A run killed with SIGKILL (or by the OOM killer) leaves its
/// recording under the temporary name, readable up to the last frame it
/// finished: every frame readable before the kill still is, in order, and
/// the reader's error says the file is a killed run's, cut after them.
#[test]
fn a_killed_run_leaves_every_finished_frame_readable() {
    let d = dir("killed");
    let mut child = Command::new(BIN)
        .args(["--quiet", "--set", "lattice.particles=[20,20,40]"])
        .args(["--out", "run.mcap"])
        .current_dir(&d)
        .stdin(Stdio::null())
        .spawn()
        .unwrap();
    let partial = d.join(format!(".run.mcap.partial-{}", child.id()));
    wait_for_messages(
        &partial,
        3,
        frames_written,
        Duration::from_secs(30),
        "frames",
    );
    kill("-KILL", child.id());
    child.wait().unwrap();
    assert!(
        !d.join("run.mcap").exists(),
        "never finished, never renamed"
    );
    let (msgs, err) = read_back(&partial);
    assert!(matches!(msgs[0], Message::Header(_)));
    let seqs: Vec<u64> = msgs
        .iter()
        .filter_map(|m| match m {
            Message::Forces(f) => Some(f.seq),
            _ => None,
        })
        .collect();
    assert!(seqs.len() >= 3, "{seqs:?}");
    assert_eq!(seqs, (0..seqs.len() as u64).collect::<Vec<_>>());
    let err = err.expect("a killed run's file has no end").to_string();
    assert!(
        err.contains(&format!("truncated after message {}", msgs.len())) && err.contains("killed"),
        "{err}"
    );
}

/// `--chunks` takes `frame` or a size; anything else is a usage
/// error (exit 2) naming the value, before anything is written.
#[test]
fn chunking_is_a_setting() {
    let d = dir("chunks");
    let o = run(&["--chunks", "lots", "--out", "x.mcap", "--quiet"], &d);
    fails(&o, 2, &["lots", "frame"]);
    assert!(!d.join("x.mcap").exists());
    for chunks in ["frame", "64KiB"] {
        let out = format!("{chunks}.mcap");
        let o = run(&["--chunks", chunks, "--out", &out, "--quiet"], &d);
        assert!(o.status.success(), "{}", stderr(&o));
        let (msgs, err) = read_back(&d.join(&out));
        assert!(err.is_none(), "{err:?}");
        assert!(matches!(msgs.last(), Some(Message::DryingEnd(_))));
    }
}

/// Two SIGTERMs at once (what `timeout` sends: to the child and to
/// its process group) still end the run cleanly: exit 143, the finished
/// recording (status "interrupted") in place, no temporary left.
#[test]
fn two_signals_at_once_finish_the_recording() {
    let d = dir("two-signals");
    let mut child = Command::new(BIN)
        .args(["--quiet", "--set", "lattice.particles=[20,20,40]"])
        .args(["--out", "run.mcap"])
        .current_dir(&d)
        .stdin(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let partial = d.join(format!(".run.mcap.partial-{}", child.id()));
    wait_for_messages(
        &partial,
        1,
        frames_written,
        Duration::from_secs(30),
        "frames",
    );
    kill("-TERM", child.id());
    kill("-TERM", child.id());
    assert_eq!(child.wait().unwrap().code(), Some(143));
    let (msgs, err) = read_back(&d.join("run.mcap"));
    assert!(err.is_none(), "{err:?}");
    match msgs.last() {
        Some(Message::DryingEnd(end)) => assert_eq!(end.status, "interrupted"),
        other => panic!("the recording does not end with DryingEnd: {other:?}"),
    }
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}

/// `--out` a FIFO that no reader opens waits, but SIGTERM ends
/// the wait: exit 143 at once, naming the FIFO.
#[test]
fn an_output_fifo_without_reader_is_interruptible() {
    let d = dir("fifo");
    assert!(
        Command::new("mkfifo")
            .arg(d.join("out.fifo"))
            .status()
            .unwrap()
            .success()
    );
    let child = Command::new(BIN)
        .args(["--quiet", "--out", "out.fifo"])
        .current_dir(&d)
        .stdin(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let t0 = Instant::now();
    kill("-TERM", child.id());
    let o = child.wait_with_output().unwrap();
    assert!(t0.elapsed() < Duration::from_secs(5));
    fails(
        &o,
        143,
        &["out.fifo", "interrupted", "waiting for a reader"],
    );
}

/// A scene or radii file is read with a size cap: `/dev/zero` or
/// a file far larger than any scene is refused at once (exit 2) naming
/// the file and the limit, with no output written.
#[test]
fn scene_and_radii_files_are_read_with_a_size_cap() {
    let d = dir("size-cap");
    std::fs::write(d.join("huge.toml"), "# padding\n".repeat(200_000)).unwrap();
    for (args, file, limit) in [
        (
            vec!["--scene", "/dev/zero"],
            "/dev/zero",
            "1.0 MiB limit of a scene file",
        ),
        (
            vec!["--scene", "huge.toml"],
            "huge.toml",
            "1.0 MiB limit of a scene file",
        ),
        (
            vec!["--set", "network.radii_file=/dev/zero"],
            "/dev/zero",
            "limit of a radii file for 360 throats",
        ),
    ] {
        let t0 = Instant::now();
        let mut all = args.clone();
        all.extend(["--out", "x.mcap", "--quiet"]);
        fails(&run(&all, &d), 2, &[file, limit]);
        assert!(t0.elapsed() < Duration::from_secs(5), "{args:?}");
        assert!(!d.join("x.mcap").exists());
    }
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}

/// A lattice whose run cannot fit in the memory the process may
/// use (here `ulimit -v` 4 GB; the scene's own cap is 5·10⁷ particles) is
/// refused before anything is allocated, naming the key, the need and the
/// limit: exit 2, never an allocation abort.
#[test]
fn a_lattice_too_large_for_memory_is_refused_with_the_figures() {
    let d = dir("memory");
    let o = sh(
        "ulimit -v 4000000; exec \"$0\" --set 'lattice.particles=[368,368,368]' --out x.mcap",
        &d,
    );
    fails(
        &o,
        2,
        &[
            "lattice.particles",
            "[368, 368, 368]",
            "47.5 GiB",
            "ulimit -v",
            "3.8 GiB",
        ],
    );
    assert!(!d.join("x.mcap").exists());
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}
