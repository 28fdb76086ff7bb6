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
