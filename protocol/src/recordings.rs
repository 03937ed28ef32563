//! The flight recorder as the station shows it: its state in the status document, and the
//! recordings in `recordings/` (`GET /api/recordings`).

use controller::flight::FailsafeReason;
use serde::{Deserialize, Serialize};

/// What the recorder is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum RecorderState {
    /// Recording is off in the configuration.
    Off,
    /// Waiting for the next flight (arming starts a file).
    Idle,
    /// A file is being written.
    Recording,
    /// The last file failed (disk full, a write error); the next flight tries again.
    Failed,
}

/// The recorder, in the status document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RecordingStatus {
    /// What it is doing.
    pub state: RecorderState,
    /// The file being written (or the last one), by name.
    pub file: Option<String>,
    /// Bytes written to it so far.
    pub bytes: u64,
    /// Ticks the recorder could not take since the station started (its queue was full).
    pub dropped_samples: u64,
    /// Why the last file failed.
    pub error: Option<String>,
}

/// Whether a recording file is complete.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum RecordingFileState {
    /// Being written now.
    Recording,
    /// Finished: indexed, with its summary.
    Complete,
    /// Cut short (the station was killed or lost power): readable up to its last second;
    /// `beeline recordings recover FILE` writes a complete copy. Its summary is the one the
    /// recorder wrote at its last whole second.
    Cut,
}

/// A flight's summary, written beside its recording once a second while it is written (so
/// that a file cut by a crash is listed with its start and length) and when it ends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct FlightSummary {
    /// Wall clock of the first tick, ms since the Unix epoch.
    pub started_unix_ms: u64,
    /// Flight time from the first to the last tick, s.
    pub duration_s: f64,
    /// Ticks recorded.
    pub ticks: u64,
    /// Events recorded.
    pub events: u64,
    /// Ticks the recorder could not take during the flight.
    pub dropped_samples: u64,
    /// Time in the flying state, s.
    pub flying_s: f64,
    /// RMS of the measured position error while flying, per axis, m (0 without flight).
    pub rms_m: [f64; 3],
    /// The failsafes that fired, in order.
    pub failsafes: Vec<FailsafeReason>,
}

/// One recording in `GET /api/recordings`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct RecordingEntry {
    /// The file's name (`2026-12-17T22-14-05Z.mcap`), as `GET /api/recordings/{name}` takes it.
    pub name: String,
    /// Its size, bytes.
    pub size_bytes: u64,
    /// Whether it is complete.
    pub state: RecordingFileState,
    /// The flight's summary: whole for a complete file, up to its last whole second for a
    /// cut one (`None`: the file has none beside it, e.g. a headless flight's).
    pub summary: Option<FlightSummary>,
}
