//! External conformance: the official Python `mcap` reader reads a file and
//! a captured stream written by this crate, sees every topic with the right
//! count, and parses every JSON message with `json.loads`.
//!
//! Python: `$MCAP_PYTHON`, else `<workspace>/.venv/bin/python`, which
//! `scripts/test-setup` creates with the `mcap` package (the README's
//! test command runs it first). Without it the test fails
//! naming that script; it never passes without checking.

mod common;

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

use common::*;
use protocol::transport::McapSink;
use protocol::*;

fn python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("MCAP_PYTHON") {
        return Some(PathBuf::from(p));
    }
    let venv = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python");
    venv.exists().then_some(venv)
}

fn python_has_mcap(py: &PathBuf) -> bool {
    Command::new(py)
        .args(["-c", "import mcap.reader"])
        .output()
        .is_ok_and(|o| o.status.success())
}

fn run(py: &PathBuf, args: &[&str], stdin: Option<&[u8]>) -> Vec<serde_json::Value> {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/python_mcap_reader.py");
    let mut child = Command::new(py)
        .arg(script)
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start python");
    let input = stdin.unwrap_or_default().to_vec();
    let mut pipe = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || pipe.write_all(&input));
    let out = child.wait_with_output().unwrap();
    feeder.join().unwrap().unwrap();
    assert!(
        out.status.success(),
        "python mcap reader failed on {args:?}:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn expected_counts(msgs: &[Message]) -> BTreeMap<String, u64> {
    let mut counts = BTreeMap::new();
    for m in msgs {
        *counts.entry(m.topic().to_string()).or_insert(0) += 1;
    }
    counts
}

fn check(report: &serde_json::Value, msgs: &[Message], seekable: bool) {
    let counts: BTreeMap<String, u64> = serde_json::from_value(report["counts"].clone()).unwrap();
    assert_eq!(counts, expected_counts(msgs), "{report}");
    for m in msgs {
        let t = protocol::schema::for_topic(m.topic()).unwrap();
        assert_eq!(
            report["schemas"][m.topic()],
            serde_json::json!([t.name, t.encoding()])
        );
        assert_eq!(report["message_encodings"][m.topic()], t.message_encoding());
    }
    if seekable {
        assert_eq!(report["summary_count"], msgs.len(), "{report}");
    }
}

/// The official Python reader reads a file and a captured stream
/// (as a file and from a pipe) with every topic, schema and count; a
/// missing reader fails this test instead of skipping it.
#[test]
fn official_python_reader_reads_files_and_streams() {
    let Some(py) = python().filter(python_has_mcap) else {
        panic!(
            "prerequisite missing: no Python with the `mcap` package ($MCAP_PYTHON unset or \
             without it, and no <workspace>/.venv/bin/python that imports mcap.reader); \
             run `scripts/test-setup` (creates .venv and pip-installs mcap), then the tests again"
        );
    };
    let msgs = recording(2 * common::K + 1, 40);

    let file = temp_path("conformance.mcap");
    let mut sink = McapSink::create_file(&file).unwrap();
    write_all(&mut sink, &msgs);
    drop(sink);
    let stream = stream_bytes(&msgs);
    let captured = temp_path("conformance-stream.mcap");
    std::fs::write(&captured, &stream).unwrap();

    let reports = run(
        &py,
        &[file.to_str().unwrap(), captured.to_str().unwrap(), "-"],
        Some(&stream),
    );
    assert_eq!(reports.len(), 3);
    check(&reports[0], &msgs, true);
    check(&reports[1], &msgs, true);
    // The stream read from a pipe, as a non-seekable stream.
    check(&reports[2], &msgs, false);
    std::fs::remove_file(file).ok();
    std::fs::remove_file(captured).ok();
}

/// The set-up script the failure message names exists and is
/// executable (the README's test command runs it before `cargo test`).
#[test]
fn the_setup_script_named_by_the_failure_exists() {
    use std::os::unix::fs::PermissionsExt;
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scripts/test-setup");
    let mode = std::fs::metadata(&script)
        .unwrap_or_else(|e| panic!("{}: {e}", script.display()))
        .permissions()
        .mode();
    assert!(mode & 0o111 != 0, "{} is not executable", script.display());
    let text = std::fs::read_to_string(&script).unwrap();
    assert!(text.contains("python3 -m venv") && text.contains("mcap"));
}
