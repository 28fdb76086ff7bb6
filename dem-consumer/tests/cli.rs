//! The `dem-consumer` binary end to end: MCAP file and live pipe inputs,
//! several material sets from one read, truncated input, SIGINT, usage errors.

mod common;

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use common::*;
use protocol::transport::{McapSink, McapSource};
use protocol::{Message, MessageSink, MessageSource};

const BIN: &str = env!("CARGO_BIN_EXE_dem-consumer");

fn materials_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../materials")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dem-consumer-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn input(frames: u64) -> Vec<Message> {
    input_of([5, 5, 10], frames)
}

/// A synthetic drying of `frames` keyframes on a `dims` lattice at 1e-8 N.
fn input_of(dims: [usize; 3], frames: u64) -> Vec<Message> {
    let f = 1e-8;
    let mut m = vec![Message::Header(header(dims.map(|v| v as u32), f))];
    m.extend(synthetic_drying(dims, f, frames));
    m
}

fn write_file(path: &Path, msgs: &[Message]) {
    let mut s = McapSink::create_file(path).unwrap();
    for m in msgs {
        s.write(m).unwrap();
    }
    s.finish().unwrap();
}

fn read_file(path: &Path) -> Vec<Message> {
    let mut src = McapSource::open_file(path).unwrap();
    let mut out = Vec::new();
    while let Some(m) = src.next_message() {
        out.push(m.unwrap());
    }
    out
}

fn crack_records(msgs: &[Message]) -> Vec<Message> {
    msgs.iter()
        .filter(|m| matches!(m, Message::BondBreak(_) | Message::Equilibrium(_)))
        .cloned()
        .collect()
}

fn summary(msgs: &[Message]) -> protocol::RunSummary {
    match msgs.last() {
        Some(Message::Summary(s)) => s.clone(),
        other => panic!("last message is not a summary: {other:?}"),
    }
}

#[test]
fn file_and_pipe_inputs_give_identical_records() {
    let msgs = input(6);
    let inp = tmp("in.mcap");
    write_file(&inp, &msgs);
    let out_file = tmp("from-file.mcap");
    let st = Command::new(BIN)
        .args(["--input", inp.to_str().unwrap(), "--material"])
        .arg(materials_dir().join("stiff-alumina.toml"))
        .args(["--out", out_file.to_str().unwrap(), "--quiet"])
        .status()
        .unwrap();
    assert!(st.success());
    let a = read_file(&out_file);
    assert!(matches!(a[0], Message::Header(_)));
    assert_eq!(summary(&a).status, "complete");
    assert_eq!(summary(&a).frames, 6);

    // Live stream on stdin, written while the consumer runs.
    let out_pipe = tmp("from-pipe.mcap");
    let mut child = Command::new(BIN)
        .args(["--input", "-", "--material"])
        .arg(materials_dir().join("stiff-alumina.toml"))
        .args(["--out", out_pipe.to_str().unwrap(), "--quiet"])
        .stdin(Stdio::piped())
        .spawn()
        .unwrap();
    let stdin = child.stdin.take().unwrap();
    let mut sink = McapSink::stream(Box::new(BufWriter::new(stdin)), "child stdin").unwrap();
    for m in &msgs {
        sink.write(m).unwrap();
    }
    sink.finish().unwrap();
    drop(sink);
    assert!(child.wait().unwrap().success());
    let b = read_file(&out_pipe);
    assert_eq!(crack_records(&a), crack_records(&b));
    assert!(!crack_records(&a).is_empty());
}

