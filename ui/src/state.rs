//! Everything the dashboard knows, fed by the server's messages: connection, hello, status,
//! telemetry (a bounded ring), events, the operator's forms and the replies to them. Pure: the
//! browser link hands it messages, the panels read it.

use std::collections::BTreeMap;

use controller::vehicle::VehicleParams;
use protocol::api::{ControlState, ErrorBody, ErrorCode, LoopHealth, Status};
use protocol::recordings::RecordingEntry;
use protocol::replay::{ReplayInfo, ReplayState};
use protocol::telemetry::decode_frame;
use protocol::{
    Event, EventKind, FailsafeReason, FlightState, ParamSchemaEntry, ParamValue, ServerMessage,
    TelemetrySample, Trajectory,
};

use crate::commands::{Outbox, Pending};
use crate::event_text::EventLine;
use crate::forms::{ParamForm, TrajectoryForm};
use crate::ring::Ring;

/// Telemetry rate the dashboard subscribes to, Hz.
pub const TELEMETRY_RATE_HZ: f64 = 500.0;
/// Longest plot window, s; the ring holds this much telemetry.
pub const MAX_WINDOW_S: f64 = 60.0;
/// Events kept in the log.
const EVENT_LOG: usize = 500;
/// What a read-only page says when asked to do what only an operator may.
pub const VIEWER_SENTENCE: &str =
    "This page is a read-only viewer: enter the operator token (left) to fly.";

/// True when the vehicle follows the reference a sample in `state` carries: in flight, and in a
/// position-controlled failsafe descent (a blind one follows nothing).
#[must_use]
pub fn reference_followed(state: FlightState, failsafe: Option<FailsafeReason>) -> bool {
    match state {
        FlightState::TakingOff | FlightState::Flying | FlightState::Landing => true,
        FlightState::Failsafe => failsafe != Some(FailsafeReason::MocapStale),
        _ => false,
    }
}

/// The link to the server.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Connection {
    /// Connecting (or reconnecting).
    Connecting,
    /// Open; the hello has arrived.
    Open,
    /// Closed; retrying.
    Closed,
}

/// The dashboard's state.
#[derive(Debug)]
pub struct DashState {
    /// The link.
    pub connection: Connection,
    /// Our connection's name on the server (`ws#3 …`).
    pub client: String,
    /// Parameter schema from the hello.
    pub schema: Vec<ParamSchemaEntry>,
    /// Parameter values in force.
    pub params: BTreeMap<String, ParamValue>,
    /// The mission trajectory in force.
    pub trajectory: Option<Trajectory>,
    /// The newest status document.
    pub status: Option<Status>,
    /// This page may write (the token was accepted).
    pub operator: bool,
    /// Telemetry, newest `MAX_WINDOW_S` seconds at the subscribed rate.
    pub samples: Ring<TelemetrySample>,
    /// Samples the server told us we skipped.
    pub skipped: u64,
    /// Event log.
    pub events: Ring<Event>,
    /// The event log as display lines, formatted once on arrival.
    pub event_lines: Ring<EventLine>,
    /// Minutes to add to UTC for the wall-clock times shown (the browser's time zone).
    pub utc_offset_min: i32,
    /// The last refusal or failure to show in the status line.
    pub notice: Option<String>,
    /// Outgoing requests.
    pub outbox: Outbox,
    /// The gains editor.
    pub param_form: ParamForm,
    /// The trajectory editor.
    pub trajectory_form: TrajectoryForm,
    /// The last trajectory error (from the form or the server).
    pub trajectory_error: Option<String>,
    /// Malformed frames received (should stay 0).
    pub bad_frames: u64,
    /// Whether the station's flight loop ticks (from the hello's status and the loop events).
    pub loop_health: LoopHealth,
    /// The nominal vehicle the station flies with (from the hello).
    pub vehicle: Option<VehicleParams>,
    /// The station's flight recordings, as last listed.
    pub recordings: Vec<RecordingEntry>,
    /// The list should be asked for again (on connecting, and when a recording ends).
    pub recordings_stale: bool,
    /// The recording this page replays (`None`: the live flight).
    pub replay: Option<Replay>,
    /// Times the telemetry started afresh (a replay's seek): views that cache what they drew
    /// from the samples rebuild when it changes.
    pub restarts: u64,
}

/// A replay the page shows: the recording, and where its playback is.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    /// The recording's span, events and description.
    pub info: ReplayInfo,
    /// The playback, as last told (`None` before the first `replay_state`).
    pub state: Option<ReplayState>,
}

