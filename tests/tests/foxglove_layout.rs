//! The Foxglove layout shipped in `foxglove/pnm-dem.layout.json` reads only
//! what a real run records. A small scene goes through the user's path —
//! `pnm-producer --out - | dem-consumer --input - --out run.mcap`, then
//! `pnm-inspect scene run.mcap run-scene.mcap` — and the file Foxglove
//! opens must hold every topic a panel subscribes to, every field path a
//! plot or raw-message panel reads (numbers where a plot draws them), and
//! `foxglove.SceneUpdate` messages in the followed frame where the 3-D
//! panel looks. A renamed topic or field fails here until the layout is
//! updated with it.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;

use serde_json::Value;
use tests::bins::{binary, scratch_dir, workspace_root};

const LAYOUT: &str = "foxglove/pnm-dem.layout.json";

/// 36 particles; at this force scale some bonds break and some hold, so
/// `/dem/bond_breaks` has messages without the run taking long.
const SCENE: &[&str] = &[
    "--set",
    "lattice.particles=[3,3,4]",
    "--set",
    "forces.scale_n=1e-7",
    "--quiet",
];

/// One recorded topic: its channel and every message decoded (JSON topics).
struct Topic {
    schema_name: String,
    schema_encoding: String,
    message_encoding: String,
    messages: Vec<Value>,
}

type Recorded = BTreeMap<String, Topic>;

fn layout() -> Value {
    let path = workspace_root().join(LAYOUT);
    let text =
        std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("read {}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{LAYOUT} is not JSON: {e}"))
}

/// The main job's files and the consumer's terminal output, made once for
/// every test here.
struct Made {
    /// The consumer's output.
    run: PathBuf,
    /// What `pnm-inspect scene` made of it: the file a user opens in Foxglove.
    scene: PathBuf,
    consumer_stderr: String,
}

fn made() -> &'static Made {
    static MADE: OnceLock<Made> = OnceLock::new();
    MADE.get_or_init(|| record(&scratch_dir("foxglove-layout")))
}

fn recording() -> &'static Recorded {
    static REC: OnceLock<Recorded> = OnceLock::new();
    REC.get_or_init(|| read_topics(&made().scene))
}

fn record(dir: &Path) -> Made {
    let run = dir.join("run.mcap");
    let mut producer = Command::new(binary("pnm-producer"))
        .args(SCENE)
        .args(["--out", "-"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let material = workspace_root().join("materials/stiff-alumina.toml");
    let o = Command::new(binary("dem-consumer"))
        .args(["--input", "-", "--material"])
        .arg(&material)
        .args(["--threads", "1", "--out"])
        .arg(&run)
        .stdin(producer.stdout.take().unwrap())
        .output()
        .unwrap();
    assert!(producer.wait().unwrap().success());
    let consumer_stderr = String::from_utf8(o.stderr).unwrap();
    assert!(o.status.success(), "consumer: {consumer_stderr}");
    let scene = dir.join("run-scene.mcap");
    let st = Command::new(binary("pnm-inspect"))
        .arg("scene")
        .arg(&run)
        .arg(&scene)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(st.success(), "pnm-inspect scene: {st}");
    Made {
        run,
        scene,
        consumer_stderr,
    }
}

fn read_topics(path: &Path) -> Recorded {
    let mut topics = Recorded::new();
    inspect::raw::for_each_message(path, |m| {
        let c = &m.channel;
        let t = topics.entry(c.topic.clone()).or_insert_with(|| Topic {
            schema_name: c
                .schema
                .as_ref()
                .map_or("", |s| s.name.as_str())
                .to_string(),
            schema_encoding: c
                .schema
                .as_ref()
                .map_or("", |s| s.encoding.as_str())
                .to_string(),
            message_encoding: c.message_encoding.clone(),
            messages: Vec::new(),
        });
        if t.message_encoding == "json" {
            let v = serde_json::from_slice(&m.data)
                .unwrap_or_else(|e| panic!("{}: undecodable JSON message: {e}", c.topic));
            t.messages.push(v);
        }
        Ok(())
    })
    .unwrap();
    topics
}

/// Panel ids at the leaves of the layout's mosaic tree.
fn leaves(node: &Value, out: &mut Vec<String>) {
    match node {
        Value::String(id) => out.push(id.clone()),
        Value::Object(split) => {
            for side in ["first", "second"] {
                leaves(split.get(side).expect("a split has first and second"), out);
            }
        }
        other => panic!("layout tree node {other}"),
    }
}

/// One step of a Foxglove message path: a field, optionally indexed.
#[derive(Debug)]
struct Step {
    field: String,
    index: Option<usize>,
}

/// `/topic.field[2].sub` → (`/topic`, steps). Only the syntax the layout
/// uses is understood; filters, slices and variables are refused so that a
/// layout using them makes this test grow with it rather than pass blindly.
fn parse_path(path: &str) -> (String, Vec<Step>) {
    assert!(
        !path.contains(['{', '$', '@', ':']),
        "message path {path}: syntax this test does not check yet"
    );
    let (topic, rest) = match path.find('.') {
        Some(i) => (&path[..i], &path[i + 1..]),
        None => (path, ""),
    };
    let steps = rest
        .split('.')
        .filter(|s| !s.is_empty())
        .map(|s| match s.split_once('[') {
            Some((field, idx)) => Step {
                field: field.to_string(),
                index: Some(
                    idx.strip_suffix(']')
                        .and_then(|i| i.parse().ok())
                        .unwrap_or_else(|| panic!("message path {path}: bad index {s}")),
                ),
            },
            None => Step {
                field: s.to_string(),
                index: None,
            },
        })
        .collect();
    (topic.to_string(), steps)
}

fn walk<'a>(mut v: &'a Value, steps: &[Step]) -> Option<&'a Value> {
    for s in steps {
        v = v.get(&s.field)?;
        if let Some(i) = s.index {
            v = v.get(i)?;
        }
    }
    Some(v)
}

