//! Scene values are refused by key before anything runs (issue 24, row
//! 13): arrays of the exact length, every positive quantity within a range
//! whose arithmetic stays finite. Exit 2, nothing written.

#[path = "../../protocol/tests/support/exits.rs"]
mod exits;

use exits::*;

const BIN: &str = env!("CARGO_BIN_EXE_pnm-producer");

/// Row 13: `lattice.particles` with a fourth element (a number, −1 or a
/// string) is refused instead of losing it; `forces.scale_n = 1e308`,
/// `lattice.particle_radius_m = 1e300` (infinite forces, NaN rates before)
/// and other out-of-range magnitudes are refused naming key and range.
#[test]
fn row13_scene_values_are_checked_by_key() {
    let d = scratch(env!("CARGO_TARGET_TMPDIR"), "pnm-input-validation", "row13");
    for (set, needles) in [
        (
            "lattice.particles=[5,5,10,1000000]",
            &[
                "lattice.particles",
                "[5, 5, 10, 1000000]",
                "exactly 3 elements",
            ][..],
        ),
        (
            "lattice.particles=[5,5,10,-1]",
            &["lattice.particles", "exactly 3 elements"],
        ),
        (
            "lattice.particles=[5,5,10,\"x\"]",
            &["lattice.particles", "exactly 3 elements"],
        ),
        (
            "forces.scale_n=1e308",
            &["forces.scale_n = 1e308", "1e-30..=1e30"],
        ),
        (
            "lattice.particle_radius_m=1e300",
            &["lattice.particle_radius_m = 1e300", "1e-30..=1e30"],
        ),
        (
            "lattice.particle_radius_m=nan",
            &["lattice.particle_radius_m = NaN"],
        ),
        ("air.temperature_k=1e300", &["air.temperature_k = 1e300"]),
        (
            "frames.keyframe_interval=0",
            &["frames.keyframe_interval = 0"],
        ),
    ] {
        let o = run_in(BIN, &["--set", set, "--out", "x.mcap", "--quiet"], &d);
        fails(&o, 2, needles);
        assert!(!d.join("x.mcap").exists(), "{set}");
    }
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}
