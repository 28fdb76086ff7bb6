//! Every way the consumer can refuse its input, each naming the offending
//! value, and every way an engine can fail to relax a frame at all.

use thiserror::Error;

#[derive(Debug, Error)]
pub enum DemError {
    #[error("material {path}: {reason}")]
    Material { path: String, reason: String },
    #[error("geometry: {0}")]
    Geometry(String),
    #[error("header/material mismatch: {0}")]
    Mismatch(String),
    #[error("frame {frame}: {reason}")]
    BadFrame { frame: u64, reason: String },
    #[error("recording: {0}")]
    Recording(String),
    #[error(transparent)]
    Protocol(#[from] protocol::ProtocolError),
    #[error("{0}")]
    Usage(String),
    #[error(
        "interrupted by signal during frame {0} (the output holds every frame before it, and this \
         frame's equilibrium report, unconverged, if the engine had measured its balance)"
    )]
    Interrupted(u64),
}

/// Why the static engine could not solve a frame at all (as opposed to
/// not converging).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum StaticError {
    /// The sparse Cholesky factor of the stiffness could not be made.
    #[error("{0}")]
    Factor(#[from] FactorError),
    /// Part of the aggregate slid away: the frame has no quasi-static
    /// answer in this model.
    #[error(
        "no quasi-static equilibrium: particle {particle} slid {slid_m:.3e} m, more than \
         {limit_radii} radii of {radius_m:.3e} m (part of the aggregate is loaded past what \
         its bonds and friction hold); the dynamic engine follows such runaway loads"
    )]
    Runaway {
        particle: usize,
        slid_m: f64,
        radius_m: f64,
        limit_radii: f64,
    },
}

/// Why the sparse Cholesky factor could not be made (faer's reason).
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum FactorError {
    #[error("Cholesky scratch: {0}")]
    Scratch(String),
    #[error("symbolic Cholesky failed: {0}")]
    Symbolic(String),
    #[error("Cholesky factorisation failed: {0}")]
    Numeric(String),
    #[error("no factor")]
    Missing,
    /// Abandoned on a stop request (not a failure: the frame ends as
    /// interrupted).
    #[error("interrupted during a factorisation")]
    Interrupted,
}
