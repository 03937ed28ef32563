//! The REST handlers: thin wrappers over the hub's operations.

use std::collections::BTreeMap;
use std::sync::Arc;

use axum::Json;
use axum::extract::{Path, State};
use controller::flight::{Mode, StateCommand};
use controller::params::ParamValue;
use controller::trajectory::Trajectory;
use protocol::api::{
    ErrorCode, FlightCommandReply, MocapBlock, ParamSchemaEntry, ParamsApplied, Status,
};

use super::AppState;
use super::auth::Operator;
use super::error::{ApiError, JsonBody};

type Reply<T> = Result<Json<T>, ApiError>;

/// `GET /api/status`.
pub async fn status(State(app): State<Arc<AppState>>) -> Json<Status> {
    Json(app.hub.status())
}

/// `GET /api/params/schema`.
pub async fn params_schema(State(app): State<Arc<AppState>>) -> Json<Vec<ParamSchemaEntry>> {
    Json(app.hub.schema())
}

/// `GET /api/params`.
pub async fn params_get(State(app): State<Arc<AppState>>) -> Json<BTreeMap<String, ParamValue>> {
    Json(app.hub.params())
}

/// `PATCH /api/params`.
///
/// # Errors
/// The API's error shape: 400/401/413/415 for the request, 409/422 for its content, 503.
pub async fn params_patch(
    State(app): State<Arc<AppState>>,
    Operator(who): Operator,
    JsonBody(changes): JsonBody<BTreeMap<String, ParamValue>>,
) -> Reply<ParamsApplied> {
    Ok(Json(app.hub.patch_params(changes, &who).await?))
}

/// `GET /api/trajectory`.
pub async fn trajectory_get(State(app): State<Arc<AppState>>) -> Json<Trajectory> {
    Json(app.hub.trajectory())
}

/// `PUT /api/trajectory`.
///
/// # Errors
/// The API's error shape: 400/401/413/415 for the request, 409/422 for its content, 503.
pub async fn trajectory_put(
    State(app): State<Arc<AppState>>,
    Operator(who): Operator,
    JsonBody(trajectory): JsonBody<Trajectory>,
) -> Reply<Trajectory> {
    Ok(Json(app.hub.set_trajectory(trajectory, &who).await?))
}

/// `GET /api/mode`.
pub async fn mode_get(State(app): State<Arc<AppState>>) -> Json<Mode> {
    Json(app.hub.mode())
}

/// `PUT /api/mode`.
///
/// # Errors
/// The API's error shape: 400/401/413/415 for the request, 409/422 for its content, 503.
pub async fn mode_put(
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

/// `POST /api/flight/{command}`.
///
/// # Errors
/// The API's error shape: 400/401/413/415 for the request, 409/422 for its content, 503.
pub async fn flight(
    State(app): State<Arc<AppState>>,
    Operator(who): Operator,
    Path(command): Path<String>,
) -> Reply<FlightCommandReply> {
    let command = parse_command(&command)?;
    Ok(Json(app.hub.flight_command(command, &who).await?))
}

/// `GET /api/sim/mocap`.
pub async fn mocap_get(State(app): State<Arc<AppState>>) -> Json<MocapBlock> {
    Json(MocapBlock {
        blocked: app.hub.mocap_blocked(),
    })
}

/// `PUT /api/sim/mocap`.
///
/// # Errors
/// The API's error shape: 400/401/413/415 for the request, 409/422 for its content, 503.
pub async fn mocap_put(
    State(app): State<Arc<AppState>>,
    Operator(who): Operator,
    JsonBody(block): JsonBody<MocapBlock>,
) -> Reply<MocapBlock> {
    Ok(Json(app.hub.set_mocap_blocked(block, &who).await?))
}
