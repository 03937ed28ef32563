//! The HTTP side of the station (DESIGN §5): REST under `/api` (JSON, described by the OpenAPI
//! document at `/api/openapi.json`), the WebSocket at `/api/ws`, and the dashboard at `/`.
//!
//! Every error — a bad body, an unknown route, a wrong method, a missing token, a panic in a
//! handler — is answered with the one [`protocol::ErrorBody`] shape and a 4xx (or 500), and
//! nothing from here reaches the flight loop except through the hub's validated operations.

pub mod auth;
pub mod dashboard;
pub mod error;
pub mod openapi;
pub mod rest;
pub mod ws;

use std::sync::Arc;

use axum::Router;
use axum::extract::DefaultBodyLimit;
use axum::http::{Method, Uri};

use axum::routing::{get, post};
use protocol::api::ErrorCode;
use tower_http::catch_panic::CatchPanicLayer;

use crate::hub::Hub;
pub use dashboard::DashboardSource;
use error::ApiError;

/// What every handler shares.
#[derive(Debug)]
pub struct AppState {
    /// The hub.
    pub hub: Arc<Hub>,
    /// Where the dashboard comes from.
    pub dashboard: DashboardSource,
}

/// Every route of the API as (method, path): the OpenAPI document describes exactly these, and a
/// test checks that the router answers each of them.
pub const ROUTES: &[(&str, &str)] = &[
    ("get", "/api/status"),
    ("get", "/api/params/schema"),
    ("get", "/api/params"),
    ("patch", "/api/params"),
    ("get", "/api/trajectory"),
    ("put", "/api/trajectory"),
    ("get", "/api/mode"),
    ("put", "/api/mode"),
    ("post", "/api/flight/{command}"),
    ("get", "/api/sim/mocap"),
    ("put", "/api/sim/mocap"),
    ("get", "/api/openapi.json"),
    ("get", "/api/ws"),
];

/// The router: the whole API over `hub`, the dashboard from `dashboard`, with `body_limit`
/// bytes per request body.
pub fn app(hub: Arc<Hub>, dashboard: DashboardSource, body_limit: usize) -> Router {
    let state = Arc::new(AppState { hub, dashboard });
    let api = Router::new()
        .route("/api/status", get(rest::status))
        .route("/api/params/schema", get(rest::params_schema))
        .route(
            "/api/params",
            get(rest::params_get).patch(rest::params_patch),
        )
        .route(
            "/api/trajectory",
            get(rest::trajectory_get).put(rest::trajectory_put),
        )
        .route("/api/mode", get(rest::mode_get).put(rest::mode_put))
        .route("/api/flight/{command}", post(rest::flight))
        .route("/api/sim/mocap", get(rest::mocap_get).put(rest::mocap_put))
        .route("/api/openapi.json", get(openapi::serve))
        .route("/api/ws", get(ws::upgrade))
        .method_not_allowed_fallback(method_not_allowed);
    api.merge(dashboard::routes())
        .fallback(dashboard::fallback)
        .layer(DefaultBodyLimit::max(body_limit))
        .layer(CatchPanicLayer::custom(panic_response))
        .with_state(state)
}

async fn method_not_allowed(method: Method, uri: Uri) -> ApiError {
    ApiError::new(
        ErrorCode::MethodNotAllowed,
        format!("{} does not accept {method}", uri.path()),
    )
}

fn panic_response(_: Box<dyn std::any::Any + Send + 'static>) -> axum::response::Response {
    use axum::response::IntoResponse;
    tracing::error!("a request handler panicked; the flight loop is unaffected");
    ApiError::new(
        ErrorCode::Internal,
        "internal error; the flight loop is unaffected",
    )
    .into_response()
}
