//! What is written when: the frame policy, and force updates as keyframes
//! or sparse lists.
//!
//! Rules (README "Frame policy"):
//! - frame 0 is the saturated state, the last frame the dry state (or the
//!   state at an interruption); in between a frame is emitted after an event
//!   when the policy says so: `every_event`; `delta_saturation` (saturation
//!   fell by at least ΔS since the last frame); `force_change` (some
//!   particle's force moved by more than the tolerance, Euclidean norm,
//!   since the last frame);
//! - frame 0 and every K-th frame (`seq % K == 0`) carry a full keyframe;
//!   the others list exactly the particles whose force differs bitwise
//!   from the previous frame's.

use std::time::Instant;

use protocol::ForceUpdate;

use crate::forces::{Incidence, debug_check_zero_sum};
use crate::network::Network;
use crate::phase::Phase;
use crate::scene::{FramePolicyKind, Frames as FrameScene};

/// Forces as last emitted, forces now, and what changed in between.
pub struct ForceTracker {
    pub incidence: Incidence,
    pub scale_n: f64,
    current: Vec<[f64; 3]>,
    emitted: Vec<[f64; 3]>,
    dirty_throat: Vec<bool>,
    dirty_throats: Vec<u32>,
    changed: Vec<bool>,
    changed_list: Vec<u32>,
    stamp: Vec<u32>,
    epoch: u32,
    round: Vec<u32>,
    /// Particle-force evaluations.
    pub work: u64,
    pub time_s: f64,
}

impl ForceTracker {
    pub fn new(net: &Network, phase: &Phase, scale_n: f64) -> Self {
        let t0 = Instant::now();
        let incidence = Incidence::build(net);
        let p = net.particle_count();
        let current: Vec<[f64; 3]> = (0..p).map(|i| incidence.force(i, phase, scale_n)).collect();
        Self {
            incidence,
            scale_n,
            emitted: current.clone(),
            current,
            dirty_throat: vec![false; net.throat_count],
            dirty_throats: Vec::new(),
            changed: vec![false; p],
            changed_list: Vec::new(),
            stamp: vec![0; p],
            epoch: 0,
            round: Vec::new(),
            work: p as u64,
            time_s: t0.elapsed().as_secs_f64(),
        }
    }

    /// Throat t's saturation changed.
    pub fn touch(&mut self, t: u32) {
        if !self.dirty_throat[t as usize] {
            self.dirty_throat[t as usize] = true;
            self.dirty_throats.push(t);
        }
    }

    /// Recomputes the forces of particles next to touched throats.
    pub fn update(&mut self, phase: &Phase) {
        if self.dirty_throats.is_empty() {
            return;
        }
        let t0 = Instant::now();
        self.epoch = self.epoch.wrapping_add(1);
        if self.epoch == 0 {
            self.stamp.fill(0);
            self.epoch = 1;
        }
        self.round.clear();
        for &t in &self.dirty_throats {
            self.dirty_throat[t as usize] = false;
            for p in self.incidence.throat_particles[t as usize] {
                if self.stamp[p as usize] != self.epoch {
                    self.stamp[p as usize] = self.epoch;
                    self.round.push(p);
                }
            }
        }
        self.dirty_throats.clear();
        // Each particle is recomputed once per update, however many of its
        // faces changed.
        for &p in &self.round {
            self.current[p as usize] = self.incidence.force(p as usize, phase, self.scale_n);
            if !self.changed[p as usize] {
                self.changed[p as usize] = true;
                self.changed_list.push(p);
            }
        }
        self.work += self.round.len() as u64;
        self.time_s += t0.elapsed().as_secs_f64();
    }

    /// Largest |F_now − F_last frame| \[N\] (after [`ForceTracker::update`]).
    pub fn max_change_n(&self) -> f64 {
        self.changed_list
            .iter()
            .map(|&p| {
                let (a, b) = (self.current[p as usize], self.emitted[p as usize]);
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
            })
            .fold(0.0, f64::max)
    }

    /// The update for a frame, after which "last emitted" = now.
    pub fn emit(&mut self, keyframe: bool) -> ForceUpdate {
        let t0 = Instant::now();
        debug_check_zero_sum(&self.current, self.scale_n);
        let update = if keyframe {
            ForceUpdate::Keyframe {
                force_n: self.current.clone(),
            }
        } else {
            self.changed_list.sort_unstable();
            let mut particle = Vec::new();
            let mut force_n = Vec::new();
            for &p in &self.changed_list {
                let (a, b) = (self.current[p as usize], self.emitted[p as usize]);
                if a.map(f64::to_bits) != b.map(f64::to_bits) {
                    particle.push(p);
                    force_n.push(a);
                }
            }
            ForceUpdate::Sparse { particle, force_n }
        };
        for &p in &self.changed_list {
            self.emitted[p as usize] = self.current[p as usize];
            self.changed[p as usize] = false;
        }
        self.changed_list.clear();
        self.time_s += t0.elapsed().as_secs_f64();
        update
    }

    pub fn current(&self) -> &[[f64; 3]] {
        &self.current
    }
}

/// Decides after each event whether a frame is due.
#[derive(Debug, Clone)]
pub struct FramePolicy {
    pub kind: FramePolicyKind,
    pub delta_saturation: f64,
    pub force_change_n: f64,
    pub keyframe_interval: u64,
    last_saturation: f64,
}

impl FramePolicy {
    pub fn new(scene: &FrameScene) -> Self {
        Self {
            kind: scene.policy,
            delta_saturation: scene.delta_saturation,
            force_change_n: scene.force_change_n,
            keyframe_interval: scene.keyframe_interval as u64,
            last_saturation: 1.0,
        }
    }

    /// Whether the policy needs forces after every event.
    pub fn needs_forces_each_event(&self) -> bool {
        self.kind == FramePolicyKind::ForceChange
    }

    pub fn due(&self, saturation: f64, max_force_change_n: impl FnOnce() -> f64) -> bool {
        match self.kind {
            FramePolicyKind::EveryEvent => true,
            // The relative slack keeps a step of exactly ΔS from being
            // missed by round-off in the saturation sum.
            FramePolicyKind::DeltaSaturation => {
                self.last_saturation - saturation >= self.delta_saturation * (1.0 - 1e-12)
            }
            FramePolicyKind::ForceChange => max_force_change_n() > self.force_change_n,
        }
    }

    pub fn emitted(&mut self, saturation: f64) {
        self.last_saturation = saturation;
    }

    pub fn is_keyframe(&self, seq: u64) -> bool {
        seq.is_multiple_of(self.keyframe_interval)
    }
}