/// What a path names must exist in every message of its topic (and be a
/// number where a plot draws it). Problems are collected, not panicked on,
/// so that the renaming tests can see them.
fn check_path(rec: &Recorded, panel: &str, path: &str, numeric: bool, problems: &mut Vec<String>) {
    let (topic, steps) = parse_path(path);
    let Some(t) = rec.get(&topic) else {
        problems.push(format!(
            "{panel}: {path}: no topic {topic} in the recording"
        ));
        return;
    };
    if t.message_encoding != "json" {
        problems.push(format!(
            "{panel}: {path}: {topic} is {}, not JSON",
            t.message_encoding
        ));
        return;
    }
    if t.messages.is_empty() {
        problems.push(format!("{panel}: {path}: {topic} has no messages"));
    }
    for (n, m) in t.messages.iter().enumerate() {
        match walk(m, &steps) {
            None => {
                problems.push(format!(
                    "{panel}: {path}: message {n} of {topic} has no such field"
                ));
                return;
            }
            Some(v) if numeric && !v.is_number() => {
                problems.push(format!(
                    "{panel}: {path}: message {n} holds {v}, not a number"
                ));
                return;
            }
            Some(_) => {}
        }
    }
}

/// Every problem of `layout` against `rec`; empty when every panel finds
/// what it reads.
fn problems(layout: &Value, rec: &Recorded) -> Vec<String> {
    let mut problems = Vec::new();
    for key in [
        "configById",
        "layout",
        "globalVariables",
        "userNodes",
        "playbackConfig",
    ] {
        if layout.get(key).is_none() {
            problems.push(format!(
                "the layout has no {key} (Foxglove's export format)"
            ));
        }
    }
    let configs = layout["configById"]
        .as_object()
        .cloned()
        .unwrap_or_default();
    let mut ids = Vec::new();
    leaves(&layout["layout"], &mut ids);
    ids.sort();
    let mut configured: Vec<String> = configs.keys().cloned().collect();
    configured.sort();
    if ids != configured {
        problems.push(format!(
            "panels in the tree {ids:?} vs configured {configured:?}"
        ));
    }
    for (id, config) in &configs {
        let kind = id.split('!').next().unwrap_or_default();
        match kind {
            "3D" => {
                let frame = config["followTf"].as_str().unwrap_or_default();
                let topics = config["topics"].as_object().cloned().unwrap_or_default();
                if topics.is_empty() {
                    problems.push(format!("{id}: shows no topic"));
                }
                for (topic, settings) in &topics {
                    if settings["visible"] != Value::Bool(true) {
                        continue;
                    }
                    let Some(t) = rec.get(topic) else {
                        problems.push(format!("{id}: no topic {topic} in the recording"));
                        continue;
                    };
                    // The names Foxglove's 3-D panel recognises a scene by.
                    let channel = (
                        t.schema_name.as_str(),
                        t.schema_encoding.as_str(),
                        t.message_encoding.as_str(),
                    );
                    if channel != ("foxglove.SceneUpdate", "jsonschema", "json") {
                        problems.push(format!("{id}: {topic} is {channel:?}"));
                        continue;
                    }
                    if t.messages.is_empty() {
                        problems.push(format!("{id}: {topic} has no messages"));
                    }
                    for m in &t.messages {
                        let entities = m["entities"].as_array().cloned().unwrap_or_default();
                        if entities.is_empty() {
                            problems.push(format!("{id}: a {topic} update has no entities"));
                        }
                        if let Some(e) = entities.iter().find(|e| e["frame_id"] != frame) {
                            problems.push(format!(
                                "{id}: entity {} is in frame {}, the panel follows {frame:?}",
                                e["id"], e["frame_id"]
                            ));
                        }
                    }
                }
            }
            "Plot" => {
                // Over log time (= drying time): our messages have no header stamp.
                if config["xAxisVal"] != "timestamp" {
                    problems.push(format!("{id}: x axis {}, not log time", config["xAxisVal"]));
                }
                let paths = config["paths"].as_array().cloned().unwrap_or_default();
                if paths.is_empty() {
                    problems.push(format!("{id}: plots nothing"));
                }
                for p in &paths {
                    if p["timestampMethod"] != "receiveTime" {
                        problems.push(format!("{id}: {} is not on log time", p["value"]));
                    }
                    let path = p["value"].as_str().unwrap_or_default();
                    check_path(rec, id, path, true, &mut problems);
                }
            }
            "RawMessages" => {
                let path = config["topicPath"].as_str().unwrap_or_default();
                check_path(rec, id, path, false, &mut problems);
            }
            other => problems.push(format!(
                "{id}: panel type {other} is not checked here; extend this test"
            )),
        }
    }
    problems
}

