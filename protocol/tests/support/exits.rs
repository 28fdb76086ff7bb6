//! Checks shared by the binaries' output-safety tests (included with
//! `#[path]` by `protocol/tests/output.rs` and each binary's
//! `tests/output_safety.rs`, so that one crate holds them).
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// An empty scratch directory `CARGO_TARGET_TMPDIR/<group>/<name>`.
pub fn scratch(tmp: &str, group: &str, name: &str) -> PathBuf {
    let d = PathBuf::from(tmp).join(group).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `bin` with `args` in `cwd`, stdin closed.
pub fn run_in(bin: &str, args: &[&str], cwd: &Path) -> Output {
    Command::new(bin)
        .args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

/// Runs `script` with `sh -c`, `bin` as `$0` and `rest` as `$1…`.
pub fn sh_in(bin: &str, rest: &[&str], script: &str, cwd: &Path) -> Output {
    Command::new("sh")
        .args(["-c", script, bin])
        .args(rest)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .output()
        .unwrap()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// An error exit with `code` whose message contains every needle; never
/// a panic.
pub fn fails(o: &Output, code: i32, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "missing {n:?} in: {err}");
    }
}

/// Names in `d` that look like temporary outputs.
pub fn partials(d: &Path) -> Vec<String> {
    std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".partial-"))
        .collect()
}

/// Sends `signal` (`"-KILL"`, `"-TERM"`, …) to `pid` with kill(1).
pub fn kill(signal: &str, pid: u32) {
    let status = Command::new("kill")
        .args([signal, &pid.to_string()])
        .status()
        .unwrap();
    assert!(status.success(), "kill {signal} {pid}");
}

/// Every message that reads back from `path` and the error that ended
/// the reading, if any (a missing file reads as nothing).
pub fn read_back(path: &Path) -> (Vec<protocol::Message>, Option<protocol::ProtocolError>) {
    use protocol::MessageSource;
    let Ok(mut source) = protocol::transport::McapSource::open_file(path) else {
        return (Vec::new(), None);
    };
    let mut msgs = Vec::new();
    while let Some(m) = source.next_message() {
        match m {
            Ok(m) => msgs.push(m),
            Err(e) => return (msgs, Some(e)),
        }
    }
    (msgs, None)
}

/// Waits (up to `limit`) until `count` of the messages readable from
/// `path` reach `n`; panics naming `what` after that.
pub fn wait_for_messages(
    path: &Path,
    n: usize,
    count: impl Fn(&[protocol::Message]) -> usize,
    limit: std::time::Duration,
    what: &str,
) {
    let t0 = std::time::Instant::now();
    while count(&read_back(path).0) < n {
        assert!(
            t0.elapsed() < limit,
            "fewer than {n} {what} after {limit:?}"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}
