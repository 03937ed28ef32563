//! One replay's playback (`protocol::replay`): a recording read through its index
//! ([`recorder::ReplayFile`]), a playback clock anchored at the last play, speed change or seek,
//! and the controls — play, pause, speed, step, seek. The WebSocket connection that owns a
//! [`Player`] asks it for what is due every few milliseconds ([`Player::advance`]) and sends
//! that as it would live telemetry; file reads happen on the blocking pool, never on the async
//! workers.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use controller::params::ParamValue;
use controller::trajectory::Trajectory;
use controller::vehicle::VehicleParams;
use protocol::api::{ErrorBody, ErrorCode, Status};
use protocol::replay::{
    MAX_REPLAY_SPEED, MAX_REPLAY_STEP_TICKS, MIN_REPLAY_SPEED, REPLAY_HISTORY_S, ReplayInfo,
    ReplayState,
};
use protocol::{ClientRequest, Event, TelemetrySample};
use recorder::{Cursor, ReplayError, ReplayFile};

use crate::flight_tally::FlightTally;
use crate::hub::HISTORY_EVERY_TICKS;

/// Events re-sent after a seek (the newest before the new position): the log's depth.
const EVENTS_AFTER_SEEK: usize = 200;

/// What the connection sends after a step of the playback, in this order.
#[derive(Debug, Default)]
pub struct Played {
    /// The playback's new state, when it changed other than by playing on.
    pub state: Option<ReplayState>,
    /// After a seek: the flight before the new position, every
    /// [`HISTORY_EVERY_TICKS`]th tick (the client's plots start afresh with it).
    pub history: Vec<TelemetrySample>,
    /// Events that are now due, oldest first.
    pub events: Vec<Event>,
    /// Records that are now due, oldest first.
    pub samples: Vec<TelemetrySample>,
}

/// A recording being played back.
#[derive(Debug)]
pub struct Player {
    name: String,
    file: ReplayFile,
    cursor: Cursor,
    state: ReplayState,
    /// The playback clock: flight time `anchor_s` at wall time `anchor`.
    anchor: Instant,
    anchor_s: f64,
    /// The next event to send (index into the file's events).
    next_event: usize,
    /// The newest record played.
    current: TelemetrySample,
    /// The played flight's RMS so far (from the history after a seek).
    tally: FlightTally,
    /// The tick period, s.
    dt_s: f64,
}

/// A refusal of a replay control, naming what was wrong.
fn invalid(message: String) -> ErrorBody {
    ErrorBody::new(ErrorCode::Invalid, message)
}

fn failed(e: &ReplayError) -> ErrorBody {
    ErrorBody::new(ErrorCode::Internal, format!("reading the recording: {e}"))
}

impl Player {
    /// Opens `path` (shown as `name`), paused before its first record.
    ///
    /// # Errors
    /// As [`ReplayFile::open`].
    pub fn open(path: &Path, name: &str) -> Result<Self, ReplayError> {
        let mut file = ReplayFile::open(path)?;
        let first = *file.first();
        // The station's control period (the file's span over its ticks would be longer when
        // a stall put missed periods on the flight clock).
        let dt_s = controller::flight::CONTROL_PERIOD_S;
        let cursor = file.seek(first.time_s)?;
        Ok(Self {
            name: name.to_owned(),
            file,
            cursor,
            state: ReplayState {
                position_s: first.time_s,
                tick: first.tick,
                playing: false,
                speed: 1.0,
                seeks: 0,
                ended: false,
            },
            anchor: Instant::now(),
            anchor_s: first.time_s,
            next_event: 0,
            current: first,
            tally: FlightTally::default(),
            dt_s,
        })
    }

    /// The recording's span, events and description.
    #[must_use]
    pub fn info(&self) -> ReplayInfo {
        let (first, last) = (self.file.first(), self.file.last());
        ReplayInfo {
            name: self.name.clone(),
            start_time_s: first.time_s,
            end_time_s: last.time_s,
            start_tick: first.tick,
            end_tick: last.tick,
            events: self.file.events().to_vec(),
            flight: self
                .file
                .metadata()
                .get("beeline.flight")
                .cloned()
                .unwrap_or_default(),
        }
    }

    /// Where the playback is.
    #[must_use]
    pub fn state(&self) -> ReplayState {
        self.state
    }

