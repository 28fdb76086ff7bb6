//! Every way a drying run can fail; each message names the key, file, line
//! or value at fault.

use thiserror::Error;

#[derive(Debug, Error)]
pub enum Error {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("scene {origin}: {message}")]
    Scene { origin: String, message: String },
    #[error("--set {spec}: {message}")]
    Override { spec: String, message: String },
    #[error("--set: unknown scene key `{key}` (known keys: {known})")]
    UnknownKey { key: String, known: String },
    #[error("scene key {key} = {value} is out of range: allowed {allowed}")]
    InvalidValue {
        key: String,
        value: String,
        allowed: String,
    },
    #[error(
        "no drying under these conditions: {key} gives a far-field vapour pressure of {far_field_pa} Pa, \
         not below the saturation vapour pressure {saturation_pa} Pa (water.saturation_vapour_pressure_pa); \
         allowed: relative humidity < 1"
    )]
    NoDrying {
        key: String,
        far_field_pa: f64,
        saturation_pa: f64,
    },
    #[error("radii file {path}, line {line}: {message}")]
    RadiiFile {
        path: String,
        line: usize,
        message: String,
    },
    #[error("radii file {path}: holds {found} radii, the network has {expected} throats")]
    RadiiCount {
        path: String,
        found: usize,
        expected: usize,
    },
    #[error("vapour solver: {0}")]
    Solver(String),
    #[error("drying stalled at event {event}, saturation {saturation}: {reason}")]
    Stalled {
        event: u64,
        saturation: f64,
        reason: String,
    },
    #[error(transparent)]
    Protocol(#[from] protocol::ProtocolError),
}

impl Error {
    /// True for input the run refuses before it writes anything (scene,
    /// `--set`, radii file, an output path that cannot be used); false for
    /// a failure while running (the physics, writing the recording).
    pub fn is_bad_input(&self) -> bool {
        match self {
            Error::Io { .. }
            | Error::Scene { .. }
            | Error::Override { .. }
            | Error::UnknownKey { .. }
            | Error::InvalidValue { .. }
            | Error::NoDrying { .. }
            | Error::RadiiFile { .. }
            | Error::RadiiCount { .. } => true,
            Error::Protocol(e) => matches!(e, protocol::ProtocolError::SameFile { .. }),
            Error::Solver(_) | Error::Stalled { .. } => false,
        }
    }
}
