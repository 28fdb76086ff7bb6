//! The JSON Schemas in `schemas/` are what the Rust types generate, are the
//! schema records written, and real messages validate against them.

mod common;

use std::collections::HashSet;
use std::path::PathBuf;

use common::*;
use protocol::schema::{self, REGENERATE_COMMAND, TOPICS};
use protocol::transport::McapSink;
use protocol::*;

fn schemas_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../schemas")
}

#[test]
fn schema_files_are_up_to_date() {
    let mut stale = Vec::new();
    for t in &TOPICS {
        let generated = t.generate();
        let on_disk = std::fs::read_to_string(schemas_dir().join(t.file)).unwrap_or_default();
        if on_disk != generated || t.text != generated {
            stale.push(t.file);
        }
    }
    assert!(
        stale.is_empty(),
        "schemas/ is stale ({}): run `{REGENERATE_COMMAND}` and rebuild",
        stale.join(", ")
    );
}

#[test]
fn every_topic_has_one_schema_and_no_schema_file_is_orphaned() {
    let all = [
        topics::HEADER,
        topics::FORCES,
        topics::STATS,
        topics::DRYING_END,
        topics::BOND_BREAKS,
        topics::EQUILIBRIUM,
        topics::CONTACT_FORCES,
        topics::CRACK_COUNTS,
        topics::SUMMARY,
        topics::THROAT_GEOMETRY,
        topics::THROATS,
    ];
    for topic in all {
        let s = schema::for_topic(topic).unwrap_or_else(|| panic!("{topic} has no schema"));
        assert_eq!(Some(s.codec), Codec::of_topic(topic));
        assert_eq!(
            s.file,
            format!("{}.json", topic.trim_start_matches('/').replace('/', "-"))
        );
    }
    assert_eq!(TOPICS.len(), all.len());
    for t in &TOPICS {
        assert!(
            t.name
                .starts_with(&format!("{}.", schema::SCHEMA_NAMESPACE)),
            "{}",
            t.name
        );
    }
    let names: HashSet<_> = TOPICS.iter().map(|t| t.name).collect();
    assert_eq!(names.len(), TOPICS.len(), "schema names are unique");
    let ours: HashSet<_> = TOPICS.iter().map(|t| t.file.to_string()).collect();
    for entry in std::fs::read_dir(schemas_dir()).unwrap() {
        let name = entry.unwrap().file_name().into_string().unwrap();
        if name.ends_with(".json") {
            assert!(ours.contains(&name), "schemas/{name} belongs to no topic");
        }
    }
}

fn validator(t: &schema::TopicSchema) -> jsonschema::Validator {
    let schema: serde_json::Value = serde_json::from_str(t.text).unwrap();
    jsonschema::draft202012::new(&schema)
        .unwrap_or_else(|e| panic!("{}: not a valid JSON Schema: {e}", t.file))
}

#[test]
fn real_messages_validate_against_their_schemas() {
    let msgs = recording(2 * common::K, 12);
    let mut seen = HashSet::new();
    for m in &msgs {
        let t = schema::for_topic(m.topic()).unwrap();
        // Bincode topics: their schema describes the logical value, so the
        // same value as JSON must fit it too.
        let json: serde_json::Value =
            serde_json::from_slice(&codec::json::encode(m).unwrap()).unwrap();
        let errors: Vec<String> = validator(t)
            .iter_errors(&json)
            .map(|e| e.to_string())
            .collect();
        assert!(errors.is_empty(), "{}: {errors:?}", m.topic());
        seen.insert(m.topic());
    }
    assert_eq!(seen.len(), TOPICS.len(), "the fixture covers every topic");
}

#[test]
fn schemas_reject_wrong_messages() {
    // A schema that accepted anything would make the test above vacuous.
    let t = schema::for_topic(topics::STATS).unwrap();
    let v = validator(t);
    let mut good: serde_json::Value = serde_json::from_slice(
        &codec::json::encode(&Message::Stats(stats(0, &mut Doubles::new(0)))).unwrap(),
    )
    .unwrap();
    assert!(v.is_valid(&good));
    good["period"] = "third".into();
    assert!(!v.is_valid(&good));
    let t = schema::for_topic(topics::FORCES).unwrap();
    let v = validator(t);
    let frame = serde_json::json!({"seq": 0, "time_s": 0.0, "saturation": 1.0,
        "evaporation_rate_kg_s": 0.0, "normalised_rate": 1.0, "surface_wet_fraction": 1.0,
        "period": "first", "forces": {"Keyframe": {"force_n": [[0.0, 1.0]]}}});
    assert!(!v.is_valid(&frame), "a force has 3 components");
}

