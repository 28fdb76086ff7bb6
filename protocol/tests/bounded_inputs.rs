//! `protocol::input`: text inputs read with a size cap, and the memory
//! limit a run's need is checked against (at the library level; the binaries' `output_safety.rs` run the command lines).

mod common;

use std::io::ErrorKind;
use std::time::{Duration, Instant};

use common::temp_path;
use protocol::input::{check_memory, human_bytes, memory_limit, read_text};

/// A file within the cap reads whole; one above it (checked by its
/// size, before reading), an endless device, a directory and non-UTF-8
/// bytes are errors saying which limit or why.
#[test]
fn text_inputs_are_capped() {
    let path = temp_path("bounded-input.toml");
    std::fs::write(&path, "a = 1\n").unwrap();
    assert_eq!(read_text(&path, 6, "scene file").unwrap(), "a = 1\n");
    let err = read_text(&path, 5, "scene file").unwrap_err();
    assert_eq!(err.kind(), ErrorKind::FileTooLarge);
    assert!(
        err.to_string().contains("5 B limit of a scene file"),
        "{err}"
    );

    let t0 = Instant::now();
    let err = read_text("/dev/zero".as_ref(), 1 << 20, "material file").unwrap_err();
    assert!(t0.elapsed() < Duration::from_secs(2));
    assert!(
        err.to_string().contains("1.0 MiB limit of a material file"),
        "{err}"
    );

    let err = read_text(path.parent().unwrap(), 1 << 20, "scene file").unwrap_err();
    assert!(
        err.to_string().contains("directory, not a scene file"),
        "{err}"
    );

    std::fs::write(&path, b"a = \xff\n").unwrap();
    let err = read_text(&path, 1 << 20, "scene file").unwrap_err();
    assert!(err.to_string().contains("not UTF-8 text (byte 4)"), "{err}");
    std::fs::remove_file(&path).ok();
}

/// The limit is known on Linux (at most the machine's memory) and
/// a need above it is refused with both figures; one below it passes.
#[test]
fn memory_needs_are_checked_against_the_limit() {
    let (limit, source) = memory_limit().expect("Linux reports its memory");
    assert!(limit > 0 && !source.is_empty());
    assert!(check_memory(1 << 20, "a small run").is_ok());
    let err = check_memory(u64::MAX, "a forged lattice")
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with("a forged lattice needs about 16777216.0 TiB of memory, more than ")
            && err.contains(&human_bytes(limit)),
        "{err}"
    );
    assert_eq!(human_bytes(512), "512 B");
    assert_eq!(human_bytes(3 << 29), "1.5 GiB");
}
