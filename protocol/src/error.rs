//! Every way reading or writing a recording can fail, each naming what it can.

use thiserror::Error;

#[derive(Debug, Error)]
pub enum ProtocolError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a valid MCAP recording: {reason}")]
    BadMcap { path: String, reason: String },
    #[error("{path}: recording truncated after message {after}: {reason}")]
    Truncated {
        path: String,
        after: u64,
        reason: String,
    },
    #[error(
        "{path}: protocol major version {found} is not supported (this build reads {supported})"
    )]
    UnsupportedVersion {
        path: String,
        found: u16,
        supported: u16,
    },
    #[error("{path}: topic {topic}, message {sequence}: cannot decode: {reason}")]
    Decode {
        path: String,
        topic: String,
        sequence: u64,
        reason: String,
    },
    #[error(
        "{path}: topic {topic}, message {sequence}: unexpected schema {found:?} (expected {expected:?})"
    )]
    UnexpectedSchema {
        path: String,
        topic: String,
        /// Index of the message (0-based, in recording order) that used it.
        sequence: u64,
        found: String,
        expected: String,
    },
    #[error("{path}: cannot encode message for topic {topic}: {reason}")]
    Encode {
        path: String,
        topic: String,
        reason: String,
    },
    #[error("{path}: the other end of the channel has gone away")]
    Disconnected { path: String },
    /// An output path that is one of the run's inputs (same device and
    /// inode), refused before anything is opened.
    #[error(
        "refusing to write {output}: it is the same file as the input {input}, which writing \
         would overwrite; name another output"
    )]
    SameFile { output: String, input: String },
}

impl ProtocolError {
    /// True when the other end of a pipe has closed (EPIPE): the reader
    /// went away, which a writer usually reports and stops on.
    pub fn is_broken_pipe(&self) -> bool {
        matches!(self, ProtocolError::Io { source, .. }
            if source.kind() == std::io::ErrorKind::BrokenPipe)
    }

    /// The same error, restated for the recording `name` and the message at
    /// index `sequence` (codec functions do not know either).
    pub(crate) fn located(mut self, name: &str, seq: u64) -> Self {
        match &mut self {
            ProtocolError::Io { path, .. }
            | ProtocolError::BadMcap { path, .. }
            | ProtocolError::Truncated { path, .. }
            | ProtocolError::UnsupportedVersion { path, .. }
            | ProtocolError::Encode { path, .. }
            | ProtocolError::Disconnected { path } => *path = name.into(),
            ProtocolError::SameFile { .. } => {}
            ProtocolError::Decode { path, sequence, .. }
            | ProtocolError::UnexpectedSchema { path, sequence, .. } => {
                *path = name.into();
                *sequence = seq;
            }
        }
        self
    }
}
