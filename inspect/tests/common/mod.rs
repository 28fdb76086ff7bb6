//! A synthetic run (producer and consumer records of a 5×5×10 lattice)
//! written with the protocol crate's own sink, so tests see real MCAP.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use protocol::transport::McapSink;
use protocol::*;

pub const SIZE: [u32; 3] = [5, 5, 10];
pub const R: f64 = 1.0e-7;
pub const FRAMES: u64 = 30;
pub const KEYFRAME_EVERY: u64 = 4;
/// Frames with a contact-force snapshot.
pub const SNAPSHOT_EVERY: u64 = 10;

pub fn particles() -> usize {
    (SIZE[0] * SIZE[1] * SIZE[2]) as usize
}

pub fn bonds() -> usize {
    let [x, y, z] = SIZE.map(|n| n as usize);
    (x - 1) * y * z + x * (y - 1) * z + x * y * (z - 1)
}

pub fn position(p: usize) -> [f64; 3] {
    let [px, py, _] = SIZE.map(|n| n as usize);
    [p % px, (p / px) % py, p / (px * py)].map(|c| c as f64 * 2.0 * R)
}

/// Throats as the producer numbers them: internal x-, y-, z-faces, then
/// the surface throats through the top faces.
pub fn throat_geometry() -> ThroatGeometry {
    let [cx, cy, cz] = SIZE.map(|n| n as usize - 1);
    let a = 2.0 * R;
    let mut g = ThroatGeometry {
        centre_m: Vec::new(),
        axis: Vec::new(),
        radius_m: Vec::new(),
        surface: Vec::new(),
    };
    let mut push = |c: [f64; 3], axis: u8, surface: bool| {
        let k = g.centre_m.len() as f64;
        g.centre_m.push(c);
        g.axis.push(axis);
        g.radius_m.push(1.03e-7 + 1e-9 * (k * 0.37).sin());
        g.surface.push(surface);
    };
    for c in 0..cz {
        for b in 0..cy {
            for x in 0..cx - 1 {
                push(
                    [
                        (x + 1) as f64 * a,
                        (b as f64 + 0.5) * a,
                        (c as f64 + 0.5) * a,
                    ],
                    0,
                    false,
                );
            }
        }
    }
    for c in 0..cz {
        for b in 0..cy - 1 {
            for x in 0..cx {
                push(
                    [
                        (x as f64 + 0.5) * a,
                        (b + 1) as f64 * a,
                        (c as f64 + 0.5) * a,
                    ],
                    1,
                    false,
                );
            }
        }
    }
    for c in 0..cz - 1 {
        for b in 0..cy {
            for x in 0..cx {
                push(
                    [
                        (x as f64 + 0.5) * a,
                        (b as f64 + 0.5) * a,
                        (c + 1) as f64 * a,
                    ],
                    2,
                    false,
                );
            }
        }
    }
    for b in 0..cy {
        for x in 0..cx {
            push(
                [(x as f64 + 0.5) * a, (b as f64 + 0.5) * a, cz as f64 * a],
                2,
                true,
            );
        }
    }
    g
}

pub fn header(throats: u32) -> RecordingHeader {
    RecordingHeader {
        protocol: PROTOCOL_VERSION,
        producer: "inspect test fixture".into(),
        units: "SI".into(),
        lattice: SIZE,
        particle_radius_m: R,
        pore_length_m: 2.0 * R,
        particle_count: particles() as u32,
        bond_count: bonds() as u32,
        pore_node_count: 4 * 4 * 9,
        throat_count: throats,
        surface_throat_count: 16,
        incidence_convention: INCIDENCE_CONVENTION.into(),
        force_scale_n: 3.5e-7,
        regime: protocol::LiquidRegime::Nonviscous,
        seed: 7,
        keyframe_interval: KEYFRAME_EVERY as u32,
        initial_liquid_mass_kg: 1e-15,
        scene_toml: "[lattice]\nsize = [5, 5, 10]\n".into(),
    }
}

pub fn saturation(seq: u64) -> f64 {
    1.0 - seq as f64 / (FRAMES - 1) as f64
}

pub fn rate(seq: u64) -> f64 {
    let s = saturation(seq);
    if s > 0.7 { 1.0 } else { s / 0.7 }
}

pub fn period(seq: u64) -> DryingPeriod {
    if rate(seq) >= FIRST_PERIOD_MIN_NORMALISED_RATE {
        DryingPeriod::First
    } else {
        DryingPeriod::Second
    }
}

pub fn time(seq: u64) -> f64 {
    10.0 * seq as f64
}

