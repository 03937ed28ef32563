//! `[recording]`: the flight recorder.
//!
//! ```toml
//! [recording]
//! enabled = true          # record every flight, from arming to disarming
//! dir = "recordings"      # where the files go (created when missing)
//! always = false          # record while disarmed too (from start to stop)
//! rotate_mib = 1024       # a file larger than this is closed and the next one started
//! queue = 4096            # batches of ticks waiting for the writer; a full queue drops, counted
//! ```

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::config::ConfigError;

/// `[recording]` as written.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordingSection {
    /// Record at all.
    pub enabled: bool,
    /// The recordings' folder.
    pub dir: PathBuf,
    /// Record while disarmed too.
    pub always: bool,
    /// Rotation size, MiB.
    pub rotate_mib: u64,
    /// Queue length, batches.
    pub queue: usize,
}

impl Default for RecordingSection {
    fn default() -> Self {
        Self {
            enabled: true,
            dir: PathBuf::from("recordings"),
            always: false,
            rotate_mib: 1024,
            queue: 4096,
        }
    }
}

/// `[recording]`, validated.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordingSettings {
    /// The recordings' folder.
    pub dir: PathBuf,
    /// Record while disarmed too.
    pub always: bool,
    /// Rotation size, bytes.
    pub rotate_bytes: u64,
    /// Queue length, batches.
    pub queue: usize,
}

impl RecordingSection {
    /// The settings, `None` when recording is off.
    ///
    /// # Errors
    /// The first bad key, by name.
    pub fn resolve(&self) -> Result<Option<RecordingSettings>, ConfigError> {
        let invalid = |key, value: String, reason: &str| ConfigError::Invalid {
            key,
            value,
            reason: reason.to_owned(),
        };
        if !(1..=1 << 20).contains(&self.rotate_mib) {
            return Err(invalid(
                "recording.rotate_mib",
                self.rotate_mib.to_string(),
                "must be in [1, 1048576]",
            ));
        }
        if !(16..=65_536).contains(&self.queue) {
            return Err(invalid(
                "recording.queue",
                self.queue.to_string(),
                "must be in [16, 65536]",
            ));
        }
        if self.dir.as_os_str().is_empty() {
            return Err(invalid(
                "recording.dir",
                String::new(),
                "must name a folder",
            ));
        }
        Ok(self.enabled.then(|| RecordingSettings {
            dir: self.dir.clone(),
            always: self.always,
            rotate_bytes: self.rotate_mib << 20,
            queue: self.queue,
        }))
    }
}
