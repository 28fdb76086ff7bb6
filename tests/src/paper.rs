//! Running the paper's cases end to end: a drying recording written to an
//! MCAP file by the producer library, replayed by the consumer's own
//! command line (in process), results read back from the output files.

use std::path::{Path, PathBuf};

use clap::Parser;
use protocol::transport::mcap::McapSink;
use protocol::{DryingStats, Message, RunSummary};

use crate::bins::workspace_root;
use crate::recording::{read_all, summary};

/// A scene file under `scenes/`.
pub fn scene_path(name: &str) -> PathBuf {
    workspace_root().join("scenes").join(format!("{name}.toml"))
}

/// A material file under `materials/`.
pub fn material_path(name: &str) -> PathBuf {
    workspace_root()
        .join("materials")
        .join(format!("{name}.toml"))
}

/// Output directory of a reproduction case, emptied.
pub fn case_dir(case: &str) -> PathBuf {
    let dir = workspace_root().join("out").join("reproduce").join(case);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("create {}: {e}", dir.display()));
    dir
}

/// Dry a scene (with `key=value` overrides) into `out`; returns the drying curve.
pub fn produce(scene: &Path, overrides: &[String], out: &Path) -> Vec<DryingStats> {
    let scene = pnm_producer::Scene::load(Some(scene), overrides)
        .unwrap_or_else(|e| panic!("scene {}: {e}", scene.display()));
    let mut sink = McapSink::create_file(out).unwrap_or_else(|e| panic!("{e}"));
    pnm_producer::run(&scene, &mut sink, &mut pnm_producer::Silent)
        .unwrap_or_else(|e| panic!("drying {}: {e}", out.display()));
    drop(sink);
    drying_curve(&read_all(out))
}

pub fn drying_curve(msgs: &[Message]) -> Vec<DryingStats> {
    msgs.iter()
        .filter_map(|m| match m {
            Message::Stats(s) => Some(s.clone()),
            _ => None,
        })
        .collect()
}

/// Replay `input` with the consumer's command line, `args` after
/// `--input … --quiet`; the outputs are the `.mcap` files it writes into
/// `out_dir`, which must hold nothing else (it is created here).
pub fn consume(input: &Path, args: &[String], out_dir: &Path) -> Vec<(PathBuf, RunSummary)> {
    std::fs::create_dir_all(out_dir).unwrap_or_else(|e| panic!("{}: {e}", out_dir.display()));
    let mut argv = vec![
        "dem-consumer".to_string(),
        "--input".into(),
        input.display().to_string(),
        "--quiet".into(),
        "--out-dir".into(),
        out_dir.display().to_string(),
    ];
    argv.extend(args.iter().cloned());
    let cli = dem_consumer::cli::Cli::try_parse_from(&argv)
        .unwrap_or_else(|e| panic!("consumer arguments {argv:?}: {e}"));
    let code = dem_consumer::cli::run(cli).unwrap_or_else(|e| panic!("consumer: {e}"));
    assert_eq!(code, 0, "consumer exit code for {argv:?}");
    let mut outs: Vec<PathBuf> = std::fs::read_dir(out_dir)
        .unwrap_or_else(|e| panic!("{}: {e}", out_dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap"))
        .collect();
    outs.sort();
    outs.into_iter()
        .map(|p| {
            let s = summary(&read_all(&p))
                .unwrap_or_else(|| panic!("{} has no run summary", p.display()));
            (p, s)
        })
        .collect()
}

/// Linear interpolation of `y(x)` on a curve sampled at decreasing `x`
/// (saturation falls during drying); `None` outside the sampled range.
pub fn at_saturation(curve: &[(f64, f64)], s: f64) -> Option<f64> {
    curve.windows(2).find_map(|w| {
        let ((s0, y0), (s1, y1)) = (w[0], w[1]);
        if (s1..=s0).contains(&s) {
            let t = if s0 == s1 { 0.0 } else { (s0 - s) / (s0 - s1) };
            Some(y0 + t * (y1 - y0))
        } else {
            None
        }
    })
}

/// Mean and sample standard deviation, as the study tables give them.
pub use study::gather::mean_std;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_on_a_falling_axis() {
        let c = [(1.0, 1.0), (0.5, 0.0), (0.0, 0.0)];
        assert_eq!(at_saturation(&c, 0.75), Some(0.5));
        assert_eq!(at_saturation(&c, 1.5), None);
    }

    #[test]
    fn sample_std() {
        let (m, s) = mean_std(&[1.0, 3.0]);
        assert_eq!(m, 2.0);
        assert!((s - 2f64.sqrt()).abs() < 1e-15);
    }
}
