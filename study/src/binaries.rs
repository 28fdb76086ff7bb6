//! Where the two binaries the study drives are: `$PNM_PRODUCER` /
//! `$DEM_CONSUMER`, else next to the running executable (where `cargo build
//! --release` puts the whole workspace), else a clear error. A PATH lookup
//! is deliberately not made: a stale installed copy would silently produce
//! the study's numbers.

use std::path::{Path, PathBuf};

use crate::error::{Result, StudyError};

/// The programs a study runs.
#[derive(Debug, Clone)]
pub struct Binaries {
    pub producer: PathBuf,
    pub consumer: PathBuf,
}

impl Binaries {
    /// Finds both binaries (see the module doc).
    pub fn locate() -> Result<Self> {
        let exe_dir = std::env::current_exe()
            .ok()
            .and_then(|e| e.parent().map(Path::to_path_buf));
        Ok(Self {
            producer: locate("pnm-producer", "PNM_PRODUCER", exe_dir.as_deref())?,
            consumer: locate("dem-consumer", "DEM_CONSUMER", exe_dir.as_deref())?,
        })
    }
}

fn locate(name: &'static str, env: &'static str, exe_dir: Option<&Path>) -> Result<PathBuf> {
    let mut looked = Vec::new();
    if let Some(p) = std::env::var_os(env).filter(|p| !p.is_empty()) {
        let p = PathBuf::from(p);
        if p.is_file() {
            return crate::study_file::absolute(&p);
        }
        looked.push(format!("${env} = {}", p.display()));
    }
    if let Some(dir) = exe_dir {
        let p = dir.join(name);
        if p.is_file() {
            return Ok(p);
        }
        looked.push(p.display().to_string());
    }
    Err(StudyError::BinaryNotFound {
        name,
        env,
        looked: if looked.is_empty() {
            "nowhere: no $".to_string() + env + " and no executable directory"
        } else {
            looked.join(", ")
        },
    })
}