#[test]
fn every_topic_and_field_the_layout_names_is_in_a_real_recording() {
    let layout = layout();
    let found = problems(&layout, recording());
    assert!(found.is_empty(), "{LAYOUT}:\n  {}", found.join("\n  "));
    // The panels the issue asks for, so that none is dropped unnoticed.
    let text = layout.to_string();
    for wanted in [
        "\"/viz/scene\"",
        "\"/pnm/stats.saturation\"",
        "\"/pnm/stats.normalised_rate\"",
        "\"/dem/crack_counts.",
        "\"/dem/bond_breaks\"",
    ] {
        assert!(text.contains(wanted), "{LAYOUT} no longer reads {wanted}");
    }
}

/// The check itself: a layout naming a renamed topic or field, a plotted
/// non-number, or a scene in another frame is caught.
#[test]
fn a_renamed_topic_or_field_is_caught() {
    let rec = recording();
    let rename = |from: &str, to: &str| -> Vec<String> {
        let text = layout().to_string();
        assert!(text.contains(from), "the layout has no {from}");
        problems(&serde_json::from_str(&text.replace(from, to)).unwrap(), rec)
    };
    let cases = [
        (
            "/pnm/stats.saturation",
            "/pnm/stats.saturaton",
            "no such field",
        ),
        (
            "/pnm/stats.normalised_rate",
            "/pnm/stat.normalised_rate",
            "no topic",
        ),
        (
            "/dem/crack_counts.total",
            "/dem/crack_counts.period",
            "no such field",
        ),
        ("/pnm/stats.saturation", "/pnm/stats.period", "not a number"),
        ("\"/dem/bond_breaks\"", "\"/dem/bond_break\"", "no topic"),
        ("\"/viz/scene\"", "\"/viz/scenes\"", "no topic"),
        (
            "\"followTf\":\"world\"",
            "\"followTf\":\"map\"",
            "the panel follows",
        ),
    ];
    for (from, to, says) in cases {
        let found = rename(from, to);
        assert!(
            found.iter().any(|p| p.contains(says)),
            "{from} → {to}: expected a problem saying {says:?}, got {found:?}"
        );
    }
}

/// The main job ends by naming its output and the commands that show it,
/// and the layout those lines name is the one checked above.
#[test]
fn the_consumer_ends_by_naming_the_output_and_how_to_look_at_it() {
    let m = made();
    let err = &m.consumer_stderr;
    let last: Vec<&str> = err.lines().rev().take(3).collect();
    let run = m.run.display().to_string();
    assert!(last[2].ends_with(&format!("→ {run}")), "{err}");
    assert!(last[1].starts_with("figures:  "), "{err}");
    assert!(last[1].contains(&format!(" plot {run} --out ")), "{err}");
    assert!(last[0].starts_with("Foxglove: "), "{err}");
    assert!(last[0].contains(&format!(" scene {run} ")), "{err}");
    let layout = last[0].rsplit(' ').next().unwrap();
    assert_eq!(
        std::fs::canonicalize(layout).unwrap(),
        std::fs::canonicalize(workspace_root().join(LAYOUT)).unwrap(),
        "{err}"
    );
}
