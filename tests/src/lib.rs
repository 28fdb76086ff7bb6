//! End-to-end checks and the paper-reproduction driver. Drives the real
//! `pnm-producer` and `dem-consumer` binaries as a user would; owns no
//! physics and must not reach into either crate's internals.

pub mod bins;
