//! Every way inspecting a recording can fail; each error names the file.

use thiserror::Error;

#[derive(Debug, Error)]
pub enum InspectError {
    /// The protocol reader refused the recording (its text names the file).
    #[error(transparent)]
    Read(#[from] protocol::ProtocolError),
    /// The recording reads, but what it says is inconsistent or missing.
    #[error("{path}: {reason}")]
    Recording { path: String, reason: String },
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A raw MCAP record could not be read or written.
    #[error("{path}: MCAP: {reason}")]
    Mcap { path: String, reason: String },
    #[error("{path}: cannot draw the figure: {reason}")]
    Plot { path: String, reason: String },
    /// A command-line value that cannot be used.
    #[error("{0}")]
    Usage(String),
}

impl InspectError {
    pub fn recording(path: impl std::fmt::Display, reason: impl std::fmt::Display) -> Self {
        InspectError::Recording {
            path: path.to_string(),
            reason: reason.to_string(),
        }
    }

    pub fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        InspectError::Io {
            path: path.display().to_string(),
            source,
        }
    }

    pub fn plot(path: &std::path::Path, reason: impl std::fmt::Display) -> Self {
        InspectError::Plot {
            path: path.display().to_string(),
            reason: reason.to_string(),
        }
    }

    pub fn mcap(path: impl std::fmt::Display, reason: impl std::fmt::Display) -> Self {
        InspectError::Mcap {
            path: path.to_string(),
            reason: reason.to_string(),
        }
    }
}
