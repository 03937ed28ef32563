//! REST bodies: the error shape every 4xx/5xx answer carries, the status document, the
//! parameter schema and the replies of the write routes.

use controller::flight::{FailsafeReason, FlightState, Mode};
use controller::params::{ParamChange, ParamError, ParamSpec, ParamValue};
use serde::{Deserialize, Serialize};

/// Machine-readable error class of an [`ErrorBody`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum ErrorCode {
    /// The body is not valid JSON, has unknown fields or wrong types (400).
    BadRequest,
    /// No or a wrong operator token (401).
    Unauthorized,
    /// The `Host` or the page's `Origin` is not one this station serves (403).
    Forbidden,
    /// No such route (404).
    NotFound,
    /// The route exists but not with this method (405).
    MethodNotAllowed,
    /// The command is not valid in the current flight state (409).
    InvalidTransition,
    /// The vehicle is not ready for the command, e.g. no fresh mocap (409).
    NotReady,
    /// The body is larger than the server accepts (413).
    PayloadTooLarge,
    /// The content type is not `application/json` (415).
    UnsupportedMediaType,
    /// The request did not arrive within `server.request_timeout_s` (408); the connection closes.
    RequestTimeout,
    /// Too many wrong tokens from this address: wait `retry_after_s` (429).
    TooManyAttempts,
    /// Well-formed, but a value is out of bounds, not finite or not certifiable (422).
    Invalid,
    /// A flight command or change sent to a replay, which flies nothing (409).
    Replaying,
    /// Another client has control: take control first (409).
    NotInControl,
    /// The flight loop did not answer in time (503).
    Unavailable,
    /// A bug in the server (500); the loop is unaffected.
    Internal,
}

/// The one error shape of the API: `{code, message, details: [{key, value, reason, min, max}]}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ErrorBody {
    /// Error class.
    pub code: ErrorCode,
    /// One human-readable sentence.
    pub message: String,
    /// One entry per offending input (empty when the error is not about a value).
    #[serde(default)]
    pub details: Vec<ParamError>,
    /// The flight state, for command errors (409).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state: Option<FlightState>,
    /// Seconds to wait before trying again, for `too_many_attempts` (429; also the
    /// `Retry-After` header).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub retry_after_s: Option<u64>,
}

impl ErrorBody {
    /// An error without details.
    #[must_use]
    pub fn new(code: ErrorCode, message: impl Into<String>) -> Self {
        Self {
            code,
            message: message.into(),
            details: Vec::new(),
            state: None,
            retry_after_s: None,
        }
    }

    /// The HTTP status this error is answered with.
    #[must_use]
    pub fn http_status(&self) -> u16 {
        match self.code {
            ErrorCode::BadRequest => 400,
            ErrorCode::Unauthorized => 401,
            ErrorCode::Forbidden => 403,
            ErrorCode::NotFound => 404,
            ErrorCode::MethodNotAllowed => 405,
            ErrorCode::InvalidTransition
            | ErrorCode::NotReady
            | ErrorCode::Replaying
            | ErrorCode::NotInControl => 409,
            ErrorCode::PayloadTooLarge => 413,
            ErrorCode::UnsupportedMediaType => 415,
            ErrorCode::RequestTimeout => 408,
            ErrorCode::Invalid => 422,
            ErrorCode::TooManyAttempts => 429,
            ErrorCode::Internal => 500,
            ErrorCode::Unavailable => 503,
        }
    }
}

impl std::fmt::Display for ErrorBody {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}: {}", self.code, self.message)?;
        for d in &self.details {
            write!(f, "; {d}")?;
        }
        Ok(())
    }
}

