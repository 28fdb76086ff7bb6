//! SIGTERM/SIGINT stop a writer in order: the loop sees the flag, finishes
//! its sink, exits 128 + signal, and the recording is complete.
//!
//! The writer is this test binary run again as a child (selected by an
//! environment variable), so a real signal hits a real process.

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::*;
use protocol::transport::{McapSink, McapSource};
use protocol::*;

const CHILD_ENV: &str = "PROTOCOL_INTERRUPT_CHILD";

/// In the child: write messages until a signal asks to stop, then finish.
#[test]
fn child_writer() {
    let Some(spec) = std::env::var_os(CHILD_ENV) else {
        return; // Only does something when run as the child.
    };
    let spec = spec.into_string().unwrap();
    let (kind, path) = spec.split_once(':').unwrap();
    interrupt::install().unwrap();
    let mut sink: Box<dyn MessageSink> = match kind {
        "file" => Box::new(McapSink::create_file(path.as_ref()).unwrap()),
        _ => Box::new(
            McapSink::stream(Box::new(std::fs::File::create(path).unwrap()), path).unwrap(),
        ),
    };
    let mut d = Doubles::new(1);
    sink.write(&Message::Header(header(20))).unwrap();
    let mut seq = 0;
    while !interrupt::requested() {
        sink.write(&Message::Forces(force_frame(seq, 20, &mut d)))
            .unwrap();
        if seq == 3 {
            // Tell the parent there is something to interrupt.
            eprintln!("READY");
        }
        seq += 1;
        std::thread::sleep(Duration::from_millis(2));
    }
    sink.finish().unwrap();
    std::process::exit(interrupt::exit_code());
}

fn interrupt_child(kind: &str, signal: &str, expected_code: i32) {
    let path = temp_path(&format!("interrupted-{kind}-{signal}.mcap"));
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "child_writer", "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, format!("{kind}:{}", path.display()))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    assert!(
        lines.any(|l| l.is_ok_and(|l| l.contains("READY"))),
        "child never got going"
    );
    let pid = child.id().to_string();
    let status = Command::new("kill").args([signal, &pid]).status().unwrap();
    assert!(status.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(expected_code), "{kind} {signal}");

    let mut source = McapSource::open_file(&path).unwrap();
    let msgs = read_all(&mut source);
    assert!(msgs.len() > 4, "{} messages", msgs.len());
    assert!(matches!(msgs[0], Message::Header(_)));
    for (i, m) in msgs[1..].iter().enumerate() {
        assert!(matches!(m, Message::Forces(f) if f.seq == i as u64));
    }
    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("finished: has a summary");
    assert_eq!(summary.stats.unwrap().message_count, msgs.len() as u64);
    std::fs::remove_file(path).ok();
}

#[test]
fn sigterm_finishes_a_file() {
    interrupt_child("file", "-TERM", 143);
}

#[test]
fn sigint_finishes_a_stream() {
    interrupt_child("stream", "-INT", 130);
}

#[test]
fn flag_is_clear_until_a_signal() {
    interrupt::install().unwrap();
    interrupt::install().unwrap();
    if std::env::var_os(CHILD_ENV).is_none() {
        assert!(!interrupt::requested());
        assert_eq!(interrupt::signal(), None);
        assert_eq!(interrupt::exit_code(), 1);
    }
}
