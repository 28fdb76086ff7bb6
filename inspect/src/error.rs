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
    /// An output (file, directory, stdout) could not be written.
    #[error("cannot write {path}: {source}")]
    Output {
        path: String,
        #[source]
        source: std::io::Error,
    },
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

    pub fn output(path: &std::path::Path, source: std::io::Error) -> Self {
        InspectError::Output {
            path: path.display().to_string(),
            source,
        }
    }

    /// A failure of the protocol's output helpers (creating, committing a
    /// file; printing) as an output error; a refusal stays what it is.
    pub fn writing(e: protocol::ProtocolError) -> Self {
        match e {
            protocol::ProtocolError::Io { path, source } => InspectError::Output { path, source },
            other => InspectError::Read(other),
        }
    }

    /// Exit status of the binary: 1 when an output could not be written
    /// or drawn, 2 for bad input (a recording, file or option value that
    /// cannot be used, or an output that is an input; refused before any
    /// output is written).
    pub fn exit_status(&self) -> u8 {
        match self {
            InspectError::Output { .. } | InspectError::Plot { .. } => 1,
            _ => 2,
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
