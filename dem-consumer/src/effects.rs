//! Per-effect work counters and stage timers (after rapier's `Counters`).
//!
//! An effect is enabled only when the material names it; a disabled
//! effect's code path is not instantiated, so its counter stays at zero work
//! (the tests check this). Work units: `contacts`, `friction`,
//! `contact_bonds`, `parallel_bonds`, `viscous_damping` count
//! interaction-steps (one pair evaluated in one step; friction counts
//! Coulomb-cap evaluations); `integration`, `rotation`, `local_damping`
//! count particle-steps; `snapshots` counts snapshots written.
//!
//! Time is measured per *stage*. The step is one fused pass (interactions
//! and integration, see `kernel`), timed as a whole under `contacts`; the
//! effects fused into it (friction, bonds, damping, integration, rotation)
//! report their work and `time_s = 0`, their cost being inside that time.
//! `snapshots` is timed on its own.

use std::time::Instant;

use protocol::EffectCounter;

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Counter {
    pub enabled: bool,
    pub work: u64,
    pub time_s: f64,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Effects {
    pub contacts: Counter,
    pub friction: Counter,
    pub contact_bonds: Counter,
    pub parallel_bonds: Counter,
    pub viscous_damping: Counter,
    pub integration: Counter,
    pub rotation: Counter,
    pub local_damping: Counter,
    pub snapshots: Counter,
}

impl Effects {
    pub fn to_protocol(&self) -> Vec<EffectCounter> {
        let e = |name: &str, c: &Counter| EffectCounter {
            name: name.into(),
            enabled: c.enabled,
            work: c.work,
            time_s: c.time_s,
        };
        vec![
            e("contacts", &self.contacts),
            e("friction", &self.friction),
            e("contact_bonds", &self.contact_bonds),
            e("parallel_bonds", &self.parallel_bonds),
            e("viscous_damping", &self.viscous_damping),
            e("integration", &self.integration),
            e("rotation", &self.rotation),
            e("local_damping", &self.local_damping),
            e("snapshots", &self.snapshots),
        ]
    }
}

/// A running stopwatch for one stage.
pub struct Stopwatch(Instant);

impl Stopwatch {
    pub fn start() -> Self {
        Self(Instant::now())
    }
    pub fn stop_into(self, c: &mut Counter) {
        c.time_s += self.0.elapsed().as_secs_f64();
    }
}
