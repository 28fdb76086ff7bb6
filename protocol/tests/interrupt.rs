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

const MODE_ENV: &str = "PROTOCOL_INTERRUPT_MODE";

/// In the child: repeated signals during a write and the finish, and a
/// FIFO opened without a partner, selected by `MODE_ENV` = `MODE:PATH`.
#[test]
fn child_mode() {
    let Some(spec) = std::env::var_os(MODE_ENV) else {
        return; // Only does something when run as the child.
    };
    let spec = spec.into_string().unwrap();
    let (mode, path) = spec.split_once(':').unwrap();
    let path = std::path::Path::new(path);
    interrupt::install().unwrap();
    match mode {
        // Sees the signal, then takes a second to finish its file.
        "slow-finish" => {
            let mut sink = McapSink::create_file(path).unwrap();
            let mut d = Doubles::new(2);
            sink.write(&Message::Header(header(20))).unwrap();
            let mut seq = 0;
            while !interrupt::requested() {
                sink.write(&Message::Forces(force_frame(seq, 20, &mut d)))
                    .unwrap();
                sink.checkpoint().unwrap();
                if seq == 3 {
                    eprintln!("READY");
                }
                seq += 1;
                std::thread::sleep(Duration::from_millis(2));
            }
            eprintln!("STOPPING");
            std::thread::sleep(Duration::from_millis(1000));
            sink.finish().unwrap();
            std::process::exit(interrupt::exit_code());
        }
        // Never looks at the flag.
        "never-polls" => {
            eprintln!("READY");
            std::thread::sleep(Duration::from_secs(30));
            std::process::exit(0);
        }
        "fifo-read" | "fifo-write" => {
            eprintln!("READY");
            let err = if mode == "fifo-read" {
                McapSource::open_file(path).err().map(|e| e.to_string())
            } else {
                McapSink::create_file(path).err().map(|e| e.to_string())
            };
            eprintln!("ERR {}", err.as_deref().unwrap_or("none: it opened"));
            std::process::exit(interrupt::exit_code());
        }
        other => panic!("unknown mode {other}"),
    }
}

/// Starts this test binary as the child in `mode`, waits for its READY.
fn spawn_mode(mode: &str, path: &std::path::Path) -> (std::process::Child, ChildLines) {
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "child_mode", "--nocapture", "--test-threads=1"])
        .env(MODE_ENV, format!("{mode}:{}", path.display()))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = ChildLines::new(child.stderr.take().unwrap());
    lines.wait_for("READY");
    (child, lines)
}

/// The child's stderr, read on a thread so that waits can time out.
struct ChildLines {
    rx: std::sync::mpsc::Receiver<String>,
    seen: Vec<String>,
}

impl ChildLines {
    fn new(stderr: std::process::ChildStderr) -> Self {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for l in BufReader::new(stderr).lines().map_while(Result::ok) {
                if tx.send(l).is_err() {
                    break;
                }
            }
        });
        Self {
            rx,
            seen: Vec::new(),
        }
    }

    fn wait_for(&mut self, needle: &str) {
        let t0 = std::time::Instant::now();
        while !self.seen.iter().any(|l| l.contains(needle)) {
            let left = Duration::from_secs(20).saturating_sub(t0.elapsed());
            match self.rx.recv_timeout(left) {
                Ok(l) => self.seen.push(l),
                Err(_) => panic!("no {needle:?} from the child; it wrote {:?}", self.seen),
            }
        }
    }

    /// Everything the child wrote, up to its exit.
    fn rest(mut self) -> String {
        self.seen.extend(self.rx.iter());
        self.seen.join("\n")
    }
}

fn signal(sig: &str, child: &std::process::Child) {
    let pid = child.id().to_string();
    assert!(
        Command::new("kill")
            .args([sig, &pid])
            .status()
            .unwrap()
            .success()
    );
}

/// Exit status within `limit`, or a panic (the child is killed).
fn wait_within(child: &mut std::process::Child, limit: Duration) -> Option<i32> {
    let t0 = std::time::Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status.code();
        }
        if t0.elapsed() > limit {
            child.kill().ok();
            panic!("the child did not exit within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn assert_complete(path: &std::path::Path) {
    let msgs = read_all(&mut McapSource::open_file(path).unwrap());
    assert!(msgs.len() > 4, "{} messages", msgs.len());
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("finished: has a summary");
    assert_eq!(summary.stats.unwrap().message_count, msgs.len() as u64);
}

/// Two SIGTERMs at once (what `timeout` sends: to the child and to
/// its process group) still finish the file: exit 143, complete recording.
#[test]
fn two_signals_at_once_still_finish_the_file() {
    let path = temp_path("interrupt-two-signals.mcap");
    let (mut child, _lines) = spawn_mode("slow-finish", &path);
    signal("-TERM", &child);
    signal("-TERM", &child);
    assert_eq!(wait_within(&mut child, Duration::from_secs(10)), Some(143));
    assert_complete(&path);
    std::fs::remove_file(path).ok();
}

/// Signals that arrive while the file is being finished are
/// ignored, with a note; the file is finished and the exit is that of the
/// first signal.
#[test]
fn signals_during_the_finish_are_ignored() {
    let path = temp_path("interrupt-during-finish.mcap");
    let (mut child, mut lines) = spawn_mode("slow-finish", &path);
    signal("-INT", &child);
    lines.wait_for("STOPPING");
    for _ in 0..4 {
        signal("-TERM", &child);
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(wait_within(&mut child, Duration::from_secs(10)), Some(130));
    assert!(lines.rest().contains("already stopping"));
    assert_complete(&path);
    std::fs::remove_file(path).ok();
}

/// Code that never looks at the flag survives two signals and
/// ends at once on the third, saying why.
#[test]
fn a_third_signal_ends_code_that_never_polls() {
    let (mut child, lines) = spawn_mode("never-polls", &temp_path("unused"));
    // Two signals pending before the child's handler runs count as one
    // (the kernel keeps one pending bit): on a loaded machine the gap
    // lets each be delivered on its own.
    signal("-INT", &child);
    std::thread::sleep(Duration::from_millis(300));
    signal("-INT", &child);
    std::thread::sleep(Duration::from_millis(300));
    assert!(child.try_wait().unwrap().is_none(), "two signals ended it");
    signal("-INT", &child);
    assert_eq!(wait_within(&mut child, Duration::from_secs(5)), Some(130));
    assert!(lines.rest().contains("terminating at once"));
}

/// Opening a FIFO that nobody opens from the other end, for
/// reading (a recording) or writing (an output), ends on SIGTERM with an
/// error saying so, instead of waiting forever.
#[test]
fn a_fifo_open_without_partner_is_interruptible() {
    for (mode, partner) in [("fifo-read", "writer"), ("fifo-write", "reader")] {
        let fifo = temp_path(&format!("interrupt-{mode}.fifo"));
        std::fs::remove_file(&fifo).ok();
        assert!(
            Command::new("mkfifo")
                .arg(&fifo)
                .status()
                .unwrap()
                .success()
        );
        let (mut child, lines) = spawn_mode(mode, &fifo);
        std::thread::sleep(Duration::from_millis(200));
        signal("-TERM", &child);
        assert_eq!(
            wait_within(&mut child, Duration::from_secs(5)),
            Some(143),
            "{mode}"
        );
        let text = lines.rest();
        assert!(
            text.contains(&format!("ERR {}", fifo.display()))
                && text.contains(&format!("waiting for a {partner}")),
            "{mode}: {text}"
        );
        std::fs::remove_file(&fifo).ok();
    }
}
