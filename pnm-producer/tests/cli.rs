//! The `pnm-producer` binary: scene printing, outputs, bad input, signals.

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

use pnm_producer::scene::DEFAULT_SCENE_TOML;
use protocol::transport::McapSource;
use protocol::{Message, MessageSource};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pnm-producer"))
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pnm-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn read_all(mut src: impl MessageSource) -> Vec<Message> {
    let mut out = Vec::new();
    while let Some(m) = src.next_message() {
        out.push(m.expect("readable recording"));
    }
    out
}

#[test]
fn prints_the_default_scene() {
    let out = bin().arg("--print-default-scene").output().unwrap();
    assert!(out.status.success());
    assert_eq!(String::from_utf8(out.stdout).unwrap(), DEFAULT_SCENE_TOML);
    let out = bin()
        .args([
            "--print-scene",
            "--set",
            "liquid.regime=immobile",
            "--seed",
            "5",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("regime = \"immobile\"") && text.contains("seed = 5"),
        "{text}"
    );
}

#[test]
fn writes_an_mcap_file_and_a_stream() {
    let path = tmp("run.mcap");
    let out = bin()
        .args(["--quiet", "--out"])
        .arg(&path)
        .args(["--set", "lattice.particles=[4,4,6]"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.stderr.is_empty(), "--quiet prints nothing");
    let msgs = read_all(McapSource::open_file(&path).unwrap());
    assert!(matches!(msgs.first(), Some(Message::Header(h)) if h.lattice == [4, 4, 6]));
    assert!(matches!(msgs.last(), Some(Message::DryingEnd(e)) if e.status == "dry"));

    let child = bin()
        .args(["--out", "-", "--set", "lattice.particles=[4,4,6]"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let summary = String::from_utf8(out.stderr).unwrap();
    assert!(
        summary.contains("events")
            && summary.contains("vapour solves")
            && summary.contains("wall time"),
        "{summary}"
    );
    let streamed = read_all(McapSource::from_reader(
        Box::new(std::io::Cursor::new(out.stdout)),
        "<pipe>",
    ));
    // Same scene, same recording (up to the wall-clock fields of the end record).
    assert_eq!(streamed.len(), msgs.len());
    assert_eq!(streamed[..streamed.len() - 1], msgs[..msgs.len() - 1]);
}

#[test]
fn bad_input_is_refused_before_any_output_naming_the_key() {
    let path = tmp("never.mcap");
    for (args, expect) in [
        (
            vec!["--set", "lattice.particles=[1,5,5]"],
            "lattice.particles[0]",
        ),
        (
            vec!["--set", "air.relative_humidity=1.0"],
            "no drying under these conditions",
        ),
        (
            vec!["--set", "lattice.colour=red"],
            "unknown scene key `lattice.colour`",
        ),
        (
            vec!["--set", "network.radii_file=/nonexistent/radii.txt"],
            "/nonexistent/radii.txt",
        ),
        (
            vec!["--scene", "/nonexistent/scene.toml"],
            "/nonexistent/scene.toml",
        ),
    ] {
        let out = bin().args(&args).arg("--out").arg(&path).output().unwrap();
        assert!(!out.status.success(), "{args:?} should fail");
        let err = String::from_utf8(out.stderr).unwrap();
        assert!(err.contains(expect), "{args:?}: {err}");
        assert!(!path.exists(), "{args:?}: no output for refused input");
    }
    let out = bin().output().unwrap();
    assert!(!out.status.success(), "--out is required");
}

#[cfg(unix)]
#[test]
fn sigint_stops_cleanly_with_a_complete_recording() {
    let path = tmp("interrupted.mcap");
    let mut child = bin()
        .args(["--quiet", "--set", "lattice.particles=[20,20,40]", "--out"])
        .arg(&path)
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let pid = child.id().to_string();
    Command::new("kill").args(["-INT", &pid]).status().unwrap();
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "exit status after SIGINT");
    let msgs = read_all(McapSource::open_file(&path).unwrap());
    let Some(Message::DryingEnd(end)) = msgs.last() else {
        panic!("recording does not end with DryingEnd");
    };
    assert_eq!(end.status, "interrupted");
    assert!(end.final_saturation > 0.0);
    // The state at the interruption is the last frame.
    let last_stats = msgs.iter().rev().find_map(|m| match m {
        Message::Stats(s) => Some(s.clone()),
        _ => None,
    });
    assert_eq!(last_stats.unwrap().events, end.events);
}