    /// The parameter values the flight started with (`beeline.params`).
    #[must_use]
    pub fn params(&self) -> BTreeMap<String, ParamValue> {
        self.file
            .metadata()
            .get("beeline.params")
            .map(|m| {
                m.iter()
                    .filter_map(|(k, v)| Some((k.clone(), serde_json::from_str(v).ok()?)))
                    .collect()
            })
            .unwrap_or_default()
    }

    /// The trajectory the flight started with, if the recording says.
    #[must_use]
    pub fn trajectory(&self) -> Option<Trajectory> {
        let flight = self.file.metadata().get("beeline.flight")?;
        serde_json::from_str(flight.get("trajectory")?).ok()
    }

    /// The nominal vehicle of the station that recorded it, if the recording says.
    #[must_use]
    pub fn vehicle(&self) -> Option<VehicleParams> {
        let config: serde_json::Value =
            serde_json::from_slice(self.file.attachment("configuration.json")?).ok()?;
        serde_json::from_value(config.get("vehicle")?.clone()).ok()
    }

    /// `base` (the station's status) as the recording was at the newest record played.
    #[must_use]
    pub fn status(&self, base: Status) -> Status {
        let s = &self.current;
        let f64s = |v: [f32; 3]| v.map(f64::from);
        let flight = self.file.metadata().get("beeline.flight");
        let field = |k: &str| flight.and_then(|f| f.get(k)).cloned();
        Status {
            state: s.state,
            failsafe: s.failsafe,
            mode: s.mode,
            tick: s.tick,
            time_s: s.time_s,
            flight_time_s: s.time_s - self.file.first().time_s,
            flight_rms_m: self.tally.rms_m(),
            pre_arm: s.pre_arm().iter().collect(),
            position_m: f64s(s.position_m),
            reference_m: f64s(s.reference_m),
            attitude_rpy_rad: f64s(s.attitude_rpy_rad),
            trajectory: field("trajectory_kind").unwrap_or(base.trajectory),
            vehicle: format!("replay of {}", field("vehicle").unwrap_or_default()),
            scenario: field("scenario").unwrap_or(base.scenario),
            sample_age_s: None,
            links: None,
            ..base
        }
    }

    /// Applies one replay control; the connection sends the returned state (and what a seek
    /// or step brings) before anything else.
    ///
    /// # Errors
    /// A value out of range (nothing changes), or a file that cannot be read.
    pub fn control(&mut self, request: &ClientRequest, now: Instant) -> Result<Played, ErrorBody> {
        let mut played = Played::default();
        match *request {
            ClientRequest::ReplayPlay {} => {
                if self.state.ended {
                    self.seek_to(self.file.first().time_s, now, &mut played)?;
                }
                self.state.playing = true;
                self.reanchor(now);
            }
            ClientRequest::ReplayPause {} => {
                self.state.playing = false;
                self.reanchor(now);
            }
            ClientRequest::ReplaySpeed { speed } => {
                if !(speed.is_finite() && (MIN_REPLAY_SPEED..=MAX_REPLAY_SPEED).contains(&speed)) {
                    return Err(invalid(format!(
                        "speed must be in [{MIN_REPLAY_SPEED}, {MAX_REPLAY_SPEED}], not {speed}; nothing was changed"
                    )));
                }
                self.reanchor(now);
                self.state.speed = speed;
            }
            ClientRequest::ReplayStep { ticks } => {
                if ticks == 0 || ticks.unsigned_abs() > MAX_REPLAY_STEP_TICKS.unsigned_abs() {
                    return Err(invalid(format!(
                        "ticks must be non-zero and at most {MAX_REPLAY_STEP_TICKS} either way, not {ticks}; nothing was changed"
                    )));
                }
                self.state.playing = false;
                if ticks > 0 {
                    let until = self.current.tick.saturating_add(ticks.unsigned_abs());
                    self.play_while(|s| s.tick <= until, &mut played)
                        .map_err(|e| failed(&e))?;
                    self.reanchor(now);
                } else {
                    // Half a tick early, so that float rounding never lands one tick late.
                    #[expect(clippy::cast_precision_loss, reason = "at most 120 000 ticks")]
                    let back_s = (ticks.unsigned_abs() as f64 + 0.5) * self.dt_s;
                    let to = (self.current.time_s - back_s).max(self.file.first().time_s);
                    self.seek_to(to, now, &mut played)?;
                }
            }
            ClientRequest::ReplaySeek { time_s } => {
                let (start, end) = (self.file.first().time_s, self.file.last().time_s);
                // Half a tick either way: a client that asks for the span's ends gets them.
                let slack = self.dt_s / 2.0;
                if !(time_s.is_finite() && (start - slack..=end + slack).contains(&time_s)) {
                    return Err(invalid(format!(
                        "time_s must be within the recording, [{start:.4}, {end:.4}] s, not {time_s}; nothing was changed"
                    )));
                }
                // Within the span (a crafted file may end before it starts: the start then).
                self.seek_to(time_s.min(end).max(start), now, &mut played)?;
            }
            _ => {
                return Err(ErrorBody::new(
                    ErrorCode::BadRequest,
                    "not a replay control",
                ));
            }
        }
        played.state = Some(self.state);
        Ok(played)
    }

