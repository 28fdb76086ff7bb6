//! Every shipped scene and material is valid input, and `scenes/default.toml`
//! is exactly the producer's built-in default.

use tests::bins::workspace_root;

fn files(dir: &str) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(workspace_root().join(dir))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn every_scene_loads_and_validates() {
    let scenes = files("scenes");
    assert!(
        scenes.len() >= 6,
        "scenes/ should hold the default and the paper cases"
    );
    for p in scenes {
        pnm_producer::Scene::load(Some(&p), &[]).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    }
}

#[test]
fn default_scene_file_is_the_built_in_default() {
    let p = workspace_root().join("scenes/default.toml");
    let from_file = pnm_producer::Scene::load(Some(&p), &[]).unwrap();
    let built_in = pnm_producer::Scene::load(None, &[]).unwrap();
    assert_eq!(from_file, built_in);
}

#[test]
fn every_material_parses() {
    let mats = files("materials");
    assert!(mats.len() >= 2);
    for p in mats {
        let m = dem_consumer::MaterialSource::read(&p)
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        m.resolve(2.5e-7, 1e-9)
            .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    }
}
