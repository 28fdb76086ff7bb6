//! Foxglove scene: the copy keeps every message of the input, adds
//! `/viz/scene` with the official schema record, and every generated
//! message validates against that schema and holds the expected entities.

mod common;

use std::collections::BTreeMap;
use std::path::Path;

use common::*;
use inspect::foxglove::{SCENE_UPDATE, SCENE_UPDATE_SCHEMA};
use inspect::scene::{SCENE_TOPIC, SceneOptions, build_updates, write_scene_copy};
use inspect::{Recording, raw};

fn schema_file() -> serde_json::Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../schemas/foxglove/SceneUpdate.json");
    let text = std::fs::read_to_string(path).unwrap();
    assert_eq!(
        text, SCENE_UPDATE_SCHEMA,
        "the embedded schema is the checked-in file"
    );
    serde_json::from_str(&text).unwrap()
}

fn validator() -> jsonschema::Validator {
    jsonschema::draft202012::new(&schema_file()).expect("a valid JSON Schema")
}

fn raw_messages(path: &Path) -> Vec<mcap::Message<'static>> {
    let mut out = Vec::new();
    raw::for_each_message(path, |m| {
        out.push(m);
        Ok(())
    })
    .unwrap();
    out
}

#[test]
fn scene_copy_keeps_the_recording_and_adds_valid_scene_updates() {
    let dir = temp_dir("scene");
    let input = dir.join("run.mcap");
    let output = dir.join("scene.mcap");
    let msgs = full_messages();
    write(&input, &msgs);
    let opts = SceneOptions {
        every: 7,
        metres_per_unit: None,
    };
    let report = write_scene_copy(&input, &[], &output, &opts).unwrap();
    let expected_frames: Vec<u64> = vec![0, 7, 14, 21, 28, 29];
    assert_eq!(report.updates, expected_frames.len());
    assert_eq!(report.copied as usize, msgs.len());
    assert_eq!(report.replaced, 0);

    // The protocol reader reads the copy as the original (it skips /viz/scene).
    assert_eq!(read_all(&output), msgs);

    let raw = raw_messages(&output);
    let scene: Vec<_> = raw
        .iter()
        .filter(|m| m.channel.topic == SCENE_TOPIC)
        .collect();
    assert_eq!(scene.len(), expected_frames.len());
    let schema = scene[0].channel.schema.as_ref().unwrap();
    assert_eq!(schema.name, SCENE_UPDATE);
    assert_eq!(schema.encoding, "jsonschema");
    assert_eq!(&schema.data[..], SCENE_UPDATE_SCHEMA.as_bytes());
    assert_eq!(scene[0].channel.message_encoding, "json");
    // Sequence numbers are the file-wide index, as protocol writers number them.
    for (i, m) in raw.iter().enumerate() {
        assert_eq!(m.sequence as usize, i);
    }
    // Every other channel keeps its schema record and metadata.
    let original: BTreeMap<String, _> = raw_messages(&input)
        .into_iter()
        .map(|m| (m.channel.topic.clone(), m.channel.clone()))
        .collect();
    for m in raw.iter().filter(|m| m.channel.topic != SCENE_TOPIC) {
        let o = &original[&m.channel.topic];
        assert_eq!(m.channel.metadata, o.metadata);
        assert_eq!(m.channel.message_encoding, o.message_encoding);
        assert_eq!(
            m.channel.schema.as_ref().unwrap().data,
            o.schema.as_ref().unwrap().data
        );
    }
    // Each update follows the records of its frame: the message before it
    // is not later than it.
    for (i, m) in raw.iter().enumerate() {
        if m.channel.topic == SCENE_TOPIC && i > 0 {
            assert!(raw[i - 1].log_time <= m.log_time);
        }
    }

    let v = validator();
    let g = throat_geometry();
    for (m, &seq) in scene.iter().zip(&expected_frames) {
        let json: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        let errors: Vec<String> = v.iter_errors(&json).map(|e| e.to_string()).collect();
        assert!(errors.is_empty(), "frame {seq}: {errors:?}");
        assert_eq!(m.log_time, protocol::time::log_time_ns(time(seq)));
        let entities = json["entities"].as_array().unwrap();
        let by_id = |id: &str| {
            entities
                .iter()
                .find(|e| e["id"] == id)
                .unwrap_or_else(|| panic!("no entity {id}"))
        };
        assert_eq!(
            by_id("particles")["spheres"].as_array().unwrap().len(),
            particles()
        );
        assert_eq!(
            by_id("throats")["cylinders"].as_array().unwrap().len(),
            g.len()
        );
        let cracks = break_plan().iter().filter(|(s, _)| *s <= seq).count();
        assert_eq!(
            by_id("cracks")["cylinders"].as_array().unwrap().len(),
            cracks
        );
        let arrows = (0..particles())
            .filter(|&p| force(p, seq) != [0.0; 3])
            .count();
        assert_eq!(
            by_id("capillary_forces")["arrows"]
                .as_array()
                .unwrap()
                .len(),
            arrows
        );
        assert!(
            !by_id("contact_forces")["cylinders"]
                .as_array()
                .unwrap()
                .is_empty()
        );
        for e in entities {
            assert_eq!(e["frame_id"], "world");
        }
    }
}

