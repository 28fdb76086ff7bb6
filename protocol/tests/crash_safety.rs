//! A file a killed writer leaves is readable up to its last frame (at the
//! library level; the binaries' `output_safety.rs` tests
//! kill real runs with SIGKILL).
//!
//! "Killed" here is `std::mem::forget` of the sink: no destructor runs, not
//! even the flush of its buffer, which is all a SIGKILL adds to what the
//! process had written.

mod common;

use common::*;
use protocol::output::partial_path;
use protocol::transport::{Chunking, McapSink, McapSource};
use protocol::*;

fn read_file(path: &std::path::Path) -> (Vec<Message>, Option<ProtocolError>) {
    let mut source = McapSource::open_file(path).unwrap();
    read_until_error(&mut source)
}

/// With the default chunking every message written before a
/// checkpoint reads back from the temporary file at any moment, and the
/// error after them says the file was cut short by a killed run.
#[test]
fn every_checkpointed_message_survives_a_kill() {
    let msgs = recording(12, 300);
    let path = temp_path("crash-per-frame.mcap");
    let partial = partial_path(&path).unwrap();
    let mut sink = McapSink::create_file(&path).unwrap();
    for (i, m) in msgs.iter().enumerate() {
        sink.write(m).unwrap();
        sink.checkpoint().unwrap();
        // What a SIGKILL right now would leave.
        let (got, err) = read_file(&partial);
        assert_eq!(got[..], msgs[..=i], "after message {i}");
        match err {
            Some(ProtocolError::Truncated { after, reason, .. }) => {
                assert_eq!(after, i as u64 + 1);
                assert!(reason.contains("killed"), "{reason}");
            }
            other => panic!("after message {i}: {other:?}"),
        }
    }
    std::mem::forget(sink);
    assert!(!path.exists(), "renamed into place only when finished");
    let (got, err) = read_file(&partial);
    assert_eq!(got, msgs);
    assert!(
        matches!(err, Some(ProtocolError::Truncated { .. })),
        "{err:?}"
    );
    let text = err.unwrap().to_string();
    assert!(
        text.contains(&partial.display().to_string()) && text.contains("messages before the cut"),
        "{text}"
    );
    std::fs::remove_file(&partial).ok();
}

/// The other way: chunks closed by size only keep small frames in
/// one open chunk, which a kill loses whole. This is why the default
/// closes a chunk at every frame.
#[test]
fn size_only_chunks_lose_the_open_chunk() {
    let msgs = recording(12, 300);
    let path = temp_path("crash-by-size.mcap");
    let partial = partial_path(&path).unwrap();
    let mut sink = McapSink::create_file_with(&path, Chunking::by_size(1 << 20)).unwrap();
    for m in &msgs {
        sink.write(m).unwrap();
        sink.checkpoint().unwrap();
    }
    std::mem::forget(sink);
    let bytes = std::fs::read(&partial).unwrap();
    std::fs::remove_file(&partial).ok();
    let mut source = McapSource::from_reader(Box::new(std::io::Cursor::new(bytes)), "<cut>");
    let (got, err) = read_until_error(&mut source);
    assert!(
        got.len() < msgs.len() / 2,
        "{} of {}",
        got.len(),
        msgs.len()
    );
    assert!(err.is_some());
}

/// Chunk boundaries depend on the messages only, so the default
/// chunking keeps outputs byte-identical from run to run, and a finished
/// file reads back whole.
#[test]
fn per_frame_chunking_is_deterministic() {
    let msgs = recording(8, 200);
    let write = |name: &str| {
        let path = temp_path(name);
        let mut sink = McapSink::create_file(&path).unwrap();
        for m in &msgs {
            sink.write(m).unwrap();
            sink.checkpoint().unwrap();
        }
        sink.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(read_all(&mut McapSource::open_file(&path).unwrap()), msgs);
        std::fs::remove_file(&path).ok();
        bytes
    };
    assert_eq!(write("crash-det-a.mcap"), write("crash-det-b.mcap"));
}

/// The command-line spelling of a chunking (`--chunks`).
#[test]
fn chunking_values() {
    assert_eq!(Chunking::parse("frame"), Ok(Chunking::PER_FRAME));
    assert_eq!(Chunking::default(), Chunking::PER_FRAME);
    assert_eq!(Chunking::parse("4MiB"), Ok(Chunking::by_size(4 << 20)));
    assert_eq!(Chunking::parse("256KiB"), Ok(Chunking::by_size(256 << 10)));
    assert_eq!(Chunking::parse("65536"), Ok(Chunking::by_size(65536)));
    for bad in [
        "0",
        "",
        "x",
        "-1",
        "1GiB",
        "300MiB",
        "1.5MiB",
        "18446744073709551615MiB",
    ] {
        let err = Chunking::parse(bad).unwrap_err().to_string();
        assert!(
            err.contains("frame") && err.contains("256 MiB"),
            "{bad}: {err}"
        );
    }
}
