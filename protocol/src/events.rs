//! Events: what changed in the flight and who changed it. Sent as JSON to every WebSocket
//! client (never dropped for a slow client, unlike telemetry).

use controller::flight::{FailsafeReason, FlightState, Mode};
use controller::params::ParamChange;
use controller::trajectory::Trajectory;
use serde::{Deserialize, Serialize};

/// One event (its `kind` is flattened in: `{"seq": …, "type": "state_changed", "from": …}`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Sequence number, from 1, without gaps: a client can tell whether it missed one.
    pub seq: u64,
    /// The loop tick at which the change took effect (or was observed).
    pub tick: u64,
    /// Flight-clock time of that tick, s.
    pub time_s: f64,
    /// Wall-clock time when the server recorded it, ms since the Unix epoch.
    pub unix_ms: u64,
    /// Who made the change (`rest 127.0.0.1:51234`, `ws#3 127.0.0.1:51240`), or `loop` for the
    /// flight loop's own decisions (phase changes, failsafes).
    pub who: String,
    /// What happened.
    #[serde(flatten)]
    pub kind: EventKind,
}

/// Something the body-rate estimator did that an operator should know.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorIssue {
    /// Its covariance stopped being positive definite and was reset.
    CovarianceReset,
    /// Too many measurements in a row failed the gate: it started again from the next one.
    Reinitialised,
    /// Its warm-up was interrupted and started again.
    WarmupRestarted,
    /// It refused a non-finite input (torque or time step).
    InputRejected,
}

/// What an [`Event`] reports.
#[expect(
    clippy::large_enum_variant,
    reason = "events are rare and built off the loop"
)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum EventKind {
    /// The flight state changed.
    StateChanged {
        /// State before.
        from: FlightState,
        /// State after.
        to: FlightState,
    },
    /// A failsafe fired.
    Failsafe {
        /// Why.
        reason: FailsafeReason,
        /// The state it led to (`failsafe` for a descent, `killed`).
        state: FlightState,
    },
    /// Parameters changed (one event per applied batch).
    ParamsChanged {
        /// Each changed key with old and new value.
        changes: Vec<ParamChange>,
    },
    /// The mission trajectory changed.
    TrajectoryChanged {
        /// The trajectory before.
        old: Trajectory,
        /// The trajectory after.
        new: Trajectory,
    },
    /// Controller or estimator changed.
    ModeChanged {
        /// Before.
        old: Mode,
        /// After.
        new: Mode,
    },
    /// The simulated mocap was blocked or restored.
    MocapBlocked {
        /// True while blocked.
        blocked: bool,
    },
    /// The body-rate estimator (MEKF) reset its covariance, re-initialised, restarted its
    /// warm-up, or refused a non-finite input.
    Estimator {
        /// What it did.
        issue: EstimatorIssue,
        /// How often it has done so since the station started.
        count: u64,
    },
    /// Events the flight loop reported were lost (its event queue was full).
    EventsLost {
        /// How many, since the previous report.
        count: u64,
    },
    /// The flight loop has not ticked for longer than `api::LOOP_STALL_S`.
    LoopStalled {
        /// How long it has been silent when this was noticed, s.
        silent_s: f64,
    },
    /// The flight loop ticks again after a stall.
    LoopResumed {
        /// How long it was silent, s.
        silent_s: f64,
    },
    /// The flight loop's thread ended: the station flies nothing and refuses to arm.
    LoopEnded {
        /// It ended in a panic (false: it was stopped).
        panicked: bool,
    },
    /// A real vehicle's link went up or down: motion capture connected or lost, the drive side
    /// reporting a fault or clear again.
    LinkChanged {
        /// Which link.
        link: crate::links::LinkName,
        /// Up (connected, no fault) after the change.
        up: bool,
        /// One sentence: what happened.
        detail: String,
    },
    /// The flight recorder started or ended a file, or failed (disk full, a write error: the
    /// flight goes on unrecorded).
    RecordingChanged {
        /// The file, by name.
        file: String,
        /// A file is being written after the change.
        recording: bool,
        /// One sentence: what happened.
        detail: String,
    },
    /// A recording was deleted (`DELETE /api/recordings/{name}`; `who` deleted it).
    RecordingDeleted {
        /// The file, by name.
        file: String,
    },
    /// The control lease changed hands: taken (`from` null: nobody had it), taken over from
    /// another client, or given up (`to` null).
    ControlChanged {
        /// The client that had control.
        from: Option<String>,
        /// The client that has it now.
        to: Option<String>,
    },
    /// Something an operator should see that changed nothing (e.g. loop overruns).
    Warning {
        /// One sentence.
        message: String,
    },
}
