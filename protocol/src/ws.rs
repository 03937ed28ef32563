//! WebSocket messages (`GET /api/ws`). Text frames carry JSON in both directions; telemetry is
//! sent as binary frames ([`crate::telemetry`]) or, for clients that ask, as JSON text.
//!
//! A client message is a JSON object with an optional `id` (echoed in the reply) and a `type`:
//!
//! * `{"type": "auth", "token": "…"}` — become the operator (needed for every write);
//! * `{"type": "subscribe", "rate_hz": 100, "format": "binary"|"json"}` — telemetry rate
//!   (0 stops it; at most 2000) and form; both optional;
//! * `{"type": "command", "command": "arm"|"disarm"|"takeoff"|"land"|"kill"|"reset"}`;
//! * `{"type": "set_params", "params": {"position.kp_xy": 2.5e-4}}`;
//! * `{"type": "set_trajectory", "trajectory": {"kind": "circle", …}}`;
//! * `{"type": "set_mode", "mode": {"controller": "mrac", "estimator": "ekf"}}`;
//! * `{"type": "set_mocap_blocked", "blocked": true}` (simulator only);
//! * `{"type": "get_status"}`, `{"type": "list_recordings"}`;
//! * on a replay connection ([`crate::replay`]): `{"type": "replay_play"}`, `replay_pause`,
//!   `{"type": "replay_speed", "speed": 2}`, `{"type": "replay_step", "ticks": -20}`,
//!   `{"type": "replay_seek", "time_s": 12.5}`.
//!
//! Every client message gets exactly one `reply` with its `id`, `ok` and either `result` (the same
//! body the matching REST route answers) or `error` (the REST error shape).

use std::collections::BTreeMap;

use controller::flight::{Mode, StateCommand};
use controller::params::ParamValue;
use controller::trajectory::Trajectory;
use controller::vehicle::VehicleParams;
use serde::{Deserialize, Serialize};

use crate::api::{ErrorBody, ErrorCode, ParamSchemaEntry, Status};
use crate::events::Event;
use crate::replay::{ReplayInfo, ReplayState};
use crate::telemetry::TelemetrySample;

/// Highest telemetry rate a client may ask for, Hz (every tick).
pub const MAX_TELEMETRY_RATE_HZ: f64 = 2000.0;
/// Telemetry rate of a client that asks for nothing, Hz.
pub const DEFAULT_TELEMETRY_RATE_HZ: f64 = 50.0;

/// How telemetry reaches a client.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum TelemetryFormat {
    /// Binary frames, the layout of [`crate::telemetry`].
    #[default]
    Binary,
    /// JSON text messages of type `telemetry`.
    Json,
}

/// What a client asks for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ClientRequest {
    /// Present the operator token.
    Auth {
        /// The token.
        token: String,
    },
    /// Choose telemetry rate and form.
    Subscribe {
        /// Samples per second, 0…2000; absent keeps the current rate.
        #[serde(default)]
        rate_hz: Option<f64>,
        /// Binary or JSON; absent keeps the current form.
        #[serde(default)]
        format: Option<TelemetryFormat>,
    },
    /// A flight command.
    Command {
        /// Which.
        command: StateCommand,
    },
    /// Change parameters atomically.
    SetParams {
        /// Keys to new values.
        params: BTreeMap<String, ParamValue>,
    },
    /// Replace the mission trajectory.
    SetTrajectory {
        /// The new trajectory.
        trajectory: Trajectory,
    },
    /// Switch controller and estimator.
    SetMode {
        /// The new mode.
        mode: Mode,
    },
    /// Block or restore the simulated mocap.
    SetMocapBlocked {
        /// True blocks.
        blocked: bool,
    },
    /// Take control (from whoever holds it: they see it as an event); needs the token.
    TakeControl {},
    /// Give control up, when this connection holds it.
    ReleaseControl {},
    /// Ask for the status document.
    GetStatus {},
    /// List the flight recordings, as `GET /api/recordings` does.
    ListRecordings {},
    /// A replay: play on (from the start again when it has ended).
    ReplayPlay {},
    /// A replay: pause.
    ReplayPause {},
    /// A replay: play at `speed` × real time.
    ReplaySpeed {
        /// [`crate::replay::MIN_REPLAY_SPEED`] to [`crate::replay::MAX_REPLAY_SPEED`].
        speed: f64,
    },
    /// A replay: pause, and move by `ticks` (negative: back).
    ReplayStep {
        /// Non-zero, at most [`crate::replay::MAX_REPLAY_STEP_TICKS`] either way.
        ticks: i64,
    },
    /// A replay: go to flight time `time_s` (a time outside the recording's span is refused).
    ReplaySeek {
        /// Flight time, s, within the recording's span.
        time_s: f64,
    },
}

/// A parsed client message.
#[derive(Debug, Clone, PartialEq)]
pub struct ClientMessage {
    /// Correlation id, echoed in the reply.
    pub id: Option<u64>,
    /// The request.
    pub request: ClientRequest,
}