#[test]
fn one_read_many_sets_named_after_the_set() {
    let msgs = input(4);
    let inp = tmp("in-sweep.mcap");
    write_file(&inp, &msgs);
    let dir = tmp("sweep");
    let st = Command::new(BIN)
        .args(["--input", inp.to_str().unwrap(), "--material"])
        .arg(materials_dir().join("stiff-alumina.toml"))
        .arg("--material")
        .arg(materials_dir().join("soft-gel.toml"))
        .args(["--sweep", "relaxation.max_steps=100,200"])
        .args([
            "--out-dir",
            dir.to_str().unwrap(),
            "--threads",
            "2",
            "--quiet",
        ])
        .status()
        .unwrap();
    assert!(st.success());
    for name in [
        "stiff-alumina-relaxation.max_steps=100",
        "stiff-alumina-relaxation.max_steps=200",
        "soft-gel-relaxation.max_steps=100",
        "soft-gel-relaxation.max_steps=200",
    ] {
        let out = read_file(&dir.join(format!("{name}.mcap")));
        let s = summary(&out);
        assert_eq!(s.status, "complete");
        assert_eq!(s.material, name);
        assert_eq!(s.frames, 4);
    }
    // The fan-out replays are the same as a replay on its own.
    let single = tmp("single.mcap");
    let st = Command::new(BIN)
        .args(["--input", inp.to_str().unwrap(), "--material"])
        .arg(materials_dir().join("stiff-alumina.toml"))
        .args(["--set", "relaxation.max_steps=200"])
        .args([
            "--out",
            single.to_str().unwrap(),
            "--threads",
            "1",
            "--quiet",
        ])
        .status()
        .unwrap();
    assert!(st.success());
    assert_eq!(
        crack_records(&read_file(&single)),
        crack_records(&read_file(
            &dir.join("stiff-alumina-relaxation.max_steps=200.mcap")
        ))
    );
}

#[test]
fn same_input_gives_a_byte_identical_file_without_timing() {
    // Determinism: with the wall-clock fields zeroed the whole output file
    // is reproducible, across thread counts too.
    let inp = tmp("in-det.mcap");
    write_file(&inp, &input(3));
    let mut files = Vec::new();
    for (i, threads) in ["1", "2"].iter().enumerate() {
        let out = tmp(&format!("det-{i}.mcap"));
        let st = Command::new(BIN)
            .args(["--input", inp.to_str().unwrap(), "--material"])
            .arg(materials_dir().join("stiff-alumina.toml"))
            .args(["--out", out.to_str().unwrap(), "--threads", threads])
            .args(["--no-timing", "--quiet"])
            .status()
            .unwrap();
        assert!(st.success());
        files.push(std::fs::read(&out).unwrap());
    }
    assert_eq!(files[0], files[1]);
}

