//! The REST handlers: thin wrappers over the hub's operations.

use std::collections::BTreeMap;
use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, State};
use controller::flight::{Mode, StateCommand};
use controller::params::ParamValue;
use controller::trajectory::Trajectory;
use protocol::api::{
    ControlState, ErrorBody, ErrorCode, FlightCommandReply, MocapBlock, ParamSchemaEntry,
    ParamsApplied, Status,
};

use super::AppState;
use super::auth::Operator;
use super::error::{ApiError, JsonBody};
use super::openapi::WriteErrors;

type Reply<T> = Result<Json<T>, ApiError>;

/// Flight state, mode, tick, flight time, pose and reference, loop timing, clients.
///
/// `GET /api/status`.
#[utoipa::path(get, path = "/api/status",
    responses((status = 200, description = "The station's status", body = Status)))]
pub(crate) async fn status(State(app): State<Arc<AppState>>) -> Json<Status> {
    Json(app.hub.status())
}

/// Every parameter with key, unit, default, min, max, step, in-flight flag and doc.
///
/// `GET /api/params/schema`.
#[utoipa::path(get, path = "/api/params/schema",
    responses((status = 200, description = "The parameter registry", body = Vec<ParamSchemaEntry>)))]
pub(crate) async fn params_schema(State(app): State<Arc<AppState>>) -> Json<Vec<ParamSchemaEntry>> {
    Json(app.hub.schema())
}

/// Current parameter values.
///
/// `GET /api/params`.
#[utoipa::path(get, path = "/api/params",
    responses((status = 200, description = "Values by key", body = BTreeMap<String, ParamValue>)))]
pub(crate) async fn params_get(
    State(app): State<Arc<AppState>>,
) -> Json<BTreeMap<String, ParamValue>> {
    Json(app.hub.params())
}

/// Change parameters atomically (all or nothing); position gains are certified (A Hurwitz, Lyapunov P ≻ 0).
///
/// `PATCH /api/params`.
#[utoipa::path(patch, path = "/api/params",
    security(("operator" = [])),
    request_body = BTreeMap<String, ParamValue>,
    responses(
        (status = 200, description = "The values now in force", body = ParamsApplied),
        (status = 422, description = "Unknown key, wrong type, out of bounds, ground-only in flight, or uncertifiable gains; details name each", body = ErrorBody),
        WriteErrors,
    ))]
pub(crate) async fn params_patch(
    State(app): State<Arc<AppState>>,
    Operator(who): Operator,
    JsonBody(changes): JsonBody<BTreeMap<String, ParamValue>>,
) -> Reply<ParamsApplied> {
    Ok(Json(app.hub.patch_params(changes, &who).await?))
}

/// The mission trajectory.
///
/// `GET /api/trajectory`.
#[utoipa::path(get, path = "/api/trajectory",
    responses((status = 200, description = "The mission trajectory", body = Trajectory)))]
pub(crate) async fn trajectory_get(State(app): State<Arc<AppState>>) -> Json<Trajectory> {
    Json(app.hub.trajectory())
}

/// Replace the mission trajectory; mid-flight it blends in smoothly.
///
/// `PUT /api/trajectory`.
#[utoipa::path(put, path = "/api/trajectory",
    security(("operator" = [])),
    request_body = Trajectory,
    responses(
        (status = 200, description = "The trajectory now in force", body = Trajectory),
        (status = 422, description = "Outside the geofence or the vehicle's limits, or not finite", body = ErrorBody),
        WriteErrors,
    ))]
pub(crate) async fn trajectory_put(
    State(app): State<Arc<AppState>>,
    Operator(who): Operator,
    JsonBody(trajectory): JsonBody<Trajectory>,
) -> Reply<Trajectory> {
    Ok(Json(app.hub.set_trajectory(trajectory, &who).await?))
}

/// Controller and estimator in use.
///
/// `GET /api/mode`.
#[utoipa::path(get, path = "/api/mode",
    responses((status = 200, description = "The mode in use", body = Mode)))]
pub(crate) async fn mode_get(State(app): State<Arc<AppState>>) -> Json<Mode> {
    Json(app.hub.mode())
}

/// Switch controller and estimator mid-flight, bumplessly.
///
/// `PUT /api/mode`.
#[utoipa::path(put, path = "/api/mode",
    security(("operator" = [])),
    request_body = Mode,
    responses(
        (status = 200, description = "The mode now in force", body = Mode),
        WriteErrors,
    ))]
