//! `run --local`: the tasks on this machine, `jobs` at a time, each
//! replay with an equal share of the cores. A failed task is reported
//! with its log and the others go on; SIGINT/SIGTERM starts no new task
//! (the running ones stop cleanly: their children got the signal too).

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::binaries::Binaries;
use crate::error::{Result, StudyError};
use crate::plan::Plan;
use crate::task::{self, Failure, Outcome};

/// What a local run did.
#[derive(Debug, Clone, Default)]
pub struct Report {
    pub ran: usize,
    pub skipped: usize,
    pub failed: Vec<Failure>,
    /// Tasks not started because of an interrupt.
    pub not_started: usize,
}

/// The cores of this machine (1 when unknown).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Runs every task of `plan`, `jobs` at once; progress on stderr unless
/// `quiet`.
pub fn run(plan: &Plan, binaries: &Binaries, jobs: usize, quiet: bool) -> Report {
    let jobs = jobs.clamp(1, plan.tasks.len().max(1));
    let threads = (cores() / jobs).max(1);
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let report = Mutex::new(Report::default());
    let runs_log = crate::runs_log(&plan.study);
    let total = plan.tasks.len();
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    if protocol::interrupt::requested() {
                        break;
                    }
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(t) = plan.tasks.get(i) else { break };
                    let result = task::run(t, binaries, threads, &runs_log);
                    let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                    let mut r = report.lock().unwrap_or_else(|e| e.into_inner());
                    let line = match result {
                        Ok(Outcome::Skipped) => {
                            r.skipped += 1;
                            "skipped (complete)".to_string()
                        }
                        Ok(Outcome::Ran { dried, wall_s }) => {
                            r.ran += 1;
                            format!(
                                "{} in {wall_s:.1} s",
                                if dried {
                                    "dried and replayed"
                                } else {
                                    "replayed"
                                }
                            )
                        }
                        Err(f) => {
                            let line = format!("FAILED: {}; log: {}", f.reason, f.log.display());
                            r.failed.push(f);
                            line
                        }
                    };
                    if !quiet {
                        eprintln!("[{n}/{total}] {}: {line}", t.id);
                    }
                }
            });
        }
    });
    let mut r = report.into_inner().unwrap_or_else(|e| e.into_inner());
    r.not_started = total - r.ran - r.skipped - r.failed.len();
    r
}

impl Report {
    /// `Ok` when every task is complete; else the failures as one error.
    pub fn into_result(self, total: usize) -> Result<Self> {
        if self.failed.is_empty() && self.not_started == 0 {
            Ok(self)
        } else {
            Err(StudyError::TasksFailed {
                failed: self.failed.len() + self.not_started,
                total,
            })
        }
    }
}