#[test]
fn truncated_recording_is_processed_finalised_and_reported() {
    // A producer killed mid-stream: an MCAP stream (one chunk per message)
    // cut in the middle of a message.
    let msgs = input(8);
    let inp = tmp("in-trunc.mcap");
    let mut sink = McapSink::stream(
        Box::new(BufWriter::new(std::fs::File::create(&inp).unwrap())),
        "stream",
    )
    .unwrap();
    for m in &msgs {
        sink.write(m).unwrap();
    }
    sink.finish().unwrap();
    drop(sink);
    let bytes = std::fs::read(&inp).unwrap();
    let cut = tmp("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let out = tmp("from-cut.mcap");
    let o = Command::new(BIN)
        .args(["--input", cut.to_str().unwrap(), "--material"])
        .arg(materials_dir().join("stiff-alumina.toml"))
        .args(["--out", out.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let res = read_file(&out);
    let s = summary(&res);
    assert_ne!(s.status, "complete");
    assert!(s.frames > 0 && s.frames < 8, "{} frames", s.frames);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains(s.status.as_str()), "{stderr}");
}

/// Sends SIGINT after 1.5 s of work, waits (at most 60 s, so that a run
/// that ignores the signal fails instead of hanging the test), checks the
/// exit status 130 and an "interrupted" summary, and returns the output.
fn interrupt_after_1500_ms(mut child: std::process::Child, out: &Path) -> Vec<Message> {
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let st = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
    let t0 = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if t0.elapsed().as_secs() > 60 {
            child.kill().unwrap();
            panic!("the interrupted run did not stop within 60 s");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let res = read_file(out);
    let s = summary(&res);
    assert!(s.status.as_str().contains("interrupted"), "{}", s.status);
    res
}

/// Replays `msgs` from a file (Table 1 material, one thread, `sets` as
/// `--set`), sends SIGINT after 1.5 s and returns the finalised output.
fn interrupted_file_run(name: &str, msgs: &[Message], sets: &[&str]) -> Vec<Message> {
    let inp = tmp(&format!("in-{name}.mcap"));
    write_file(&inp, msgs);
    let out = tmp(&format!("from-{name}.mcap"));
    let mut cmd = Command::new(BIN);
    cmd.args(["--input", inp.to_str().unwrap(), "--material"])
        .arg(materials_dir().join("stiff-alumina.toml"));
    for s in sets {
        cmd.args(["--set", s]);
    }
    let child = cmd
        .args(["--out", out.to_str().unwrap(), "--quiet", "--threads", "1"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    interrupt_after_1500_ms(child, &out)
}

#[test]
fn sigint_finalises_the_output_and_exits_nonzero() {
    let msgs = input(3);
    let out = tmp("from-sigint.mcap");
    let mut child = Command::new(BIN)
        .args(["--input", "-", "--material"])
        .arg(materials_dir().join("stiff-alumina.toml"))
        .args(["--out", out.to_str().unwrap(), "--quiet"])
        .stdin(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stdin = child.stdin.take().unwrap();
    let mut sink = McapSink::stream(Box::new(BufWriter::new(stdin)), "child stdin").unwrap();
    for m in &msgs {
        sink.write(m).unwrap();
    }
    // Let it work on what it has, keep the pipe open (a live producer).
    let res = interrupt_after_1500_ms(child, &out);
    drop(sink);
    let s = summary(&res);
    assert_eq!(
        s.frames, 3,
        "the frames sent before the signal are processed"
    );
}

#[test]
fn sigint_inside_a_long_frame_stops_that_frame_and_finalises() {
    // A frame that would relax for ~10⁹ steps (tolerance unreachable): the
    // signal must cut it short, not wait for the frame to end. The frame is
    // reported unconverged, the output is a complete MCAP and the exit is 130.
    let res = interrupted_file_run(
        "long-frame",
        &input(3),
        &[
            "relaxation.max_steps=1000000000",
            "relaxation.tolerance=1e-300",
        ],
    );
    let s = summary(&res);
    assert!(s.status.as_str().contains("frame 0"), "{}", s.status);
    assert_eq!(s.frames, 1, "only the interrupted frame ran");
    let reports = equilibria(&res);
    assert_eq!(reports.len(), 1);
    assert!(!reports[0].converged && reports[0].steps > 0);
}

#[test]
fn sigint_inside_a_long_static_frame_stops_that_frame_and_finalises() {
    // The static engine polls the flag every active-set iteration. Frame 0
    // of a 10×10×20 drying with Table 1's friction takes far longer than
    // the 1.5 s before the signal (tens of seconds measured: its slip
    // iteration runs to the active-set cap); the run must stop inside it.
    let res = interrupted_file_run(
        "long-static-frame",
        &input_of([10, 10, 20], 3),
        &["relaxation.engine=static"],
    );
    let s = summary(&res);
    assert!(
        s.frames < 3,
        "the run went on after the signal: {}",
        s.status
    );
    let reports = equilibria(&res);
    let last = reports.last().expect("the interrupted frame is reported");
    assert!(
        !last.converged,
        "the interrupted frame is reported unconverged"
    );
}

#[test]
fn usage_errors_are_clear() {
    let inp = tmp("in-usage.mcap");
    write_file(&inp, &input(1));
    let run = |args: &[&str]| {
        let o = Command::new(BIN).args(args).output().unwrap();
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let m = materials_dir().join("stiff-alumina.toml");
    let m = m.to_str().unwrap();
    let (code, err) = run(&[
        "--input",
        inp.to_str().unwrap(),
        "--material",
        m,
        "--set",
        "bond.strenght_pa=1",
        "--out",
        "/dev/null",
    ]);
    assert_eq!(code, Some(2));
    assert!(err.contains("strenght_pa"), "{err}");
    let (code, err) = run(&[
        "--input",
        inp.to_str().unwrap(),
        "--material",
        m,
        "--sweep",
        "bond.strength_pa=1e3,2e3",
        "--out",
        "x.mcap",
    ]);
    assert_eq!(code, Some(2));
    assert!(err.contains("--out-dir"), "{err}");
    let (code, err) = run(&[
        "--input",
        "/nonexistent.mcap",
        "--material",
        m,
        "--out",
        tmp("x.mcap").to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2));
    assert!(err.contains("nonexistent"), "{err}");
}

#[test]
fn stdout_output_is_a_readable_stream() {
    let inp = tmp("in-stdout.mcap");
    write_file(&inp, &input(2));
    let o = Command::new(BIN)
        .args(["--input", inp.to_str().unwrap(), "--material"])
        .arg(materials_dir().join("soft-gel.toml"))
        .args(["--out", "-", "--quiet"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let mut src = McapSource::from_reader(Box::new(std::io::Cursor::new(o.stdout)), "stdout");
    let mut msgs = Vec::new();
    while let Some(m) = src.next_message() {
        msgs.push(m.unwrap());
    }
    assert_eq!(summary(&msgs).status, "complete");
    let _ = std::io::stdout().flush();
}
