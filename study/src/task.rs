//! Running one task, the same way here (`run --local`) and in a Slurm
//! array element (`task`): skip it when its outputs are complete, else
//! remove what a killed run left, dry (unless the drying is complete) and
//! replay (all sets, in one `dem-consumer`), with both processes' output
//! in the task's log. Every action is one line in the study's `runs.log`,
//! which shows afterwards what was computed and what was skipped.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use crate::binaries::Binaries;
use crate::completion::{self, State};
use crate::plan::Task;

/// What running a task did.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Everything was complete already.
    Skipped,
    /// Computed; `dried` false when only the replays were redone.
    Ran { dried: bool, wall_s: f64 },
}

/// A task that did not complete.
#[derive(Debug, Clone, PartialEq)]
pub struct Failure {
    pub id: String,
    pub reason: String,
    pub log: PathBuf,
}

/// The state of every output of a task.
#[derive(Debug, Clone, PartialEq)]
pub struct Status {
    pub drying: State,
    pub replays: Vec<State>,
}

impl Status {
    pub fn of(task: &Task) -> Self {
        Self {
            drying: completion::drying(&task.drying),
            replays: task
                .replays
                .iter()
                .map(|r| completion::replay(&r.path).0)
                .collect(),
        }
    }

    pub fn is_complete(&self) -> bool {
        self.drying.is_complete() && self.replays.iter().all(State::is_complete)
    }
}

/// Runs `task` with a budget of `threads` for the replays.
pub fn run(
    task: &Task,
    binaries: &Binaries,
    threads: usize,
    runs_log: &Path,
) -> Result<Outcome, Failure> {
    let status = Status::of(task);
    if status.is_complete() {
        note(runs_log, &task.id, "skipped (complete)");
        return Ok(Outcome::Skipped);
    }
    let t0 = Instant::now();
    let fail = |reason: String| {
        note(runs_log, &task.id, &format!("failed: {reason}"));
        Failure {
            id: task.id.clone(),
            reason,
            log: task.log.clone(),
        }
    };
    for dir in [
        task.drying.parent(),
        Some(task.replay_dir.as_path()),
        task.log.parent(),
    ]
    .into_iter()
    .flatten()
    {
        std::fs::create_dir_all(dir).map_err(|e| fail(format!("create {}: {e}", dir.display())))?;
    }
    let mut log = File::create(&task.log)
        .map_err(|e| fail(format!("create log {}: {e}", task.log.display())))?;

    let dried = !status.drying.is_complete();
    if dried {
        note(runs_log, &task.id, "drying");
        remove_leftovers(&task.drying, &mut log);
        run_binary(&binaries.producer, &task.producer_args, &mut log)
            .map_err(|e| fail(e.to_string()))?;
        match completion::drying(&task.drying) {
            State::Complete => {}
            other => {
                return Err(fail(format!(
                    "pnm-producer exited 0 but its recording is {other:?}"
                )));
            }
        }
    }
    // A new drying invalidates every replay of the old one (they are
    // bit-identical for a deterministic drying, but a redone drying is the
    // sign of something having gone wrong; recomputing is the safe side).
    note(runs_log, &task.id, "replaying");
    for r in &task.replays {
        remove_leftovers(&r.path, &mut log);
    }
    let mut args = task.consumer_args.clone();
    args.push("--threads".into());
    args.push(threads.max(1).to_string());
    run_binary(&binaries.consumer, &args, &mut log).map_err(|e| fail(e.to_string()))?;
    for r in &task.replays {
        if let (state, _) = completion::replay(&r.path)
            && !state.is_complete()
        {
            return Err(fail(format!(
                "dem-consumer exited 0 but {} is {state:?}",
                r.path.display()
            )));
        }
    }
    let wall_s = t0.elapsed().as_secs_f64();
    note(
        runs_log,
        &task.id,
        &format!(
            "ran ({}{} replays) in {wall_s:.1} s",
            if dried { "drying + " } else { "" },
            task.replays.len()
        ),
    );
    Ok(Outcome::Ran { dried, wall_s })
}

/// Why a binary a task runs did not succeed.
#[derive(Debug, thiserror::Error)]
enum RunError {
    #[error("log: {0}")]
    Log(#[source] std::io::Error),
    #[error("cannot start {bin}: {source}")]
    Start {
        bin: PathBuf,
        source: std::io::Error,
    },
    #[error("{name} was interrupted (exit {code})")]
    Interrupted { name: String, code: i32 },
    #[error("{name} exited with status {code}")]
    Exited { name: String, code: i32 },
    #[error("{name} was killed ({status})")]
    Killed {
        name: String,
        status: std::process::ExitStatus,
    },
}

/// Runs a binary with its stdout and stderr in the log.
fn run_binary(bin: &Path, args: &[String], log: &mut File) -> Result<(), RunError> {
    let _ = writeln!(log, "$ {} {}", bin.display(), shell_words(args));
    let _ = log.flush();
    let out = log.try_clone().map_err(RunError::Log)?;
    let err = log.try_clone().map_err(RunError::Log)?;
    let status = Command::new(bin)
        .args(args)
        .stdin(Stdio::null())
        .stdout(out)
        .stderr(err)
        .status()
        .map_err(|source| RunError::Start {
            bin: bin.to_path_buf(),
            source,
        })?;
    let name = bin
        .file_name()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned();
    match status.code() {
        Some(0) => Ok(()),
        Some(code @ (130 | 143)) => Err(RunError::Interrupted { name, code }),
        Some(code) => Err(RunError::Exited { name, code }),
        None => Err(RunError::Killed { name, status }),
    }
}

/// Removes the temporary files a killed writer left for `target`.
fn remove_leftovers(target: &Path, log: &mut File) {
    for p in completion::leftovers(target) {
        let _ = writeln!(log, "removing {} (left by a killed run)", p.display());
        let _ = std::fs::remove_file(&p);
    }
}

/// Appends one line to the study's run log: `<unix time s> <task id> <what>`.
/// One `write` per line in append mode, so that array elements writing at
/// once on the same node do not interleave within a line.
pub fn note(runs_log: &Path, id: &str, what: &str) {
    let t = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64());
    if let Some(dir) = runs_log.parent() {
        let _ = std::fs::create_dir_all(dir);
    }
    if let Ok(mut f) = OpenOptions::new().create(true).append(true).open(runs_log) {
        let _ = f.write_all(format!("{t:.3} {id} {what}\n").as_bytes());
    }
}

/// Arguments as a shell would need them typed (for the log).
pub fn shell_words(args: &[String]) -> String {
    args.iter()
        .map(|a| shell_quote(a))
        .collect::<Vec<_>>()
        .join(" ")
}

/// `a` quoted for a POSIX shell when it needs it.
pub fn shell_quote(a: &str) -> String {
    if !a.is_empty()
        && a.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=+:,@%".contains(c))
    {
        a.to_string()
    } else {
        format!("'{}'", a.replace('\'', r"'\''"))
    }
}
