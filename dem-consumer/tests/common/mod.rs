//! Helpers shared by the tests and the benchmark: materials from TOML text,
//! headers, and capillary-force frames built with the rule of Eq. 11 on
//! the cubic dual lattice (a stand-in for the producer, so the consumer can
//! be tested on its own).
#![allow(dead_code)]

use dem_consumer::{Dem, Lattice, MaterialSource};
use protocol::{
    DryingPeriod, EquilibriumReport, ForceFrame, ForceUpdate, Message, RecordingHeader,
};

pub const ALUMINA: &str = include_str!("../../../materials/stiff-alumina.toml");
pub const GEL: &str = include_str!("../../../materials/soft-gel.toml");
pub const R: f64 = 250e-9;
/// Unbonded frictional contacts (Table 4 particles without bonds).
pub const CONTACTS: &str = r#"
name = "contacts"
density_kg_m3 = 2000.0
[contact]
normal_stiffness_n_m = 10.0
shear_stiffness_n_m = 10.0
friction = 0.5
[damping]
kind = "viscous"
ratio = 0.7
[bond]
model = "none"
"#;

pub fn source(text: &str, overrides: &[&str]) -> MaterialSource {
    let mut s = MaterialSource::parse("test", "test", text).unwrap();
    for o in overrides {
        s.set(o).unwrap();
    }
    s
}

pub fn dem(dims: [usize; 3], text: &str, overrides: &[&str], force_scale_n: f64) -> Dem {
    let m = source(text, overrides).resolve(R, force_scale_n).unwrap();
    Dem::new(Lattice::new(dims, R).unwrap(), m, 1).unwrap()
}

pub fn header(dims: [u32; 3], force_scale_n: f64) -> RecordingHeader {
    let l = Lattice::new(dims.map(|v| v as usize), R).unwrap();
    RecordingHeader {
        protocol: protocol::PROTOCOL_VERSION,
        producer: "test".into(),
        units: "SI".into(),
        lattice: dims,
        particle_radius_m: R,
        pore_length_m: 2.0 * R,
        particle_count: l.particle_count as u32,
        bond_count: l.bond_count() as u32,
        pore_node_count: 0,
        throat_count: 0,
        surface_throat_count: 0,
        incidence_convention: protocol::INCIDENCE_CONVENTION.into(),
        force_scale_n,
        regime: protocol::LiquidRegime::Nonviscous,
        seed: 0,
        keyframe_interval: 1,
        initial_liquid_mass_kg: 0.0,
        scene_toml: String::new(),
    }
}

pub fn frame(seq: u64, period: DryingPeriod, forces: ForceUpdate) -> ForceFrame {
    ForceFrame {
        seq,
        time_s: seq as f64,
        saturation: 1.0 - seq as f64 * 0.01,
        evaporation_rate_kg_s: 0.0,
        normalised_rate: 1.0,
        surface_wet_fraction: 1.0,
        period,
        forces,
    }
}

/// A face of the dual lattice: normal axis and lower corner particle coords.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Face {
    pub axis: usize,
    pub corner: [usize; 3],
}

/// Whether a face carries a throat (both neighbouring cells exist, or it is
/// on the top surface) rather than being a wall (saturation 0 forever).
pub fn is_throat(dims: [usize; 3], f: Face) -> bool {
    let c = f.corner[f.axis];
    let below = c >= 1;
    let above = c + 1 < dims[f.axis];
    (below && above) || (f.axis == 2 && c + 1 == dims[2] && below)
}

