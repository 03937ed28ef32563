//! Beeline wire types shared by the server and the dashboard (DESIGN §5): the REST bodies, the
//! WebSocket messages, the events and the telemetry sample with its compact binary layout.
//!
//! Everything here is plain serde data, so that a script in any language can speak the protocol
//! from the JSON alone; [`telemetry`] documents the binary frame byte by byte, [`drive`] the
//! packets to the wings' amplifiers and back (`protocol/DRIVE.md`). The flight-core
//! types that cross the wire unchanged (trajectories, modes, flight states, parameter values and
//! errors) are the `controller` crate's own, re-exported here.

pub mod api;
pub mod drive;
pub mod events;
pub mod json;
pub mod links;
pub mod nullable;
pub mod record;
pub mod recordings;
pub mod replay;
pub mod telemetry;
pub mod ws;

pub use api::{ErrorBody, ErrorCode, ParamSchemaEntry, Status};
pub use controller::flight::{FailsafeReason, FlightState, Mode, StateCommand};
pub use controller::params::{ParamChange, ParamError, ParamValue};
pub use controller::trajectory::Trajectory;
pub use events::{EstimatorIssue, Event, EventKind};
pub use telemetry::{TelemetryDecodeError, TelemetrySample};
pub use ws::{ClientMessage, ClientRequest, ServerMessage, TelemetryFormat};

/// Version of the Beeline wire protocol; bumped on any incompatible change.
pub const PROTOCOL_VERSION: u32 = 2;
