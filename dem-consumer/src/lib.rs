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
//! Physics (Cundall & Strack; Potyondy & Cundall 2004): linear
//! contacts with Coulomb friction ([`contact`]), contact bonds
//! ([`contact_bond`]), parallel bonds with force and moment
//! ([`parallel_bond`], made unloaded or in the saturated equilibrium:
//! [`bond_creation`]), viscous and local damping ([`damping`]), a critical
//! time step that includes rotation and damping ([`timestep`]). Only the
//! effects a material names run ([`effects`]). The aggregate is held
//! against rigid-body motion, as the static engine holds it
//! ([`rigid_body`]: dead loads make a free aggregate's rigid rotation
//! unstable); results do not depend on the
//! number of threads.

// The engines' module docs explain their private parts to maintainers
// (`cargo doc --document-private-items`); links to them are intended.
#![allow(rustdoc::private_intra_doc_links)]

pub mod balance;
pub mod bond_creation;
pub mod cli;
pub mod contact;
pub mod contact_bond;
pub mod crack;
pub mod damping;
pub mod dem;
pub mod effects;
pub mod error;
pub mod frame;
pub mod kernel;
pub mod lattice;
pub mod material;
pub mod parallel_bond;
pub mod progress;
pub mod relax;
pub mod relaxation;
pub mod replay;
pub mod rigid_body;
pub mod state;
pub mod static_relax;
pub mod sweep;
pub mod timestep;
pub mod vec3;

pub use dem::Dem;
pub use error::DemError;
pub use lattice::Lattice;
pub use material::{Material, MaterialSource};
