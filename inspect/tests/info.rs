//! `info`: counts every topic (known or not), reports the drying-time
//! range, header, drying end and summary, as text and as JSON.

mod common;

use std::collections::BTreeMap;

use common::*;
use inspect::info::info;
use inspect::scene::{SceneOptions, write_scene_copy};

#[test]
fn info_counts_topics_and_reports_the_run() {
    let dir = temp_dir("info");
    let path = dir.join("run.mcap");
    let msgs = full_messages();
    write(&path, &msgs);
    let i = info(&path).unwrap();
    let mut expected: BTreeMap<String, u64> = BTreeMap::new();
    for m in &msgs {
        *expected.entry(m.topic().to_string()).or_default() += 1;
    }
    let got: BTreeMap<String, u64> = i
        .topics
        .iter()
        .map(|t| (t.topic.clone(), t.messages))
        .collect();
    assert_eq!(got, expected);
    assert_eq!(i.messages as usize, msgs.len());
    assert_eq!(i.frames, FRAMES as usize);
    assert_eq!(i.drying_time_s, Some([0.0, time(FRAMES - 1)]));
    assert_eq!(i.saturation, Some([1.0, 0.0]));
    let t = i.throats.as_ref().unwrap();
    assert_eq!(
        (t.throats, t.surface_throats, t.saturation_frames),
        (throat_geometry().len(), 16, FRAMES as usize)
    );
    let c = &i.cracks;
    let total = c.normal_first_period
        + c.shear_first_period
        + c.normal_second_period
        + c.shear_second_period;
    assert_eq!(total as usize, break_plan().len());
    let s = i.summary.as_ref().unwrap();
    assert_eq!(c.normal_first_period, s.first_period.normal);
    assert_eq!(c.shear_second_period, s.second_period.shear);
    let forces = i.topics.iter().find(|t| t.topic == "/pnm/forces").unwrap();
    assert_eq!(forces.schema, "pnm_dem.ForceFrame");
    assert_eq!(forces.message_encoding, "bincode2");
    assert_eq!(forces.log_time_s, [0.0, time(FRAMES - 1)]);

    let json: serde_json::Value = serde_json::from_str(&i.to_json()).unwrap();
    assert_eq!(json["header"]["lattice"], serde_json::json!(SIZE));
    assert_eq!(json["summary"]["status"], "complete");
    assert_eq!(json["drying_end"]["status"], "dry");
    assert_eq!(json["topics"].as_array().unwrap().len(), expected.len());

    let text = i.to_text();
    for needle in [
        "/pnm/throats",
        "/dem/summary",
        "lattice",
        "[5, 5, 10]",
        "run summary: complete",
        "drying end: dry",
    ] {
        assert!(text.contains(needle), "missing {needle:?} in:\n{text}");
    }
}

#[test]
fn info_counts_topics_it_does_not_decode() {
    let dir = temp_dir("info-scene");
    let (a, b) = (dir.join("a.mcap"), dir.join("b.mcap"));
    write(&a, &full_messages());
    let r = write_scene_copy(&a, &[], &b, &SceneOptions::default()).unwrap();
    let i = info(&b).unwrap();
    let scene = i.topics.iter().find(|t| t.topic == "/viz/scene").unwrap();
    assert_eq!(scene.messages as usize, r.updates);
    assert_eq!(scene.schema, "foxglove.SceneUpdate");
    assert_eq!(scene.schema_encoding, "jsonschema");
}

/// A recording cut by `kill -9` or a full disk:
/// `info` of a file with no summary section and its last chunk cut lists
/// the complete messages before the cut, with counts per topic, and says
/// the file is partial; the binary prints it, warns on stderr and exits 0
/// (inspect/README.md). Cuts at many points of a file of small chunks.
#[test]
fn info_of_a_cut_recording_reports_what_it_can_read_and_says_it_is_partial() {
    use protocol::transport::{Chunking, McapSink};
    use protocol::{MessageSink, MessageSource};
    let dir = temp_dir("info-partial");
    let full = dir.join("full.mcap");
    let msgs = full_messages();
    // A chunk per message or two, as per-frame chunking leaves a run.
    let mut sink = McapSink::create_file_with(&full, Chunking::by_size(64)).unwrap();
    for m in &msgs {
        sink.write(m).unwrap();
    }
    sink.finish().unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let cut_path = dir.join("cut.mcap");
    let mut partial_seen = 0;
    let step = bytes.len() / 37;
    for len in (step..bytes.len() - 1).step_by(step) {
        std::fs::write(&cut_path, &bytes[..len]).unwrap();
        // What the protocol reader gets from the cut file: a prefix.
        let mut src = protocol::transport::McapSource::open_file(&cut_path).unwrap();
        let mut read = Vec::new();
        while let Some(Ok(m)) = src.next_message() {
            read.push(m);
        }
        let i = match info(&cut_path) {
            Ok(i) => i,
            // Before the header is complete there is no run to describe.
            Err(e) => {
                assert!(read.is_empty(), "cut at {len}: {e}");
                assert!(
                    e.to_string().contains("truncated after message 0"),
                    "cut at {len}: {e}"
                );
                continue;
            }
        };
        partial_seen += 1;
        let why = i.partial.as_deref().expect("a cut file is partial");
        assert!(why.contains("truncated"), "cut at {len}: {why}");
        assert_eq!(i.messages as usize, read.len(), "cut at {len}");
        assert_eq!(read[..], msgs[..read.len()], "a prefix, cut at {len}");
        let mut expected: BTreeMap<String, u64> = BTreeMap::new();
        for m in &read {
            *expected.entry(m.topic().to_string()).or_default() += 1;
        }
        let got: BTreeMap<String, u64> = i
            .topics
            .iter()
            .map(|t| (t.topic.clone(), t.messages))
            .collect();
        assert_eq!(got, expected, "cut at {len}");
        assert_eq!(
            i.summary.is_some(),
            read.iter()
                .any(|m| matches!(m, protocol::Message::Summary(_))),
            "cut at {len}"
        );
        assert!(i.to_text().contains("PARTIAL RECORDING"));
        let json: serde_json::Value = serde_json::from_str(&i.to_json()).unwrap();
        assert_eq!(json["partial"], why, "cut at {len}");
    }
    assert!(partial_seen > 30, "{partial_seen} cuts had a header");
    // A complete file is not partial.
    let whole = info(&full).unwrap();
    assert_eq!(whole.partial, None);
    assert!(!whole.to_text().contains("PARTIAL"));

    // The binary: the text on stdout, a warning on stderr, exit 0.
    std::fs::write(&cut_path, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_pnm-inspect"))
        .arg("info")
        .arg(&cut_path)
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(stdout.contains("PARTIAL RECORDING"), "{stdout}");
    assert!(stdout.contains("/pnm/forces"), "{stdout}");
    assert!(
        stderr.contains("warning") && stderr.contains("partial recording"),
        "{stderr}"
    );
}
