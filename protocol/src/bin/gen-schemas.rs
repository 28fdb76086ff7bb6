//! Writes `schemas/<topic>.json` from the Rust message types.
//!
//! Usage: `cargo run -p protocol --release --bin gen-schemas [DIR]`
//! (default DIR: the workspace's `schemas/`). Rebuild afterwards: the files
//! are embedded into the protocol crate.

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let dir = std::env::args_os()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../schemas"));
    if let Err(e) = std::fs::create_dir_all(&dir) {
        eprintln!("gen-schemas: {}: {e}", dir.display());
        return ExitCode::FAILURE;
    }
    for t in &protocol::schema::TOPICS {
        let path = dir.join(t.file);
        let text = t.generate();
        let unchanged = std::fs::read_to_string(&path).is_ok_and(|old| old == text);
        if unchanged {
            continue;
        }
        if let Err(e) = std::fs::write(&path, text) {
            eprintln!("gen-schemas: {}: {e}", path.display());
            return ExitCode::FAILURE;
        }
        println!("wrote {}", path.display());
    }
    ExitCode::SUCCESS
}