impl Default for DashState {
    fn default() -> Self {
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "30 000"
        )]
        let capacity = (TELEMETRY_RATE_HZ * MAX_WINDOW_S) as usize;
        Self {
            connection: Connection::Connecting,
            client: String::new(),
            schema: Vec::new(),
            params: BTreeMap::new(),
            trajectory: None,
            status: None,
            operator: false,
            samples: Ring::new(capacity),
            skipped: 0,
            events: Ring::new(EVENT_LOG),
            event_lines: Ring::new(EVENT_LOG),
            utc_offset_min: 0,
            notice: None,
            outbox: Outbox::default(),
            param_form: ParamForm::default(),
            trajectory_form: TrajectoryForm::default(),
            trajectory_error: None,
            bad_frames: 0,
            loop_health: LoopHealth::Running,
            vehicle: None,
            recordings: Vec::new(),
            recordings_stale: true,
            replay: None,
            restarts: 0,
        }
    }
}

impl DashState {
    /// The newest sample.
    #[must_use]
    pub fn latest(&self) -> Option<&TelemetrySample> {
        self.samples.last()
    }

    /// The flight state (from telemetry, else the status).
    #[must_use]
    pub fn flight_state(&self) -> FlightState {
        self.latest()
            .map(|s| s.state)
            .or_else(|| self.status.as_ref().map(|s| s.state))
            .unwrap_or(FlightState::Disarmed)
    }

    /// A binary telemetry frame.
    pub fn apply_frame(&mut self, bytes: &[u8]) {
        match decode_frame(bytes) {
            Ok(frame) => {
                self.skipped += frame.skipped;
                for s in &frame.samples {
                    self.push_sample(s);
                }
            }
            Err(_) => self.bad_frames += 1,
        }
    }

    fn push_sample(&mut self, s: &TelemetrySample) {
        self.samples.push(*s);
    }

    /// Who has control, when it is another client than this page (`None`: this page, or
    /// nobody).
    #[must_use]
    pub fn controlled_elsewhere(&self) -> Option<&str> {
        self.status
            .as_ref()?
            .control
            .as_ref()
            .map(|c| c.who.as_str())
            .filter(|who| *who != self.client)
    }

    /// The flight's RMS position error per axis, m: the station's figure (the same for every
    /// viewer, however late it joined).
    #[must_use]
    pub fn flight_rms_m(&self) -> [f64; 3] {
        self.status.as_ref().map_or([0.0; 3], |s| s.flight_rms_m)
    }

    /// A parameter's number in force (`None` before the hello or for a non-number).
    #[must_use]
    pub fn number(&self, key: &str) -> Option<f64> {
        match self.params.get(key)? {
            ParamValue::Number(x) => Some(*x),
            _ => None,
        }
    }

    /// The stale-mocap bound in force (`failsafe.mocap_stale_s`), s.
    #[must_use]
    pub fn mocap_stale_s(&self) -> f64 {
        self.number("failsafe.mocap_stale_s").unwrap_or(0.05)
    }

    /// How long ago the newest motion-capture frame arrived, s, when that is longer than the
    /// stale-mocap bound (`failsafe.mocap_stale_s`); `None` while the frames are fresh (or
    /// before the first sample). The measured position shown is then that old.
    #[must_use]
    pub fn mocap_lost_for_s(&self) -> Option<f64> {
        let bound = self.mocap_stale_s();
        let s = self.latest()?;
        let age = s.mocap_age_s.map_or(f64::INFINITY, f64::from);
        (age > bound).then_some(age)
    }

    /// A text message; `Err` for text that is not a server message.
    ///
    /// # Errors
    /// The JSON parser's message.
    pub fn apply_text(&mut self, text: &str) -> Result<(), String> {
        let m: ServerMessage = serde_json::from_str(text).map_err(|e| e.to_string())?;
        self.apply(m);
        Ok(())
    }

    /// One server message.
    pub fn apply(&mut self, m: ServerMessage) {
        match m {
            ServerMessage::Hello {
                client,
                schema,
                params,
                status,
                trajectory,
                vehicle,
                operator,
                recent_events,
                ..
            } => {
                self.connection = Connection::Open;
                self.client = client;
                self.schema = schema;
                self.params = params;
                self.loop_health = status.flight_loop;
                self.status = Some(*status);
                self.trajectory_form.follow(&trajectory);
                self.trajectory = Some(trajectory);
                self.vehicle = Some(vehicle);
                self.operator = operator;
                // What happened before this page connected (a reconnect starts afresh).
                self.events.clear();
                self.event_lines.clear();
                for e in recent_events {
                    self.log_event(e);
                }
            }
            ServerMessage::Telemetry { skipped, samples } => {
                self.skipped += skipped;
                for s in &samples {
                    self.push_sample(s);
                }
            }
            ServerMessage::Event { event } => self.apply_event(event),
            ServerMessage::ReplayOpened { replay } => {
                self.replay = Some(Replay {
                    info: *replay,
                    state: None,
                });
            }
            ServerMessage::ReplayState { replay } => self.apply_replay_state(replay),
            ServerMessage::Links { links } => {
                if let Some(st) = &mut self.status {
                    st.links = Some(*links);
                }
            }
            ServerMessage::Reply {
                id,
                ok,
                result,
                error,
            } => self.apply_reply(id, ok, result, error),
        }
    }

