//! Fuzz target: the material decoder (`MaterialSource::parse`, `set`
//! overrides, `validate`, `resolve` against a header).
//! Seeds: the shipped `materials/*.toml`. Each case parses a mutated
//! material (key/value edits and byte mutations, see
//! `protocol/tests/support/fuzz_toml.rs`), applies up to two random
//! `key=value` overrides, validates it and resolves it against the
//! default recording's radius and force scale (and now and then another).
//!
//! Property: no panic, no case slower than `CASE_LIMIT`; a refusal is a
//! `DemError` of the set-up kinds (`Material` naming the file, `Mismatch`
//! or `Geometry`: exit 2) with a message.
//!
//! Default 50 000 cases (CI: ~10 s on a 2-vCPU machine); the long job:
//! `FUZZ_CASES=1000000 nice -n 19 cargo test --release -p dem-consumer --test fuzz_material`.

#[path = "../../protocol/tests/support/fuzz.rs"]
mod fuzz;
#[path = "../../protocol/tests/support/fuzz_toml.rs"]
mod fuzz_toml;

use std::path::PathBuf;

use dem_consumer::{DemError, MaterialSource};

const DEFAULT_CASES: u64 = 50_000;
const NAME: &str = "<fuzz material>";

fn seeds() -> Vec<Vec<u8>> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../materials");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    paths.sort();
    assert!(paths.len() >= 2, "materials not found in {}", dir.display());
    paths.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

#[test]
fn fuzz_material_toml() {
    let seeds = seeds();
    let keys = fuzz_toml::all_keys(&seeds);
    let mut resolved = 0u64;
    let report = fuzz::run(
        "material",
        DEFAULT_CASES,
        |rng| {
            let text = fuzz_toml::mutate_text(rng, &seeds, &keys);
            let mut overrides = Vec::new();
            while rng.one_in(4) && overrides.len() < 2 {
                let key = if rng.one_in(8) {
                    "no.such.key".to_string()
                } else {
                    rng.pick(&keys).join(".")
                };
                overrides.push(format!("{key}={}", fuzz_toml::value(rng)));
            }
            // The default recording's radius and force scale, or others.
            let header = if rng.one_in(4) {
                *rng.pick(&[
                    (2.5e-7, 1.0),
                    (1e-300, 1e300),
                    (1.0, f64::MIN_POSITIVE),
                    (2.5e-7, 0.0),
                ])
            } else {
                (2.5e-7, 7e-8)
            };
            (text, overrides, header)
        },
        |(text, overrides, header)| resolved += u64::from(check(text, overrides, *header)),
        |(text, overrides, header)| {
            let mut out = text.clone();
            out.extend_from_slice(
                format!("\n# overrides {overrides:?}, header {header:?}\n").as_bytes(),
            );
            out
        },
    );
    // (Not for a rerun of a few cases.) The edits stay close enough to real materials that some resolve.
    assert!(
        report.cases < 1000 || resolved * 50 >= report.cases,
        "only {resolved} of {} mutated materials resolved",
        report.cases
    );
}

/// The properties of one case; true when the material resolved.
fn check(text: &[u8], overrides: &[String], (radius, force_scale): (f64, f64)) -> bool {
    let text = String::from_utf8_lossy(text);
    let result = MaterialSource::parse(NAME, "fuzz", &text).and_then(|mut src| {
        for o in overrides {
            src.set(o)?;
        }
        src.validate()?;
        src.resolve(radius, force_scale)
    });
    match result {
        Ok(_) => true,
        Err(e) => {
            let text = e.to_string();
            assert!(!text.is_empty());
            match &e {
                DemError::Material { path, .. } => assert_eq!(path, NAME, "{text}"),
                DemError::Mismatch(_) | DemError::Geometry(_) => {}
                other => panic!("not a set-up error (exit 2): {other:?}"),
            }
            false
        }
    }
}
