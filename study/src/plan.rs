//! From a study to its tasks: one task per (scene, regime, seed) — the
//! drying, then its replay against every material set, in one
//! `dem-consumer` process that reads the drying once.
//!
//! Names are derived from the inputs only, so planning the same study
//! again (from anywhere, at any time) gives the same names and a finished
//! output is found again: a task is `<scene>-<regime>-seed<N>-<hash>`, the
//! hash over the scene file's bytes, the drying overrides, the regime and
//! the seed; its replays go to `replays/<task>-m<hash>/`, that hash over
//! the material files' bytes, the mechanics overrides and the sweeps. So a
//! changed input gets new outputs, and never reuses stale ones. (Not
//! hashed: the binaries themselves, and files a scene refers to, such as
//! `network.radii_file`.)
//!
//! Planning also has the binaries check the study's settings before any
//! work: `pnm-producer --print-scene` for every scene and regime, and the
//! material sets through `dem-consumer`, which refuses bad material keys
//! before it opens its input.

use std::path::{Path, PathBuf};
use std::process::Command;

use serde::Serialize;

use crate::binaries::Binaries;
use crate::error::{Result, StudyError};
use crate::hash::StableHash;
use crate::study_file::{Regime, Study};

/// Cost model of the estimate (measured 2026-12-22 on the 2-vCPU sandbox,
/// one thread): a drying costs this many CPU-seconds per pore node and
/// frame (5×5×10: 0.02 s; 10×10×20: 0.26 s for 99 frames)…
pub const DRYING_CORE_S_PER_NODE_FRAME: f64 = 1.7e-6;
/// …and a dynamic-engine replay relaxes this many bond-steps per CPU-second,
/// frame overhead included (5×5×10, 500 steps × 83 frames: 1.4 s). The
/// static engine is not modelled: its replays are counted as dynamic ones.
pub const REPLAY_BOND_STEPS_PER_CORE_S: f64 = 1.9e7;
/// `relaxation.max_steps` when a material file gives none (dem-consumer's default).
const DEFAULT_MAX_STEPS: u64 = 500;

/// One replay output of a task.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Replay {
    /// The material set's name, as dem-consumer names it.
    pub set: String,
    pub path: PathBuf,
}

/// One drying and its replays: one Slurm array element.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Task {
    pub index: usize,
    pub id: String,
    /// The scene file's stem (the table's `scene` column).
    pub scene_name: String,
    pub scene: PathBuf,
    pub regime: Regime,
    pub seed: u64,
    pub drying: PathBuf,
    pub replay_dir: PathBuf,
    pub replays: Vec<Replay>,
    /// stdout and stderr of the task's two processes.
    pub log: PathBuf,
    pub producer_args: Vec<String>,
    /// Without `--threads`, which the runner adds.
    pub consumer_args: Vec<String>,
    pub estimate_core_s: f64,
}

/// A material set of the study: a material file, after sweeps.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct MaterialSet {
    pub name: String,
    /// File name in a task's replay directory.
    pub file_name: String,
    /// For the cost estimate.
    pub max_steps: u64,
}

/// The study's tasks and what they cost.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    #[serde(skip)]
    pub study: Study,
    pub study_file: PathBuf,
    pub sets: Vec<MaterialSet>,
    pub tasks: Vec<Task>,
    pub dryings: usize,
    pub replays: usize,
    pub estimate_core_hours: f64,
}

impl Plan {
    /// Plans `study`, having `binaries` check its settings first.
    pub fn new(study: &Study, binaries: &Binaries) -> Result<Self> {
        let sets = material_sets(study)?;
        check_materials(study, binaries)?;
        let mech_hash = {
            let mut h = StableHash::default();
            h.part(b"pnm-study mechanics v1");
            for m in &study.materials {
                h.part(&read(m)?);
            }
            for s in &study.mechanics_set {
                h.part(b"set").part(s.as_bytes());
            }
            for s in &study.sweeps {
                h.part(b"sweep").part(s.key.as_bytes());
                for v in &s.values {
                    h.part(v.as_bytes());
                }
            }
            h.short()
        };
        let replay_core_s_per_bond_frame: f64 = sets
            .iter()
            .map(|s| s.max_steps as f64 / REPLAY_BOND_STEPS_PER_CORE_S)
            .sum();

        let mut tasks = Vec::new();
        for scene in &study.scenes {
            let scene_bytes = read(scene)?;
            let scene_name = clean(&scene.file_stem().unwrap_or_default().to_string_lossy());
            for &regime in &study.regimes {
                let size = check_scene(study, binaries, scene, regime)?;
                let core_s = size.pore_nodes * size.frames * DRYING_CORE_S_PER_NODE_FRAME
                    + size.bonds * size.frames * replay_core_s_per_bond_frame;
                for &seed in &study.seeds {
                    let mut h = StableHash::default();
                    h.part(b"pnm-study drying v1").part(&scene_bytes);
                    for s in &study.drying_set {
                        h.part(b"set").part(s.as_bytes());
                    }
                    h.part(regime.as_str().as_bytes())
                        .part(seed.to_string().as_bytes());
                    let id = format!("{scene_name}-{}-seed{seed}-{}", regime.as_str(), h.short());
                    let out = &study.out_dir;
                    let drying = out.join("dryings").join(format!("{id}.mcap"));
                    let replay_dir = out.join("replays").join(format!("{id}-m{mech_hash}"));
                    let replays = sets
                        .iter()
                        .map(|s| Replay {
                            set: s.name.clone(),
                            path: replay_dir.join(&s.file_name),
                        })
                        .collect();
                    tasks.push(Task {
                        index: tasks.len(),
                        scene_name: scene_name.clone(),
                        scene: scene.clone(),
                        regime,
                        seed,
                        producer_args: producer_args(study, scene, regime, Some(seed), &drying),
                        consumer_args: consumer_args(study, &drying, &replay_dir),
                        log: out.join("logs").join(format!("{id}.log")),
                        drying,
                        replay_dir,
                        replays,
                        estimate_core_s: core_s,
                        id,
                    });
                }
            }
        }
        let estimate_core_hours = tasks.iter().map(|t| t.estimate_core_s).sum::<f64>() / 3600.0;
        Ok(Self {
            study: study.clone(),
            study_file: study.file.clone(),
            dryings: tasks.len(),
            replays: tasks.len() * sets.len(),
            sets,
            tasks,
            estimate_core_hours,
        })
    }

