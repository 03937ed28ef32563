//! The HTTP side of the station (DESIGN §5): REST under `/api` (JSON, described by the OpenAPI
//! document at `/api/openapi.json`), the WebSocket at `/api/ws`, and the dashboard at `/`.
//!
//! Every error — a bad body, an unknown route, a wrong method, a missing token, a panic in a
//! handler — is answered with the one [`protocol::ErrorBody`] shape and a 4xx (or 500), and
//! nothing from here reaches the flight loop except through the hub's validated operations.

pub mod auth;
pub mod auth_guard;
pub mod dashboard;
pub mod error;
pub mod foxglove;
pub mod http_server;
pub mod limits;
pub mod openapi;
pub mod origins;
pub mod recordings;
pub mod rest;
mod upgrade_headers;
pub mod ws;

use std::sync::Arc;

use axum::Router;
use axum::extract::DefaultBodyLimit;
use axum::http::{Method, Uri};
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
    /// What each client and all clients together may do.
    pub limits: limits::ConnectionLimits,
    /// Wrong tokens over REST, per address.
    pub auth_guard: auth_guard::AuthGuard,
    /// The names and origins served.
    pub origins: origins::AllowedOrigins,
}

impl AppState {
    /// Refuses one more WebSocket connection when `limits.max_ws_clients` are open.
    ///
    /// # Errors
    /// 503 naming the limit.
    pub fn admit_ws_client(&self) -> Result<(), ApiError> {
        let open = self.hub.client_count();
        if open >= self.limits.max_ws_clients {
            return Err(ApiError::new(
                ErrorCode::Unavailable,
                format!(
                    "{open} WebSocket clients are connected, the most this station serves \
                     (server.max_ws_clients); try again when one leaves"
                ),
            ));
        }
        Ok(())
    }
}

/// The router: the whole API over `hub`, the dashboard from `dashboard`, within `limits`,
/// answering the names and origins of `origins`.
pub fn app(
    hub: Arc<Hub>,
    dashboard: DashboardSource,
    limits: limits::ConnectionLimits,
    origins: origins::AllowedOrigins,
) -> Router {
    let body_limit = limits.body_limit_bytes;
    let state = Arc::new(AppState {
        hub,
        dashboard,
        limits,
        auth_guard: auth_guard::AuthGuard::default(),
        origins,
    });
    // The routes and their documentation come from one list: a route is served only if it is
    // documented.
    let (api, _document) = openapi::routes().split_for_parts();
    // Live answers: no cache may keep them (RFC 9111 §4.2.2 lets caches guess a freshness
    // for responses that say nothing).
    let api = api.layer(axum::middleware::map_response(no_store));
    api.merge(dashboard::routes())
        .method_not_allowed_fallback(method_not_allowed)
        .fallback(dashboard::fallback)
        .layer(DefaultBodyLimit::max(body_limit))
        .layer(axum::middleware::from_fn_with_state(
            Arc::clone(&state),
            origins::check_host,
        ))
        .layer(CatchPanicLayer::custom(panic_response))
        .with_state(state)
}

async fn no_store(mut response: axum::response::Response) -> axum::response::Response {
    response
        .headers_mut()
        .entry(axum::http::header::CACHE_CONTROL)
        .or_insert(axum::http::HeaderValue::from_static("no-store"));
    response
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
