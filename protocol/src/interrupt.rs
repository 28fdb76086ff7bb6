//! Orderly stop on SIGINT/SIGTERM: the signal only sets a flag; the
//! binaries' loops poll [`requested`], finish their sink (so the recording
//! stays complete) and exit non-zero ([`exit_code`]). A second signal while
//! the first is pending terminates at once, for a loop that never polls.
//!
//! SIGPIPE needs nothing here: Rust ignores it, so a write to a closed pipe
//! returns EPIPE, which the sinks report as an error
//! ([`crate::ProtocolError::is_broken_pipe`]) instead of killing the process.

use std::sync::Arc;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use signal_hook::consts::{SIGINT, SIGTERM};

use crate::ProtocolError;

struct Flags {
    requested: Arc<AtomicBool>,
    signal: Arc<AtomicUsize>,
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
    };
    let io = |source| ProtocolError::Io {
        path: "<signal handlers>".into(),
        source,
    };
    for sig in [SIGINT, SIGTERM] {
        // Order matters: the shutdown check runs first and sees the flag of
        // an *earlier* signal only.
        signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, flags.requested.clone())
            .map_err(io)?;
        signal_hook::flag::register_usize(sig, flags.signal.clone(), sig as usize).map_err(io)?;
        signal_hook::flag::register(sig, flags.requested.clone()).map_err(io)?;
    }
    // A concurrent install lost the race: its handlers set flags nobody
    // reads, which is harmless.
    let _ = FLAGS.set(flags);
    Ok(())
}

/// True once SIGINT or SIGTERM has arrived (after [`install`]).
pub fn requested() -> bool {
    FLAGS
        .get()
        .is_some_and(|f| f.requested.load(Ordering::SeqCst))
}

/// The signal that asked to stop, if any.
pub fn signal() -> Option<i32> {
    let sig = FLAGS.get()?.signal.load(Ordering::SeqCst);
    (sig != 0).then_some(sig as i32)
}

/// Conventional exit status after an interruption: 128 + signal number
/// (130 for SIGINT, 143 for SIGTERM); 1 if no signal was seen.
pub fn exit_code() -> i32 {
    signal().map_or(1, |s| 128 + s)
}