pub(crate) async fn mode_put(
    State(app): State<Arc<AppState>>,
    Operator(who): Operator,
    JsonBody(mode): JsonBody<Mode>,
) -> Reply<Mode> {
    Ok(Json(app.hub.set_mode(mode, &who).await?))
}

/// The flight command named by a path segment.
///
/// # Errors
/// 404 naming the commands that exist.
pub fn parse_command(name: &str) -> Result<StateCommand, ApiError> {
    serde_json::from_value(serde_json::Value::String(name.to_owned())).map_err(|_| {
        ApiError::new(
            ErrorCode::NotFound,
            format!("no flight command {name:?}; one of arm, disarm, takeoff, land, kill, reset"),
        )
    })
}

/// Flight command: arm, disarm, takeoff, land, kill (never waits behind other commands), reset.
///
/// `POST /api/flight/{command}`.
#[utoipa::path(post, path = "/api/flight/{command}",
    security(("operator" = [])),
    params(("command" = StateCommand, Path, description = "The command")),
    responses(
        (status = 200, description = "The state after the command", body = FlightCommandReply),
        (status = 404, description = "No such command", body = ErrorBody),
        (status = 409, description = "Invalid in the current state (the body names it), or the vehicle is not ready", body = ErrorBody),
        WriteErrors,
    ))]
pub(crate) async fn flight(
    State(app): State<Arc<AppState>>,
    Operator(who): Operator,
    Path(command): Path<String>,
) -> Reply<FlightCommandReply> {
    let command = parse_command(&command)?;
    Ok(Json(app.hub.flight_command(command, &who).await?))
}

/// Whether the simulated mocap is blocked.
///
/// `GET /api/sim/mocap`.
#[utoipa::path(get, path = "/api/sim/mocap",
    responses((status = 200, description = "The block flag", body = MocapBlock)))]
pub(crate) async fn mocap_get(State(app): State<Arc<AppState>>) -> Json<MocapBlock> {
    Json(MocapBlock {
        blocked: app.hub.mocap_blocked(),
    })
}

/// Block or restore the simulated mocap (a dropout drill: the stale-mocap failsafe fires after failsafe.mocap_stale_s).
///
/// `PUT /api/sim/mocap`.
#[utoipa::path(put, path = "/api/sim/mocap",
    security(("operator" = [])),
    request_body = MocapBlock,
    responses(
        (status = 200, description = "The flag now in force", body = MocapBlock),
        WriteErrors,
    ))]
pub(crate) async fn mocap_put(
    State(app): State<Arc<AppState>>,
    Operator(who): Operator,
    JsonBody(block): JsonBody<MocapBlock>,
) -> Reply<MocapBlock> {
    Ok(Json(app.hub.set_mocap_blocked(block, &who).await?))
}

/// Who has control: only that client may change what the vehicle does (anyone with the token
/// may kill).
///
/// `GET /api/control`.
#[utoipa::path(get, path = "/api/control",
    responses((status = 200, description = "The holder, or null", body = ControlState)))]
pub(crate) async fn control_get(State(app): State<Arc<AppState>>) -> Json<ControlState> {
    Json(ControlState {
        holder: app.hub.control_holder(),
    })
}

/// Take control, from whoever holds it (the holder sees a `control_changed` event). Over REST
/// a client is its host: the lease runs out after 30 s without a change.
///
/// `POST /api/control`.
#[utoipa::path(post, path = "/api/control",
    security(("operator" = [])),
    responses(
        (status = 200, description = "This client has control", body = ControlState),
        WriteErrors,
    ))]
pub(crate) async fn control_post(
    State(app): State<Arc<AppState>>,
    Operator(who): Operator,
) -> Reply<ControlState> {
    Ok(Json(ControlState {
        holder: Some(app.hub.take_control(&who)),
    }))
}

/// Give control up, when this client holds it.
///
/// `DELETE /api/control`.
#[utoipa::path(delete, path = "/api/control",
    security(("operator" = [])),
    responses(
        (status = 200, description = "Who has control now", body = ControlState),
        WriteErrors,
    ))]
pub(crate) async fn control_delete(
    State(app): State<Arc<AppState>>,
    Operator(who): Operator,
) -> Reply<ControlState> {
    app.hub.release_control(&who);
    Ok(Json(ControlState {
        holder: app.hub.control_holder(),
    }))
}
