//! Every way the consumer can refuse its input, each naming the offending value.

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
