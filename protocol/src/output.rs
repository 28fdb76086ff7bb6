//! Output files that never cost an existing file: [`PendingFile`] writes
//! under a hidden temporary name next to the target and renames it into
//! place only once the content is complete, so a run that fails at set-up,
//! or whose writes fail, leaves whatever had the target's name untouched;
//! and [`refuse_inputs_as_outputs`] refuses, before anything is opened, an
//! output that is one of the run's inputs, however the two paths are
//! spelled (relative or absolute, through a symlink, or as hard links).
//!
//! Every output of the three binaries goes through here: the MCAP file
//! sink ([`crate::transport::McapSink::create_file`]) and the files
//! `pnm-inspect` writes.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use crate::ProtocolError;

/// A file being written to `target`.
///
/// Regular files (and paths that do not exist yet) are written to
/// `.NAME.partial-<pid>` in the target's directory, which is on the same
/// file system, so [`PendingFile::commit`] is an atomic rename: readers see
/// the old file or the complete new one, never a part. Anything else at the
/// target (`/dev/null`, `/dev/full`, a FIFO, a symlink to one of them) is
/// written in place: a device cannot be replaced, and renaming over it
/// would be wrong. A symlink at the target is replaced by the new file, not
/// written through.
///
/// Dropped without [`commit`](Self::commit) or [`keep`](Self::keep), the
/// temporary file is removed. No fsync: this protects against the process
/// failing (an error, a signal, `kill -9`), not against power loss.
#[derive(Debug)]
pub struct PendingFile {
    target: PathBuf,
    /// `None`: the target is written in place.
    temp: Option<PathBuf>,
    settled: bool,
}

impl PendingFile {
    /// Creates the temporary file (or opens a device or FIFO target) and
    /// returns the handle to write the content to. Refuses a target that
    /// is a directory or has no file name, naming it.
    pub fn create(target: &Path) -> Result<(Self, File), ProtocolError> {
        let io_error = |source| ProtocolError::Io {
            path: target.display().to_string(),
            source,
        };
        match std::fs::metadata(target) {
            Ok(m) if m.is_dir() => {
                return Err(io_error(io::Error::new(
                    io::ErrorKind::IsADirectory,
                    "is a directory, not an output file",
                )));
            }
            Ok(m) if !m.is_file() => {
                // A FIFO waits here for its reader, interruptibly.
                let file = crate::interrupt::open_waiting(target, true).map_err(io_error)?;
                let pending = Self {
                    target: target.to_path_buf(),
                    temp: None,
                    settled: false,
                };
                return Ok((pending, file));
            }
            _ => {}
        }
        let first = partial_path(target).ok_or_else(|| {
            io_error(io::Error::new(
                io::ErrorKind::InvalidInput,
                "names no file (a directory or the root)",
            ))
        })?;
        // The name carries this process's id, so an existing file of that
        // name is another output of this process (or left by a killed
        // process that had the same id): never truncate it, take the next.
        let mut attempt = 0u32;
        loop {
            let candidate = match attempt {
                0 => first.clone(),
                n => with_suffix(&first, n),
            };
            match OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&candidate)
            {
                Ok(file) => {
                    let pending = Self {
                        target: target.to_path_buf(),
                        temp: Some(candidate),
                        settled: false,
                    };
                    return Ok((pending, file));
                }
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists && attempt < 100 => {
                    attempt += 1;
                }
                Err(e) => return Err(io_error(e)),
            }
        }
    }

    /// Where the output will be once committed.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Where the bytes go until then: the temporary file, or the target
    /// itself when it is written in place.
    pub fn writing_to(&self) -> &Path {
        self.temp.as_deref().unwrap_or(&self.target)
    }

    /// Renames the complete content into place. The caller flushes its
    /// writer first. If the rename fails, the complete content stays in
    /// the temporary file, which the error names.
    pub fn commit(mut self) -> Result<(), ProtocolError> {
        self.settled = true;
        let Some(temp) = self.temp.take() else {
            return Ok(());
        };
        std::fs::rename(&temp, &self.target).map_err(|e| ProtocolError::Io {
            path: self.target.display().to_string(),
            source: io::Error::new(
                e.kind(),
                format!(
                    "cannot move the finished output into place ({e}); it is in {}",
                    temp.display()
                ),
            ),
        })
    }

    /// Leaves the temporary file where it is (what was written before a
    /// write failed is kept for whoever can use it; the target stays
    /// untouched). Returns its path, `None` for an in-place target.
    pub fn keep(mut self) -> Option<PathBuf> {
        self.settled = true;
        self.temp.take()
    }
}

impl Drop for PendingFile {
    fn drop(&mut self) {
        if !self.settled
            && let Some(temp) = &self.temp
        {
            let _ = std::fs::remove_file(temp);
        }
    }
}