/// Eq. 11: `F_p = f Σ_faces S_face û_p→face`, with `sat(face)` for throats.
pub fn capillary_forces(
    dims: [usize; 3],
    force_scale_n: f64,
    sat: &dyn Fn(Face) -> f64,
) -> Vec<[f64; 3]> {
    let l = Lattice::new(dims, R).unwrap();
    let mut out = vec![[0.0; 3]; l.particle_count];
    let h = std::f64::consts::FRAC_1_SQRT_2;
    for (p, f) in out.iter_mut().enumerate() {
        let c = l.coords(p);
        for axis in 0..3 {
            let (a1, a2) = ((axis + 1) % 3, (axis + 2) % 3);
            for s1 in [-1i64, 1] {
                for s2 in [-1i64, 1] {
                    let c1 = c[a1] as i64 + s1;
                    let c2 = c[a2] as i64 + s2;
                    if c1 < 0 || c2 < 0 || c1 >= dims[a1] as i64 || c2 >= dims[a2] as i64 {
                        continue;
                    }
                    let mut corner = c;
                    corner[a1] = c[a1].min(c1 as usize);
                    corner[a2] = c[a2].min(c2 as usize);
                    let face = Face { axis, corner };
                    if !is_throat(dims, face) {
                        continue;
                    }
                    let s = sat(face);
                    f[a1] += force_scale_n * s * h * s1 as f64;
                    f[a2] += force_scale_n * s * h * s2 as f64;
                }
            }
        }
    }
    out
}

/// A deterministic hash in [0, 1) of a face (for synthetic drying orders).
pub fn face_hash(f: Face) -> f64 {
    let mut x = (f.axis as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (f.corner[0] as u64).wrapping_mul(0xBF58_476D_1CE4_E5B9)
        ^ (f.corner[1] as u64).wrapping_mul(0x94D0_49BB_1331_11EB)
        ^ (f.corner[2] as u64).wrapping_mul(0x2545_F491_4F6C_DD1D);
    x ^= x >> 31;
    x = x.wrapping_mul(0xD6E8_FEB8_6659_FD93);
    x ^= x >> 32;
    (x >> 11) as f64 / (1u64 << 53) as f64
}

/// A synthetic drying: a front moving down from the top with a random
/// fringe; `frames` keyframes from saturated to dry.
pub fn synthetic_drying(dims: [usize; 3], force_scale_n: f64, frames: u64) -> Vec<Message> {
    let mut out = Vec::new();
    for seq in 0..frames {
        let t = seq as f64 / (frames - 1).max(1) as f64;
        let front = dims[2] as f64 * (1.0 - t);
        let sat = |f: Face| {
            let z = f.corner[2] as f64 + if f.axis == 2 { 0.0 } else { 0.5 };
            if z + 2.0 * face_hash(f) < front + 1.0 {
                1.0
            } else {
                0.0
            }
        };
        let period = if t < 0.3 {
            DryingPeriod::First
        } else {
            DryingPeriod::Second
        };
        let forces = capillary_forces(dims, force_scale_n, &sat);
        let mut fr = frame(seq, period, ForceUpdate::Keyframe { force_n: forces });
        fr.saturation = 1.0 - t;
        out.push(Message::Forces(fr));
    }
    out
}

/// Run a replay over in-memory input items and collect its output.
pub fn run_items(
    items: Vec<Result<Message, dem_consumer::InputError>>,
    material: &MaterialSource,
    threads: usize,
) -> (Vec<Message>, protocol::RunSummary) {
    let mut sink = protocol::transport::MemorySink::default();
    let summary = dem_consumer::replay::replay(items.into_iter(), material, &mut sink, threads);
    assert!(sink.finished, "the output must be finalised");
    (sink.messages, summary)
}

/// Run a replay over in-memory messages and collect its output.
pub fn run(
    messages: Vec<Message>,
    material: &MaterialSource,
    threads: usize,
) -> (Vec<Message>, protocol::RunSummary) {
    run_items(messages.into_iter().map(Ok).collect(), material, threads)
}

/// Largest |a − b| over all particles, relative to the largest |b|.
pub fn max_rel_diff(a: &[dem_consumer::vec3::V3], b: &[dem_consumer::vec3::V3]) -> f64 {
    use dem_consumer::vec3::{norm, sub};
    let scale = b.iter().map(|&v| norm(v)).fold(0.0, f64::max);
    a.iter()
        .zip(b)
        .map(|(&x, &y)| norm(sub(x, y)))
        .fold(0.0, f64::max)
        / scale
}

/// The equilibrium reports of a run's output, in order.
pub fn equilibria(msgs: &[Message]) -> Vec<EquilibriumReport> {
    msgs.iter()
        .filter_map(|m| match m {
            Message::Equilibrium(e) => Some(e.clone()),
            _ => None,
        })
        .collect()
}
