//! Studies of the two binaries: many dryings (scenes × liquid regimes ×
//! seeds), each replayed against many material sets, run on this machine
//! or as a Slurm job array, and gathered into one table.
//!
//! This crate owns the study: its file ([`study_file`]), the task list with
//! names derived from the inputs ([`plan`]), running one task with the
//! skip-if-complete rule ([`task`], [`completion`]), running them all here
//! ([`local`]) or on Slurm ([`slurm`]), and the table ([`gather`]). It knows
//! the command lines of `pnm-producer` and `dem-consumer` ([`binaries`]
//! finds them) and the records they end their recordings with, and nothing
//! of the physics: no scene or material key is interpreted here beyond what
//! names outputs and estimates cost; the binaries check their own keys.
//!
//! Reference (study keys, commands, the Slurm script, the table):
//! `study/README.md`; the workspace: `docs/architecture.md`.

pub mod binaries;
pub mod completion;
pub mod error;
pub mod gather;
pub mod hash;
pub mod local;
pub mod plan;
pub mod slurm;
pub mod study_file;
pub mod task;

use std::io::Write;
use std::path::{Path, PathBuf};

pub use binaries::Binaries;
pub use error::{Result, StudyError};
pub use plan::Plan;
pub use study_file::Study;

/// The study's log of task actions (`runs.log` in its output directory).
pub fn runs_log(study: &Study) -> PathBuf {
    study.out_dir.join("runs.log")
}

/// Writes a text output renamed into place when complete
/// ([`protocol::output::PendingFile`]), creating its directory.
pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |e: std::io::Error| StudyError::io(path, e);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    let to_study = |e: protocol::ProtocolError| StudyError::Output {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let (pending, mut file) = protocol::output::PendingFile::create(path).map_err(to_study)?;
    file.write_all(bytes).map_err(io)?;
    file.flush().map_err(io)?;
    drop(file);
    pending.commit().map_err(to_study)
}