    /// What is due at wall time `now`: the records up to the playback clock, and the events up
    /// to the newest of them. At the end the playback pauses and says so.
    ///
    /// # Errors
    /// When the file cannot be read (the replay cannot go on).
    pub fn advance(&mut self, now: Instant) -> Result<Played, ReplayError> {
        let mut played = Played::default();
        if !self.state.playing {
            return Ok(played);
        }
        let head_s =
            self.anchor_s + self.state.speed * now.duration_since(self.anchor).as_secs_f64();
        self.play_while(|s| s.time_s <= head_s, &mut played)?;
        if self.state.ended {
            self.state.playing = false;
            played.state = Some(self.state);
        }
        Ok(played)
    }

    /// Plays the records from the cursor on while `due` holds for them.
    fn play_while(
        &mut self,
        due: impl Fn(&TelemetrySample) -> bool,
        played: &mut Played,
    ) -> Result<(), ReplayError> {
        loop {
            match self.file.peek(&mut self.cursor)? {
                None => {
                    self.state.ended = true;
                    break;
                }
                Some(s) if !due(&s) => break,
                Some(s) => {
                    self.file.next(&mut self.cursor)?;
                    self.current = s;
                    self.tally.push(&s);
                    played.samples.push(s);
                }
            }
        }
        self.state.position_s = self.current.time_s;
        self.state.tick = self.current.tick;
        self.events_due(played);
        Ok(())
    }

    /// The events up to the newest record played.
    fn events_due(&mut self, played: &mut Played) {
        let events = self.file.events();
        while let Some(e) = events.get(self.next_event)
            && e.tick <= self.current.tick
        {
            played.events.push(e.clone());
            self.next_event += 1;
        }
    }

    /// The clock restarts from the newest record at `now` (so a pause, a play or a new speed
    /// never jumps).
    fn reanchor(&mut self, now: Instant) {
        self.anchor = now;
        self.anchor_s = self.current.time_s;
    }

    /// Moves to the first record at or after `time_s`, with the history before it and the
    /// events up to it.
    fn seek_to(&mut self, time_s: f64, now: Instant, played: &mut Played) -> Result<(), ErrorBody> {
        let start = self.file.first().time_s;
        let history = self
            .file
            .every(
                (time_s - REPLAY_HISTORY_S).max(start),
                time_s,
                HISTORY_EVERY_TICKS,
            )
            .map_err(|e| failed(&e))?;
        let mut cursor = self.file.seek(time_s).map_err(|e| failed(&e))?;
        let landed = self
            .file
            .next(&mut cursor)
            .map_err(|e| failed(&e))?
            .unwrap_or(*self.file.last());
        self.cursor = cursor;
        self.current = landed;
        self.state.ended = self
            .file
            .peek(&mut self.cursor)
            .map_err(|e| failed(&e))?
            .is_none();
        self.state.seeks += 1;
        self.state.position_s = landed.time_s;
        self.state.tick = landed.tick;
        // The RMS goes on from the history (every 20th tick: an estimate of the same figure).
        self.tally = FlightTally::default();
        for s in history.iter().chain(std::iter::once(&landed)) {
            self.tally.push(s);
        }
        played.history = history;
        played.samples.push(landed);
        let events = self.file.events();
        self.next_event = events.partition_point(|e| e.tick <= landed.tick);
        played.events =
            events[self.next_event.saturating_sub(EVENTS_AFTER_SEEK)..self.next_event].to_vec();
        self.reanchor(now);
        Ok(())
    }
}
