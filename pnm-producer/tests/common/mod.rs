//! Helpers shared by the integration tests.
#![allow(dead_code)]

use pnm_producer::scene::{FramePolicyKind, RegimeKind};
use pnm_producer::{Scene, Silent};
use protocol::transport::MemorySink;
use protocol::{
    DryingEnd, DryingStats, EffectCounter, ForceFrame, ForceUpdate, Message, RecordingHeader,
};

/// The paper's scene at a given lattice size and regime, every event a frame.
pub fn scene(particles: [u32; 3], regime: RegimeKind) -> Scene {
    let mut s = Scene::default();
    s.lattice.particles = particles;
    s.liquid.regime = regime;
    s.frames.policy = FramePolicyKind::EveryEvent;
    s
}

pub struct Recording {
    pub header: RecordingHeader,
    pub forces: Vec<ForceFrame>,
    pub stats: Vec<DryingStats>,
    pub end: DryingEnd,
    pub messages: Vec<Message>,
}

impl Recording {
    /// The end record's counter for effect `name` (panics if absent).
    pub fn effect(&self, name: &str) -> EffectCounter {
        self.end
            .effects
            .iter()
            .find(|e| e.name == name)
            .unwrap_or_else(|| panic!("no effect {name}"))
            .clone()
    }
}

/// The messages with wall-clock times zeroed: what must repeat bit for bit.
pub fn without_timing(mut msgs: Vec<Message>) -> Vec<Message> {
    for m in &mut msgs {
        if let Message::DryingEnd(e) = m {
            e.wall_time_s = 0.0;
            for c in &mut e.effects {
                c.time_s = 0.0;
            }
        }
    }
    msgs
}

pub fn record(scene: &Scene) -> Recording {
    let mut sink = MemorySink::default();
    let end = pnm_producer::run(scene, &mut sink, &mut Silent).expect("run failed");
    assert!(sink.finished, "sink not finished");
    let mut header = None;
    let mut forces = Vec::new();
    let mut stats = Vec::new();
    let mut last_end = None;
    for m in &sink.messages {
        match m {
            Message::Header(h) => header = Some(h.clone()),
            Message::Forces(f) => forces.push(f.clone()),
            Message::Stats(s) => stats.push(s.clone()),
            Message::DryingEnd(e) => last_end = Some(e.clone()),
            other => panic!("unexpected message {other:?}"),
        }
    }
    assert_eq!(last_end.as_ref(), Some(&end));
    Recording {
        header: header.expect("no header"),
        forces,
        stats,
        end,
        messages: sink.messages,
    }
}

/// Applies keyframes and sparse updates in order: the force of every
/// particle after each frame.
pub fn replay_forces(particles: usize, frames: &[ForceFrame]) -> Vec<Vec<[f64; 3]>> {
    let mut cur = vec![[f64::NAN; 3]; particles];
    frames
        .iter()
        .map(|f| {
            match &f.forces {
                ForceUpdate::Keyframe { force_n } => {
                    assert_eq!(force_n.len(), particles);
                    cur.clone_from(force_n);
                }
                ForceUpdate::Sparse { particle, force_n } => {
                    assert_eq!(particle.len(), force_n.len());
                    for (&p, &v) in particle.iter().zip(force_n) {
                        cur[p as usize] = v;
                    }
                }
            }
            cur.clone()
        })
        .collect()
}
