//! `/`: the web dashboard (the `ui` crate), built by `cargo xtask dashboard` and embedded in the
//! binary (`server/build.rs`),
//! served gzip-compressed to browsers that accept it; or, when configured, the files of a folder
//! (for dashboard development). Without either, `/` says how to get it — the API works anyway.
//! Unknown `/api` paths get the JSON 404.

use std::path::PathBuf;
use std::sync::Arc;

use axum::Router;
use axum::extract::{Request, State};
use axum::http::{HeaderMap, HeaderValue, Method, StatusCode, Uri, header};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use protocol::api::ErrorCode;
use tower::ServiceExt;
use tower_http::services::ServeDir;

use super::AppState;
use super::error::ApiError;

/// Where the dashboard's files come from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DashboardSource {
    /// The build embedded in this binary (the default).
    Embedded,
    /// A folder with `index.html`, `ui.js`, `ui_bg.wasm` (and optionally `.gz` siblings).
    Dir(PathBuf),
}

/// One embedded file: URL path, content type, bytes, gzip bytes.
type Asset = (&'static str, &'static str, &'static [u8], &'static [u8]);

#[cfg(beeline_dashboard)]
macro_rules! asset {
    ($name:literal, $content_type:literal) => {
        (
            concat!("/", $name),
            $content_type,
            include_bytes!(concat!(env!("BEELINE_DASHBOARD_FILES"), "/", $name)),
            include_bytes!(concat!(env!("BEELINE_DASHBOARD_FILES"), "/", $name, ".gz")),
        )
    };
}

/// The embedded dashboard (empty when the build skipped it).
#[cfg(beeline_dashboard)]
const ASSETS: &[Asset] = &[
    asset!("index.html", "text/html; charset=utf-8"),
    asset!("ui.js", "text/javascript; charset=utf-8"),
    asset!("ui_bg.wasm", "application/wasm"),
];
#[cfg(not(beeline_dashboard))]
const ASSETS: &[Asset] = &[];

/// True when this binary carries the dashboard.
#[must_use]
pub fn embedded() -> bool {
    !ASSETS.is_empty()
}

/// The dashboard's own route (`/`).
pub fn routes() -> Router<Arc<AppState>> {
    Router::new().route("/", get(index))
}

fn dir_with_index(app: &AppState) -> Option<&PathBuf> {
    match &app.dashboard {
        DashboardSource::Dir(d) if d.join("index.html").is_file() => Some(d),
        _ => None,
    }
}

/// Whether `Accept-Encoding` accepts gzip (RFC 9110 §12.5.3): an explicit `gzip` entry decides
/// by its weight, else a `*` entry by its; coding names and `q` are case-insensitive, and a
/// weight of 0 (`q=0`, `q=0.0`, `q=0.000`) refuses.
fn accepts_gzip(headers: &HeaderMap) -> bool {
    let mut gzip = None;
    let mut any = None;
    for entry in headers
        .get_all(header::ACCEPT_ENCODING)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
    {
        let mut parts = entry.split(';');
        let name = parts.next().unwrap_or("").trim();
        let weight = parts
            .filter_map(|p| p.split_once('='))
            .find(|(k, _)| k.trim().eq_ignore_ascii_case("q"))
            .map_or(1.0, |(_, q)| q.trim().parse::<f32>().unwrap_or(0.0));
        if name.eq_ignore_ascii_case("gzip") {
            gzip = Some(weight);
        } else if name == "*" {
            any = Some(weight);
        }
    }
    gzip.or(any).is_some_and(|w| w > 0.0)
}

/// The dashboard file a URL path names (`/` is the page).
fn file_path(path: &str) -> &str {
    if path == "/" { "/index.html" } else { path }
}

fn embedded_response(path: &str, headers: &HeaderMap) -> Option<Response> {
    let path = file_path(path);
    let (_, content_type, raw, gz) = ASSETS.iter().find(|a| a.0 == path)?;
    let gzip = accepts_gzip(headers);
    let mut r = if gzip { gz.to_vec() } else { raw.to_vec() }.into_response();
    let h = r.headers_mut();
    h.insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    h.insert(header::VARY, HeaderValue::from_static("accept-encoding"));
    if gzip {
        h.insert(header::CONTENT_ENCODING, HeaderValue::from_static("gzip"));
    }
    Some(r)
}

