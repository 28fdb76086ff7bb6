//! The `pnm-inspect` binary: every subcommand on a real file, and bad
//! input ending in a clear error that names the file, with a non-zero exit
//! and no panic.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::*;

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pnm-inspect"))
        .args(args)
        .output()
        .expect("run pnm-inspect")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn fails_with(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "should fail: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "missing {n:?} in: {err}");
    }
}

#[test]
fn every_subcommand_runs_on_a_recording() {
    let dir = temp_dir("cli");
    let rec = dir.join("run.mcap");
    write(&rec, &full_messages());
    let out = run(&["info", s(&rec)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("/pnm/forces"));
    let out = run(&["info", s(&rec), "--json"]);
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(json["frames"], FRAMES);

    let figs = dir.join("figs");
    let out = run(&["plot", s(&rec), "--out", s(&figs), "--at", "0.8,0.4"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in [
        "drying_rate.png",
        "saturation_vs_time.png",
        "cracks_vs_saturation.png",
        "slice_S0.80.png",
        "slice_S0.40.png",
    ] {
        assert!(figs.join(f).exists(), "{f}");
    }

    let vtk = dir.join("vtk");
    let out = run(&["export-vtk", s(&rec), s(&vtk), "--every", "10"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(vtk.join("run.pvd").exists());
    assert!(vtk.join("throats_000029.vtp").exists());

    let scene = dir.join("scene.mcap");
    let out = run(&["scene", s(&rec), s(&scene), "--every", "5"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("7 scene updates"));
}

#[test]
fn bad_input_is_a_clear_error_naming_the_file() {
    let dir = temp_dir("cli-bad");
    let missing = dir.join("missing.mcap");
    fails_with(&run(&["info", s(&missing)]), &["missing.mcap"]);

    let junk = dir.join("junk.mcap");
    std::fs::write(&junk, b"this is not an MCAP file at all").unwrap();
    for cmd in [
        vec!["info", s(&junk)],
        vec!["plot", s(&junk), "--out", s(&dir)],
        vec!["export-vtk", s(&junk), s(&dir)],
    ] {
        fails_with(&run(&cmd), &["junk.mcap"]);
    }
    let out_scene = dir.join("out.mcap");
    fails_with(&run(&["scene", s(&junk), s(&out_scene)]), &["junk.mcap"]);

    // Truncated: half of a real recording.
    let rec = dir.join("run.mcap");
    write(&rec, &full_messages());
    let bytes = std::fs::read(&rec).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    fails_with(
        &run(&["plot", s(&cut), "--out", s(&dir)]),
        &["cut.mcap", "truncated"],
    );
    // `info` describes what comes before the cut and says it is partial.
    let o = run(&["info", s(&cut)]);
    assert_eq!(o.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&o.stderr).contains("cut.mcap is a partial recording"));

    // No header.
    let headless = dir.join("headless.mcap");
    write(&headless, &full_messages()[1..]);
    fails_with(
        &run(&["plot", s(&headless), "--out", s(&dir)]),
        &["headless.mcap", "/pnm/header"],
    );

    // A keyframe of the wrong size.
    let mut msgs = full_messages();
    for m in &mut msgs {
        if let protocol::Message::Forces(f) = m
            && let protocol::ForceUpdate::Keyframe { force_n } = &mut f.forces
        {
            force_n.pop();
        }
    }
    let short = dir.join("short-keyframe.mcap");
    write(&short, &msgs);
    fails_with(
        &run(&["export-vtk", s(&short), s(&dir)]),
        &[
            "short-keyframe.mcap",
            "/pnm/forces frame 0",
            "249 forces for 250 particles",
        ],
    );

    // Bad option values.
    fails_with(
        &run(&["plot", s(&rec), "--out", s(&dir), "--at", "1.5"]),
        &["--at 1.5"],
    );
    fails_with(
        &run(&["scene", s(&rec), s(&out_scene), "--unit-m=-1"]),
        &["positive length"],
    );
    fails_with(&run(&["scene", s(&rec), s(&rec)]), &["overwrite"]);
}
