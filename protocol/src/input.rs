//! Input files read whole (scene, material and radii files) with a size
//! cap, and the limits a run's memory is checked against before it
//! allocates: a wrong path (`/dev/zero`, a recording, a log) is refused
//! with a message naming it and the limit, never read until the machine
//! runs out of memory.

use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

/// Cap on a scene or material file: the default scene is 5 kB.
pub const MAX_SETTINGS_FILE_BYTES: u64 = 1 << 20;

/// Reads the UTF-8 text file `path` (`what` names its kind in errors), at
/// most `limit` bytes. Files that report their size are refused before
/// anything is read; pipes and devices are read to one byte past the cap.
pub fn read_text(path: &Path, limit: u64, what: &str) -> io::Result<String> {
    let file = File::open(path)?;
    let meta = file.metadata()?;
    if meta.is_dir() {
        return Err(io::Error::new(
            io::ErrorKind::IsADirectory,
            format!("is a directory, not a {what}"),
        ));
    }
    let too_large = || {
        io::Error::new(
            io::ErrorKind::FileTooLarge,
            format!(
                "is larger than the {} limit of a {what} (is it the right file?)",
                human_bytes(limit)
            ),
        )
    };
    if meta.is_file() && meta.len() > limit {
        return Err(too_large());
    }
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1)).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_large());
    }
    String::from_utf8(bytes).map_err(|e| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "is not UTF-8 text (byte {}): not a {what}",
                e.utf8_error().valid_up_to()
            ),
        )
    })
}

/// A byte count for messages: `512 B`, `1.0 MiB`, `3.7 GiB`.
pub fn human_bytes(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{bytes} B")
    } else {
        format!("{value:.1} {}", UNITS[unit])
    }
}

/// The memory this process may use, and what sets it: the smallest of the
/// address-space limit (`ulimit -v`), the cgroup's `memory.max`, and the
/// machine's physical memory. `None` when none can be read (not Linux).
pub fn memory_limit() -> Option<(u64, &'static str)> {
    let mut limits = Vec::new();
    if let Some(b) = address_space_limit() {
        limits.push((b, "the address-space limit (ulimit -v)"));
    }
    if let Some(b) = cgroup_memory_max() {
        limits.push((b, "the cgroup memory limit (memory.max)"));
    }
    if let Some(b) = physical_memory() {
        limits.push((b, "the machine's memory (MemTotal)"));
    }
    limits.into_iter().min_by_key(|(b, _)| *b)
}

/// A memory need refused by [`check_memory`]: what needs it, how much,
/// and the limit it exceeds.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "{what} needs about {} of memory, more than {limit_source} of {}",
    human_bytes(*.need_bytes),
    human_bytes(*.limit_bytes)
)]
pub struct MemoryError {
    /// What the memory is for (the caller's words).
    pub what: String,
    pub need_bytes: u64,
    pub limit_bytes: u64,
    /// What sets the limit ([`memory_limit`]).
    pub limit_source: &'static str,
}

/// Refuses a need of `bytes` (what `for_what` implies) larger than
/// [`memory_limit`], naming both figures; `Ok` when no limit is known.
pub fn check_memory(bytes: u64, for_what: &str) -> Result<(), MemoryError> {
    match memory_limit() {
        Some((limit, source)) if bytes > limit => Err(MemoryError {
            what: for_what.to_string(),
            need_bytes: bytes,
            limit_bytes: limit,
            limit_source: source,
        }),
        _ => Ok(()),
    }
}

fn address_space_limit() -> Option<u64> {
    // "Max address space   <soft>   <hard>   bytes"
    let text = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = text.lines().find(|l| l.starts_with("Max address space"))?;
    let soft = line
        .trim_start_matches("Max address space")
        .split_whitespace()
        .next()?;
    soft.parse().ok()
}

fn cgroup_memory_max() -> Option<u64> {
    // cgroup v2: "0::/path" in /proc/self/cgroup, the limit in memory.max.
    let cgroup = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let rel = cgroup.lines().find_map(|l| l.strip_prefix("0::"))?;
    let file = Path::new("/sys/fs/cgroup")
        .join(rel.trim_start_matches('/'))
        .join("memory.max");
    std::fs::read_to_string(file).ok()?.trim().parse().ok()
}

fn physical_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kib.checked_mul(1024)
}
