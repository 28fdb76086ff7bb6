//! Damaged, foreign or interrupted recordings: every complete message is
//! delivered, then one clear error that names what it can; never a panic.

mod common;

use std::collections::BTreeMap;
use std::io::{Cursor, Write};

use common::*;
use protocol::schema;
use protocol::transport::mcap::VERSION_METADATA_KEY;
use protocol::transport::{McapSink, McapSource};
use protocol::*;

fn read_bytes(bytes: Vec<u8>) -> (Vec<Message>, Option<ProtocolError>) {
    let mut source = McapSource::from_reader(Box::new(Cursor::new(bytes)), "<test>");
    read_until_error(&mut source)
}

fn assert_truncated_after(err: Option<ProtocolError>, n: usize, context: &str) {
    match err {
        Some(ProtocolError::Truncated { after, .. }) if after == n as u64 => {}
        other => panic!("{context}: expected Truncated after {n}, got {other:?}"),
    }
}

/// Byte length of a stream after each message (and after finish): where a
/// cut loses which messages.
fn stream_with_ends(msgs: &[Message]) -> (Vec<u8>, Vec<usize>) {
    let buf = SharedBuf::default();
    let mut sink = McapSink::stream(Box::new(buf.clone()), "<test>").unwrap();
    let mut ends = Vec::new();
    for m in msgs {
        sink.write(m).unwrap();
        ends.push(buf.bytes().len());
    }
    sink.finish().unwrap();
    drop(sink);
    (buf.bytes(), ends)
}

#[test]
fn truncated_stream_yields_every_complete_message_then_truncated() {
    let msgs = recording(6, 8);
    let (bytes, ends) = stream_with_ends(&msgs);
    // Every third byte, plus the exact ends of messages (record boundaries).
    let cuts = (0..bytes.len()).step_by(3).chain(ends.iter().copied());
    for cut in cuts {
        let (got, err) = read_bytes(bytes[..cut].to_vec());
        // Everything flushed before the cut arrives; at most the message
        // being written is lost.
        let flushed = ends.iter().filter(|&&e| e <= cut).count();
        assert!(
            got.len() == flushed || got.len() == flushed + 1,
            "cut {cut}: {} messages, {flushed} flushed",
            got.len()
        );
        assert_eq!(got[..], msgs[..got.len()], "cut {cut}");
        assert_truncated_after(err, got.len(), &format!("cut {cut}"));
    }
    // The error says so in words.
    let (_, err) = read_bytes(bytes[..ends[3] + 5].to_vec());
    let text = err.unwrap().to_string();
    assert!(text.contains("truncated after message 4"), "{text}");
    // Uncut: everything, no error.
    let (got, err) = read_bytes(bytes);
    assert_eq!(got, msgs);
    assert!(err.is_none(), "{err:?}");
}

#[test]
fn truncated_file_yields_every_message_of_complete_chunks() {
    let msgs = recording(30, 200);
    let path = temp_path("truncated.mcap");
    let mut sink = McapSink::create_file_with_chunk_size(&path, 8 * 1024).unwrap();
    write_all(&mut sink, &msgs);
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).ok();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let mut chunks = summary.chunk_indexes.clone();
    chunks.sort_by_key(|c| c.chunk_start_offset);
    assert!(chunks.len() >= 4, "{} chunks", chunks.len());
    let mut before = 0;
    for c in &chunks {
        // Cut in the middle of this chunk: the chunks before it survive.
        let cut = (c.chunk_start_offset + c.chunk_length / 2) as usize;
        let (got, err) = read_bytes(bytes[..cut].to_vec());
        assert_eq!(got.len(), before, "cut {cut}");
        assert_eq!(got[..], msgs[..before]);
        assert_truncated_after(err, before, &format!("cut {cut}"));
        before += summary.stream_chunk(&bytes, c).unwrap().count();
    }
    assert_eq!(before, msgs.len());
    // Cut in the summary: every message, then the truncation.
    let footer = mcap::read::footer(&bytes).unwrap();
    let cut = footer.summary_start as usize + 10;
    let (got, err) = read_bytes(bytes[..cut].to_vec());
    assert_eq!(got, msgs);
    assert_truncated_after(err, msgs.len(), "cut in summary");
}

