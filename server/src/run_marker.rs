//! Whether the station's last run ended cleanly: a small file (`[server] state_dir`,
//! `station-PORT.json`) written when a station starts and removed when it stops. A station that
//! finds one left by a process that no longer runs says in an event that the last run ended
//! uncleanly (killed, crashed or the power lost); it comes back disarmed whatever the last run
//! was doing, as every station starts.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// What the marker holds.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunRecord {
    /// The process that wrote it.
    pub pid: u32,
    /// When it started, ms since the Unix epoch.
    pub started_unix_ms: u64,
}

/// The marker of this station's run, removed when it is dropped (a clean stop).
#[derive(Debug)]
pub struct RunMarker {
    path: PathBuf,
}

/// What the previous run left.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PreviousRun {
    /// Nothing: it stopped cleanly (or there was none).
    Clean,
    /// Its marker, by a process that no longer runs: it ended uncleanly.
    Unclean(RunRecord),
    /// Its marker, by a process that still runs: another station uses the same state folder
    /// and port.
    Running(RunRecord),
}

impl RunMarker {
    /// Reads what the previous run on `port` left in `dir`, then marks this run.
    ///
    /// # Errors
    /// When the folder or the marker cannot be written.
    pub fn start(dir: &Path, port: u16) -> std::io::Result<(Self, PreviousRun)> {
        std::fs::create_dir_all(dir)?;
        let path = dir.join(format!("station-{port}.json"));
        let previous = match std::fs::read(&path)
            .ok()
            .and_then(|b| serde_json::from_slice::<RunRecord>(&b).ok())
        {
            None => PreviousRun::Clean,
            Some(r) if r.pid != std::process::id() && alive(r.pid) => PreviousRun::Running(r),
            Some(r) => PreviousRun::Unclean(r),
        };
        let record = RunRecord {
            pid: std::process::id(),
            started_unix_ms: crate::wall_clock::unix_ns() / 1_000_000,
        };
        let json = serde_json::to_vec(&record).unwrap_or_default();
        std::fs::write(&path, json)?;
        Ok((Self { path }, previous))
    }
}

impl Drop for RunMarker {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Whether process `pid` runs (Linux: it has a `/proc` entry that is not a zombie's).
fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        // The state follows the command's closing parenthesis.
        stat.rsplit(')')
            .next()
            .and_then(|rest| rest.split_whitespace().next())
            .is_some_and(|state| state != "Z" && state != "X")
    })
}

/// The default state folder: `$XDG_STATE_HOME/beeline`, else `~/.local/state/beeline`, else
/// `.beeline` in the working folder.
#[must_use]
pub fn default_state_dir() -> PathBuf {
    let env = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty());
    if let Some(state) = env("XDG_STATE_HOME") {
        return PathBuf::from(state).join("beeline");
    }
    env("HOME").map_or_else(
        || PathBuf::from(".beeline"),
        |home| PathBuf::from(home).join(".local/state/beeline"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("beeline-marker-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn a_clean_stop_leaves_nothing_and_a_dead_processs_marker_is_an_unclean_end() {
        let dir = scratch("clean");
        let (marker, previous) = RunMarker::start(&dir, 8080).expect("marks");
        assert_eq!(previous, PreviousRun::Clean);
        assert!(dir.join("station-8080.json").is_file());
        drop(marker);
        assert!(
            !dir.join("station-8080.json").exists(),
            "removed on a clean stop"
        );
        // A marker by a process that has ended (pid 0x7fff_fff0 is beyond any pid_max).
        let dead = RunRecord {
            pid: 0x7fff_fff0,
            started_unix_ms: 1,
        };
        std::fs::write(
            dir.join("station-8080.json"),
            serde_json::to_vec(&dead).expect("JSON"),
        )
        .expect("writes");
        let (_marker, previous) = RunMarker::start(&dir, 8080).expect("marks");
        assert_eq!(previous, PreviousRun::Unclean(dead));
        // Another port has its own marker.
        let (_other, previous) = RunMarker::start(&dir, 8081).expect("marks");
        assert_eq!(previous, PreviousRun::Clean);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_running_processs_marker_is_another_station_on_the_same_port() {
        let dir = scratch("running");
        std::fs::create_dir_all(&dir).expect("a folder");
        // pid 1 always runs.
        let init = RunRecord {
            pid: 1,
            started_unix_ms: 1,
        };
        std::fs::write(
            dir.join("station-9000.json"),
            serde_json::to_vec(&init).expect("JSON"),
        )
        .expect("writes");
        let (_marker, previous) = RunMarker::start(&dir, 9000).expect("marks");
        assert_eq!(previous, PreviousRun::Running(init));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
