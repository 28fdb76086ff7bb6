//! Shared fixtures: a recording that uses every message type, with values
//! that exercise the codecs (full-precision doubles, negative zero, tiny
//! and huge magnitudes, long strings with escapes), but no NaN (NaN != NaN
//! would defeat the equality checks, and JSON cannot carry it).
#![allow(dead_code)]

use protocol::*;

/// Keyframe interval of the fixture recording.
pub const K: u64 = 4;

/// Deterministic doubles with arbitrary mantissas (an LCG, no rand needed).
pub struct Doubles(u64);

impl Doubles {
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    fn next_u64(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        self.0
    }
    /// A finite double in about ±1e-6..1e-6 · 2^±8 with a random mantissa.
    pub fn force(&mut self) -> f64 {
        let u = self.next_u64();
        let unit = (u >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
        unit * 1e-6 * f64::from(1u32 << (u & 7))
    }
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn vec3(&mut self) -> [f64; 3] {
        [self.force(), self.force(), self.force()]
    }
}

pub fn header(particles: u32) -> RecordingHeader {
    RecordingHeader {
        protocol: PROTOCOL_VERSION,
        producer: "pnm-producer 0.1.0 (test fixture)".into(),
        units: "SI".into(),
        lattice: [particles, 1, 1],
        particle_radius_m: 0.1e-6 * (1.0 + f64::EPSILON),
        pore_length_m: 0.2e-6,
        particle_count: particles,
        bond_count: particles.saturating_sub(1),
        pore_node_count: 0,
        throat_count: 0,
        surface_throat_count: 0,
        incidence_convention: INCIDENCE_CONVENTION.into(),
        force_scale_n: 3.5e-7,
        regime: protocol::LiquidRegime::Nonviscous,
        seed: u64::MAX,
        keyframe_interval: K as u32,
        initial_liquid_mass_kg: 1.234_567_890_123_456_7e-15,
        scene_toml: "# scene \"quoted\" \\ back\\slash\n[lattice]\nsize = [5, 5, 10]\nname = \"ü → ∞\"\n\ttab = 1\n".into(),
    }
}

pub fn force_frame(seq: u64, particles: u32, d: &mut Doubles) -> ForceFrame {
    let forces = if seq.is_multiple_of(K) {
        ForceUpdate::Keyframe {
            force_n: (0..particles).map(|_| d.vec3()).collect(),
        }
    } else {
        // Every third particle changed; one force is exactly -0.0.
        let particle: Vec<u32> = (0..particles)
            .filter(|p| (p + seq as u32).is_multiple_of(3))
            .collect();
        let mut force_n: Vec<[f64; 3]> = particle.iter().map(|_| d.vec3()).collect();
        if let Some(f) = force_n.first_mut() {
            f[0] = -0.0;
        }
        ForceUpdate::Sparse { particle, force_n }
    };
    let rate = 1.0 - seq as f64 * 0.1;
    ForceFrame {
        seq,
        time_s: seq as f64 * 0.37 + d.unit() * 1e-3,
        saturation: 1.0 - d.unit() * 0.5,
        evaporation_rate_kg_s: d.unit() * 1e-12,
        normalised_rate: rate,
        surface_wet_fraction: d.unit(),
        period: if rate >= FIRST_PERIOD_MIN_NORMALISED_RATE {
            DryingPeriod::First
        } else {
            DryingPeriod::Second
        },
        forces,
    }
}

pub fn stats(seq: u64, d: &mut Doubles) -> DryingStats {
    DryingStats {
        seq,
        time_s: seq as f64 * 0.37,
        saturation: d.unit(),
        evaporation_rate_kg_s: d.unit() * 1e-12,
        normalised_rate: d.unit(),
        cluster_count: 3,
        surface_wet_fraction: d.unit(),
        period: DryingPeriod::First,
        events: seq * 17,
    }
}

/// Throats of the fixture recording.
pub const THROATS: usize = 5;

pub fn throat_geometry(throats: usize, d: &mut Doubles) -> ThroatGeometry {
    ThroatGeometry {
        centre_m: (0..throats).map(|_| d.vec3()).collect(),
        axis: (0..throats).map(|t| (t % 3) as u8).collect(),
        radius_m: (0..throats).map(|_| 1.03e-7 + d.force() * 1e-3).collect(),
        surface: (0..throats).map(|t| t + 1 == throats).collect(),
    }
}

pub fn throat_saturations(seq: u64, throats: usize, d: &mut Doubles) -> ThroatSaturations {
    ThroatSaturations {
        seq,
        time_s: seq as f64 * 0.37,
        // One exact 0, one exact 1, the rest arbitrary f32 mantissas.
        saturation: (0..throats)
            .map(|t| match t {
                0 => 0.0,
                1 => 1.0,
                _ => d.unit() as f32,
            })
            .collect(),
    }
}

fn effects(d: &mut Doubles) -> Vec<EffectCounter> {
    vec![
        EffectCounter {
            name: "vapour_solve".into(),
            enabled: true,
            work: 123_456_789_012,
            time_s: d.unit(),
        },
        EffectCounter {
            name: "viscous".into(),
            enabled: false,
            work: 0,
            time_s: 0.0,
        },
    ]
}

/// Every message type, in the order a producer then a consumer writes them:
/// header, `frames` force frames (keyframe every [`K`], sparse otherwise)
/// each with its stats, DEM-side records, drying end and run summary.
pub fn recording(frames: u64, particles: u32) -> Vec<Message> {
    let mut d = Doubles::new(frames ^ u64::from(particles));
    let mut out = vec![
        Message::Header(header(particles)),
        Message::ThroatGeometry(throat_geometry(THROATS, &mut d)),
    ];
    for seq in 0..frames {
        out.push(Message::Forces(force_frame(seq, particles, &mut d)));
        out.push(Message::Stats(stats(seq, &mut d)));
        out.push(Message::Throats(throat_saturations(seq, THROATS, &mut d)));
    }
    out.push(Message::BondBreak(BondBreak {
        bond: 7,
        particles: [3, 4],
        kind: CrackKind::Shear,
        frame_seq: 2,
        time_s: 0.74,
        saturation: d.unit(),
        period: DryingPeriod::Second,
        step_in_frame: 499,
        position_m: d.vec3(),
        normal_stress_pa: 1.5e6,
        shear_stress_pa: -2.25e-300,
    }));
    out.push(Message::Equilibrium(EquilibriumReport {
        frame_seq: 2,
        time_s: 0.74,
        saturation: d.unit(),
        steps: 500,
        balance: Balance::UnbalancedRatio(1e-4),
        converged: false,
        kinetic_energy_j: 5e-324,
        max_displacement_m: d.force(),
        bonds_broken: 1,
    }));
    let bonds = particles.saturating_sub(1) as usize;
    out.push(Message::ContactForces(ContactForceSnapshot {
        frame_seq: 2,
        time_s: 0.74,
        normal_force_n: (0..bonds).map(|_| d.force()).collect(),
        shear_force_n: (0..bonds).map(|_| d.force().abs()).collect(),
        broken: (0..bonds).map(|b| b == 7).collect(),
        displacement_m: (0..particles).map(|_| d.vec3()).collect(),
    }));
    out.push(Message::CrackCounts(FrameCrackCounts {
        frame_seq: 2,
        time_s: 0.74,
        saturation: 0.5,
        normal: 0,
        shear: 1,
        total: 1,
    }));
    out.push(Message::DryingEnd(DryingEnd {
        frames,
        events: 999,
        time_s: frames as f64 * 0.37,
        final_saturation: 0.0,
        vapour_solves: 12,
        initial_liquid_mass_kg: 1e-15,
        evaporated_mass_kg: 1e-15 * (1.0 - f64::EPSILON),
        wall_time_s: d.unit(),
        effects: effects(&mut d),
        status: "dry".into(),
    }));
    out.push(Message::Summary(RunSummary {
        material: "soft (Table 4)".into(),
        bonds_total: bonds as u64,
        cracks_normal: 0,
        cracks_shear: 1,
        first_period: CrackCounts::default(),
        second_period: CrackCounts {
            normal: 0,
            shear: 1,
        },
        broken_fraction: 1.0 / bonds.max(1) as f64,
        frames,
        dem_steps_total: 1500,
        time_step_s: 1.1e-9,
        mass_scaling: 1.0,
        wall_time_s: d.unit(),
        effects: effects(&mut d),
        status: "complete".into(),
    }));
    out
}

/// Writes `msgs` into `sink` and finishes it.
pub fn write_all(sink: &mut dyn MessageSink, msgs: &[Message]) {
    for m in msgs {
        sink.write(m)
            .unwrap_or_else(|e| panic!("write {}: {e}", m.topic()));
    }
    sink.finish().expect("finish");
}

/// Reads a source to its end; panics on any error.
pub fn read_all(source: &mut dyn MessageSource) -> Vec<Message> {
    let mut out = Vec::new();
    while let Some(m) = source.next_message() {
        out.push(m.unwrap_or_else(|e| panic!("after {} messages: {e}", out.len())));
    }
    out
}

/// Reads a source to its end, returning the messages and the error (if any)
/// that ended it.
pub fn read_until_error(source: &mut dyn MessageSource) -> (Vec<Message>, Option<ProtocolError>) {
    let mut out = Vec::new();
    while let Some(m) = source.next_message() {
        match m {
            Ok(m) => out.push(m),
            Err(e) => {
                assert!(
                    source.next_message().is_none(),
                    "a source ends after an error"
                );
                return (out, Some(e));
            }
        }
    }
    (out, None)
}

/// A fresh path in the target dir's temp area, unique per test.
pub fn temp_path(name: &str) -> std::path::PathBuf {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("protocol-tests");
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(format!("{}-{name}", std::process::id()))
}

/// A `Write` into a shared buffer, to capture a stream and look at it after
/// the sink (which owns its writer) is gone.
#[derive(Clone, Default)]
pub struct SharedBuf(pub std::sync::Arc<std::sync::Mutex<Vec<u8>>>);

impl std::io::Write for SharedBuf {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl SharedBuf {
    pub fn bytes(&self) -> Vec<u8> {
        self.0.lock().unwrap().clone()
    }
}

/// Captures everything written to an MCAP stream sink.
pub fn stream_bytes(msgs: &[Message]) -> Vec<u8> {
    let buf = SharedBuf::default();
    let mut sink =
        transport::McapSink::stream(Box::new(buf.clone()), "<test stream>").expect("sink");
    write_all(&mut sink, msgs);
    drop(sink);
    buf.bytes()
}