#[test]
fn wrong_magic_is_refused() {
    let mut bytes = stream_bytes(&recording(1, 2));
    bytes[1] ^= 0xff;
    let (got, err) = read_bytes(bytes);
    assert!(got.is_empty());
    match err {
        Some(e @ ProtocolError::BadMcap { .. }) => {
            assert!(e.to_string().contains("magic"), "{e}");
            assert!(e.to_string().contains("<test>"), "{e}");
        }
        other => panic!("expected BadMcap, got {other:?}"),
    }
    // Not MCAP at all.
    let (got, err) = read_bytes(b"{\"not\": \"an mcap file at all\"}".to_vec());
    assert!(got.is_empty());
    assert!(
        matches!(err, Some(ProtocolError::BadMcap { .. })),
        "{err:?}"
    );
}

#[test]
fn empty_input_is_truncated_after_zero() {
    let (got, err) = read_bytes(Vec::new());
    assert!(got.is_empty());
    assert_truncated_after(err, 0, "empty input");
}

/// One channel of a hand-made MCAP: what a foreign or future writer might send.
struct RawChannel {
    topic: &'static str,
    schema_name: &'static str,
    schema_encoding: &'static str,
    message_encoding: &'static str,
    version: Option<&'static str>,
}

impl RawChannel {
    /// Exactly what this build writes for `topic`.
    fn like_ours(topic: &'static str) -> Self {
        let s = schema::for_topic(topic).unwrap();
        Self {
            topic,
            schema_name: s.name,
            schema_encoding: s.encoding(),
            message_encoding: s.message_encoding(),
            version: Some("1.0"),
        }
    }
}

/// A message of a hand-made MCAP: index into its channel list, body bytes.
type RawMessage = (usize, Vec<u8>);

fn raw_mcap(channels: &[RawChannel], messages: &[RawMessage]) -> Vec<u8> {
    let mut out = Cursor::new(Vec::new());
    {
        let mut w = mcap::Writer::new(&mut out).unwrap();
        let ids: Vec<u16> = channels
            .iter()
            .map(|c| {
                let schema_id = if c.schema_name.is_empty() {
                    0
                } else {
                    w.add_schema(c.schema_name, c.schema_encoding, b"{}")
                        .unwrap()
                };
                let mut meta = BTreeMap::new();
                if let Some(v) = c.version {
                    meta.insert(VERSION_METADATA_KEY.to_string(), v.to_string());
                }
                w.add_channel(schema_id, c.topic, c.message_encoding, &meta)
                    .unwrap()
            })
            .collect();
        for (seq, (ch, data)) in messages.iter().enumerate() {
            let header = mcap::records::MessageHeader {
                channel_id: ids[*ch],
                sequence: seq as u32,
                log_time: seq as u64,
                publish_time: seq as u64,
            };
            w.write_to_known_channel(&header, data).unwrap();
        }
        w.finish().unwrap();
    }
    out.into_inner()
}

fn stats_bytes(seq: u64) -> Vec<u8> {
    codec::encode(&Message::Stats(stats(seq, &mut Doubles::new(seq)))).unwrap()
}

fn header_with_major(major: u16) -> Message {
    let mut h = header(4);
    h.protocol.major = major;
    Message::Header(h)
}

#[test]
fn unknown_major_version_in_header_is_refused() {
    let bytes = stream_bytes(&[
        header_with_major(2),
        Message::Stats(stats(0, &mut Doubles::new(0))),
    ]);
    let (got, err) = read_bytes(bytes);
    assert!(got.is_empty());
    match err {
        Some(ProtocolError::UnsupportedVersion {
            found: 2,
            supported: 1,
            ..
        }) => {}
        other => panic!("expected UnsupportedVersion, got {other:?}"),
    }
    // A future header whose other fields changed shape is still refused as
    // a version mismatch, not as garbage.
    let future = br#"{"protocol": {"major": 7, "minor": 0}, "lattice": "a string now"}"#;
    let bytes = raw_mcap(
        &[RawChannel::like_ours(topics::HEADER)],
        &[(0, future.to_vec())],
    );
    let (_, err) = read_bytes(bytes);
    assert!(
        matches!(
            err,
            Some(ProtocolError::UnsupportedVersion { found: 7, .. })
        ),
        "{err:?}"
    );
    // The same checks hold in the bare codecs.
    assert!(matches!(
        codec::decode(topics::HEADER, future),
        Err(ProtocolError::UnsupportedVersion { found: 7, .. })
    ));
    let v3 = codec::bincode::encode(&header_with_major(3)).unwrap();
    assert!(matches!(
        codec::bincode::decode(topics::HEADER, &v3),
        Err(ProtocolError::UnsupportedVersion { found: 3, .. })
    ));
}

