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
    #[error("{path}: topic {topic}: unexpected schema {found:?} (expected {expected:?})")]
    UnexpectedSchema {
        path: String,
        topic: String,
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
}
