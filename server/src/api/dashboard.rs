//! `/`: the built web dashboard (the `ui` crate) when it exists, otherwise a page that says how
//! to build it — the API works either way. Unknown `/api` paths get the JSON 404.

use std::sync::Arc;

use axum::Router;
use axum::extract::{Request, State};
use axum::http::{StatusCode, Uri};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use protocol::api::ErrorCode;
use tower::ServiceExt;
use tower_http::services::ServeDir;

use super::AppState;
use super::error::ApiError;

pub fn routes() -> Router<Arc<AppState>> {
    Router::new().route("/", get(index))
}

fn built(app: &AppState) -> bool {
    app.dashboard_dir.join("index.html").is_file()
}

async fn index(State(app): State<Arc<AppState>>, req: Request) -> Response {
    if built(&app) {
        return serve_file(&app, req).await;
    }
    let dir = app.dashboard_dir.display();
    Html(format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>Beeline</title></head><body>\
         <h1>Beeline ground station</h1>\
         <p>The web dashboard has not been built: <code>{dir}/index.html</code> does not exist. \
         README.md (section Dashboard) says how to build it; then reload this page.</p>\
         <p>The API works regardless: <a href=\"/api/status\">/api/status</a>, \
         <a href=\"/api/openapi.json\">/api/openapi.json</a>, WebSocket <code>/api/ws</code>.</p>\
         </body></html>"
    ))
    .into_response()
}

async fn serve_file(app: &AppState, req: Request) -> Response {
    match ServeDir::new(&app.dashboard_dir).oneshot(req).await {
        Ok(r) if r.status() != StatusCode::NOT_FOUND => r.into_response(),
        _ => ApiError::new(ErrorCode::NotFound, "no such file in the dashboard").into_response(),
    }
}

/// Everything no route matched.
pub async fn fallback(State(app): State<Arc<AppState>>, uri: Uri, req: Request) -> Response {
    if uri.path() == "/api" || uri.path().starts_with("/api/") || !built(&app) {
        return ApiError::new(ErrorCode::NotFound, format!("no route {}", uri.path()))
            .into_response();
    }
    serve_file(&app, req).await
}