#[test]
fn unknown_major_version_in_channel_metadata_is_refused() {
    let mut ch = RawChannel::like_ours(topics::STATS);
    ch.version = Some("2.3");
    let bytes = raw_mcap(&[ch], &[(0, stats_bytes(0))]);
    let (got, err) = read_bytes(bytes);
    assert!(got.is_empty());
    assert!(
        matches!(
            err,
            Some(ProtocolError::UnsupportedVersion { found: 2, .. })
        ),
        "{err:?}"
    );
}

#[test]
fn undecodable_message_names_topic_and_sequence() {
    let good_forces =
        codec::encode(&Message::Forces(force_frame(0, 3, &mut Doubles::new(1)))).unwrap();
    let channels = [
        RawChannel::like_ours(topics::STATS),
        RawChannel::like_ours(topics::FORCES),
    ];
    let cases: Vec<(Vec<RawMessage>, &str)> = vec![
        // Garbage bincode (a huge length prefix) on the bulk topic.
        (
            vec![
                (0, stats_bytes(0)),
                (1, good_forces.clone()),
                (1, vec![7, 255, 255, 255]),
            ],
            topics::FORCES,
        ),
        // A bincode frame with one byte too many.
        (
            vec![
                (0, stats_bytes(0)),
                (1, good_forces.clone()),
                (1, [good_forces.clone(), vec![0]].concat()),
            ],
            topics::FORCES,
        ),
        // Broken JSON on a JSON topic.
        (
            vec![
                (0, stats_bytes(0)),
                (1, good_forces.clone()),
                (0, b"{\"seq\": 1,".to_vec()),
            ],
            topics::STATS,
        ),
    ];
    for (messages, bad_topic) in cases {
        let (got, err) = read_bytes(raw_mcap(&channels, &messages));
        assert_eq!(got.len(), 2, "the good messages before the bad one arrive");
        match err {
            Some(
                ref e @ ProtocolError::Decode {
                    ref topic,
                    sequence,
                    ..
                },
            ) => {
                assert_eq!(topic, bad_topic);
                assert_eq!(sequence, 2);
                let text = e.to_string();
                assert!(
                    text.contains(bad_topic) && text.contains("message 2"),
                    "{text}"
                );
            }
            other => panic!("expected Decode, got {other:?}"),
        }
    }
}

#[test]
fn unexpected_schema_names_topic_and_sequence() {
    let variants: Vec<RawChannel> = vec![
        RawChannel {
            schema_name: "foxglove.Log",
            ..RawChannel::like_ours(topics::STATS)
        },
        RawChannel {
            schema_encoding: "protobuf",
            ..RawChannel::like_ours(topics::STATS)
        },
        RawChannel {
            message_encoding: "cbor",
            ..RawChannel::like_ours(topics::STATS)
        },
        // No schema at all.
        RawChannel {
            schema_name: "",
            ..RawChannel::like_ours(topics::STATS)
        },
        // The bulk schema on a JSON topic.
        RawChannel {
            schema_name: "pnm_dem.ForceFrame",
            ..RawChannel::like_ours(topics::STATS)
        },
    ];
    for ch in variants {
        let good = RawChannel::like_ours(topics::HEADER);
        let header = codec::encode(&Message::Header(header(2))).unwrap();
        let bytes = raw_mcap(&[good, ch], &[(0, header), (1, stats_bytes(0))]);
        let (got, err) = read_bytes(bytes);
        assert_eq!(got.len(), 1);
        match err {
            Some(
                ref e @ ProtocolError::UnexpectedSchema {
                    ref topic,
                    sequence,
                    ..
                },
            ) => {
                assert_eq!(topic, topics::STATS);
                assert_eq!(sequence, 1);
                assert!(e.to_string().contains("/pnm/stats"), "{e}");
            }
            other => panic!("expected UnexpectedSchema, got {other:?}"),
        }
    }
}

#[test]
fn messages_on_unknown_topics_are_skipped() {
    let other = RawChannel {
        topic: "/future/topic",
        schema_name: "pnm_dem.Future",
        schema_encoding: "jsonschema",
        message_encoding: "json",
        version: Some("1.4"),
    };
    let bytes = raw_mcap(
        &[RawChannel::like_ours(topics::STATS), other],
        &[
            (0, stats_bytes(0)),
            (1, b"{}".to_vec()),
            (0, stats_bytes(1)),
        ],
    );
    let (got, err) = read_bytes(bytes);
    assert!(err.is_none(), "{err:?}");
    assert_eq!(got.len(), 2);
}