impl ClientMessage {
    /// Parses a text frame. On failure returns the id (when it could be read) and the error.
    ///
    /// # Errors
    /// Not JSON, not an object, a bad `id`, an unknown `type`, unknown or missing fields.
    pub fn parse(text: &str) -> Result<Self, (Option<u64>, ErrorBody)> {
        let bad = |id, m: String| (id, ErrorBody::new(ErrorCode::BadRequest, m));
        let mut value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| bad(None, format!("not JSON: {e}")))?;
        let Some(object) = value.as_object_mut() else {
            return Err(bad(None, "a message must be a JSON object".to_owned()));
        };
        let id = match object.remove("id") {
            None | Some(serde_json::Value::Null) => None,
            Some(v) => Some(
                v.as_u64()
                    .ok_or_else(|| bad(None, format!("id must be an unsigned integer, not {v}")))?,
            ),
        };
        // serde keeps the last of a repeated key: refuse repeats (with the id, when there is one).
        crate::json::check_unique_keys(text.as_bytes())
            .map_err(|e| bad(id, format!("malformed message: {e}")))?;
        let request = serde_json::from_value(value).map_err(|e| bad(id, e.to_string()))?;
        Ok(Self { id, request })
    }

    /// The JSON text of this message.
    #[must_use]
    pub fn to_text(&self) -> String {
        let mut v = serde_json::to_value(&self.request).unwrap_or_default();
        if let (Some(id), Some(o)) = (self.id, v.as_object_mut()) {
            o.insert("id".to_owned(), id.into());
        }
        v.to_string()
    }
}

/// Telemetry settings in force for one client.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TelemetrySubscription {
    /// Samples per second.
    pub rate_hz: f64,
    /// Form.
    pub format: TelemetryFormat,
}

/// Events a new connection's hello carries at most ([`ServerMessage::Hello`]'s `recent_events`).
pub const RECENT_EVENTS: usize = 200;

/// What the server sends (as JSON text).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ServerMessage {
    /// First message on every connection.
    Hello {
        /// [`crate::PROTOCOL_VERSION`].
        protocol_version: u32,
        /// Server name and version.
        server: String,
        /// The connection's id (as it appears in events' `who`).
        client: String,
        /// The parameter schema.
        schema: Vec<ParamSchemaEntry>,
        /// Current parameter values.
        params: BTreeMap<String, ParamValue>,
        /// Current status.
        status: Box<Status>,
        /// The mission trajectory.
        trajectory: Trajectory,
        /// The nominal vehicle the flight step flies with (mass, inertia, limits, wing geometry).
        vehicle: VehicleParams,
        /// Telemetry settings in force.
        telemetry: TelemetrySubscription,
        /// Whether this connection may write: `false` in every hello. A connection becomes the
        /// operator's with `{"type": "auth", "token": …}` (the token is never in the URL).
        operator: bool,
        /// The station's most recent events, oldest first (at most
        /// [`RECENT_EVENTS`]): a client that joins mid-flight sees what happened before it
        /// came. The live events follow, none of them twice.
        #[serde(default)]
        recent_events: Vec<Event>,
    },
    /// The answer to one client message.
    Reply {
        /// The message's id.
        id: Option<u64>,
        /// Success.
        ok: bool,
        /// The result on success.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        result: Option<serde_json::Value>,
        /// The error on failure.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        error: Option<ErrorBody>,
    },
    /// Something changed.
    Event {
        /// What.
        event: Event,
    },
    /// Telemetry in JSON form.
    Telemetry {
        /// Samples this client skipped since its previous telemetry message.
        skipped: u64,
        /// Samples, oldest first.
        samples: Vec<TelemetrySample>,
    },
    /// A real vehicle's links (motion capture in, the drive out), once a second to every
    /// connection that takes telemetry, while the station flies one: the same health as the
    /// status's `links`, without asking.
    Links {
        /// The links now.
        links: Box<crate::links::Links>,
    },
    /// A replay connection's recording (once, after the hello).
    ReplayOpened {
        /// The recording.
        replay: Box<ReplayInfo>,
    },
    /// A replay connection's playback changed.
    ReplayState {
        /// Where it is and how it plays.
        replay: ReplayState,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn client_messages_parse_with_and_without_id() {
        let m = ClientMessage::parse(r#"{"id": 4, "type": "command", "command": "arm"}"#).unwrap();
        assert_eq!(m.id, Some(4));
        assert_eq!(
            m.request,
            ClientRequest::Command {
                command: StateCommand::Arm
            }
        );
        let m = ClientMessage::parse(r#"{"type": "get_status"}"#).unwrap();
        assert_eq!((m.id, m.request), (None, ClientRequest::GetStatus {}));
        let back = ClientMessage::parse(
            &ClientMessage {
                id: Some(9),
                request: ClientRequest::GetStatus {},
            }
            .to_text(),
        )
        .unwrap();
        assert_eq!(back.id, Some(9));
    }

    #[test]
    fn bad_client_messages_keep_the_id_when_it_was_readable() {
        let (id, e) =
            ClientMessage::parse(r#"{"id": 3, "type": "command", "command": "fly"}"#).unwrap_err();
        assert_eq!(id, Some(3));
        assert_eq!(e.code, ErrorCode::BadRequest);
        let (id, _) =
            ClientMessage::parse(r#"{"id": 3, "type": "get_status", "x": 1}"#).unwrap_err();
        assert_eq!(id, Some(3), "unknown fields are refused");
        assert!(ClientMessage::parse("{\"type\": \"auth\"").is_err());
        assert!(ClientMessage::parse("[1, 2]").is_err());
        assert_eq!(
            ClientMessage::parse(r#"{"id": -1, "type": "get_status"}"#)
                .unwrap_err()
                .0,
            None
        );
    }
}
