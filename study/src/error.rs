//! Every way a study command fails, and the exit status each one means.

use std::path::PathBuf;

/// Exit status for bad input (study file, its inputs, flags): nothing ran.
pub const EXIT_USAGE: u8 = 2;
/// Exit status for a failure while running (a task failed, Slurm refused).
pub const EXIT_FAILURE: u8 = 1;

#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A key of the study file has a value the study cannot use.
    #[error("{file}: {key}: {reason}")]
    Invalid {
        file: PathBuf,
        key: String,
        reason: String,
    },
    /// The study file is not valid TOML for a study (the parser's message
    /// shows the line, the key and, for a closed set, the allowed values).
    #[error("{file}: {message}")]
    Parse { file: PathBuf, message: String },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// `pnm-producer` or `dem-consumer` could not be found.
    #[error(
        "{name} not found: set {env}, or put it next to pnm-study (looked for {looked}); \
         build it with `cargo build --release -p {name}`"
    )]
    BinaryNotFound {
        name: &'static str,
        env: &'static str,
        looked: String,
    },
    /// One of the binaries refused the study's settings when checked
    /// before any work (a bad `set` key, a bad material file).
    #[error("{file}: {key}: {binary} refuses it:\n{message}")]
    Rejected {
        file: PathBuf,
        key: String,
        binary: &'static str,
        message: String,
    },
    /// `task --expect-id` does not match the re-planned task: the study
    /// file changed after the array was submitted.
    #[error(
        "task {index} of {file} is now {actual}, the submitted script expected {expected}: \
         the study changed after submission; submit it again"
    )]
    PlanChanged {
        file: PathBuf,
        index: usize,
        expected: String,
        actual: String,
    },
    #[error("{failed} of {total} tasks failed (their logs are named above)")]
    TasksFailed { failed: usize, total: usize },
    /// `gather` found tasks without complete outputs.
    #[error(
        "{} of {total} tasks are not complete, nothing gathered: {}",
        missing.len(),
        missing.join(", ")
    )]
    Incomplete { missing: Vec<String>, total: usize },
    #[error("slurm: {0}")]
    Slurm(String),
    /// A complete-looking output that cannot be read as expected.
    #[error("{path}: {reason}")]
    Output { path: PathBuf, reason: String },
    #[error("plot {path}: {reason}")]
    Plot { path: PathBuf, reason: String },
}

impl StudyError {
    /// The process exit status for this error: 2 when the input is at
    /// fault and nothing was run or submitted, 1 otherwise.
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Invalid { .. }
            | Self::Parse { .. }
            | Self::BinaryNotFound { .. }
            | Self::Rejected { .. }
            | Self::PlanChanged { .. } => EXIT_USAGE,
            Self::Io { .. }
            | Self::TasksFailed { .. }
            | Self::Incomplete { .. }
            | Self::Slurm(_)
            | Self::Output { .. }
            | Self::Plot { .. } => EXIT_FAILURE,
        }
    }

    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}

pub type Result<T> = std::result::Result<T, StudyError>;