    /// A replay's new state; after a seek, what the page shows starts afresh (the samples and
    /// events that follow are the new position's).
    fn apply_replay_state(&mut self, state: ReplayState) {
        let Some(replay) = &mut self.replay else {
            return;
        };
        if replay.state.is_some_and(|old| old.seeks != state.seeks) {
            self.samples.clear();
            self.events.clear();
            self.event_lines.clear();
            self.skipped = 0;
            self.notice = None;
            self.restarts += 1;
        }
        replay.state = Some(state);
    }

    /// True when the page replays a recording (flight controls are off).
    #[must_use]
    pub fn replaying(&self) -> bool {
        self.replay.is_some()
    }

    fn apply_event(&mut self, event: Event) {
        match &event.kind {
            EventKind::ParamsChanged { changes } => {
                for c in changes {
                    self.params.insert(c.key.clone(), c.new.clone());
                }
            }
            EventKind::TrajectoryChanged { new, .. } => {
                self.trajectory_form.follow(new);
                self.trajectory = Some(new.clone());
            }
            EventKind::RecordingChanged { .. } | EventKind::RecordingDeleted { .. } => {
                self.recordings_stale = true;
            }
            EventKind::ControlChanged { from, to } => {
                if let Some(st) = &mut self.status {
                    st.control = to.as_ref().map(|who| protocol::api::ControlHolder {
                        who: who.clone(),
                        since_unix_ms: event.unix_ms,
                    });
                }
                if from.as_deref() == Some(self.client.as_str()) && to.is_some() {
                    self.notice = Some(format!(
                        "{} took control at {}: this page's changes are refused until it takes control back",
                        to.as_deref().unwrap_or_default(),
                        crate::event_text::wall_clock(event.unix_ms, self.utc_offset_min)
                    ));
                }
            }
            EventKind::LoopStalled { .. } => self.loop_health = LoopHealth::Stalled,
            EventKind::LoopResumed { .. } => self.loop_health = LoopHealth::Running,
            EventKind::LoopEnded { panicked } => {
                self.loop_health = if *panicked {
                    LoopHealth::Panicked
                } else {
                    LoopHealth::Stopped
                };
            }
            _ => {}
        }
        self.log_event(event);
    }

    /// Adds `event` to the log; a repeat of the newest line (the same warning again) folds
    /// into it with a count.
    fn log_event(&mut self, event: Event) {
        let line = EventLine::of(&event, self.utc_offset_min, &self.client);
        match self.event_lines.last_mut() {
            Some(last) if last.folds(&line) => last.fold(line),
            _ => self.event_lines.push(line),
        }
        self.events.push(event);
    }

    fn apply_reply(
        &mut self,
        id: Option<u64>,
        ok: bool,
        result: Option<serde_json::Value>,
        error: Option<ErrorBody>,
    ) {
        let pending = self.outbox.resolve(id);
        let message = error.as_ref().map_or_else(String::new, ToString::to_string);
        match (pending, ok) {
            (Some(Pending::Auth), ok) => {
                self.operator = ok;
                self.notice = (!ok).then(|| "the operator token was refused".to_owned());
            }
            (Some(Pending::Params(keys)), true) => {
                self.param_form.applied(&keys);
                self.notice = None;
            }
            (Some(Pending::Params(_)), false) => {
                let details = error.map(|e| e.details).unwrap_or_default();
                self.param_form.refused(&details, &message);
                self.notice = Some(message);
            }
            (Some(Pending::Trajectory), ok) => {
                if ok {
                    // What the station now flies is what the form shows.
                    self.trajectory_form.edited = false;
                }
                self.trajectory_error = (!ok).then_some(message);
            }
            (Some(Pending::Control), true) => {
                if let (Some(st), Some(c)) = (
                    &mut self.status,
                    result.and_then(|v| serde_json::from_value::<ControlState>(v).ok()),
                ) {
                    st.control = c.holder;
                }
                self.notice = None;
            }
            (Some(Pending::Recordings), true) => {
                if let Some(list) =
                    result.and_then(|v| serde_json::from_value::<Vec<RecordingEntry>>(v).ok())
                {
                    self.recordings = list;
                }
            }
            (Some(Pending::Status), true) => {
                if let Some(status) = result.and_then(|v| serde_json::from_value::<Status>(v).ok())
                {
                    self.loop_health = status.flight_loop;
                    self.status = Some(status);
                }
            }
            (_, false)
                if !self.operator
                    && error
                        .as_ref()
                        .is_some_and(|e| e.code == ErrorCode::Unauthorized) =>
            {
                self.notice = Some(VIEWER_SENTENCE.to_owned());
            }
            (_, false) => self.notice = Some(message),
            (_, true) => self.notice = None,
        }
    }

