//! `-` targets: an MCAP stream on this process's stdout / stdin, exercised
//! through a child process (this test binary run again, selected by an
//! environment variable).

mod common;

use std::io::{Read, Write};
use std::process::{Command, Stdio};

use common::*;
use protocol::transport::McapSource;
use protocol::*;

const CHILD_ENV: &str = "PROTOCOL_STDIO_CHILD";
const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// In the child: write the fixture to `-`, or read `-` and report on stderr.
#[test]
fn child_stdio() {
    let Ok(role) = std::env::var(CHILD_ENV) else {
        return;
    };
    if role == "write" {
        let mut sink = open_sink("-").unwrap();
        write_all(&mut sink, &recording(3, 7));
    } else {
        let mut source = open_source("-").unwrap();
        let got = read_all(&mut source);
        let ok = got == recording(3, 7);
        eprintln!("CHILD READ {} {ok}", got.len());
    }
}

fn child(role: &str) -> Command {
    let mut c = Command::new(std::env::current_exe().unwrap());
    c.args(["--exact", "child_stdio", "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, role);
    c
}

#[test]
fn stream_on_stdout_reads_back() {
    let out = child("write")
        .stdin(Stdio::null())
        .stderr(Stdio::inherit())
        .output()
        .unwrap();
    assert!(out.status.success());
    // libtest prints its own lines around the test; the stream starts at the magic.
    let start = out
        .stdout
        .windows(MAGIC.len())
        .position(|w| w == MAGIC)
        .expect("an MCAP stream on stdout");
    let mut source = McapSource::from_reader(
        Box::new(std::io::Cursor::new(out.stdout[start..].to_vec())),
        "<child stdout>",
    );
    // libtest's closing lines after the end magic are ignored by the reader.
    assert_eq!(read_all(&mut source), recording(3, 7));
}

#[test]
fn stream_on_stdin_reads_back() {
    let mut c = child("read")
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let bytes = stream_bytes(&recording(3, 7));
    let mut stdin = c.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || stdin.write_all(&bytes));
    let mut err = String::new();
    c.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    feeder.join().unwrap().unwrap();
    assert!(c.wait().unwrap().success(), "{err}");
    let n = recording(3, 7).len();
    assert!(err.contains(&format!("CHILD READ {n} true")), "{err}");
}
