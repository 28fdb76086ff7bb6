//! Every way the consumer can refuse its input, each naming the offending
//! value, and every way an engine can fail to relax a frame at all.

use std::sync::Arc;

use protocol::RunStatus;
use thiserror::Error;

use crate::law::KeyError;

#[derive(Debug, Error)]
pub enum DemError {
    #[error("material {path}: {reason}")]
    Material { path: String, reason: MaterialError },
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

/// Why a material set was refused (the error it is in names the file).
#[derive(Debug, Error)]
pub enum MaterialError {
    /// The file could not be read (its text says why).
    #[error("{0}")]
    Read(#[source] std::io::Error),
    /// The file is not TOML.
    #[error("{0}")]
    Syntax(#[source] toml::de::Error),
    /// The TOML does not fit the material file's schema (an unknown key,
    /// a wrong type).
    #[error("{}", .0.to_string().trim())]
    Schema(#[source] toml::de::Error),
    #[error("name must be a string, got {0}")]
    NameNotAString(toml::Value),
    #[error("override {0:?} is not of the form dotted.key=value")]
    NotAnAssignment(String),
    #[error("override key {0:?} has an empty component")]
    EmptyKeyPart(String),
    #[error("override {key:?}: {part:?} is not a table")]
    NotATable { key: String, part: String },
    /// The file no longer checks after an override (`--set`, `--sweep`).
    #[error("after override {key}={value}: {source}")]
    AfterOverride {
        key: String,
        value: String,
        source: Box<DemError>,
    },
    /// A bond key, or a value out of its range.
    #[error(transparent)]
    Key(#[from] KeyError),
    #[error(
        "bond.created = \"saturated_equilibrium\" needs bond.model = \"parallel\" (contact \
         bonds are made unloaded, as the paper's soft gel is)"
    )]
    CreatedNeedsParallel,
    #[error("{0} must be at least 1")]
    Zero(&'static str),
    #[error("relaxation.safety_factor = {0} must not exceed 1 (the stability limit)")]
    SafetyAboveOne(f64),
    #[error(
        "relaxation.load_ramp_steps = {ramp} exceeds relaxation.max_steps = {max}: a frame \
         would end before its full load is applied"
    )]
    RampLongerThanFrame { ramp: u64, max: u64 },
}

/// Why a replay's input ended before the recording did.
#[derive(Debug, Clone, Error)]
pub enum InputError {
    /// The recording could not be read further (shared: the reader hands
    /// the same error to every replay).
    #[error("input error: {0}")]
    Read(Arc<protocol::ProtocolError>),
    /// A signal asked the run to stop while it waited for input.
    #[error("interrupted by signal")]
    Interrupted,
}

impl From<protocol::ProtocolError> for InputError {
    fn from(e: protocol::ProtocolError) -> Self {
        Self::Read(Arc::new(e))
    }
}

/// How a run that stopped on this input ended.
impl From<&InputError> for RunStatus {
    fn from(e: &InputError) -> Self {
        match e {
            InputError::Interrupted => RunStatus::Interrupted(e.to_string()),
            InputError::Read(_) => RunStatus::Failed(e.to_string()),
        }
    }
}

/// How a run that stopped on this error ended.
impl From<&DemError> for RunStatus {
    fn from(e: &DemError) -> Self {
        match e {
            DemError::Interrupted(_) => RunStatus::Interrupted(e.to_string()),
            _ => RunStatus::Failed(e.to_string()),
        }
    }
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
