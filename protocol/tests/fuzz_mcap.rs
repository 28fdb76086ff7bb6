//! Fuzz target: the MCAP record stream reader (`McapSource`).
//! Seeds: real recordings of the binaries committed under
//! `tests/corpus/` (producer file and stream, consumer file; see its
//! README) and recordings of this crate's writer (file with per-message
//! chunks, one big chunk, uncompressed stream). Each case mutates them
//! (see `support/fuzz.rs`) and reads the result to its end.
//!
//! Property: no panic; no case slower than `CASE_LIMIT`; the reader ends
//! (at most one message per input byte); every error is a `ProtocolError`
//! whose message names the recording; after an error the source ends.
//!
//! Default 50 000 cases (CI: ~8 s on a 2-vCPU machine); the long job:
//! `FUZZ_CASES=1000000 nice -n 19 cargo test --release -p protocol --test fuzz_mcap`
//! (figures in `protocol/README.md`, "Robustness").

mod common;
#[path = "support/fuzz.rs"]
mod fuzz;

use std::io::Cursor;
use std::path::PathBuf;

use common::*;
use protocol::transport::{Chunking, McapSink, McapSource};
use protocol::*;

const NAME: &str = "<fuzz input>";
const DEFAULT_CASES: u64 = 50_000;

/// The committed recordings of the real binaries.
pub fn corpus() -> Vec<(String, Vec<u8>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    let mut out: Vec<(String, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read(&p).unwrap())
        })
        .collect();
    out.sort();
    assert!(out.len() >= 3, "corpus in {} is missing", dir.display());
    out
}

fn written_seeds() -> Vec<Vec<u8>> {
    let msgs = recording(3, 12);
    let file = |chunking: Chunking, name: &str| {
        let path = temp_path(name);
        let mut sink = McapSink::create_file_with(&path, chunking).unwrap();
        write_all(&mut sink, &msgs);
        drop(sink);
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).ok();
        bytes
    };
    vec![
        file(Chunking::by_size(1), "fuzz-seed-small-chunks.mcap"),
        file(Chunking::by_size(1 << 20), "fuzz-seed-one-chunk.mcap"),
        stream_bytes(&msgs),
    ]
}

fn read(bytes: &[u8]) -> (Vec<Message>, Option<ProtocolError>) {
    let mut src = McapSource::from_reader(Box::new(Cursor::new(bytes.to_vec())), NAME);
    let mut msgs = Vec::new();
    while let Some(m) = src.next_message() {
        match m {
            Ok(m) => {
                msgs.push(m);
                assert!(msgs.len() <= bytes.len(), "more messages than bytes");
            }
            Err(e) => {
                assert!(
                    src.next_message().is_none(),
                    "the source ends after an error"
                );
                return (msgs, Some(e));
            }
        }
    }
    (msgs, None)
}

/// The committed corpus reads whole: it stays a corpus of valid
/// recordings (regenerate it as its README says after a format change).
#[test]
fn corpus_recordings_read_whole() {
    for (name, bytes) in corpus() {
        let (msgs, err) = read(&bytes);
        assert!(err.is_none(), "{name}: {}", err.unwrap());
        assert!(
            matches!(msgs.first(), Some(Message::Header(_))),
            "{name} starts with a header"
        );
        assert!(msgs.len() >= 5, "{name}: {} messages", msgs.len());
    }
}

#[test]
fn fuzz_mcap_record_stream() {
    let mut seeds: Vec<Vec<u8>> = corpus().into_iter().map(|(_, b)| b).collect();
    seeds.extend(written_seeds());
    let dictionary: &[&[u8]] = &[
        b"\x89MCAP0\r\n",
        &[0x06, 0, 0, 0, 0, 0, 0, 0, 0],
        &[0x0f, 0, 0, 0, 0, 0, 0, 0, 0],
        b"zstd",
        b"lz4",
        b"/pnm/forces",
        b"bincode2",
        b"json",
    ];
    let mut with_messages = 0u64;
    let report = fuzz::run(
        "mcap",
        DEFAULT_CASES,
        |rng| fuzz::mutate(rng, &seeds, dictionary),
        |input| {
            let (msgs, err) = read(input);
            with_messages += u64::from(!msgs.is_empty());
            if let Some(e) = err {
                let text = e.to_string();
                assert!(
                    text.contains(NAME),
                    "error does not name the recording: {text}"
                );
            }
        },
        |input| input.clone(),
    );
    // (Not for a rerun of a few cases.) Most damage is past the first messages, which still read.
    assert!(
        report.cases < 1000 || with_messages * 4 >= report.cases,
        "only {with_messages} of {} mutated recordings gave a message",
        report.cases
    );
}