    /// Where the task list is written.
    pub fn tasks_file(&self) -> PathBuf {
        self.study.out_dir.join("tasks.json")
    }

    /// Writes the task list (`tasks.json`: this plan as JSON).
    pub fn write(&self) -> Result<PathBuf> {
        let path = self.tasks_file();
        let mut text = serde_json::to_string_pretty(self).map_err(|e| StudyError::Output {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        text.push('\n');
        crate::write_file(&path, text.as_bytes())?;
        Ok(path)
    }

    /// One line on what the plan holds and costs.
    pub fn describe(&self) -> String {
        let s = &self.study;
        format!(
            "study {}: {} dryings ({} scene(s) × {} regime(s) × {} seed(s)), {} replays \
             ({} material set(s) each); estimated {:.3} core-hours",
            s.name,
            self.dryings,
            s.scenes.len(),
            s.regimes.len(),
            s.seeds.len(),
            self.replays,
            self.sets.len(),
            self.estimate_core_hours
        )
    }
}

/// The material sets, named as dem-consumer names its `--out-dir` files:
/// the material's `name` (else its file stem), then `-key=value` per sweep.
fn material_sets(study: &Study) -> Result<Vec<MaterialSet>> {
    let mut sets: Vec<(String, u64)> = Vec::new();
    for (i, path) in study.materials.iter().enumerate() {
        let text = String::from_utf8_lossy(&read(path)?).into_owned();
        let key = format!("mechanics.materials[{i}]");
        let table: toml::Table =
            text.parse()
                .map_err(|e: toml::de::Error| StudyError::Rejected {
                    file: study.file.clone(),
                    key: key.clone(),
                    binary: "dem-consumer",
                    message: format!("{}: {}", path.display(), e.to_string().trim_end()),
                })?;
        let name = match table.get("name") {
            Some(toml::Value::String(s)) => s.clone(),
            _ => path
                .file_stem()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned(),
        };
        let mut max_steps = table
            .get("relaxation")
            .and_then(|r| r.get("max_steps"))
            .and_then(toml::Value::as_integer)
            .map_or(DEFAULT_MAX_STEPS, |v| v.max(1) as u64);
        for s in &study.mechanics_set {
            if let Some(("relaxation.max_steps", v)) = s.split_once('=').map(|(k, v)| (k.trim(), v))
                && let Ok(v) = v.trim().parse::<u64>()
            {
                max_steps = v;
            }
        }
        sets.push((name, max_steps));
    }
    for sweep in &study.sweeps {
        let mut next = Vec::new();
        for (name, steps) in &sets {
            for v in &sweep.values {
                let steps = if sweep.key == "relaxation.max_steps" {
                    v.parse().unwrap_or(*steps)
                } else {
                    *steps
                };
                next.push((format!("{name}-{}={v}", sweep.key), steps));
            }
        }
        sets = next;
    }
    let mut out: Vec<MaterialSet> = Vec::new();
    for (name, max_steps) in sets {
        let file_name = format!("{}.mcap", clean(&name));
        if out.iter().any(|s| s.file_name == file_name) {
            return Err(StudyError::Invalid {
                file: study.file.clone(),
                key: "mechanics.materials".into(),
                reason: format!(
                    "two material sets are both named {name:?}; give the files distinct `name`s"
                ),
            });
        }
        out.push(MaterialSet {
            name,
            file_name,
            max_steps,
        });
    }
    Ok(out)
}

/// dem-consumer's rule for an output file name: characters other than
/// `A-Za-z0-9._=+-` become `_`.
fn clean(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._=+-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

fn read(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| StudyError::io(path, e))
}

fn producer_args(
    study: &Study,
    scene: &Path,
    regime: Regime,
    seed: Option<u64>,
    out: &Path,
) -> Vec<String> {
    let mut a = vec!["--scene".to_string(), scene.display().to_string()];
    for s in &study.drying_set {
        a.push("--set".into());
        a.push(s.clone());
    }
    a.push("--set".into());
    a.push(format!("liquid.regime={}", regime.as_str()));
    if let Some(seed) = seed {
        a.push("--seed".into());
        a.push(seed.to_string());
    }
    a.push("--out".into());
    a.push(out.display().to_string());
    a.push("--quiet".into());
    a
}

fn consumer_args(study: &Study, input: &Path, out_dir: &Path) -> Vec<String> {
    let mut a = vec!["--input".to_string(), input.display().to_string()];
    for m in &study.materials {
        a.push("--material".into());
        a.push(m.display().to_string());
    }
    for s in &study.mechanics_set {
        a.push("--set".into());
        a.push(s.clone());
    }
    for s in &study.sweeps {
        a.push("--sweep".into());
        a.push(format!("{}={}", s.key, s.values.join(",")));
    }
    a.push("--out-dir".into());
    a.push(out_dir.display().to_string());
    a.push("--quiet".into());
    a
}

/// The size of a drying, for the estimate.
struct Size {
    pore_nodes: f64,
    bonds: f64,
    frames: f64,
}

/// Has the producer print the effective scene (which checks every key and
/// value) and reads the lattice and frame spacing from it.
fn check_scene(study: &Study, binaries: &Binaries, scene: &Path, regime: Regime) -> Result<Size> {
    let scene_index = study.scenes.iter().position(|s| s == scene).unwrap_or(0);
    let mut args = producer_args(study, scene, regime, None, Path::new("-"));
    args.truncate(args.len() - 3); // no --out - --quiet
    args.push("--print-scene".into());
    let out = Command::new(&binaries.producer)
        .args(&args)
        .output()
        .map_err(|e| StudyError::io(&binaries.producer, e))?;
    let rejected = |message: String| StudyError::Rejected {
        file: study.file.clone(),
        key: format!(
            "drying.scenes[{scene_index}] with drying.set and regime {}",
            regime.as_str()
        ),
        binary: "pnm-producer",
        message,
    };
    if !out.status.success() {
        return Err(rejected(
            String::from_utf8_lossy(&out.stderr).trim_end().to_string(),
        ));
    }
    let table: toml::Table = String::from_utf8_lossy(&out.stdout)
        .parse()
        .map_err(|e: toml::de::Error| rejected(format!("--print-scene output: {e}")))?;
    let particles: Vec<f64> = table
        .get("lattice")
        .and_then(|l| l.get("particles"))
        .and_then(toml::Value::as_array)
        .map(|a| {
            a.iter()
                .filter_map(toml::Value::as_integer)
                .map(|v| v as f64)
                .collect()
        })
        .unwrap_or_default();
    let [px, py, pz] = particles[..] else {
        return Err(rejected(
            "--print-scene gave no lattice.particles = [x, y, z]".into(),
        ));
    };
    let frames = table
        .get("frames")
        .filter(|f| f.get("policy").and_then(toml::Value::as_str) == Some("delta_saturation"))
        .and_then(|f| f.get("delta_saturation"))
        .and_then(toml::Value::as_float)
        .filter(|d| *d > 0.0)
        .map_or(100.0, |d| (1.0 / d).ceil());
    Ok(Size {
        pore_nodes: (px - 1.0) * (py - 1.0) * (pz - 1.0),
        bonds: (px - 1.0) * py * pz + px * (py - 1.0) * pz + px * py * (pz - 1.0),
        frames,
    })
}

/// Has dem-consumer check the material sets: it refuses bad files, keys
/// and sweep values before it opens its input, so an input that does not
/// exist separates the two — an error naming that input means the
/// materials passed. (Should a future dem-consumer open its input first,
/// this check passes everything and the replays report the error.)
fn check_materials(study: &Study, binaries: &Binaries) -> Result<()> {
    let dir = std::env::temp_dir().join(format!("pnm-study-check-{}", std::process::id()));
    let input = dir.join("no-recording-here.mcap");
    let mut args = consumer_args(study, &input, &dir.join("out"));
    args.retain(|a| a != "--quiet");
    let out = Command::new(&binaries.consumer)
        .args(&args)
        .output()
        .map_err(|e| StudyError::io(&binaries.consumer, e))?;
    let _ = std::fs::remove_dir_all(&dir);
    let stderr = String::from_utf8_lossy(&out.stderr);
    if out.status.success() || stderr.contains(&input.display().to_string()) {
        return Ok(());
    }
    Err(StudyError::Rejected {
        file: study.file.clone(),
        key: "mechanics (materials, set, sweep)".into(),
        binary: "dem-consumer",
        message: stderr.trim_end().to_string(),
    })
}
