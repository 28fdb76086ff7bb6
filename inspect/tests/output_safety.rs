//! The `pnm-inspect` binary never overwrites what it reads: a
//! `scene` output that is the input or an `--also` file, and a `plot` or
//! `export-vtk` directory holding an input under a name the command
//! writes, are refused before anything is opened; bad input exits 2 with
//! an existing output untouched; a write error (full device or file,
//! closed pipe) is an error exit, never a success or a panic.

mod common;

#[path = "../../protocol/tests/support/exits.rs"]
mod exits;

use std::path::Path;
use std::process::{Command, Output};

use exits::*;

use common::*;

const BIN: &str = env!("CARGO_BIN_EXE_pnm-inspect");

/// Bytes the tests put in an existing output, to check it is untouched.
const OLD: &[u8] = b"an earlier scene file that must survive";

fn run(args: &[&str], cwd: &Path) -> Output {
    run_in(BIN, args, cwd)
}

/// Runs `script` with `sh -c`, the binary as `$0`.
fn sh(script: &str, cwd: &Path) -> Output {
    sh_in(BIN, &[], script, cwd)
}

/// A directory with `run.mcap` (the whole synthetic run) and `also.mcap`
/// (its producer records).
fn fixture(name: &str) -> std::path::PathBuf {
    let d = temp_dir(name);
    write(&d.join("run.mcap"), &full_messages());
    write(&d.join("also.mcap"), &producer_messages());
    d
}

/// OUT a hard link of IN, a symlink to it,
/// IN spelled `./` against an absolute OUT, or OUT = an `--also` file, is
/// refused naming both, with exit 2; both inputs are intact.
#[test]
fn a_scene_output_that_is_an_input_is_refused() {
    let d = fixture("scene-same-file");
    let run_bytes = std::fs::read(d.join("run.mcap")).unwrap();
    let also_bytes = std::fs::read(d.join("also.mcap")).unwrap();
    std::fs::hard_link(d.join("run.mcap"), d.join("hard.mcap")).unwrap();
    std::os::unix::fs::symlink("run.mcap", d.join("link.mcap")).unwrap();
    let abs = d.join("run.mcap").display().to_string();
    for (input, output) in [
        ("run.mcap", "hard.mcap"),
        ("run.mcap", "link.mcap"),
        ("./run.mcap", abs.as_str()),
        ("run.mcap", "also.mcap"),
    ] {
        let o = run(&["scene", input, output, "--also", "also.mcap"], &d);
        fails(&o, 2, &["same file", output, "overwrite"]);
        assert_eq!(std::fs::read(d.join("run.mcap")).unwrap(), run_bytes);
        assert_eq!(std::fs::read(d.join("also.mcap")).unwrap(), also_bytes);
    }
    // The `--also` file named as the input of another spelling: still refused.
    let o = run(
        &["scene", "run.mcap", "./also.mcap", "--also", "also.mcap"],
        &d,
    );
    fails(&o, 2, &["same file", "./also.mcap", "also.mcap"]);
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}

/// For the directory outputs: an input recording that sits in the
/// `plot` or `export-vtk` directory under a name the command writes is
/// refused (exit 2) before anything is written; other files there are
/// not the command's business.
#[test]
fn an_output_directory_holding_an_input_under_a_written_name_is_refused() {
    let d = fixture("dir-same-file");
    let run_bytes = std::fs::read(d.join("run.mcap")).unwrap();
    std::fs::create_dir(d.join("figs")).unwrap();
    std::fs::hard_link(d.join("run.mcap"), d.join("figs/drying_rate.png")).unwrap();
    fails(
        &run(&["plot", "run.mcap", "--out", "figs"], &d),
        2,
        &["same file", "figs/drying_rate.png", "run.mcap"],
    );
    std::fs::create_dir(d.join("vtk")).unwrap();
    std::fs::hard_link(d.join("also.mcap"), d.join("vtk/run.pvd")).unwrap();
    fails(
        &run(
            &["export-vtk", "run.mcap", "vtk", "--also", "also.mcap"],
            &d,
        ),
        2,
        &["same file", "vtk/run.pvd", "also.mcap"],
    );
    assert_eq!(std::fs::read(d.join("run.mcap")).unwrap(), run_bytes);
    assert_eq!(std::fs::read_dir(d.join("figs")).unwrap().count(), 1);
    assert_eq!(std::fs::read_dir(d.join("vtk")).unwrap().count(), 1);
    // An input in the directory under a name the command does not write.
    std::fs::hard_link(d.join("run.mcap"), d.join("figs/run.mcap")).unwrap();
    std::fs::remove_file(d.join("figs/drying_rate.png")).unwrap();
    let o = run(&["plot", "run.mcap", "--out", "figs"], &d);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read(d.join("run.mcap")).unwrap(), run_bytes);
    assert!(partials(&d.join("figs")).is_empty());
}

