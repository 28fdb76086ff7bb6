//! Shared by the study tests: the binaries, scratch directories, study
//! files and running `pnm-study`.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("study/ lives in the workspace")
        .to_path_buf()
}

pub fn pnm_study() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_pnm-study"))
}

/// The two binaries pnm-study drives, next to it (cargo builds only the
/// binaries of the package under test, so with `-p study` they must have
/// been built before; `cargo test --workspace` builds them).
pub fn require_binaries() {
    let dir = pnm_study().parent().expect("bin dir").to_path_buf();
    for name in ["pnm-producer", "dem-consumer"] {
        assert!(
            dir.join(name).is_file(),
            "{name} is not in {}: build it first with `cargo build --release -p pnm-producer -p \
             dem-consumer` (cargo test -p study builds only pnm-study)",
            dir.display()
        );
    }
}

/// A fresh scratch directory under target/, unique per test.
pub fn scratch(test: &str) -> PathBuf {
    let dir = workspace_root()
        .join("target")
        .join("study-tests")
        .join(test);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// A study of the built-in 5×5×10 scene written into `dir/name.toml`,
/// outputs in `dir/out-<name>`; `extra` is appended (TOML).
pub fn study(
    dir: &Path,
    name: &str,
    seeds: &str,
    regimes: &str,
    mechanics: &str,
    extra: &str,
) -> PathBuf {
    let root = workspace_root();
    let text = format!(
        "[output]\ndir = \"out-{name}\"\n\n[drying]\nscenes = [\"{scene}\"]\nseeds = {seeds}\nregimes = {regimes}\n\n\
         [mechanics]\nmaterials = [\"{material}\"]\n{mechanics}\n{extra}\n",
        scene = root.join("scenes/default.toml").display(),
        material = root.join("materials/stiff-alumina.toml").display(),
    );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).expect("write study");
    path
}

pub fn run(args: &[&str]) -> Output {
    run_env(args, &[])
}

pub fn run_env(args: &[&str], env: &[(&str, &str)]) -> Output {
    require_binaries();
    let mut c = Command::new(pnm_study());
    c.args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run pnm-study")
}

pub fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Plans a study through the library, as pnm-study does.
pub fn plan(study_file: &Path) -> study::Plan {
    require_binaries();
    let s = study::Study::load(study_file).unwrap_or_else(|e| panic!("{e}"));
    // Next to pnm-study, as the binary looks for them.
    let dir = pnm_study().parent().unwrap().to_path_buf();
    let b = study::Binaries {
        producer: dir.join("pnm-producer"),
        consumer: dir.join("dem-consumer"),
    };
    study::Plan::new(&s, &b).unwrap_or_else(|e| panic!("{e}"))
}

/// Modification times of every output of the given tasks.
pub fn mtimes(plan: &study::Plan, ids: &[&str]) -> Vec<(PathBuf, std::time::SystemTime)> {
    let mut v = Vec::new();
    for t in plan.tasks.iter().filter(|t| ids.contains(&t.id.as_str())) {
        for p in std::iter::once(&t.drying).chain(t.replays.iter().map(|r| &r.path)) {
            let m = std::fs::metadata(p)
                .and_then(|m| m.modified())
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            v.push((p.clone(), m));
        }
    }
    v
}

/// Lines of the study's runs.log.
pub fn runs_log(plan: &study::Plan) -> Vec<String> {
    std::fs::read_to_string(study::runs_log(&plan.study))
        .unwrap_or_default()
        .lines()
        .map(str::to_string)
        .collect()
}
