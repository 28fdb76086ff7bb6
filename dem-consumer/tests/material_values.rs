//! The material side of the input checks: `particle_radius_m = nan` in a
//! material used to be accepted and the run "stalled" naming no key. Every
//! non-positive or non-finite radius, in the file or with `--set`, is
//! refused at set-up: exit 2, naming the file, key and value, with an
//! existing `--out` left byte-identical and nothing written.

#[path = "../../protocol/tests/support/exits.rs"]
mod exits;

use std::path::PathBuf;

use exits::*;

const BIN: &str = env!("CARGO_BIN_EXE_dem-consumer");
const OLD: &[u8] = b"an earlier output";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn a_material_radius_that_is_nan_or_not_positive_is_refused_by_key() {
    let d = scratch(env!("CARGO_TARGET_TMPDIR"), "dem-material-values", "radius");
    // A real producer recording (the fuzz corpus of the protocol crate).
    let input = root().join("protocol/tests/corpus/producer-stream.mcap");
    let alumina = root().join("materials/stiff-alumina.toml");
    let text = std::fs::read_to_string(&alumina).unwrap();
    assert!(
        text.contains("particle_radius_m = 250e-9"),
        "seed material changed"
    );
    std::fs::write(d.join("old.mcap"), OLD).unwrap();
    // A replay of the input with `material` to old.mcap.
    let replay = |material: &std::path::Path, extra: &[&str]| {
        let mut args = vec![
            "--input",
            input.to_str().unwrap(),
            "--material",
            material.to_str().unwrap(),
            "--out",
            "old.mcap",
            "--quiet",
        ];
        args.extend(extra);
        run_in(BIN, &args, &d)
    };
    for (value, shown) in [("nan", "NaN"), ("inf", "inf"), ("-1", "-1"), ("0", "0")] {
        // Through --set.
        let set = format!("particle_radius_m={value}");
        let o = replay(&alumina, &["--set", &set]);
        fails(
            &o,
            2,
            &[
                "stiff-alumina.toml",
                &format!("particle_radius_m = {shown}"),
            ],
        );
        // In the file itself.
        let file = d.join(format!("radius-{value}.toml"));
        std::fs::write(
            &file,
            text.replace(
                "particle_radius_m = 250e-9",
                &format!("particle_radius_m = {value}"),
            ),
        )
        .unwrap();
        let o = replay(&file, &[]);
        fails(
            &o,
            2,
            &[
                &format!("radius-{value}.toml"),
                &format!("particle_radius_m = {shown}"),
            ],
        );
        assert_eq!(std::fs::read(d.join("old.mcap")).unwrap(), OLD, "{value}");
    }
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}
