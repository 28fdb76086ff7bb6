//! Text on standard output and standard error whose failures are errors
//! instead of panics (`print!` and `eprintln!` panic when the write fails:
//! a closed pipe, a full device). The three binaries share the convention:
//! a failed write of text to stdout or stderr, a broken pipe included, is
//! exit status 1 with a message on stderr (when stderr itself still takes
//! one), like a failed write of a recording; and an MCAP stream on stdout
//! (`--out -`) is refused when stdout was closed at start-up
//! ([`stdout_closed`]), since the recording would go nowhere.

use std::io::{self, Write};
use std::os::fd::AsFd;
use std::os::unix::fs::{FileTypeExt, MetadataExt};

use crate::ProtocolError;

/// Writes `text` to stdout and flushes it.
pub fn print(text: &str) -> Result<(), ProtocolError> {
    let mut out = io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(|source| ProtocolError::Io {
            path: "<stdout>".into(),
            source,
        })
}

/// Writes `text` to stderr (unbuffered).
pub fn eprint(text: &str) -> Result<(), ProtocolError> {
    io::stderr()
        .lock()
        .write_all(text.as_bytes())
        .map_err(|source| ProtocolError::Io {
            path: "<stderr>".into(),
            source,
        })
}

/// The last word of a failing command: `program: message` on stderr.
/// Best effort: when stderr fails too there is nowhere left to say it.
pub fn report(program: &str, message: &dyn std::fmt::Display) {
    let _ = eprint(&format!("{program}: {message}\n"));
}

/// True when stdout was closed when the process started (`>&-`).
///
/// The Rust runtime opens `/dev/null` read-write on a standard descriptor
/// that is closed at start-up, so a closed stdout looks like `/dev/null`
/// opened read-write; a shell's `> /dev/null` (and `Stdio::null()`) opens
/// it write-only. A parent that passes a read-write `/dev/null` (Python's
/// `subprocess.DEVNULL`) looks the same: to discard a recording, write it
/// to the file `/dev/null` instead of to `-`. Linux only (reads
/// `/proc/self/fdinfo`); elsewhere false.
pub fn stdout_closed() -> bool {
    let Some(meta) = io::stdout()
        .as_fd()
        .try_clone_to_owned()
        .ok()
        .and_then(|fd| std::fs::File::from(fd).metadata().ok())
    else {
        return true;
    };
    let Ok(null) = std::fs::metadata("/dev/null") else {
        return false;
    };
    if !(meta.file_type().is_char_device() && meta.rdev() == null.rdev()) {
        return false;
    }
    let Ok(info) = std::fs::read_to_string("/proc/self/fdinfo/1") else {
        return false;
    };
    info.lines()
        .find_map(|l| l.strip_prefix("flags:"))
        .and_then(|f| u32::from_str_radix(f.trim(), 8).ok())
        .is_some_and(|flags| flags & 0o3 == 0o2)
}

/// Exits after a command-line parser printed help, version or a usage
/// error (`printed`, the result of printing it; `status`, its exit code):
/// when that text could not be written, help and version exit with status
/// 1, never a panic or a silent success.
pub fn exit_after_parser_output(printed: io::Result<()>, status: i32) -> ! {
    let printed = printed.and_then(|()| io::stdout().flush());
    std::process::exit(if printed.is_err() {
        status.max(1)
    } else {
        status
    })
}
