//! The static engine on a real drying: the Table 2 scene dried at
//! 10×10×20 (99 frames) and relaxed without friction.

use protocol::Message;
use tests::bins::scratch_dir;
use tests::paper::{consume, material_path, produce, scene_path};
use tests::recording::{bond_breaks, read_all};

#[test]
fn static_engine_reaches_equilibrium_in_every_frame_of_a_real_drying() {
    // Law: quasi-static equilibrium in every frame — the contact laws
    // settled and ‖K u − F‖ below 10⁻⁹ of the largest load — through a
    // whole drying: hundreds of breaks, contacts opening as the front
    // passes, and the near-dry frames whose contacts sit at the opening
    // kink. (Regression: a Newton solve cut off after 20 slowly converging
    // line-searched steps left two of these frames at 10⁻⁸ and 10⁻⁵.)
    let dir = scratch_dir("static_drying");
    let rec = dir.join("drying.mcap");
    produce(
        &scene_path("table2-strength-sweep"),
        &["lattice.particles=[10,10,20]".into()],
        &rec,
    );
    let material = material_path("stiff-alumina").display().to_string();
    let outs = consume(
        &rec,
        &[
            "--material".into(),
            material,
            "--set".into(),
            "relaxation.engine=\"static\"".into(),
            "--set".into(),
            "contact.friction=0".into(),
            "--threads".into(),
            "1".into(),
        ],
        &dir.join("out"),
    );
    let msgs = read_all(&outs[0].0);
    let reports: Vec<_> = msgs
        .iter()
        .filter_map(|m| match m {
            Message::Equilibrium(e) => Some(e),
            _ => None,
        })
        .collect();
    assert_eq!(reports.len(), 99, "one report per frame");
    for e in &reports {
        assert!(
            e.converged && matches!(e.balance, protocol::Balance::Residual(r) if r < 1e-9),
            "frame {} not in equilibrium: {e:?}",
            e.frame_seq
        );
        assert_eq!(e.kinetic_energy_j, 0.0);
    }
    let breaks = bond_breaks(&msgs).len();
    assert!(
        breaks > 500,
        "{breaks} breaks: the drying was meant to crack"
    );
    // The run summary reports the engine's work: every break re-solved
    // through the low-rank update, far fewer factorisations than breaks.
    let summary = &outs[0].1;
    assert_eq!(summary.status, "complete");
    let work = |name: &str| {
        summary
            .effects
            .iter()
            .find(|e| e.name == name)
            .unwrap_or_else(|| panic!("no effect {name} in {:?}", summary.effects))
            .work
    };
    assert_eq!(work("static_breaks"), breaks as u64);
    assert!(work("static_low_rank_columns") >= 6 * breaks as u64);
    assert!(work("static_factorisations") < breaks as u64 / 2);
}