/// Force on particle `p` at frame `seq`: inward on the surface, growing.
pub fn force(p: usize, seq: u64) -> [f64; 3] {
    let [px, py, pz] = SIZE.map(|n| n as usize);
    let (i, j, k) = (p % px, (p / px) % py, p / (px * py));
    let f = 1e-7 * (1.0 + seq as f64 / 10.0);
    let side = |c: usize, n: usize| {
        if c == 0 {
            f
        } else if c + 1 == n {
            -f
        } else {
            0.0
        }
    };
    [side(i, px), side(j, py), if k + 1 == pz { -f } else { 0.0 }]
}

/// Saturation of throat `t` at frame `seq`: a front descending from the top.
pub fn throat_saturation(g: &ThroatGeometry, t: usize, seq: u64) -> f32 {
    let top = (SIZE[2] - 1) as f64 * 2.0 * R;
    let front = top * saturation(seq);
    let z = g.centre_m[t][2];
    (((front - z) / (2.0 * R)) + 0.5).clamp(0.0, 1.0) as f32
}

/// (frame, bond) of every break: 2 breaks per 3 frames from frame 3 on.
pub fn break_plan() -> Vec<(u64, u32)> {
    (3..FRAMES)
        .filter(|s| s % 3 != 0)
        .map(|s| (s, ((s * 37) % bonds() as u64) as u32))
        .collect()
}

pub fn bond_particles(bond: usize) -> ([u32; 2], usize) {
    let [px, py, pz] = SIZE.map(|n| n as usize);
    let nx = (px - 1) * py * pz;
    let ny = px * (py - 1) * pz;
    let (axis, local) = if bond < nx {
        (0, bond)
    } else if bond < nx + ny {
        (1, bond - nx)
    } else {
        (2, bond - nx - ny)
    };
    let stride = [1, px, px * py][axis];
    let mut seen = 0;
    for p in 0..px * py * pz {
        let c = [p % px, (p / px) % py, p / (px * py)][axis];
        if c + 1 < SIZE[axis] as usize {
            if seen == local {
                return ([p as u32, (p + stride) as u32], axis);
            }
            seen += 1;
        }
    }
    unreachable!("bond {bond}")
}

/// The drying-curve record of frame `seq`.
pub fn stats(seq: u64) -> DryingStats {
    DryingStats {
        seq,
        time_s: time(seq),
        saturation: saturation(seq),
        evaporation_rate_kg_s: 1e-13 * rate(seq),
        normalised_rate: rate(seq),
        cluster_count: 1,
        surface_wet_fraction: rate(seq),
        period: period(seq),
        events: seq * 10,
    }
}

/// The producer's side: header, throat geometry, frames, stats, throats, end.
pub fn producer_messages() -> Vec<Message> {
    let g = throat_geometry();
    let n = particles();
    let mut out = vec![
        Message::Header(header(g.len() as u32)),
        Message::ThroatGeometry(g.clone()),
    ];
    for seq in 0..FRAMES {
        let forces = if seq % KEYFRAME_EVERY == 0 {
            ForceUpdate::Keyframe {
                force_n: (0..n).map(|p| force(p, seq)).collect(),
            }
        } else {
            let particle: Vec<u32> = (0..n as u32)
                .filter(|p| force(*p as usize, seq) != [0.0; 3])
                .collect();
            let force_n = particle.iter().map(|&p| force(p as usize, seq)).collect();
            ForceUpdate::Sparse { particle, force_n }
        };
        out.push(Message::Forces(ForceFrame {
            seq,
            time_s: time(seq),
            saturation: saturation(seq),
            evaporation_rate_kg_s: 1e-13 * rate(seq),
            normalised_rate: rate(seq),
            surface_wet_fraction: rate(seq),
            period: period(seq),
            forces,
        }));
        out.push(Message::Stats(stats(seq)));
        out.push(Message::Throats(ThroatSaturations {
            seq,
            time_s: time(seq),
            saturation: (0..g.len())
                .map(|t| throat_saturation(&g, t, seq))
                .collect(),
        }));
    }
    out.push(Message::DryingEnd(DryingEnd {
        frames: FRAMES,
        events: FRAMES * 10,
        time_s: time(FRAMES - 1),
        final_saturation: 0.0,
        vapour_solves: 42,
        initial_liquid_mass_kg: 1e-15,
        evaporated_mass_kg: 1e-15,
        wall_time_s: 0.5,
        effects: vec![EffectCounter {
            name: "vapour_solve".into(),
            enabled: true,
            work: 42,
            time_s: 0.1,
        }],
        status: "dry".into(),
    }));
    out
}