#[test]
fn file_sink_dropped_without_finish_is_complete() {
    let msgs = recording(5, 30);
    let path = temp_path("dropped.mcap");
    {
        let mut sink = McapSink::create_file(&path).unwrap();
        for m in &msgs {
            sink.write(m).unwrap();
        }
        // Dropped here, as on an early `?` return or a panic unwinding.
    }
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).ok();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("finished on drop");
    assert_eq!(summary.stats.unwrap().message_count, msgs.len() as u64);
    let (got, err) = read_bytes(bytes);
    assert_eq!(got, msgs);
    assert!(err.is_none(), "{err:?}");
}

#[test]
fn stream_of_a_killed_writer_keeps_every_message_written() {
    let msgs = recording(5, 30);
    let buf = SharedBuf::default();
    let mut sink = McapSink::stream(Box::new(buf.clone()), "<test>").unwrap();
    for m in &msgs {
        sink.write(m).unwrap();
    }
    // A killed process runs no destructor: nothing is finished or flushed
    // beyond what `write` already did.
    std::mem::forget(sink);
    let (got, err) = read_bytes(buf.bytes());
    assert_eq!(got, msgs);
    assert_truncated_after(err, msgs.len(), "killed writer");
}

#[test]
fn broken_pipe_is_an_error_not_a_panic() {
    let msgs = recording(1, 10);
    // Unbuffered: the start magic already hits the closed pipe.
    let (r, w) = std::io::pipe().unwrap();
    drop(r);
    let err = McapSink::stream(Box::new(w), "<pipe>")
        .err()
        .expect("closed pipe");
    assert!(err.is_broken_pipe(), "{err:?}");
    // Buffered (like stdout): the first message's flush fails.
    let (r, w) = std::io::pipe().unwrap();
    drop(r);
    let mut sink = McapSink::stream(Box::new(std::io::BufWriter::new(w)), "<pipe>").unwrap();
    let err = sink
        .write(&msgs[0])
        .expect_err("writing to a closed pipe fails");
    assert!(err.is_broken_pipe(), "{err:?}");
    assert!(err.to_string().contains("<pipe>"), "{err}");
    // The sink stays failed, and finishing or dropping it does not panic.
    assert!(sink.write(&msgs[1]).is_err());
    assert!(sink.finish().is_err());
}

#[test]
fn non_finite_json_value_is_refused_at_write_and_the_sink_stays_usable() {
    let buf = SharedBuf::default();
    let mut sink = McapSink::stream(Box::new(buf.clone()), "<test>").unwrap();
    let ok = Message::Stats(stats(0, &mut Doubles::new(0)));
    let mut bad = stats(1, &mut Doubles::new(0));
    bad.normalised_rate = f64::NAN;
    sink.write(&ok).unwrap();
    let err = sink.write(&Message::Stats(bad)).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("/normalised_rate") && text.contains("/pnm/stats"),
        "{text}"
    );
    sink.write(&ok).unwrap();
    sink.finish().unwrap();
    let (got, err) = read_bytes(buf.bytes());
    assert!(err.is_none(), "{err:?}");
    assert_eq!(got, vec![ok.clone(), ok]);
    // bincode topics carry NaN as it is.
    let mut f = force_frame(0, 2, &mut Doubles::new(0));
    f.normalised_rate = f64::NAN;
    let back = codec::decode(topics::FORCES, &codec::encode(&Message::Forces(f)).unwrap()).unwrap();
    assert!(matches!(back, Message::Forces(f) if f.normalised_rate.is_nan()));
}

#[test]
fn writing_after_finish_is_an_error() {
    let mut sink = McapSink::stream(Box::new(std::io::sink()), "<null>").unwrap();
    let m = Message::Stats(stats(0, &mut Doubles::new(0)));
    sink.write(&m).unwrap();
    sink.finish().unwrap();
    sink.finish().unwrap();
    assert!(sink.write(&m).is_err());
}

