//! End-to-end checks and the paper-reproduction driver. Drives the real
//! `pnm-producer` and `dem-consumer` binaries as a user would (and their
//! libraries for the in-process channel and the reproduction cases); owns
//! no physics.
//!
//! How the crates fit together, the shared conventions (lattice numbering,
//! units) and where to extend: `docs/architecture.md`.

pub mod bins;
pub mod paper;
pub mod recording;
pub mod synthetic;