/// Break records of the plan.
pub fn breaks() -> Vec<BondBreak> {
    break_plan()
        .into_iter()
        .enumerate()
        .map(|(i, (seq, bond))| {
            let (particles, axis) = bond_particles(bond as usize);
            let mut pos = position(particles[0] as usize);
            pos[axis] += R;
            BondBreak {
                bond,
                particles,
                kind: if i % 3 == 2 {
                    CrackKind::Shear
                } else {
                    CrackKind::Normal
                },
                frame_seq: seq,
                time_s: time(seq),
                saturation: saturation(seq),
                period: period(seq),
                step_in_frame: 10,
                position_m: pos,
                normal_stress_pa: 1e6,
                shear_stress_pa: 1e5,
            }
        })
        .collect()
}

pub fn snapshot(seq: u64) -> ContactForceSnapshot {
    let broken: Vec<bool> = {
        let mut b = vec![false; bonds()];
        for (s, bond) in break_plan() {
            if s <= seq {
                b[bond as usize] = true;
            }
        }
        b
    };
    ContactForceSnapshot {
        frame_seq: seq,
        time_s: time(seq),
        normal_force_n: (0..bonds())
            .map(|b| 1e-7 * ((b as f64 * 0.1 + seq as f64).sin()))
            .collect(),
        shear_force_n: (0..bonds()).map(|b| 1e-8 * (b % 7) as f64).collect(),
        broken,
        displacement_m: (0..particles())
            .map(|p| [1e-10 * p as f64, 0.0, -1e-10 * seq as f64])
            .collect(),
    }
}

/// The consumer's output: what dem-consumer writes (header, forwarded
/// stats and drying end, mechanics records; no force frames).
pub fn consumer_messages() -> Vec<Message> {
    let g = throat_geometry();
    let mut out = vec![Message::Header(header(g.len() as u32))];
    let all_breaks = breaks();
    let (mut normal, mut shear) = (0, 0);
    let mut first = CrackCounts::default();
    let mut second = CrackCounts::default();
    for seq in 0..FRAMES {
        out.push(Message::Stats(stats(seq)));
        let mine: Vec<&BondBreak> = all_breaks.iter().filter(|b| b.frame_seq == seq).collect();
        for b in &mine {
            out.push(Message::BondBreak((*b).clone()));
            match b.kind {
                CrackKind::Normal => normal += 1,
                CrackKind::Shear => shear += 1,
            }
            match b.period {
                DryingPeriod::First => first.add(b.kind),
                DryingPeriod::Second => second.add(b.kind),
            }
        }
        out.push(Message::Equilibrium(EquilibriumReport {
            frame_seq: seq,
            time_s: time(seq),
            saturation: saturation(seq),
            steps: 100,
            balance: protocol::Balance::UnbalancedRatio(1e-3),
            converged: true,
            kinetic_energy_j: 1e-20,
            max_displacement_m: 1e-9,
            bonds_broken: mine.len() as u32,
        }));
        out.push(Message::CrackCounts(FrameCrackCounts {
            frame_seq: seq,
            time_s: time(seq),
            saturation: saturation(seq),
            normal,
            shear,
            total: normal + shear,
        }));
        if seq % SNAPSHOT_EVERY == 0 || seq == FRAMES - 1 {
            out.push(Message::ContactForces(snapshot(seq)));
        }
    }
    out.push(Message::Summary(RunSummary {
        material: "test".into(),
        bonds_total: bonds() as u64,
        cracks_normal: normal,
        cracks_shear: shear,
        first_period: first,
        second_period: second,
        broken_fraction: (normal + shear) as f64 / bonds() as f64,
        frames: FRAMES,
        dem_steps_total: 100 * FRAMES,
        time_step_s: 1e-9,
        mass_scaling: 1.0,
        wall_time_s: 1.0,
        effects: Vec::new(),
        status: "complete".into(),
    }));
    out
}

/// Everything in one file (the producer's records, then the consumer's).
pub fn full_messages() -> Vec<Message> {
    let mut out = producer_messages();
    out.extend(
        consumer_messages()
            .into_iter()
            .skip(1)
            .filter(|m| !matches!(m, Message::Stats(_))),
    );
    out
}

pub fn write(path: &Path, msgs: &[Message]) {
    let mut sink = McapSink::create_file(path).expect("create fixture");
    for m in msgs {
        sink.write(m).expect("write fixture");
    }
    sink.finish().expect("finish fixture");
}

/// A fresh directory under the target dir, unique per test.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join("inspect-tests")
        .join(format!("{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

pub fn read_all(path: &Path) -> Vec<Message> {
    let mut src = protocol::transport::McapSource::open_file(path).expect("open");
    let mut out = Vec::new();
    while let Some(m) = src.next_message() {
        out.push(m.expect("read"));
    }
    out
}
