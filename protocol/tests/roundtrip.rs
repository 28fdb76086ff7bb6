//! The same message sequence through every transport reads back identically.

mod common;

use std::io::Cursor;

use common::*;
use protocol::transport::{McapSink, McapSource, channel};
use protocol::*;

#[test]
fn file_round_trip_is_identical() {
    let msgs = recording(10, 50);
    let path = temp_path("roundtrip.mcap");
    let mut sink = McapSink::create_file(&path).unwrap();
    write_all(&mut sink, &msgs);
    let mut source = McapSource::open_file(&path).unwrap();
    assert_eq!(read_all(&mut source), msgs);
    std::fs::remove_file(path).ok();
}

#[test]
fn file_with_many_chunks_round_trips() {
    let msgs = recording(40, 300);
    let path = temp_path("roundtrip-chunks.mcap");
    let mut sink = McapSink::create_file_with_chunk_size(&path, 16 * 1024).unwrap();
    write_all(&mut sink, &msgs);
    let summary = mcap::Summary::read(&std::fs::read(&path).unwrap())
        .unwrap()
        .expect("a file has a summary");
    assert!(
        summary.chunk_indexes.len() > 5,
        "{} chunks",
        summary.chunk_indexes.len()
    );
    let mut source = McapSource::open_file(&path).unwrap();
    assert_eq!(read_all(&mut source), msgs);
    std::fs::remove_file(path).ok();
}

#[test]
fn stream_round_trip_is_identical() {
    let msgs = recording(10, 50);
    let bytes = stream_bytes(&msgs);
    let mut source = McapSource::from_reader(Box::new(Cursor::new(bytes)), "<vec>");
    assert_eq!(read_all(&mut source), msgs);
}

#[test]
fn stream_through_an_os_pipe_round_trips() {
    let msgs = recording(10, 50);
    let (r, w) = std::io::pipe().unwrap();
    let to_write = msgs.clone();
    let writer = std::thread::spawn(move || {
        let mut sink = McapSink::stream(Box::new(w), "<pipe>").unwrap();
        write_all(&mut sink, &to_write);
    });
    let mut source = McapSource::from_reader(Box::new(r), "<pipe>");
    assert_eq!(read_all(&mut source), msgs);
    writer.join().unwrap();
}

#[test]
fn channel_round_trip_is_identical() {
    let msgs = recording(10, 50);
    let (mut sink, mut source) = channel(4);
    let to_write = msgs.clone();
    let writer = std::thread::spawn(move || write_all(&mut sink, &to_write));
    assert_eq!(read_all(&mut source), msgs);
    writer.join().unwrap();
}

#[test]
fn open_sink_and_open_source_use_files_for_paths() {
    let msgs = recording(3, 10);
    let path = temp_path("open.mcap");
    let target = path.to_str().unwrap();
    let mut sink = open_sink(target).unwrap();
    write_all(&mut sink, &msgs);
    drop(sink);
    let mut source = open_source(target).unwrap();
    assert_eq!(read_all(&mut source), msgs);
    std::fs::remove_file(path).ok();
}

#[test]
fn codecs_round_trip_every_message_both_ways() {
    for m in recording(5, 20) {
        let topic = m.topic();
        assert_eq!(
            codec::decode(topic, &codec::encode(&m).unwrap()).unwrap(),
            m
        );
        assert_eq!(
            codec::json::decode(topic, &codec::json::encode(&m).unwrap()).unwrap(),
            m
        );
        assert_eq!(
            codec::bincode::decode(topic, &codec::bincode::encode(&m).unwrap()).unwrap(),
            m
        );
        let expected = match topic {
            topics::FORCES | topics::CONTACT_FORCES | topics::THROAT_GEOMETRY | topics::THROATS => {
                Codec::Bincode
            }
            _ => Codec::Json,
        };
        assert_eq!(m.codec(), expected, "{topic}");
        assert_eq!(Codec::of_topic(topic), Some(expected), "{topic}");
    }
}
