//! Fuzz target: every message codec (`protocol::codec::decode`, JSON and
//! bincode, one topic at a time). Seeds: the message
//! bodies of the committed real recordings (`tests/corpus/`, every topic
//! the binaries write) and of this crate's test recording (every message
//! type). Each case mutates a body of one topic (now and then one of
//! another topic) and decodes it as that topic.
//!
//! Property: no panic, no case slower than `CASE_LIMIT`; an error is a
//! `Decode` (or `UnsupportedVersion`) error naming the topic; a decoded
//! message is of that topic and re-encodes to bytes that decode to the
//! same encoding (encode ∘ decode is stable), or is refused by the encoder
//! with an error, never a panic.
//!
//! Default 10⁶ cases (CI: ~6 s on a 2-vCPU machine); a longer job:
//! `FUZZ_CASES=1e7 nice -n 19 cargo test --release -p protocol --test fuzz_codecs`.

mod common;
#[path = "support/fuzz.rs"]
mod fuzz;

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::PathBuf;

use protocol::transport::mcap::{RawMessages, read_options};
use protocol::{ProtocolError, codec};

const DEFAULT_CASES: u64 = 1_000_000;

/// Message bodies by topic: the real recordings' and the test recording's.
fn seeds() -> BTreeMap<String, Vec<Vec<u8>>> {
    let mut by_topic: BTreeMap<String, Vec<Vec<u8>>> = BTreeMap::new();
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_none_or(|x| x != "mcap") {
            continue;
        }
        let bytes = std::fs::read(path).unwrap();
        for m in RawMessages::new(Cursor::new(bytes), read_options()) {
            let m = m.unwrap();
            let bodies = by_topic.entry(m.channel.topic.clone()).or_default();
            // A few per topic: frames of one run differ little.
            if bodies.len() < 4 {
                bodies.push(m.data.into_owned());
            }
        }
    }
    for m in common::recording(2, 9) {
        by_topic
            .entry(m.topic().to_string())
            .or_default()
            .push(codec::encode(&m).unwrap());
    }
    by_topic
}

#[test]
fn fuzz_every_message_codec() {
    let seeds = seeds();
    // Every topic of the registry has seeds.
    for t in protocol::topics::ALL {
        assert!(seeds.contains_key(*t), "no seed for {t}");
    }
    let topics: Vec<&String> = seeds.keys().collect();
    let all: Vec<Vec<u8>> = seeds.values().flatten().cloned().collect();
    let dictionary: &[&[u8]] = &[
        b"{",
        b"}",
        b"[",
        b"]",
        b",",
        b":",
        b"\"",
        b"null",
        b"true",
        b"-",
        b"1e309",
        b"-0",
        b"18446744073709551616",
        b"\"protocol\":{\"major\":2,\"minor\":0}",
        b"\\u0000",
        b"\"balance\"",
        b"\"unbalanced_ratio\"",
        b"NaN",
        b"  ",
    ];
    let mut decoded = 0u64;
    let report = fuzz::run(
        "codecs",
        DEFAULT_CASES,
        |rng| {
            let topic = if rng.one_in(64) {
                "/not/a/topic".to_string()
            } else {
                rng.pick(&topics).to_string()
            };
            let pool = match seeds.get(&topic) {
                Some(own) if !rng.one_in(16) => own,
                _ => &all,
            };
            (topic, fuzz::mutate(rng, pool, dictionary))
        },
        |(topic, bytes)| decoded += u64::from(check(topic, bytes)),
        |(topic, bytes)| {
            let mut out = topic.as_bytes().to_vec();
            out.push(0);
            out.extend_from_slice(bytes);
            out
        },
    );
    // (Not for a rerun of a few cases.) The mutations stay close enough to real bodies that some decode.
    assert!(
        report.cases < 1000 || decoded * 200 >= report.cases,
        "only {decoded} of {} mutated bodies decoded",
        report.cases
    );
}

/// The properties of one case; true when the body decoded.
fn check(topic: &str, bytes: &[u8]) -> bool {
    match codec::decode(topic, bytes) {
        Ok(m) => {
            assert_eq!(m.topic(), topic);
            if let Ok(once) = codec::encode(&m) {
                let again = codec::decode(topic, &once)
                    .unwrap_or_else(|e| panic!("{topic}: re-encoded message does not decode: {e}"));
                let twice = codec::encode(&again).expect("re-encode");
                assert_eq!(once, twice, "{topic}: encode ∘ decode is not stable");
            }
            true
        }
        Err(ProtocolError::Decode {
            topic: t, reason, ..
        }) => {
            assert_eq!(t, topic);
            assert!(!reason.is_empty());
            false
        }
        Err(ProtocolError::UnsupportedVersion {
            found, supported, ..
        }) => {
            assert_ne!(found, supported);
            assert_eq!(topic, protocol::topics::HEADER);
            false
        }
        Err(other) => panic!("{topic}: unexpected kind of error: {other:?}"),
    }
}