    /// The link closed: everything pending is lost.
    pub fn disconnected(&mut self) {
        self.connection = Connection::Closed;
        self.outbox.clear();
        self.recordings_stale = true;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::telemetry::encode_frame;

    fn sample(tick: u64, state: FlightState, x_m: f32, ref_x_m: f32) -> TelemetrySample {
        crate::testing::sample(tick, tick as f64 * 5e-4, state, x_m, ref_x_m)
    }

    #[test]
    fn frames_are_taken_whole_and_garbage_is_counted_not_applied() {
        let mut st = DashState::default();
        let mut bytes = Vec::new();
        let flight = [
            sample(1, FlightState::TakingOff, 0.5, 0.0),
            sample(2, FlightState::Flying, 0.03, 0.0),
            sample(3, FlightState::Flying, -0.04, 0.0),
        ];
        encode_frame(&flight, 7, &mut bytes).expect("a short frame");
        st.apply_frame(&bytes);
        assert_eq!(st.samples.len(), 3);
        assert_eq!(st.skipped, 7);
        st.apply_frame(b"garbage");
        assert_eq!(st.bad_frames, 1);
        assert_eq!(st.samples.len(), 3);
    }

    #[test]
    fn a_viewer_asking_for_what_only_an_operator_may_gets_a_sentence_not_the_protocol() {
        let mut st = DashState::default();
        let text = st
            .outbox
            .message(crate::commands::command(protocol::StateCommand::Arm));
        let id = serde_json::from_str::<serde_json::Value>(&text).unwrap()["id"]
            .as_u64()
            .unwrap();
        let reply = serde_json::json!({"type": "reply", "id": id, "ok": false, "error": {
            "code": "unauthorized", "message": "send {\"type\":\"auth\"…} first", "details": []}});
        st.apply_text(&reply.to_string()).unwrap();
        assert_eq!(st.notice.as_deref(), Some(VIEWER_SENTENCE));
    }

    #[test]
    fn a_refused_parameter_batch_lands_next_to_its_fields() {
        let mut st = DashState::default();
        st.param_form
            .edits
            .insert("position.kd_z".to_owned(), "5e-5".to_owned());
        let text = st
            .outbox
            .message(crate::commands::set_params(BTreeMap::from([(
                "position.kd_z".to_owned(),
                ParamValue::Number(5e-5),
            )])));
        let id: u64 = serde_json::from_str::<serde_json::Value>(&text).unwrap()["id"]
            .as_u64()
            .unwrap();
        let reply = serde_json::json!({"type": "reply", "id": id, "ok": false, "error": {
            "code": "invalid", "message": "does not certify",
            "details": [{"key": "position.kd_z", "value": "0.00005", "reason": "not Hurwitz", "min": null, "max": null}]}});
        st.apply_text(&reply.to_string()).unwrap();
        assert_eq!(st.param_form.errors["position.kd_z"], "not Hurwitz");
        assert!(
            st.param_form.edits.contains_key("position.kd_z"),
            "the edit stays for correction"
        );
        assert!(st.notice.as_deref().unwrap().contains("does not certify"));
    }

    #[test]
    fn events_update_what_they_change_and_are_logged() {
        let mut st = DashState::default();
        let ev = serde_json::json!({"type": "event", "event": {"seq": 1, "tick": 10, "time_s": 0.005,
            "unix_ms": 0, "who": "rest 127.0.0.1:1", "type": "params_changed",
            "changes": [{"key": "position.kp_xy", "old": 0.018, "new": 0.02}]}});
        st.apply_text(&ev.to_string()).unwrap();
        assert_eq!(st.params["position.kp_xy"], ParamValue::Number(0.02));
        let ev = serde_json::json!({"type": "event", "event": {"seq": 2, "tick": 11, "time_s": 0.0055,
            "unix_ms": 0, "who": "loop", "type": "failsafe", "reason": FailsafeReason::Tilt, "state": "failsafe"}});
        st.apply_text(&ev.to_string()).unwrap();
        assert_eq!(st.events.len(), 2);
        let line = st.event_lines.iter().next().unwrap();
        assert_eq!(line.head, "--:--:-- · t=0.01s");
        assert_eq!(
            line.sentence,
            "position.kp_xy 0.018 to 0.02, by rest 127.0.0.1:1"
        );
        let failsafe = st.event_lines.iter().nth(1).unwrap();
        assert_eq!(failsafe.severity, crate::event_text::Severity::Critical);
        assert!(st.apply_text("{\"type\": \"nonsense\"}").is_err());
    }
}