#[test]
fn missing_file_error_names_the_path() {
    let path = temp_path("does-not-exist.mcap");
    let err = McapSource::open_file(&path).err().expect("no such file");
    assert!(err.to_string().contains("does-not-exist.mcap"), "{err}");
    let err = McapSink::create_file(&path.join("sub/dir.mcap"))
        .err()
        .expect("no such dir");
    assert!(err.to_string().contains("dir.mcap"), "{err}");
    let _ = std::io::stderr().flush();
}

#[test]
fn absurd_record_length_is_an_error_not_an_allocation() {
    let msgs = recording(2, 4);
    let (bytes, ends) = stream_with_ends(&msgs);
    // The length field of the header record, and of the first chunk.
    for at in [9, ends[0] + 1] {
        for len in [u64::MAX, 1 << 40] {
            let mut damaged = bytes.clone();
            damaged[at..at + 8].copy_from_slice(&len.to_le_bytes());
            let (got, err) = read_bytes(damaged);
            assert!(got.len() <= 1, "at {at}");
            assert!(
                matches!(
                    err,
                    Some(ProtocolError::BadMcap { .. } | ProtocolError::Truncated { .. })
                ),
                "at {at}, length {len}: {err:?}"
            );
        }
    }
}

#[test]
fn damaged_bytes_never_panic_and_never_deliver_damaged_messages() {
    let msgs = recording(4, 6);
    let stream = stream_bytes(&msgs);
    let path = temp_path("damaged.mcap");
    let mut sink = McapSink::create_file_with_chunk_size(&path, 512).unwrap();
    write_all(&mut sink, &msgs);
    let file = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).ok();
    let mut rng = Doubles::new(99);
    for original in [stream, file] {
        for case in 0..800 {
            let mut damaged = original.clone();
            // One to three bytes overwritten at random places.
            for _ in 0..=(case % 3) {
                let at = (rng.unit() * damaged.len() as f64) as usize % damaged.len();
                damaged[at] = (rng.unit() * 256.0) as u8;
            }
            let result = std::panic::catch_unwind(|| read_bytes(damaged.clone()));
            let (got, _err) = result.unwrap_or_else(|_| {
                std::fs::write(temp_path("panic-case.mcap"), &damaged).ok();
                panic!("case {case}: the reader panicked (input saved as panic-case.mcap)")
            });
            // CRCs catch damage inside chunks: what arrives is intact.
            assert_eq!(got[..], msgs[..got.len()], "case {case}");
        }
    }
}

#[test]
fn file_of_a_killed_writer_keeps_its_complete_chunks() {
    let msgs = recording(40, 200);
    let path = temp_path("killed.mcap");
    let mut sink = McapSink::create_file_with_chunk_size(&path, 16 * 1024).unwrap();
    for m in &msgs {
        sink.write(m).unwrap();
    }
    // No destructor runs in a killed process: not even the buffer flush.
    std::mem::forget(sink);
    // A file is renamed into place only when finished: the killed
    // writer's recording is under the temporary name.
    assert!(!path.exists());
    let partial = protocol::output::partial_path(&path).unwrap();
    let bytes = std::fs::read(&partial).unwrap();
    std::fs::remove_file(&partial).ok();
    let (got, err) = read_bytes(bytes);
    eprintln!("{} of {} messages, then {err:?}", got.len(), msgs.len());
    assert!(
        got.len() > msgs.len() / 2,
        "{} of {}",
        got.len(),
        msgs.len()
    );
    assert_eq!(got[..], msgs[..got.len()]);
    assert_truncated_after(err, got.len(), "killed file writer");
}

#[test]
fn a_record_skipped_as_unknown_is_reported_not_lost() {
    // The mcap reader skips records of unknown opcodes, as the MCAP spec
    // asks; a damaged chunk opcode would make a whole chunk vanish. The
    // sequence numbers the sink writes reveal the gap.
    let msgs = recording(4, 6);
    let (bytes, ends) = stream_with_ends(&msgs);
    // Message 5 is on a channel that already exists: its bytes start with
    // its chunk (opcode 0x06).
    assert_eq!(msgs[5].topic(), topics::FORCES);
    let at = ends[4];
    assert_eq!(bytes[at], 0x06, "a chunk starts here");
    let mut damaged = bytes.clone();
    damaged[at] = 0x80;
    let (got, err) = read_bytes(damaged);
    assert_eq!(got[..], msgs[..5]);
    match err {
        Some(ProtocolError::BadMcap { reason, .. }) => {
            assert!(reason.contains("sequence number 6"), "{reason}");
        }
        other => panic!("expected BadMcap, got {other:?}"),
    }
}