/// Bad input (missing input, a directory, not a recording, a bad
/// option value) exits 2 and leaves an existing OUT byte-identical; a
/// finished `scene` replaces it and leaves no temporary behind.
#[test]
fn setup_failures_exit_2_and_leave_the_old_output_untouched() {
    let d = fixture("setup");
    std::fs::create_dir(d.join("a-directory")).unwrap();
    std::fs::write(d.join("junk.mcap"), b"not a recording").unwrap();
    std::fs::write(d.join("old.mcap"), OLD).unwrap();
    for (args, needle) in [
        (vec!["scene", "missing.mcap", "old.mcap"], "missing.mcap"),
        (vec!["scene", "a-directory", "old.mcap"], "a-directory"),
        (vec!["scene", "junk.mcap", "old.mcap"], "junk.mcap"),
        (
            vec!["scene", "run.mcap", "old.mcap", "--unit-m=-1"],
            "positive length",
        ),
        (
            vec!["scene", "run.mcap", "old.mcap", "--also", "missing.mcap"],
            "missing.mcap",
        ),
    ] {
        fails(&run(&args, &d), 2, &[needle]);
        assert_eq!(std::fs::read(d.join("old.mcap")).unwrap(), OLD, "{args:?}");
    }
    fails(&run(&["info", "a-directory"], &d), 2, &["a-directory"]);
    let o = run(&["scene", "run.mcap", "old.mcap"], &d);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(read_all(&d.join("old.mcap")), full_messages());
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}

/// Rows 1 and 11: a write error is exit 1 with a message naming what could
/// not be written, never exit 0 or a panic: a scene on /dev/full or on a
/// regular file past the file-size limit (the old file stays), `info` on
/// a full stdout or into a pipe whose reader has gone.
#[test]
fn write_errors_are_failures_not_panics() {
    let d = fixture("write-errors");
    fails(
        &run(&["scene", "run.mcap", "/dev/full"], &d),
        1,
        &["/dev/full", "No space left"],
    );
    std::fs::write(d.join("old.mcap"), OLD).unwrap();
    // Ignored SIGXFSZ turns the limit into EFBIG on write.
    let o = sh(
        "trap '' XFSZ; ulimit -f 2; exec \"$0\" scene run.mcap old.mcap",
        &d,
    );
    fails(&o, 1, &["old.mcap"]);
    assert_eq!(std::fs::read(d.join("old.mcap")).unwrap(), OLD);
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));

    let o = Command::new(BIN)
        .args(["info", "run.mcap"])
        .current_dir(&d)
        .stdout(std::fs::File::create("/dev/full").unwrap())
        .output()
        .unwrap();
    fails(&o, 1, &["<stdout>", "No space left"]);
    for args in [&["info", "run.mcap"][..], &["info", "run.mcap", "--json"]] {
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let o = Command::new(BIN)
            .args(args)
            .current_dir(&d)
            .stdout(writer)
            .output()
            .unwrap();
        fails(&o, 1, &["<stdout>", "Broken pipe"]);
    }
}
