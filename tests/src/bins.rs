//! Finding the workspace's binaries and files from a test or a driver.

use std::path::{Path, PathBuf};

/// Workspace root (the parent of this crate's manifest directory).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ lives inside the workspace")
        .to_path_buf()
}

/// Path of a workspace binary built with the same profile as the caller.
///
/// `cargo test --workspace` builds every member's binaries next to the test
/// executables' parent directory (`target/<profile>/`), so look there first.
pub fn binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("current executable");
    let mut dir = exe.parent().map(Path::to_path_buf);
    while let Some(d) = dir {
        let candidate = d.join(name);
        if candidate.is_file() {
            return candidate;
        }
        if d.file_name().is_some_and(|n| n == "target") {
            break;
        }
        dir = d.parent().map(Path::to_path_buf);
    }
    panic!(
        "binary {name} not found next to {}; build it with `cargo build --release -p {name}`",
        exe.display()
    )
}

/// A fresh scratch directory under the target directory, unique per test.
pub fn scratch_dir(test: &str) -> PathBuf {
    let dir = workspace_root().join("target").join("e2e").join(test);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}
