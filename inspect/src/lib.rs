//! Reading recordings after the fact: what a recording holds (`info`), PNG
//! figures, a ParaView time series, and a Foxglove 3-D scene added to a
//! copy of a recording.
//!
//! How the crates fit together, the shared conventions (lattice numbering,
//! units) and where to extend: `docs/architecture.md`.
//!
//! This crate owns *how a recording is looked at*: the summary of its
//! topics, chart drawing ([`plot`]: reusable line charts and 2-D slices),
//! the VTK XML writer ([`vtk`]), the Foxglove scene primitives
//! ([`foxglove`]) and the figures, exports and scenes built from them.
//! It must not know drying or DEM physics: it only reads what the
//! recording says ([`protocol`] messages) and the lattice geometry the
//! header describes (particles `(i,j,k)` at `2R·(i,j,k)`, index
//! `i + Px(j + Py k)`, bonds x then y then z). Nothing here runs while a
//! simulation runs: every output is post-processing of a finished (or
//! streamed and saved) recording, so a run that does not ask for it pays
//! nothing.
//!
//! Map: [`recording`] (a whole recording in memory, merged from one or more
//! files) · [`lattice`] (particle and bond geometry from the header) ·
//! [`timeline`] (frame list, capillary forces rebuilt from keyframes and
//! sparse updates, latest-at lookups) · [`raw`] (topic-level scan of any
//! MCAP file) · [`info`] · [`plot`] · [`figures`] · [`vtk`] · [`paraview`]
//! · [`foxglove`] · [`scene`] · [`error`].

pub mod error;
pub mod figures;
pub mod foxglove;
pub mod info;
pub mod lattice;
pub mod paraview;
pub mod plot;
pub mod raw;
pub mod recording;
pub mod scene;
pub mod timeline;
pub mod vtk;

pub use error::InspectError;
pub use lattice::Lattice;
pub use recording::Recording;

/// Result of everything in this crate.
pub type Result<T> = std::result::Result<T, InspectError>;
