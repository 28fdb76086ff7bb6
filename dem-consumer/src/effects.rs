//! Per-effect work counters and stage timers (after rapier's `Counters`).
//!
//! An effect is enabled only when the material names it; a disabled
//! effect's code path is not instantiated, so its counter stays at zero work
//! (the tests check this). Work units: `contacts`, `friction`, the bond
//! laws' counters (`contact_bonds`, `parallel_bonds`), `viscous_damping` count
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

#[derive(Debug, Clone, PartialEq)]
pub struct Effects {
    pub contacts: Counter,
    pub friction: Counter,
    /// One counter per bond law that has one, in the order laws are listed
    /// (`crate::law::EFFECTS`).
    pub bond_laws: Vec<(&'static str, Counter)>,
    pub viscous_damping: Counter,
    pub integration: Counter,
    pub rotation: Counter,
    pub local_damping: Counter,
    pub snapshots: Counter,
}

impl Default for Effects {
    fn default() -> Self {
        Self {
            contacts: Counter::default(),
            friction: Counter::default(),
            bond_laws: crate::law::EFFECTS
                .iter()
                .flatten()
                .map(|&name| (name, Counter::default()))
                .collect(),
            viscous_damping: Counter::default(),
            integration: Counter::default(),
            rotation: Counter::default(),
            local_damping: Counter::default(),
            snapshots: Counter::default(),
        }
    }
}

impl Effects {
    /// Where in [`Self::bond_laws`] the counter of the effect `name` is.
    pub fn bond_law_index(&self, name: &str) -> Option<usize> {
        self.bond_laws.iter().position(|(n, _)| *n == name)
    }

    pub fn to_protocol(&self) -> Vec<EffectCounter> {
        let e = |name: &str, c: &Counter| EffectCounter {
            name: name.into(),
            enabled: c.enabled,
            work: c.work,
            time_s: c.time_s,
        };
        let mut v = vec![e("contacts", &self.contacts), e("friction", &self.friction)];
        v.extend(self.bond_laws.iter().map(|(name, c)| e(name, c)));
        v.extend([
            e("viscous_damping", &self.viscous_damping),
            e("integration", &self.integration),
            e("rotation", &self.rotation),
            e("local_damping", &self.local_damping),
            e("snapshots", &self.snapshots),
        ]);
        v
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