async fn from_dir(dir: &PathBuf, req: Request) -> Response {
    match ServeDir::new(dir).precompressed_gzip().oneshot(req).await {
        Ok(r) if r.status() != StatusCode::NOT_FOUND => r.into_response(),
        _ => ApiError::new(ErrorCode::NotFound, "no such file in the dashboard").into_response(),
    }
}

fn not_built(app: &AppState) -> Response {
    let why = match &app.dashboard {
        DashboardSource::Dir(d) => format!(
            "the configured folder <code>{}</code> has no <code>index.html</code>",
            d.display()
        ),
        DashboardSource::Embedded => "this binary was built without it".to_owned(),
    };
    Html(format!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>Beeline</title></head><body>\
         <h1>Beeline ground station</h1>\
         <p>The web dashboard is not available: {why}. Run the station with \
         <code>cargo xtask serve</code> (it builds the dashboard and embeds it), or point \
         <code>[server] dashboard_dir</code> at a built dashboard (<code>cargo xtask dashboard</code> \
         makes one in <code>target/dashboard-dist</code>), then reload.</p>\
         <p>The API works regardless: <a href=\"/api/status\">/api/status</a>, \
         <a href=\"/api/openapi.json\">/api/openapi.json</a>, WebSocket <code>/api/ws</code>.</p>\
         </body></html>"
    ))
    .into_response()
}

async fn index(State(app): State<Arc<AppState>>, req: Request) -> Response {
    serve(&app, req).await.unwrap_or_else(|| not_built(&app))
}

/// Whether the dashboard serves a file at `path`.
fn has_file(app: &AppState, path: &str) -> bool {
    let path = file_path(path);
    if let Some(dir) = dir_with_index(app) {
        let relative = path.trim_start_matches('/');
        return !relative.split('/').any(|part| part == "..") && dir.join(relative).is_file();
    }
    app.dashboard == DashboardSource::Embedded && ASSETS.iter().any(|a| a.0 == path)
}

async fn serve(app: &AppState, req: Request) -> Option<Response> {
    if let Some(dir) = dir_with_index(app) {
        return Some(from_dir(dir, req).await);
    }
    if app.dashboard == DashboardSource::Embedded {
        return embedded_response(req.uri().path(), req.headers());
    }
    None
}

/// Everything no route matched.
pub async fn fallback(State(app): State<Arc<AppState>>, uri: Uri, req: Request) -> Response {
    let not_found =
        || ApiError::new(ErrorCode::NotFound, format!("no route {}", uri.path())).into_response();
    if uri.path() == "/api" || uri.path().starts_with("/api/") {
        return not_found();
    }
    let method = req.method().clone();
    if method != Method::GET && method != Method::HEAD {
        // The dashboard's files are read, never written: 405 where a file is, 404 elsewhere.
        if !has_file(&app, uri.path()) {
            return not_found();
        }
        let mut refused = ApiError::new(
            ErrorCode::MethodNotAllowed,
            format!(
                "{} does not accept {method}: the dashboard's files are read with GET",
                uri.path()
            ),
        )
        .into_response();
        refused
            .headers_mut()
            .insert(header::ALLOW, HeaderValue::from_static("GET, HEAD"));
        return refused;
    }
    serve(&app, req).await.unwrap_or_else(not_found)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gzip_is_used_only_when_accepted() {
        let mut h = HeaderMap::new();
        assert!(!accepts_gzip(&h));
        h.insert(
            header::ACCEPT_ENCODING,
            HeaderValue::from_static("br, gzip;q=0.8"),
        );
        assert!(accepts_gzip(&h));
        h.insert(
            header::ACCEPT_ENCODING,
            HeaderValue::from_static("gzip;q=0, br"),
        );
        assert!(!accepts_gzip(&h));
        for (accepted, value) in [
            (false, "GZIP;Q=0.0"),
            (false, "gzip;q=0.000, *"),
            (true, "*"),
            (false, "*;q=0"),
            (true, "Gzip"),
            (true, "br;q=1, gzip;q=0.001"),
        ] {
            h.insert(header::ACCEPT_ENCODING, HeaderValue::from_static(value));
            assert_eq!(accepts_gzip(&h), accepted, "{value}");
        }
    }
}
