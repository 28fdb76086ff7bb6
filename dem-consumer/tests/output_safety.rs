//! The `dem-consumer` binary never loses a recording (issue 24): an output
//! that is an input is refused, a run refused at set-up leaves an existing
//! output as it was, a write error (full device or disk, closed pipe,
//! closed stdout or stderr) is an error exit, never a success or a panic.

mod common;
#[path = "../../protocol/tests/support/exits.rs"]
mod exits;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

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
    let d = scratch(env!("CARGO_TARGET_TMPDIR"), "dem-output-safety", name);
    let f = 1e-8;
    let mut sink = McapSink::create_file(&d.join("in.mcap")).unwrap();
    sink.write(&Message::Header(header([5, 5, 10], f))).unwrap();
    for m in synthetic_drying([5, 5, 10], f, 2) {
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

/// Row 1: `--out` that is the input recording (the same name, `./`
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

/// Row 3: a run refused at set-up (missing input, bad material value,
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
