//! Is an output finished? A recording counts as complete when its file is
//! in place (the binaries write under a temporary name and rename when
//! done), its MCAP summary section is there (a killed writer leaves none)
//! and its last message says it ran to the end: the drying's `/pnm/end`
//! with status "dry", the replay's `/dem/summary` with status "complete".
//! Anything else (missing, cut, interrupted by a signal, stopped on an
//! error) is redone.

use std::io::Cursor;
use std::path::{Path, PathBuf};

use protocol::transport::mcap::McapSource;
use protocol::{Message, MessageSource, RunSummary};

/// `/pnm/end` status of a drying that ran until the network was dry.
pub const DRYING_DONE: &str = "dry";
/// `/dem/summary` status of a replay that relaxed every frame.
pub const REPLAY_DONE: &str = "complete";

/// What is at an output path.
#[derive(Debug, Clone, PartialEq)]
pub enum State {
    Missing,
    /// There, but not finished; why.
    Incomplete(String),
    Complete,
}

impl State {
    pub fn is_complete(&self) -> bool {
        *self == Self::Complete
    }
}

/// The state of a drying recording.
pub fn drying(path: &Path) -> State {
    match last_message(path) {
        Err(s) => s,
        Ok(Message::DryingEnd(end)) if end.status == DRYING_DONE => State::Complete,
        Ok(Message::DryingEnd(end)) => State::Incomplete(format!("drying ended {:?}", end.status)),
        Ok(m) => State::Incomplete(format!(
            "ends on {}, not the drying's end record",
            m.topic()
        )),
    }
}

/// The state of a replay output, with its summary when complete.
pub fn replay(path: &Path) -> (State, Option<RunSummary>) {
    match last_message(path) {
        Err(s) => (s, None),
        Ok(Message::Summary(s)) if s.status == REPLAY_DONE => (State::Complete, Some(s)),
        Ok(Message::Summary(s)) => (
            State::Incomplete(format!("replay ended {:?}", s.status)),
            None,
        ),
        Ok(m) => (
            State::Incomplete(format!("ends on {}, not a run summary", m.topic())),
            None,
        ),
    }
}

fn last_message(path: &Path) -> Result<Message, State> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(State::Missing),
        Err(e) => return Err(State::Incomplete(format!("unreadable: {e}"))),
    };
    match mcap::Summary::read(&bytes) {
        Ok(Some(_)) => {}
        Ok(None) => return Err(State::Incomplete("no MCAP summary section".into())),
        Err(e) => return Err(State::Incomplete(format!("bad MCAP: {e}"))),
    }
    let mut src =
        McapSource::from_reader(Box::new(Cursor::new(bytes)), &path.display().to_string());
    let mut last = None;
    while let Some(m) = src.next_message() {
        match m {
            Ok(m) => last = Some(m),
            Err(e) => return Err(State::Incomplete(format!("unreadable: {e}"))),
        }
    }
    last.ok_or_else(|| State::Incomplete("holds no message".into()))
}

/// Temporary files a killed writer left for `target` (`.NAME.partial-*`).
pub fn leftovers(target: &Path) -> Vec<PathBuf> {
    let (Some(dir), Some(name)) = (target.parent(), target.file_name()) else {
        return Vec::new();
    };
    let prefix = format!(".{}.partial-", name.to_string_lossy());
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut out: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            protocol::output::is_partial_path(p)
                && p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with(&prefix))
        })
        .collect();
    out.sort();
    out
}
