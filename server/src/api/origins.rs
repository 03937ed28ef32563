//! Which names and origins the station answers, against DNS rebinding and hostile pages: a
//! request whose `Host` is a DNS name the station does not serve is refused (a rebinding page
//! reaches the station under its own name), and a WebSocket upgrade to `/api/ws` from a
//! browser page of another origin (its `Origin` header) is refused, so that a page open in the
//! operator's browser cannot read the flight. IP literals and `localhost` are always served;
//! other names and origins come from `[server] allowed_hosts` and `allowed_origins`. Clients
//! that send no `Host` or no `Origin` (scripts, not browsers) are not affected.

use axum::extract::{Request, State};
use axum::http::HeaderMap;
use axum::http::header::{HOST, ORIGIN};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use protocol::api::ErrorCode;
use std::sync::Arc;

use super::AppState;
use super::error::ApiError;

/// The names and origins served besides IP literals, `localhost` and the station's own origin.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct AllowedOrigins {
    /// DNS names (`Host`, without the port) the station answers to, lower case.
    pub hosts: Vec<String>,
    /// Origins (`scheme://host[:port]`) that may open `/api/ws` from a browser, lower case.
    pub origins: Vec<String>,
    /// Origins whose pages may open `/foxglove` besides those (Foxglove's web app), lower case.
    pub foxglove_origins: Vec<String>,
}

/// The host part of a `Host` value (`name:port`, `[v6]:port`, `v4`), lower case.
fn host_part(authority: &str) -> String {
    let a = authority.trim();
    let host = if let Some(rest) = a.strip_prefix('[') {
        rest.split(']').next().unwrap_or_default()
    } else {
        a.rsplit_once(':').map_or(a, |(h, port)| {
            if port.chars().all(|c| c.is_ascii_digit()) {
                h
            } else {
                a
            }
        })
    };
    host.to_ascii_lowercase()
}

impl AllowedOrigins {
    /// True when a request with `Host: authority` is one this station serves.
    #[must_use]
    pub fn serves_host(&self, authority: &str) -> bool {
        let host = host_part(authority);
        host.parse::<std::net::IpAddr>().is_ok()
            || host == "localhost"
            || host.ends_with(".localhost")
            || self.hosts.contains(&host)
    }

    /// True when a WebSocket upgrade with `Origin: origin` to a station reached as
    /// `Host: authority` may proceed: the station's own origin, or an allowed one.
    #[must_use]
    pub fn accepts_origin(&self, origin: &str, authority: Option<&str>) -> bool {
        let origin = origin.trim().to_ascii_lowercase();
        let own = origin
            .split_once("://")
            .map(|(_, rest)| rest.trim_end_matches('/'))
            .zip(authority)
            .is_some_and(|(o, a)| o == a.trim().to_ascii_lowercase());
        own || self.origins.contains(&origin)
    }
}

fn forbidden(message: String) -> Response {
    ApiError::new(ErrorCode::Forbidden, message).into_response()
}

/// The `Host` check, for every request.
pub(crate) async fn check_host(
    State(app): State<Arc<AppState>>,
    request: Request,
    next: Next,
) -> Response {
    if let Some(host) = request.headers().get(HOST).and_then(|v| v.to_str().ok())
        && !app.origins.serves_host(host)
    {
        return forbidden(format!(
            "this station does not serve the name {host:?} (IP addresses and localhost only, \
             and server.allowed_hosts)"
        ));
    }
    next.run(request).await
}

/// The `Origin` check of a WebSocket upgrade.
///
/// # Errors
/// 403 naming the origin.
pub(crate) fn check_origin(app: &AppState, headers: &HeaderMap) -> Result<(), ApiError> {
    check_origin_also(app, headers, &[])
}

/// The `Origin` check of a WebSocket upgrade to `/foxglove`: also the pages of
/// `[server] foxglove_origins` (Foxglove's web app by default).
///
/// # Errors
/// 403 naming the origin.
pub(crate) fn check_foxglove_origin(app: &AppState, headers: &HeaderMap) -> Result<(), ApiError> {
    check_origin_also(app, headers, &app.origins.foxglove_origins)
}

fn check_origin_also(app: &AppState, headers: &HeaderMap, also: &[String]) -> Result<(), ApiError> {
    let Some(origin) = headers.get(ORIGIN).and_then(|v| v.to_str().ok()) else {
        return Ok(());
    };
    let host = headers.get(HOST).and_then(|v| v.to_str().ok());
    if app.origins.accepts_origin(origin, host)
        || also.contains(&origin.trim().trim_end_matches('/').to_ascii_lowercase())
    {
        Ok(())
    } else {
        Err(ApiError::new(
            ErrorCode::Forbidden,
            format!(
                "a page of {origin} may not open this station's WebSocket (its own origin only, \
                 and server.allowed_origins)"
            ),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ip_literals_and_localhost_are_served_and_other_names_only_when_allowed() {
        let none = AllowedOrigins::default();
        for host in [
            "127.0.0.1:8080",
            "10.0.0.5",
            "[::1]:8080",
            "localhost:8080",
            "LOCALHOST",
        ] {
            assert!(none.serves_host(host), "{host}");
        }
        for host in [
            "evil.example",
            "evil.example:8080",
            "127.0.0.1.evil.example",
        ] {
            assert!(!none.serves_host(host), "{host}");
        }
        let lab = AllowedOrigins {
            hosts: vec!["station.lab".to_owned()],
            ..AllowedOrigins::default()
        };
        assert!(lab.serves_host("Station.Lab:8080"));
    }

    #[test]
    fn the_own_origin_and_allowed_ones_may_open_the_websocket() {
        let o = AllowedOrigins {
            origins: vec!["http://dev.lab:5173".to_owned()],
            ..AllowedOrigins::default()
        };
        assert!(o.accepts_origin("http://127.0.0.1:8080", Some("127.0.0.1:8080")));
        assert!(o.accepts_origin("http://dev.lab:5173", Some("127.0.0.1:8080")));
        assert!(!o.accepts_origin("http://evil.example", Some("127.0.0.1:8080")));
        assert!(!o.accepts_origin("http://127.0.0.1:9999", Some("127.0.0.1:8080")));
        assert!(!o.accepts_origin("null", Some("127.0.0.1:8080")));
    }
}
