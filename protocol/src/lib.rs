//! The vocabulary shared by `pnm-producer` and `dem-consumer`: message
//! types, topic names, versioning, codecs, the drying-period rule, and the
//! transports that carry messages (MCAP file, MCAP stream on a pipe,
//! in-process channel).
//!
//! How the crates fit together, the shared conventions (lattice numbering,
//! units) and where to extend: `docs/architecture.md`.
//!
//! This crate owns *what* is exchanged and *how it travels*. It must not
//! know any physics: no pore network, no DEM, no material parameters.
//!
//! Map: [`messages`] (the types) and [`message`] (their sum, topic and
//! codec) · [`topics`] · [`codec`] (bytes) · [`schema`] (the schema record of
//! each topic, generated into `schemas/`) · [`transport`] (sink/source
//! traits; [`transport::mcap`] file and stream, [`transport::channel`](mod@transport::channel)) ·
//! [`lattice`] (particle and bond numbering) · [`interrupt`] (orderly stop on SIGINT/SIGTERM,
//! interruptible FIFO opens) · [`input`] (size-capped input files, the
//! memory limit) · [`output`] (output
//! files renamed into place when complete; an output that is an input
//! refused) · [`stdio`] (text on stdout/stderr, failures as errors) ·
//! [`status`] (the regime and end states, typed) ·
//! [`period`] · [`time`].

pub mod codec;
pub mod error;
pub mod input;
pub mod interrupt;
pub mod lattice;
pub mod message;
pub mod messages;
pub mod output;
pub mod period;
pub mod schema;
pub mod status;
pub mod stdio;
pub mod time;
pub mod topics;
pub mod transport;

pub use error::ProtocolError;
pub use message::{Codec, Message};
pub use messages::*;
pub use period::{DryingPeriod, FIRST_PERIOD_MIN_NORMALISED_RATE, PeriodTracker};
pub use status::{DryingStatus, LiquidRegime, RunStatus};
pub use transport::{MessageSink, MessageSource, open_sink, open_sink_with, open_source};
