//! Everything the dashboard knows, fed by the server's messages: connection, hello, status,
//! telemetry (a bounded ring), events, the operator's forms and the replies to them. Pure: the
//! browser link hands it messages, the panels read it.

use std::collections::BTreeMap;

use controller::math::Vec3;
use controller::metrics::RmsAccumulator;
use controller::vehicle::VehicleParams;
use protocol::api::{ErrorBody, LoopHealth, Status};
use protocol::recordings::RecordingEntry;
use protocol::replay::{ReplayInfo, ReplayState};
use protocol::telemetry::decode_frame;
use protocol::{
    Event, EventKind, FlightState, ParamSchemaEntry, ParamValue, ServerMessage, TelemetrySample,
    Trajectory,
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

/// The running RMS of the position error while flying (since the last take-off): the flight
/// metrics' own accumulator over the record's position error.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RunningRms(RmsAccumulator);

impl RunningRms {
    fn add(&mut self, s: &TelemetrySample) {
        let e = s.position_error_m.map(f64::from);
        self.0.push(s.time_s, &Vec3::new(e[0], e[1], e[2]));
    }

    /// RMS per axis, m (0 before any sample).
    #[must_use]
    pub fn rms_m(&self) -> [f64; 3] {
        self.0.rms().map_or([0.0; 3], |r| [r.x, r.y, r.z])
    }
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
    /// RMS error since the last take-off.
    pub rms: RunningRms,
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
            rms: RunningRms::default(),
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
        let previous = self.latest().map(|p| p.state);
        if s.state == FlightState::TakingOff && previous != Some(FlightState::TakingOff) {
            self.rms = RunningRms::default();
        }
        if s.state == FlightState::Flying {
            self.rms.add(s);
        }
        self.samples.push(*s);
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
                ..
            } => {
                self.connection = Connection::Open;
                self.client = client;
                self.schema = schema;
                self.params = params;
                self.loop_health = status.flight_loop;
                self.status = Some(*status);
                self.trajectory = Some(trajectory);
                self.vehicle = Some(vehicle);
                self.operator = operator;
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
            self.rms = RunningRms::default();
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
            EventKind::TrajectoryChanged { new, .. } => self.trajectory = Some(new.clone()),
            EventKind::Failsafe { reason, .. } => {
                self.notice = Some(format!("FAILSAFE: {reason:?}"));
            }
            EventKind::RecordingChanged { .. } => self.recordings_stale = true,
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
        self.event_lines.push(EventLine::of(&event));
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
                self.trajectory_error = (!ok).then_some(message);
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
    use protocol::FailsafeReason;
    use protocol::telemetry::encode_frame;

    fn sample(tick: u64, state: FlightState, x_m: f32, ref_x_m: f32) -> TelemetrySample {
        crate::testing::sample(tick, tick as f64 * 5e-4, state, x_m, ref_x_m)
    }

    #[test]
    fn rms_counts_only_flying_samples_and_restarts_at_take_off() {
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
        let rms = st.rms.rms_m()[0];
        assert!(
            (rms - (0.5_f64 * (0.03_f64.powi(2) + 0.04_f64.powi(2))).sqrt()).abs() < 1e-7,
            "{rms}"
        );
        encode_frame(
            &[
                sample(4, FlightState::Landed, 0.0, 0.0),
                sample(5, FlightState::TakingOff, 0.0, 0.0),
            ],
            0,
            &mut bytes,
        )
        .expect("a short frame");
        st.apply_frame(&bytes);
        assert!(
            st.rms.rms_m().iter().all(|x| *x == 0.0),
            "a new take-off starts a new RMS"
        );
        st.apply_frame(b"garbage");
        assert_eq!(st.bad_frames, 1);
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
        assert_eq!(line.head, "#1 t=0.01s");
        assert_eq!(
            line.sentence,
            "position.kp_xy 0.018 → 0.02, by rest 127.0.0.1:1"
        );
        assert!(st.notice.as_deref().unwrap().contains("Tilt"));
        assert!(st.apply_text("{\"type\": \"nonsense\"}").is_err());
    }
}