/// One parameter of `GET /api/params/schema` (and of the WebSocket hello).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ParamSchemaEntry {
    /// Dotted key.
    pub key: String,
    /// SI unit (`1` dimensionless, `bool`, `choice`).
    pub unit: String,
    /// `real`, `integer`, `bool` or `choice`.
    #[serde(rename = "type")]
    pub kind: String,
    /// The names of a choice parameter, in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub choices: Vec<String>,
    /// Default value.
    pub default: ParamValue,
    /// Smallest allowed value (booleans 0, choices 0).
    pub min: f64,
    /// Largest allowed value.
    pub max: f64,
    /// Suggested UI step.
    pub step: f64,
    /// Whether the value may change while the vehicle flies.
    pub in_flight: bool,
    /// One-line description with the source of the default.
    pub doc: String,
}

impl ParamSchemaEntry {
    /// The wire form of a registry entry.
    #[must_use]
    pub fn from_spec(spec: &ParamSpec) -> Self {
        use controller::params::ParamKind;
        let (kind, choices) = match spec.kind {
            ParamKind::Real => ("real", Vec::new()),
            ParamKind::Integer => ("integer", Vec::new()),
            ParamKind::Bool => ("bool", Vec::new()),
            ParamKind::Choice(names) => ("choice", names.iter().map(|s| (*s).to_owned()).collect()),
        };
        Self {
            key: spec.key.to_owned(),
            unit: spec.unit.to_owned(),
            kind: kind.to_owned(),
            choices,
            default: spec.decode(spec.default),
            min: spec.min,
            max: spec.max,
            step: spec.step,
            in_flight: spec.in_flight,
            doc: spec.doc.to_owned(),
        }
    }

    /// The whole registry.
    #[must_use]
    pub fn all() -> Vec<Self> {
        controller::params::REGISTRY
            .iter()
            .map(Self::from_spec)
            .collect()
    }
}

/// The flight loop's timing over its last one-second window (DESIGN §3).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct LoopTiming {
    /// Ticks in the window.
    pub ticks: u32,
    /// Median duration of one step (commands, flight step, plant, telemetry), µs.
    pub step_median_us: f64,
    /// Longest step, µs.
    pub step_max_us: f64,
    /// Wake-up lateness after the tick's deadline: median, µs.
    pub lateness_p50_us: f64,
    /// Wake-up lateness, 99th percentile, µs.
    pub lateness_p99_us: f64,
    /// Wake-up lateness, maximum, µs.
    pub lateness_max_us: f64,
    /// Ticks in the window whose step ended after the next tick's deadline.
    pub overruns: u32,
    /// Overruns since the loop started.
    pub overruns_total: u64,
    /// Telemetry samples dropped because the ring was full, since the loop started.
    pub telemetry_drops_total: u64,
    /// The loop paces against the wall clock (false: as fast as the CPU allows).
    pub paced: bool,
    /// Flight-clock seconds per wall-clock second when paced.
    pub speed: f64,
}

