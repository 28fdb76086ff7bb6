//! Orderly stop on SIGINT/SIGTERM: the signal only sets a flag; the
//! binaries' loops poll [`requested`], finish their sink (so the recording
//! stays complete) and exit non-zero ([`exit_code`]).
//!
//! Further signals never cut that finishing short: `timeout` signals a
//! child and its process group (two SIGTERMs at once), and Ctrl-C on a
//! pipeline reaches every process, so a second signal is routine, not a
//! request to abandon the output. Once a loop has seen the request
//! ([`requested`] returned true) every later SIGINT/SIGTERM is ignored,
//! with a note on stderr; until then the third one terminates at once, for
//! code that does not poll (SIGQUIT, Ctrl-\, and SIGKILL always do: the
//! output is then left under its temporary name, readable up to its last
//! frame, see [`crate::transport::McapSink`]).
//!
//! [`open_waiting`] opens FIFOs, whose `open` waits for the other end, so
//! that a signal still stops a run that waits there.
//!
//! SIGPIPE needs nothing here: Rust ignores it, so a write to a closed pipe
//! returns EPIPE, which the sinks report as an error
//! ([`crate::ProtocolError::is_broken_pipe`]) instead of killing the process.

use std::fs::{File, OpenOptions};
use std::io;
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::Path;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, mpsc};
use std::time::Duration;

use signal_hook::consts::{SIGINT, SIGTERM};
use signal_hook::iterator::Signals;

use crate::ProtocolError;

/// Signals that end a run at once while it has not yet seen the first.
pub const SIGNALS_TO_ABANDON: usize = 3;

struct Flags {
    requested: Arc<AtomicBool>,
    signal: Arc<AtomicUsize>,
    /// A loop has seen the request and is finishing the output.
    stopping: AtomicBool,
    /// `signal` when the request was first seen: the exit status stays
    /// that of the signal that stopped the run, whatever arrives later.
    stopped_by: AtomicUsize,
}

static FLAGS: OnceLock<Flags> = OnceLock::new();

/// Installs the handlers (idempotent: later calls do nothing).
pub fn install() -> Result<(), ProtocolError> {
    if FLAGS.get().is_some() {
        return Ok(());
    }
    let flags = Flags {
        requested: Arc::new(AtomicBool::new(false)),
        signal: Arc::new(AtomicUsize::new(0)),
        stopping: AtomicBool::new(false),
        stopped_by: AtomicUsize::new(0),
    };
    let io = |source| ProtocolError::Io {
        path: "<signal handlers>".into(),
        source,
    };
    // The flags are set in the handler itself, so a poll right after the
    // signal sees them; the thread below only counts.
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_usize(sig, flags.signal.clone(), sig as usize).map_err(io)?;
        signal_hook::flag::register(sig, flags.requested.clone()).map_err(io)?;
    }
    let signals = Signals::new([SIGINT, SIGTERM]).map_err(io)?;
    if FLAGS.set(flags).is_err() {
        // A concurrent install won the race: its handlers and counter are
        // the ones that act; these set flags nobody reads, which is harmless.
        return Ok(());
    }
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || count_signals(signals))
        .map_err(io)?;
    Ok(())
}

fn count_signals(mut signals: Signals) {
    let Some(flags) = FLAGS.get() else { return };
    let mut seen = 0;
    let mut noted = false;
    for sig in signals.forever() {
        seen += 1;
        if seen == 1 {
            continue;
        }
        if flags.stopping.load(Ordering::SeqCst) {
            if !noted {
                noted = true;
                crate::stdio::report(
                    &program(),
                    &"already stopping: finishing the output (SIGINT/SIGTERM are ignored now; \
                      SIGKILL or Ctrl-\\ abandons it)",
                );
            }
        } else if seen >= SIGNALS_TO_ABANDON {
            crate::stdio::report(
                &program(),
                &format_args!(
                    "signal {sig} received {seen} times before the run could stop: terminating \
                     at once (an output file is left unfinished under its temporary \
                     .NAME.partial-<pid> name, readable up to its last frame)"
                ),
            );
            std::process::exit(128 + sig);
        }
    }
}

fn program() -> String {
    std::env::args_os()
        .next()
        .as_deref()
        .map(Path::new)
        .and_then(Path::file_name)
        .map_or_else(|| "pnm".into(), |n| n.to_string_lossy().into_owned())
}

/// True once SIGINT or SIGTERM has arrived (after [`install`]). A caller
/// that sees true is taken to be stopping cleanly: from then on further
/// signals are ignored (see the module documentation).
pub fn requested() -> bool {
    let Some(f) = FLAGS.get() else { return false };
    let asked = f.requested.load(Ordering::SeqCst);
    if asked && !f.stopping.swap(true, Ordering::SeqCst) {
        f.stopped_by
            .store(f.signal.load(Ordering::SeqCst), Ordering::SeqCst);
    }
    asked
}

/// The signal that asked to stop, if any (the one [`requested`] first
/// saw, or the last to arrive if none has been seen yet).
pub fn signal() -> Option<i32> {
    let f = FLAGS.get()?;
    let sig = match f.stopped_by.load(Ordering::SeqCst) {
        0 => f.signal.load(Ordering::SeqCst),
        first => first,
    };
    (sig != 0).then_some(sig as i32)
}

/// Conventional exit status after an interruption: 128 + signal number
/// (130 for SIGINT, 143 for SIGTERM); 1 if no signal was seen.
pub fn exit_code() -> i32 {
    signal().map_or(1, |s| 128 + s)
}

/// How often a wait on a FIFO looks at the interrupt flag.
const FIFO_POLL: Duration = Duration::from_millis(50);

/// Opens `path` for reading, or for writing (truncated). A FIFO's `open`
/// blocks until the other end is opened, and signal handlers restart it,
/// so a FIFO is opened on a helper thread while this one polls
/// [`requested`]: a signal ends the wait with an
/// [`io::ErrorKind::Interrupted`] error saying so. Anything else is opened
/// directly.
pub fn open_waiting(path: &Path, write: bool) -> io::Result<File> {
    let mut options = OpenOptions::new();
    if write {
        options.write(true).truncate(true);
    } else {
        options.read(true);
    }
    let is_fifo = std::fs::metadata(path).is_ok_and(|m| m.file_type().is_fifo());
    if !is_fifo {
        return options.open(path);
    }
    let (tx, rx) = mpsc::channel();
    let owned = path.to_path_buf();
    let helper = std::thread::Builder::new()
        .name("fifo-open".into())
        .spawn(move || {
            let _ = tx.send(options.open(&owned));
        })?;
    loop {
        match rx.recv_timeout(FIFO_POLL) {
            Ok(opened) => {
                let _ = helper.join();
                return opened;
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(io::Error::other("the thread opening the FIFO failed"));
            }
            Err(mpsc::RecvTimeoutError::Timeout) if requested() => break,
            Err(mpsc::RecvTimeoutError::Timeout) => {}
        }
    }
    // Release the helper: opening the other end without blocking
    // completes its open, and both ends are closed again at once.
    let other_end = if write {
        OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(path)
    } else {
        OpenOptions::new()
            .write(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(path)
    };
    if other_end.is_ok() {
        let _ = rx.recv_timeout(Duration::from_secs(1));
    }
    let partner = if write { "reader" } else { "writer" };
    Err(io::Error::new(
        io::ErrorKind::Interrupted,
        format!("interrupted by signal while waiting for a {partner} to open this FIFO"),
    ))
}
