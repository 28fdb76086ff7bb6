//! Hand-made recordings for mechanics tests: a header for any lattice and
//! force frames built directly, without a drying run.

use protocol::{
    DryingPeriod, ForceFrame, ForceUpdate, INCIDENCE_CONVENTION, Message, PROTOCOL_VERSION,
    RecordingHeader,
};

pub const RADIUS_M: f64 = 2.5e-7;

/// Header of a `px×py×pz` lattice of radius [`RADIUS_M`] with force scale `f`.
pub fn header(lattice: [u32; 3], force_scale_n: f64) -> RecordingHeader {
    let [px, py, pz] = lattice;
    let cells = |a: u32| a.saturating_sub(1);
    RecordingHeader {
        protocol: PROTOCOL_VERSION,
        producer: "tests::synthetic".into(),
        units: "SI".into(),
        lattice,
        particle_radius_m: RADIUS_M,
        pore_length_m: 2.0 * RADIUS_M,
        particle_count: px * py * pz,
        bond_count: (px - 1) * py * pz + px * (py - 1) * pz + px * py * (pz - 1),
        pore_node_count: cells(px) * cells(py) * cells(pz),
        throat_count: 0,
        surface_throat_count: 0,
        incidence_convention: INCIDENCE_CONVENTION.into(),
        force_scale_n,
        // The forces are made up here; the header must still name one of
        // the closed set of regimes.
        regime: protocol::LiquidRegime::Nonviscous,
        seed: 0,
        keyframe_interval: 1,
        initial_liquid_mass_kg: 0.0,
        scene_toml: String::new(),
    }
}

/// A keyframe with the given per-particle forces.
pub fn frame(seq: u64, force_n: Vec<[f64; 3]>) -> Message {
    Message::Forces(ForceFrame {
        seq,
        time_s: seq as f64,
        saturation: 1.0 - seq as f64 * 1e-3,
        evaporation_rate_kg_s: 0.0,
        normalised_rate: 1.0,
        surface_wet_fraction: 1.0,
        period: DryingPeriod::First,
        forces: ForceUpdate::Keyframe { force_n },
    })
}

/// Particle index of lattice site (i, j, k).
pub fn index(lattice: [u32; 3], i: u32, j: u32, k: u32) -> usize {
    (i + lattice[0] * (j + lattice[1] * k)) as usize
}

/// Forces of a saturated body: every particle pushed toward the centre by
/// `magnitude` along each axis on which it lies on the outer face (the
/// pattern of a wet interior behind dry walls); zero net force.
pub fn inward_surface_forces(lattice: [u32; 3], magnitude: f64) -> Vec<[f64; 3]> {
    let [px, py, pz] = lattice;
    let mut f = vec![[0.0; 3]; (px * py * pz) as usize];
    for k in 0..pz {
        for j in 0..py {
            for i in 0..px {
                let p = index(lattice, i, j, k);
                for (axis, (c, n)) in [(i, px), (j, py), (k, pz)].into_iter().enumerate() {
                    if n > 1 && c == 0 {
                        f[p][axis] += magnitude;
                    } else if n > 1 && c == n - 1 {
                        f[p][axis] -= magnitude;
                    }
                }
            }
        }
    }
    f
}
