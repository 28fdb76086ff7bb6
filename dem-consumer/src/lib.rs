//! Bonded-particle DEM that relaxes recorded capillary-force frames and
//! records cracks. Knows the protocol, must not know the pore network.
//!
//! How the crates fit together, the shared conventions (lattice numbering,
//! units) and where to extend: `docs/architecture.md`.
//!
//! A recording (header + force frames, see the `protocol` crate) is
//! replayed against one or more material sets. For each set the lattice is
//! rebuilt from the header ([`lattice`]), every frame's forces are applied
//! onto the last state ([`frame`]) and the aggregate is relaxed to
//! quasi-static equilibrium ([`relax`]) by damped explicit steps
//! ([`kernel`], [`dem`]) or solved exactly as small-displacement statics
//! with sequential break-and-resolve ([`static_relax`]), recording every
//! bond that breaks ([`replay`]; a terminal shows a progress line,
//! [`progress`]).
//!
//! Physics (Cundall & Strack; Potyondy & Cundall 2004), one interaction
//! law per file in [`law`]: linear contacts with Coulomb friction
//! ([`law::contact`]), contact bonds ([`law::contact_bond`]), parallel
//! bonds with force and moment ([`law::parallel_bond`], made unloaded or
//! in the saturated equilibrium: [`bond_creation`]), viscous and local damping ([`damping`]), a critical
//! time step that includes rotation and damping ([`timestep`]). Only the
//! effects a material names run ([`effects`]). The aggregate is held
//! against rigid-body motion, as the static engine holds it
//! ([`rigid_body`]: dead loads make a free aggregate's rigid rotation
//! unstable); results do not depend on the
//! number of threads.

// The engines' module docs explain their private parts to maintainers
// (`cargo doc --document-private-items`); links to them are intended.
#![allow(rustdoc::private_intra_doc_links)]

mod balance;
pub mod bond_creation;
pub mod cli;
mod damping;
pub mod dem;
mod effects;
mod error;
pub mod frame;
pub mod kernel;
mod lattice;
mod law;
pub mod material;
mod progress;
pub mod relax;
mod relaxation;
pub mod replay;
pub mod rigid_body;
mod state;
pub mod static_relax;
mod sweep;
mod timestep;
pub mod vec3;

pub use dem::Dem;
pub use error::{DemError, InputError, MaterialError};
pub use lattice::Lattice;
pub use law::KeyError;
pub use material::{Material, MaterialSource};