#[test]
fn scene_geometry_follows_the_recording() {
    let rec = Recording::from_messages("fixture", full_messages()).unwrap();
    let updates = build_updates(
        &rec,
        &SceneOptions {
            every: 100,
            metres_per_unit: Some(1e-6),
        },
    )
    .unwrap();
    assert_eq!(updates.len(), 2, "first and last frame");
    let last = &updates[1];
    assert_eq!(last.frame_seq, FRAMES - 1);
    let snap = snapshot(FRAMES - 1);
    let particles = &last.update.entities[0];
    for (p, s) in particles.spheres.iter().enumerate() {
        let x = position(p)[0] + snap.displacement_m[p][0];
        assert!((s.pose.position.x - x / 1e-6).abs() < 1e-12, "particle {p}");
        assert!((s.size.x - 0.95 * 2.0 * R / 1e-6).abs() < 1e-12);
    }
    // A full throat is blue and opaque, an empty one grey and translucent.
    let g = throat_geometry();
    let throats = &last.update.entities[1];
    let first = &updates[0].update.entities[1];
    let bottom = (0..g.len())
        .find(|&t| throat_saturation(&g, t, 0) == 1.0)
        .unwrap();
    assert!(first.cylinders[bottom].color.b > 0.8 && first.cylinders[bottom].color.a > 0.8);
    let empty = (0..g.len())
        .find(|&t| throat_saturation(&g, t, FRAMES - 1) == 0.0)
        .unwrap();
    assert!(throats.cylinders[empty].color.a < 0.2);
    // Cylinders lie along the throat axis: rotating z by the pose gives it.
    let t = (0..g.len()).find(|&t| g.axis[t] == 0).unwrap();
    let q = throats.cylinders[t].pose.orientation;
    let z = q.rotate([0.0, 0.0, 1.0]);
    assert!((z[0].abs() - 1.0).abs() < 1e-12, "{z:?}");
    // The largest capillary force is one lattice spacing long.
    let longest = last.update.entities[2]
        .arrows
        .iter()
        .map(|a| a.shaft_length + a.head_length)
        .fold(0.0, f64::max);
    assert!((longest - 2.0 * R / 1e-6).abs() < 1e-12, "{longest}");
    // Contact cylinders: green in compression, red in tension.
    for c in &last.update.entities[4].cylinders {
        assert!(c.color.g > 0.5 || c.color.r > 0.5);
    }
}

#[test]
fn the_schema_rejects_a_damaged_update() {
    // Guard against a vacuous validation above.
    let rec = Recording::from_messages("fixture", full_messages()).unwrap();
    let u = &build_updates(&rec, &SceneOptions::default()).unwrap()[0];
    let mut json = serde_json::to_value(&u.update).unwrap();
    let v = validator();
    assert!(v.is_valid(&json));
    json["entities"][0]["spheres"][0]["color"]
        .as_object_mut()
        .unwrap()
        .remove("a");
    assert!(!v.is_valid(&json));
    let mut json = serde_json::to_value(&u.update).unwrap();
    json["entities"][0]["timestamp"]["nsec"] = 2_000_000_000u64.into();
    assert!(!v.is_valid(&json));
}

#[test]
fn scene_of_a_scene_replaces_the_old_topic_and_refuses_to_overwrite_its_input() {
    let dir = temp_dir("scene-again");
    let (a, b, c) = (dir.join("a.mcap"), dir.join("b.mcap"), dir.join("c.mcap"));
    write(&a, &full_messages());
    let opts = SceneOptions::default();
    let first = write_scene_copy(&a, &[], &b, &opts).unwrap();
    let second = write_scene_copy(&b, &[], &c, &opts).unwrap();
    assert_eq!(second.replaced as usize, first.updates);
    assert_eq!(second.updates, first.updates);
    let scene = raw_messages(&c)
        .iter()
        .filter(|m| m.channel.topic == SCENE_TOPIC)
        .count();
    assert_eq!(scene, first.updates);
    let err = write_scene_copy(&a, &[], &a, &opts)
        .unwrap_err()
        .to_string();
    assert!(err.contains("overwrite"), "{err}");
    assert_eq!(read_all(&a), full_messages(), "the input is untouched");
}
