//! Throat saturations of a real drying reach the 3-D views: the producer
//! writes them when the scene asks (`output.throats`), the consumer copies
//! them into its output, and `pnm-inspect` colours throats from the
//! consumer's file alone.

use std::process::{Command, Stdio};

use protocol::{Message, RecordingHeader, ThroatGeometry, ThroatSaturations};
use tests::bins::{binary, scratch_dir, workspace_root};
use tests::recording::read_all;

const SCENE: &[&str] = &[
    "--set",
    "lattice.particles=[3,3,4]",
    "--set",
    "output.throats=true",
    "--set",
    "frames.policy=\"every_event\"",
    "--quiet",
];

struct Throats {
    header: RecordingHeader,
    geometry: ThroatGeometry,
    frames: Vec<ThroatSaturations>,
    stats_saturation: Vec<(u64, f64)>,
}

fn throats(msgs: &[Message]) -> Throats {
    let mut header = None;
    let mut geometry = None;
    let mut frames = Vec::new();
    let mut stats_saturation = Vec::new();
    for m in msgs {
        match m {
            Message::Header(h) => header = Some(h.clone()),
            Message::ThroatGeometry(g) => {
                assert!(geometry.is_none(), "one geometry per recording");
                geometry = Some(g.clone());
            }
            Message::Throats(t) => frames.push(t.clone()),
            Message::Stats(s) => stats_saturation.push((s.seq, s.saturation)),
            _ => {}
        }
    }
    Throats {
        header: header.expect("header"),
        geometry: geometry.expect("/pnm/throat_geometry"),
        frames,
        stats_saturation,
    }
}

/// The network saturation is the volume-weighted mean of the throat
/// saturations (all throats have length L, so volume ∝ r²): the throat
/// topic and the drying curve describe the same liquid.
fn check_consistent(t: &Throats) {
    let g = &t.geometry;
    assert_eq!(g.len(), t.header.throat_count as usize);
    assert_eq!(
        g.surface.iter().filter(|&&s| s).count(),
        t.header.surface_throat_count as usize
    );
    assert!(g.axis.iter().all(|&a| a <= 2));
    let (lx, ly, lz) = {
        let [px, py, pz] = t.header.lattice;
        let l = t.header.pore_length_m;
        (
            l * f64::from(px - 1),
            l * f64::from(py - 1),
            l * f64::from(pz - 1),
        )
    };
    for c in &g.centre_m {
        assert!(c[0] >= 0.0 && c[0] <= lx && c[1] >= 0.0 && c[1] <= ly);
        assert!(
            c[2] >= 0.0 && c[2] <= lz,
            "throat centre {c:?} outside the body"
        );
    }
    assert_eq!(t.frames.len(), t.stats_saturation.len());
    let w: Vec<f64> = g.radius_m.iter().map(|r| r * r).collect();
    let total: f64 = w.iter().sum();
    for (f, &(seq, s)) in t.frames.iter().zip(&t.stats_saturation) {
        assert_eq!(f.seq, seq);
        assert_eq!(f.saturation.len(), g.len());
        assert!(f.saturation.iter().all(|s| (0.0..=1.0).contains(s)));
        let mean: f64 = f
            .saturation
            .iter()
            .zip(&w)
            .map(|(&s, w)| f64::from(s) * w)
            .sum::<f64>()
            / total;
        // f32 storage: 1e-6 relative per value.
        assert!(
            (mean - s).abs() < 1e-6,
            "frame {seq}: throats {mean} vs stats {s}"
        );
    }
    let first = t.frames.first().unwrap();
    let last = t.frames.last().unwrap();
    assert!(
        first.saturation.iter().all(|&s| s == 1.0),
        "frame 0 is saturated"
    );
    assert!(
        last.saturation.iter().all(|&s| s == 0.0),
        "the last frame is dry"
    );
}

#[test]
fn throat_saturations_flow_from_producer_through_consumer_to_the_views() {
    let dir = scratch_dir("throats");
    let drying = dir.join("drying.mcap");
    let st = Command::new(binary("pnm-producer"))
        .args(SCENE)
        .arg("--out")
        .arg(&drying)
        .status()
        .unwrap();
    assert!(st.success());
    let produced = throats(&read_all(&drying));
    check_consistent(&produced);

    let run = dir.join("run.mcap");
    let material = workspace_root().join("materials/stiff-alumina.toml");
    let st = Command::new(binary("dem-consumer"))
        .arg("--input")
        .arg(&drying)
        .arg("--material")
        .arg(&material)
        .args(["--quiet", "--out"])
        .arg(&run)
        .status()
        .unwrap();
    assert!(st.success());
    let copied = throats(&read_all(&run));
    assert_eq!(copied.geometry, produced.geometry);
    assert_eq!(copied.frames, produced.frames);

    // The views read throats from the consumer's file alone.
    let out = Command::new(binary("pnm-inspect"))
        .arg("info")
        .arg(&run)
        .arg("--json")
        .stderr(Stdio::inherit())
        .output()
        .unwrap();
    assert!(out.status.success());
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let t = &info["throats"];
    let count = produced.geometry.len();
    assert_eq!(t["throats"], produced.geometry.len());
    assert_eq!(t["saturation_frames"], produced.frames.len());
    let vtk = dir.join("vtk");
    let st = Command::new(binary("pnm-inspect"))
        .arg("export-vtk")
        .arg(&run)
        .arg(&vtk)
        .status()
        .unwrap();
    assert!(st.success());
    let throat_files = std::fs::read_dir(&vtk)
        .unwrap()
        .filter(|e| {
            let name = e.as_ref().unwrap().file_name();
            name.to_string_lossy().starts_with("throats_")
        })
        .count();
    assert!(
        throat_files >= 2,
        "a throat piece per exported frame, got {throat_files}"
    );

    // Foxglove: one cylinder per throat, liquid-coloured at frame 0 and
    // gas-coloured in the dry state.
    let rec = inspect::recording::Recording::open(&run).unwrap();
    let updates =
        inspect::scene::build_updates(&rec, &inspect::scene::SceneOptions::default()).unwrap();
    let colours = |u: &inspect::scene::TimedUpdate| {
        let e = u
            .update
            .entities
            .iter()
            .find(|e| e.id == "throats")
            .unwrap();
        e.cylinders.iter().map(|c| c.color).collect::<Vec<_>>()
    };
    let (first, last) = (colours(&updates[0]), colours(updates.last().unwrap()));
    assert_eq!(first.len(), count);
    assert_eq!(last.len(), count);
    assert!(first.iter().all(|c| *c == first[0]) && last.iter().all(|c| *c == last[0]));
    assert_ne!(first[0], last[0], "wet and dry throats differ in colour");
}

#[test]
fn throats_are_off_by_default_and_cost_nothing() {
    let dir = scratch_dir("throats-off");
    let drying = dir.join("drying.mcap");
    let st = Command::new(binary("pnm-producer"))
        .args(["--set", "lattice.particles=[3,3,4]", "--quiet", "--out"])
        .arg(&drying)
        .status()
        .unwrap();
    assert!(st.success());
    let msgs = read_all(&drying);
    assert!(
        !msgs
            .iter()
            .any(|m| matches!(m, Message::ThroatGeometry(_) | Message::Throats(_)))
    );
    let end = msgs
        .iter()
        .find_map(|m| match m {
            Message::DryingEnd(e) => Some(e.clone()),
            _ => None,
        })
        .unwrap();
    let e = end
        .effects
        .iter()
        .find(|e| e.name == "throat_frames")
        .unwrap();
    assert!(!e.enabled);
    assert_eq!(e.work, 0);
}
