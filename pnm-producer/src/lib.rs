//! Pore network drying: the network, vapour transport, liquid regimes and
//! capillary forces. Knows the protocol, must not know the DEM.
//!
//! How the crates fit together, the shared conventions (lattice numbering,
//! units) and where to extend: `docs/architecture.md`.
//!
//! Modules, one concept each: [`scene`] (input), [`network`] (geometry and
//! numbering), [`phase`] (where the liquid is, flux split), [`vapour`]
//! (Eq. 1 on the gas domain), [`clusters`] (liquid connectivity),
//! [`regime`] (how evaporation is taken out of the liquid), [`forces`]
//! (Eq. 11), [`simulation`] (the event loop, one emptying per step),
//! [`frames`] (what is written when), [`run()`] (a recording: header, frames,
//! end record).

pub mod clusters;
pub mod error;
pub mod forces;
pub mod frames;
pub mod network;
pub mod phase;
pub mod regime;
pub mod run;
pub mod scene;
pub mod simulation;
pub mod vapour;

pub use error::Error;
pub use run::{Observer, Progress, Silent, run};
pub use scene::Scene;
pub use simulation::Simulation;