/// `GET /api/status`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Status {
    /// Flight state.
    pub state: FlightState,
    /// Why the failsafe fired, while in `failsafe` (and after a kill it caused).
    pub failsafe: Option<FailsafeReason>,
    /// Controller and estimator in use.
    pub mode: Mode,
    /// The newest tick the loop published.
    pub tick: u64,
    /// Flight-clock time of that tick, s.
    pub time_s: f64,
    /// Duration of the current flight, or of the last one (from its take-off until it landed,
    /// was killed or failed safe), s; 0 before the first take-off.
    pub flight_time_s: f64,
    /// RMS of the position error over every `flying` tick of that flight, per axis, m: the
    /// station's own figure, the same for every viewer.
    #[cfg_attr(feature = "openapi", schema(value_type = controller::math::Vec3Schema))]
    pub flight_rms_m: [f64; 3],
    /// The pre-arm checks that fail now (empty: the vehicle may be armed); arm and take-off
    /// are refused with these as the details.
    pub pre_arm: Vec<controller::flight::PreArmCheck>,
    /// Measured position, 𝒩, m.
    #[cfg_attr(feature = "openapi", schema(value_type = crate::nullable::MeasuredVec3))]
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub position_m: [f64; 3],
    /// Reference position, 𝒩, m.
    #[cfg_attr(feature = "openapi", schema(value_type = crate::nullable::MeasuredVec3))]
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub reference_m: [f64; 3],
    /// Roll, pitch, yaw (Z-Y-X) of the attitude estimate, rad.
    #[cfg_attr(feature = "openapi", schema(value_type = crate::nullable::MeasuredVec3))]
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub attitude_rpy_rad: [f64; 3],
    /// Kind of the mission trajectory (`hover`, `circle`, …).
    pub trajectory: String,
    /// The simulated mocap is blocked (a dropout drill).
    pub mocap_blocked: bool,
    /// Loop timing of the last second.
    pub timing: LoopTiming,
    /// WebSocket clients connected now.
    pub clients: usize,
    /// Of those, the ones that hold the operator token.
    pub operators: usize,
    /// Who has control (`null`: nobody; the next client with the token to change something
    /// takes it).
    pub control: Option<ControlHolder>,
    /// The vehicle: `sim` (the simulated Bee++) or `arena` (a real one, over VRPN and the drive
    /// link).
    pub vehicle: String,
    /// The scenario the simulator runs.
    pub scenario: String,
    /// Age of the newest telemetry sample the station holds, s (the wall clock now minus the
    /// sample's stamp at the source); `None` before the first sample.
    pub sample_age_s: Option<f64>,
    /// Whether the flight loop is ticking.
    pub flight_loop: LoopHealth,
    /// The failsafe's box in force.
    pub geofence: Geofence,
    /// A real vehicle's links (motion capture in, the drive out); `None` for the simulation.
    pub links: Option<crate::links::Links>,
    /// The flight recorder.
    pub recording: crate::recordings::RecordingStatus,
}

/// The client that has control: only it may change what the vehicle does (anyone with the
/// token may kill).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ControlHolder {
    /// The client, as events name it (`ws#3 127.0.0.1:51240`, `rest 127.0.0.1:40112`).
    pub who: String,
    /// Since when, Unix time, ms.
    pub since_unix_ms: u64,
}

/// The answer of `GET`/`POST`/`DELETE /api/control`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ControlState {
    /// Who has control now (`null`: nobody).
    pub holder: Option<ControlHolder>,
}

/// The failsafe's box in 𝒩: leaving it fires the geofence failsafe.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Geofence {
    /// Minimum corner, m.
    #[cfg_attr(feature = "openapi", schema(value_type = controller::math::Vec3Schema))]
    pub min_m: [f64; 3],
    /// Maximum corner, m.
    #[cfg_attr(feature = "openapi", schema(value_type = controller::math::Vec3Schema))]
    pub max_m: [f64; 3],
}

/// Whether the flight loop is ticking.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum LoopHealth {
    /// It ticked within the last [`LOOP_STALL_S`].
    #[default]
    Running,
    /// It has not ticked for more than [`LOOP_STALL_S`] (or four ticks, when paced so slowly
    /// that they are further apart): its thread is alive but held up.
    Stalled,
    /// Its thread has ended (the station is stopping); nothing is armed or flown any more.
    Stopped,
    /// Its thread ended in a panic; nothing is armed or flown any more.
    Panicked,
}

impl LoopHealth {
    /// True when the loop can fly a command.
    #[must_use]
    pub fn is_alive(self) -> bool {
        matches!(self, Self::Running | Self::Stalled)
    }
}

/// A loop that has not ticked for longer than this is stalled, s (100 ticks).
pub const LOOP_STALL_S: f64 = 0.05;

/// Reply of `POST /api/flight/{command}`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct FlightCommandReply {
    /// The state after the command.
    pub state: FlightState,
}

/// Reply of `PATCH /api/params`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ParamsApplied {
    /// Every key that was sent, with the value now in force.
    pub applied: std::collections::BTreeMap<String, ParamValue>,
    /// The values that actually changed, with old and new.
    pub changes: Vec<ParamChange>,
}

/// Body of `PUT /api/sim/mocap`: a mocap dropout drill on the simulated vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct MocapBlock {
    /// True stops the delivery of mocap frames to the flight loop; false restores it.
    pub blocked: bool,
}
