//! Fuzz target: the scene decoder (`Scene::load`: TOML, `--set`
//! overrides, array lengths, validation, the radii file it names).
//! Seeds: the shipped `scenes/*.toml` and `default-scene.toml`, a
//! valid radii file. Each case writes a mutated scene (key/value edits
//! and byte mutations, see `support/fuzz_toml.rs`), sometimes a mutated
//! radii file it names and 1–2 random `--set` overrides, and loads it.
//!
//! Property: no panic, no case slower than `CASE_LIMIT`; a refusal is an
//! `Error` of the bad-input class (exit 2) with a message; an accepted
//! scene validates, fits the memory check or is refused by it naming
//! `lattice.particles`, and its `to_toml` (what the header records) loads
//! back to the same scene.
//!
//! Default 20 000 cases (CI: ~10 s on a 2-vCPU machine); the long job:
//! `FUZZ_CASES=1000000 nice -n 19 cargo test --release -p pnm-producer --test fuzz_scene`.

#[path = "../../protocol/tests/support/fuzz.rs"]
mod fuzz;
#[path = "../../protocol/tests/support/fuzz_toml.rs"]
mod fuzz_toml;

use std::path::PathBuf;

use pnm_producer::{Error, Scene};

const DEFAULT_CASES: u64 = 20_000;

fn seeds() -> Vec<Vec<u8>> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut paths: Vec<PathBuf> = std::fs::read_dir(root.join("../scenes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    paths.push(root.join("default-scene.toml"));
    paths.sort();
    let seeds: Vec<Vec<u8>> = paths.iter().map(|p| std::fs::read(p).unwrap()).collect();
    assert!(seeds.len() >= 5, "scenes not found");
    seeds
}

#[test]
fn fuzz_scene_toml() {
    let seeds = seeds();
    let keys = fuzz_toml::all_keys(&seeds);
    let known = Scene::known_keys();
    // A radii file for the default lattice (360 throats), one radius a line.
    let radii_seed = vec![
        (0..360)
            .map(|i| format!("{:e}\n", 1.0e-7 + 1e-10 * f64::from(i % 7)))
            .collect::<String>()
            .into_bytes(),
    ];
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fuzz-scene");
    std::fs::create_dir_all(&dir).unwrap();
    let scene_path = dir.join("scene.toml");
    let radii_path = dir.join("radii.txt");
    let mut accepted = 0u64;
    let report = fuzz::run(
        "scene",
        DEFAULT_CASES,
        |rng| {
            let mut text = fuzz_toml::mutate_text(rng, &seeds, &keys);
            if rng.one_in(8) {
                text.extend_from_slice(b"\n[network]\nradii_file = \"radii.txt\"\n");
            }
            let radii = if rng.one_in(2) {
                radii_seed[0].clone()
            } else {
                fuzz::mutate(
                    rng,
                    &radii_seed,
                    &[b"\n", b"-", b"e", b"nan", b"#", b"1e300"],
                )
            };
            let mut overrides = Vec::new();
            while rng.one_in(4) && overrides.len() < 2 {
                let key = if rng.one_in(8) {
                    "no.such.key"
                } else {
                    rng.pick(&known).as_str()
                };
                let value = fuzz_toml::value(rng).to_string();
                overrides.push(format!("{key}={value}"));
            }
            (text, radii, overrides)
        },
        |(text, radii, overrides)| {
            // Unlinked first: ext4 flushes a file truncated by a rewrite
            // (auto_da_alloc), 1.5 ms a write.
            for (path, bytes) in [(&scene_path, text), (&radii_path, radii)] {
                let _ = std::fs::remove_file(path);
                std::fs::write(path, bytes).unwrap();
            }
            accepted += u64::from(check(&scene_path, overrides));
        },
        |(text, radii, overrides)| {
            let mut out = text.clone();
            out.extend_from_slice(b"\n# ---- radii file ----\n");
            out.extend_from_slice(radii);
            out.extend_from_slice(format!("\n# ---- overrides: {overrides:?}\n").as_bytes());
            out
        },
    );
    // (Not for a rerun of a few cases.) The edits stay close enough to real scenes that some load.
    assert!(
        report.cases < 1000 || accepted * 50 >= report.cases,
        "only {accepted} of {} mutated scenes loaded",
        report.cases
    );
}

/// The properties of one case; true when the scene was accepted.
fn check(path: &std::path::Path, overrides: &[String]) -> bool {
    match Scene::load(Some(path), overrides) {
        Ok(scene) => {
            scene.validate().expect("a loaded scene validates");
            if let Err(e) = scene.check_memory() {
                assert!(
                    matches!(&e, Error::InvalidValue { key, .. } if key == "lattice.particles")
                );
            }
            let again = Scene::from_toml_str(&scene.to_toml(), "<to_toml>")
                .unwrap_or_else(|e| panic!("the effective scene does not parse back: {e}"));
            assert_eq!(again, scene, "to_toml does not round-trip");
            true
        }
        Err(e) => {
            assert!(e.is_bad_input(), "not a bad-input error (exit 2): {e:?}");
            assert!(!e.to_string().is_empty());
            false
        }
    }
}