/// Writes a whole file through a [`PendingFile`]: `fill` writes the
/// content (buffered), then it is renamed into place. On any error the
/// temporary file is removed and the target left as it was; the error
/// names the target.
pub fn write_file(
    target: &Path,
    fill: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> Result<(), ProtocolError> {
    let (pending, file) = PendingFile::create(target)?;
    let mut w = BufWriter::with_capacity(1 << 16, file);
    fill(&mut w)
        .and_then(|()| w.flush())
        .map_err(|source| ProtocolError::Io {
            path: target.display().to_string(),
            source,
        })?;
    drop(w);
    pending.commit()
}

/// The temporary name [`PendingFile::create`] tries first for `target` in
/// this process: `.NAME.partial-<pid>` in the same directory. A killed
/// writer leaves its recording there. `None` when `target` names no file.
pub fn partial_path(target: &Path) -> Option<PathBuf> {
    let name = target.file_name()?;
    let mut hidden = std::ffi::OsString::from(".");
    hidden.push(name);
    hidden.push(format!(".partial-{}", std::process::id()));
    Some(target.with_file_name(hidden))
}

/// True for a name [`PendingFile::create`] gives its temporary files
/// (`.NAME.partial-<pid>`, possibly with a `.<n>` suffix).
pub fn is_partial_path(path: &Path) -> bool {
    path.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.starts_with('.') && n.contains(".partial-"))
}

fn with_suffix(path: &Path, n: u32) -> PathBuf {
    let mut s = path.as_os_str().to_os_string();
    s.push(format!(".{n}"));
    PathBuf::from(s)
}

/// One end of a run, as a command line names it.
#[derive(Debug, Clone, Copy)]
pub enum End<'a> {
    Path(&'a Path),
    /// Standard input (an input `-`).
    Stdin,
    /// Standard output (an output `-`).
    Stdout,
}

impl<'a> End<'a> {
    /// An input target as [`crate::open_source`] reads it (`-` = stdin).
    pub fn input(target: &'a str) -> Self {
        if target == "-" {
            End::Stdin
        } else {
            End::Path(Path::new(target))
        }
    }

    /// An output target as [`crate::open_sink`] reads it (`-` = stdout).
    pub fn output(target: &'a str) -> Self {
        if target == "-" {
            End::Stdout
        } else {
            End::Path(Path::new(target))
        }
    }

    fn name(&self) -> String {
        match self {
            End::Path(p) => p.display().to_string(),
            End::Stdin => "<stdin>".into(),
            End::Stdout => "<stdout>".into(),
        }
    }

    /// Device and inode of the regular file behind this end (symlinks
    /// followed); `None` when there is none yet, or it is a device, FIFO,
    /// socket or directory (writing one of those cannot destroy a file).
    fn identity(&self) -> Option<(u64, u64)> {
        let meta = match self {
            End::Path(p) => std::fs::metadata(p).ok()?,
            End::Stdin => stdio_metadata(std::io::stdin())?,
            End::Stdout => stdio_metadata(std::io::stdout())?,
        };
        meta.is_file().then(|| (meta.dev(), meta.ino()))
    }
}

fn stdio_metadata(stream: impl std::os::fd::AsFd) -> Option<std::fs::Metadata> {
    let fd = stream.as_fd().try_clone_to_owned().ok()?;
    File::from(fd).metadata().ok()
}

/// Refuses the first output that is the same file (device and inode) as
/// an input, naming both. Call it before opening anything, with every file
/// the run reads (recordings, scene, material and radii files).
pub fn refuse_inputs_as_outputs(
    inputs: &[End<'_>],
    outputs: &[End<'_>],
) -> Result<(), ProtocolError> {
    let inputs: Vec<(End<'_>, (u64, u64))> = inputs
        .iter()
        .filter_map(|i| i.identity().map(|id| (*i, id)))
        .collect();
    for output in outputs {
        let Some(id) = output.identity() else {
            continue;
        };
        if let Some((input, _)) = inputs.iter().find(|(_, i)| *i == id) {
            return Err(ProtocolError::SameFile {
                output: output.name(),
                input: input.name(),
            });
        }
    }
    Ok(())
}

/// [`refuse_inputs_as_outputs`] for a command that writes files of
/// generated names into `dir`: refuses when a file there whose name
/// `writes` says the command may write is one of the inputs. A directory
/// that does not exist yet holds nothing to refuse.
pub fn refuse_inputs_in_output_dir(
    inputs: &[End<'_>],
    dir: &Path,
    writes: impl Fn(&str) -> bool,
) -> Result<(), ProtocolError> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Ok(());
    };
    let candidates: Vec<PathBuf> = entries
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.file_name().and_then(|n| n.to_str()).is_some_and(&writes))
        .collect();
    let outputs: Vec<End<'_>> = candidates.iter().map(|p| End::Path(p)).collect();
    refuse_inputs_as_outputs(inputs, &outputs)
}
