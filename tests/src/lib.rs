//! Shared helpers for Beeline's end-to-end tests (see `tests/tests/`).

use std::path::PathBuf;

/// A fresh, empty folder under the system's temporary directory for one test.
///
/// # Panics
/// When the folder cannot be created.
#[must_use]
pub fn scratch_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("beeline-{name}-{}", std::process::id()));
    if dir.exists() {
        std::fs::remove_dir_all(&dir).expect("clear the scratch folder");
    }
    std::fs::create_dir_all(&dir).expect("create the scratch folder");
    dir
}