#[test]
fn schema_records_written_are_the_checked_in_files() {
    let msgs = recording(1, 4);
    let path = temp_path("schemas.mcap");
    let mut sink = McapSink::create_file(&path).unwrap();
    write_all(&mut sink, &msgs);
    let bytes = std::fs::read(&path).unwrap();
    std::fs::remove_file(&path).ok();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.channels.len(), TOPICS.len());
    for ch in summary.channels.values() {
        let t = schema::for_topic(&ch.topic).unwrap();
        let s = ch.schema.as_ref().expect("every channel has a schema");
        assert_eq!(s.name, t.name);
        assert_eq!(s.encoding, t.encoding());
        assert_eq!(ch.message_encoding, t.message_encoding());
        let on_disk = std::fs::read(schemas_dir().join(t.file)).unwrap();
        assert_eq!(s.data.as_ref(), on_disk.as_slice(), "{}", ch.topic);
        assert_eq!(
            ch.metadata.get("protocol_version").map(String::as_str),
            Some(format!("{}.{}", PROTOCOL_VERSION.major, PROTOCOL_VERSION.minor).as_str())
        );
    }
    let encodings: HashSet<_> = summary
        .schemas
        .values()
        .map(|s| s.encoding.clone())
        .collect();
    assert_eq!(
        encodings,
        HashSet::from(["jsonschema".to_string(), "bincode2-jsonschema".to_string()])
    );
}

#[test]
fn bincode_schemas_document_the_layout() {
    for t in TOPICS.iter().filter(|t| t.codec == Codec::Bincode) {
        let v: serde_json::Value = serde_json::from_str(t.text).unwrap();
        let comment = v["$comment"].as_str().unwrap();
        assert!(comment.contains(schema::BINCODE_LAYOUT), "{}", t.file);
        assert!(comment.contains("config::standard()"), "{}", t.file);
    }
}

#[test]
fn equilibrium_reports_name_their_engines_measure() {
    // The two engines measure different things: the dynamic
    // engine's report carries `balance.unbalanced_ratio`, the static
    // one's `balance.residual`, never both, and the schema refuses a
    // report with both or neither.
    let v = validator(schema::for_topic(topics::EQUILIBRIUM).unwrap());
    for (balance, key, other) in [
        (
            Balance::UnbalancedRatio(1e-4),
            "unbalanced_ratio",
            "residual",
        ),
        (Balance::Residual(3e-15), "residual", "unbalanced_ratio"),
    ] {
        let report = EquilibriumReport {
            frame_seq: 3,
            time_s: 0.5,
            saturation: 0.75,
            steps: 12,
            balance,
            converged: true,
            kinetic_energy_j: 0.0,
            max_displacement_m: 1e-10,
            bonds_broken: 2,
        };
        let msg = Message::Equilibrium(report.clone());
        let bytes = codec::json::encode(&msg).unwrap();
        let mut json: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        assert_eq!(
            json["balance"][key],
            serde_json::json!(balance.value()),
            "{json}"
        );
        assert!(json["balance"].get(other).is_none(), "{json}");
        assert!(v.is_valid(&json));
        let back = codec::json::decode(topics::EQUILIBRIUM, &bytes).unwrap();
        assert_eq!(back, msg);
        json["balance"][other] = 1.0.into();
        assert!(!v.is_valid(&json), "both measures: {json}");
        json["balance"] = serde_json::json!({});
        assert!(!v.is_valid(&json), "no measure: {json}");
    }
}

#[test]
fn a_protocol_1_0_equilibrium_report_still_reads() {
    // 1.0 wrote one top-level `unbalanced_ratio` for either engine; a 1.1
    // reader takes it as the dynamic engine's ratio (minor versions stay
    // readable).
    let old = br#"{"frame_seq":4,"time_s":0.25,"saturation":0.5,"steps":500,"unbalanced_ratio":0.002,"converged":false,"kinetic_energy_j":1e-20,"max_displacement_m":3e-11,"bonds_broken":1}"#;
    match codec::json::decode(topics::EQUILIBRIUM, old).unwrap() {
        Message::Equilibrium(e) => {
            assert_eq!(e.balance, Balance::UnbalancedRatio(0.002));
            assert_eq!((e.frame_seq, e.steps, e.bonds_broken), (4, 500, 1));
        }
        other => panic!("{other:?}"),
    }
    // Neither form: a clear decode error naming the topic.
    let neither = br#"{"frame_seq":4,"time_s":0.25,"saturation":0.5,"steps":500,"converged":false,"kinetic_energy_j":1e-20,"max_displacement_m":3e-11,"bonds_broken":1}"#;
    let err = codec::json::decode(topics::EQUILIBRIUM, neither).unwrap_err();
    assert!(err.to_string().contains(topics::EQUILIBRIUM), "{err}");
}
