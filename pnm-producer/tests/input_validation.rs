//! Scene values are refused by key before anything runs: arrays of the exact length, every positive quantity within a range
//! whose arithmetic stays finite. Exit 2, nothing written.

#[path = "../../protocol/tests/support/exits.rs"]
mod exits;

use exits::*;

const BIN: &str = env!("CARGO_BIN_EXE_pnm-producer");

/// `lattice.particles` with a fourth element (a number, −1 or a
/// string) is refused instead of losing it; `forces.scale_n = 1e308`,
/// `lattice.particle_radius_m = 1e300` (infinite forces, NaN rates before)
/// and other out-of-range magnitudes are refused naming key and range.
#[test]
fn scene_values_are_checked_by_key() {
    let d = scratch(
        env!("CARGO_TARGET_TMPDIR"),
        "pnm-input-validation",
        "scenes",
    );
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

/// `air.gas_pressure_pa=1e30` used to stall the drying ("evaporates 0
/// kg/s") naming no key. Every air and liquid property has a physical
/// range; a value outside it (either side, and NaN) exits 2 naming the
/// key, the value and the range, and writes nothing.
#[test]
fn air_and_liquid_properties_outside_their_physical_range_are_refused_by_key() {
    let d = scratch(
        env!("CARGO_TARGET_TMPDIR"),
        "pnm-input-validation",
        "physical-ranges",
    );
    for (key, range, bad) in [
        (
            "air.gas_pressure_pa",
            "1..=1e8 Pa",
            &["1e30", "0.5", "nan"][..],
        ),
        ("air.temperature_k", "150..=650 K", &["1e30", "10", "inf"]),
        (
            "air.vapour_diffusivity_m2_s",
            "1e-9..=10 m²/s",
            &["1e30", "1e-12"],
        ),
        (
            "air.vapour_molar_mass_kg_mol",
            "0.001..=1 kg/mol",
            &["1e30", "1e-6"],
        ),
        (
            "water.saturation_vapour_pressure_pa",
            "0.001..=2.3e7 Pa",
            &["1e-30", "nan"],
        ),
        ("water.density_kg_m3", "50..=25000 kg/m³", &["1e-30", "1e6"]),
        (
            "water.surface_tension_n_m",
            "0.0001..=1 N/m",
            &["1e30", "1e-9"],
        ),
        (
            "water.kinematic_viscosity_m2_s",
            "1e-13..=1000 m²/s",
            &["1e30", "1e-15"],
        ),
    ] {
        for value in bad {
            let set = format!("{key}={value}");
            let o = run_in(BIN, &["--set", &set, "--out", "x.mcap", "--quiet"], &d);
            let shown = match *value {
                "nan" => "NaN",
                "inf" => "inf",
                v => v,
            };
            fails(&o, 2, &[&format!("{key} = {shown}"), range, "out of range"]);
            assert!(!d.join("x.mcap").exists(), "{set}");
        }
    }
    // The ends of each range are accepted (the scene validates; a run at
    // 1000 bar dries like one at 1 bar, only slower).
    for set in [
        "air.gas_pressure_pa=1e8",
        "air.temperature_k=650",
        "air.temperature_k=150",
        "water.saturation_vapour_pressure_pa=0.001",
    ] {
        pnm_producer::Scene::load(None, &[set.to_string()]).expect(set);
    }
    assert!(partials(&d).is_empty(), "{:?}", partials(&d));
}
