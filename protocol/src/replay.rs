//! A recorded flight played back over the WebSocket, as if it were live
//! (`GET /api/ws?replay=NAME`, or every connection of `beeline replay FILE`).
//!
//! The connection speaks the live protocol — hello, telemetry frames, events, replies — with
//! the recording as its source, and two more server messages: `replay_opened` once after the
//! hello ([`ReplayInfo`]: the flight's time span and every event, for the timeline) and
//! `replay_state` ([`ReplayState`]) whenever the playback changes. The client drives the
//! playback with `replay_play`, `replay_pause`, `replay_speed` (0.1–10×), `replay_step`
//! (±ticks, paused) and `replay_seek` (flight time, s); each is answered with the new state.
//! Flight commands and changes on a replay connection are refused (`replaying`, 409): a replay
//! flies nothing.
//!
//! After a seek (`seeks` goes up by one) the client's plots start afresh: the samples that
//! follow begin with the 60 s of flight before the new position, at the history's resolution
//! (every 20th tick), then the playback goes on from it.

use serde::{Deserialize, Serialize};

use crate::events::Event;

/// The slowest playback, × real time.
pub const MIN_REPLAY_SPEED: f64 = 0.1;
/// The fastest playback, × real time.
pub const MAX_REPLAY_SPEED: f64 = 10.0;
/// The most ticks one `replay_step` moves (a minute of flight).
pub const MAX_REPLAY_STEP_TICKS: i64 = 120_000;
/// Flight time sent before the new position after a seek, s (at the history's resolution).
pub const REPLAY_HISTORY_S: f64 = 60.0;

/// What a replay plays: sent once, after the hello.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplayInfo {
    /// The recording's file name.
    pub name: String,
    /// Flight time of its first record, s.
    pub start_time_s: f64,
    /// Flight time of its last record, s.
    pub end_time_s: f64,
    /// Tick of its first record.
    pub start_tick: u64,
    /// Tick of its last record.
    pub end_tick: u64,
    /// Every event of the flight, by tick (the timeline's marks).
    pub events: Vec<Event>,
    /// The recording's own description (`beeline.flight` metadata: software, version, commit,
    /// vehicle, scenario, seed).
    pub flight: std::collections::BTreeMap<String, String>,
}

/// Where a replay is and how it plays.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplayState {
    /// Flight time of the newest record played, s.
    pub position_s: f64,
    /// Tick of the newest record played.
    pub tick: u64,
    /// True while it plays; false when paused or at the end.
    pub playing: bool,
    /// Playback speed, × real time.
    pub speed: f64,
    /// Seeks so far: when it changes, the samples that follow start afresh.
    pub seeks: u64,
    /// True once the last record has been played.
    pub ended: bool,
}
