//! Scene parsing, overrides and validation.

use pnm_producer::Scene;
use pnm_producer::scene::{DEFAULT_SCENE_TOML, RegimeKind, apply_override};

#[test]
fn checked_in_default_scene_parses_to_the_default() {
    let parsed = Scene::from_toml_str(DEFAULT_SCENE_TOML, "default-scene.toml").unwrap();
    // Every key at its default but the force scale, which the built-in
    // scene sets to the paper scenes' value (a scene that gives none gets
    // the physical (2σ/r̄)·L²): it is the Fig. 7 drying.
    let mut expected = Scene::default();
    expected.forces.scale_n = Some(7e-8);
    assert_eq!(parsed, expected);
    let fig7 = Scene::from_toml_str(
        include_str!("../../scenes/fig7-nonviscous.toml"),
        "fig7-nonviscous.toml",
    )
    .unwrap();
    assert_eq!(
        parsed, fig7,
        "the built-in scene is scenes/fig7-nonviscous.toml"
    );
    parsed.validate().unwrap();
    // Every key a scene knows appears in the default file (set or commented).
    for key in Scene::known_keys() {
        let leaf = key.rsplit('.').next().unwrap();
        assert!(
            DEFAULT_SCENE_TOML.contains(&format!("{leaf} =")),
            "default-scene.toml does not mention {key}"
        );
    }
}

#[test]
fn effective_scene_round_trips_through_toml() {
    let mut s = Scene::default();
    s.forces.scale_n = Some(1e-7);
    s.liquid.regime = RegimeKind::Immobile;
    let back = Scene::from_toml_str(&s.to_toml(), "round trip").unwrap();
    assert_eq!(back, s);
}

#[test]
fn unknown_keys_are_refused_with_their_name() {
    let err = Scene::from_toml_str("[lattice]\nparticle = [5,5,10]\n", "x.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("particle") && err.contains("x.toml"), "{err}");
    let err = Scene::from_toml_str("colour = 3\n", "x.toml")
        .unwrap_err()
        .to_string();
    assert!(err.contains("colour"), "{err}");
    let err = Scene::load(None, &["lattice.colour=3".into()])
        .unwrap_err()
        .to_string();
    assert!(err.contains("lattice.colour"), "{err}");
}

#[test]
fn overrides_set_values_of_every_type() {
    let s = Scene::load(
        None,
        &[
            "lattice.particles=[3,4,5]".into(),
            "liquid.regime=immobile".into(),
            "air.relative_humidity = 0.5".into(),
            "network.seed=42".into(),
            "forces.scale_n=2e-7".into(),
            "frames.policy=\"every_event\"".into(),
        ],
    )
    .unwrap();
    assert_eq!(s.lattice.particles, [3, 4, 5]);
    assert_eq!(s.liquid.regime, RegimeKind::Immobile);
    assert_eq!(s.air.relative_humidity, 0.5);
    assert_eq!(s.network.seed, 42);
    assert_eq!(s.forces.scale_n, Some(2e-7));
    let err = Scene::load(None, &["liquid.regime=viscid".into()])
        .unwrap_err()
        .to_string();
    assert!(err.contains("viscid"), "{err}");
    let err = Scene::load(None, &["lattice.particle_radius_m=big".into()])
        .unwrap_err()
        .to_string();
    assert!(err.contains("particle_radius_m"), "{err}");
    let mut t = toml::Table::new();
    assert!(apply_override(&mut t, "no-equals-sign").is_err());
}

#[test]
fn scene_file_relative_radii_path_is_taken_from_its_directory() {
    let dir = std::env::temp_dir().join(format!("pnm-scene-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("s.toml");
    std::fs::write(&p, "[network]\nradii_file = \"r.txt\"\n").unwrap();
    std::fs::write(dir.join("r.txt"), "1e-7\n".repeat(360)).unwrap();
    let s = Scene::load(Some(&p), &[]).unwrap();
    assert_eq!(
        s.network.radii_file.as_deref(),
        Some(dir.join("r.txt").to_str().unwrap())
    );
    let err = Scene::load(Some(&dir.join("missing.toml")), &[])
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing.toml"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Each bad value is refused by `validate` with its key and allowed range.
#[test]
fn every_invalid_value_is_refused_naming_key_and_range() {
    let cases: Vec<(&str, &str, &str)> = vec![
        (
            "lattice.particles=[1,5,10]",
            "lattice.particles[0]",
            "2..=4096",
        ),
        (
            "lattice.particles=[5,5,0]",
            "lattice.particles[2]",
            "2..=4096",
        ),
        (
            "lattice.particle_radius_m=0.0",
            "lattice.particle_radius_m",
            "> 0",
        ),
        (
            "lattice.particle_radius_m=-1e-7",
            "lattice.particle_radius_m",
            "> 0",
        ),
        (
            "lattice.particle_radius_m=nan",
            "lattice.particle_radius_m",
            "> 0",
        ),
        (
            "network.throat_radius_mean_m=0.0",
            "network.throat_radius_mean_m",
            "> 0",
        ),
        (
            "network.throat_radius_std_m=-1e-9",
            "network.throat_radius_std_m",
            "≥ 0",
        ),
        (
            "network.throat_radius_std_m=4e-8",
            "network.throat_radius_std_m",
            "mean/3",
        ),
        (
            "network.throat_radius_std_m=nan",
            "network.throat_radius_std_m",
            "≥ 0",
        ),
        (
            "network.throat_radius_mean_m=2.49e-7",
            "network.throat_radius_mean_m",
            "≤ R",
        ),
        (
            "network.throat_radius_truncation_sigmas=0.0",
            "network.throat_radius_truncation_sigmas",
            "≥ 0.1",
        ),
        (
            "boundary_layer.thickness_m=0.0",
            "boundary_layer.thickness_m",
            "> 0",
        ),
        (
            "boundary_layer.thickness_m=inf",
            "boundary_layer.thickness_m",
            "> 0",
        ),
        ("air.gas_pressure_pa=-5.0", "air.gas_pressure_pa", "> 0"),
        ("air.temperature_k=0.0", "air.temperature_k", "> 0"),
        (
            "air.vapour_diffusivity_m2_s=nan",
            "air.vapour_diffusivity_m2_s",
            "> 0",
        ),
        (
            "air.relative_humidity=-0.1",
            "air.relative_humidity",
            "RH < 1",
        ),
        (
            "water.saturation_vapour_pressure_pa=2e5",
            "water.saturation_vapour_pressure_pa",
            "p_v* < air.gas_pressure_pa",
        ),
        ("water.density_kg_m3=0.0", "water.density_kg_m3", "> 0"),
        (
            "water.surface_tension_n_m=-1.0",
            "water.surface_tension_n_m",
            "> 0",
        ),
        (
            "water.kinematic_viscosity_m2_s=0.0",
            "water.kinematic_viscosity_m2_s",
            "> 0",
        ),
        ("forces.scale_n=0.0", "forces.scale_n", "> 0"),
        (
            "frames.delta_saturation=0.0",
            "frames.delta_saturation",
            "0 < ΔS ≤ 1",
        ),
        (
            "frames.delta_saturation=1.5",
            "frames.delta_saturation",
            "0 < ΔS ≤ 1",
        ),
        ("frames.force_change_n=-1.0", "frames.force_change_n", "> 0"),
        (
            "frames.keyframe_interval=0",
            "frames.keyframe_interval",
            "≥ 1",
        ),
        ("vapour.cg_tolerance=0.1", "vapour.cg_tolerance", "1e-3"),
    ];
    for (set, key, range) in cases {
        let err = Scene::load(None, &[set.to_string()])
            .expect_err(set)
            .to_string();
        assert!(
            err.contains(key) && err.contains(range),
            "--set {set}: {err}"
        );
    }
}

#[test]
fn saturated_air_is_no_drying_not_an_endless_run() {
    for set in [
        vec!["air.relative_humidity=1.0".to_string()],
        vec!["air.relative_humidity=1.2".to_string()],
        vec!["air.far_field_vapour_pressure_pa=2339.0".to_string()],
        vec!["air.far_field_vapour_pressure_pa=3000.0".to_string()],
    ] {
        let err = Scene::load(None, &set).unwrap_err().to_string();
        assert!(
            err.contains("no drying under these conditions"),
            "{set:?}: {err}"
        );
    }
    // p_v,∞ = p_v* set through the struct, bypassing load, is refused by run too.
    let mut s = Scene::default();
    s.air.far_field_vapour_pressure_pa = Some(s.water.saturation_vapour_pressure_pa);
    let mut sink = protocol::transport::MemorySink::default();
    let err = pnm_producer::run(&s, &mut sink, &mut pnm_producer::Silent).unwrap_err();
    assert!(err.to_string().contains("no drying"), "{err}");
    assert!(
        sink.messages.is_empty(),
        "nothing is written for refused input"
    );
    // Both humidity forms at once are ambiguous.
    let err = Scene::load(
        None,
        &[
            "air.relative_humidity=0.3".into(),
            "air.far_field_vapour_pressure_pa=100.0".into(),
        ],
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("air.far_field_vapour_pressure_pa"), "{err}");
}

#[test]
fn default_force_scale_is_capillary_pressure_on_one_face() {
    let s = Scene::default();
    let f = s.default_force_scale_n(103e-9);
    let pc: f64 = 2.0 * 0.07275 / 103e-9;
    assert!((pc - 1.4126e6).abs() < 1e3, "2σ/r̄ = {pc}");
    assert!((f - pc * 25e-14).abs() < 1e-18);
    assert!((f - 0.353e-6).abs() < 0.001e-6, "f = {f}");
}
