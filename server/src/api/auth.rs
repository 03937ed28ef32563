//! Operator access: every write needs the operator token (`Authorization: Bearer …`); reads are
//! open. The extractor also names the client for the audit trail.

use std::net::SocketAddr;
use std::sync::Arc;

use axum::extract::{ConnectInfo, FromRequestParts};
use axum::http::header::AUTHORIZATION;
use axum::http::request::Parts;
use protocol::EventKind;
use protocol::api::{ErrorBody, ErrorCode};

use super::AppState;
use super::auth_guard::Verdict;
use super::error::ApiError;

/// The client's address, when the server runs with connection info.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Peer(pub Option<SocketAddr>);

impl Peer {
    fn of(parts: &Parts) -> Self {
        Self(
            parts
                .extensions
                .get::<ConnectInfo<SocketAddr>>()
                .map(|ConnectInfo(a)| *a),
        )
    }

    /// `channel addr`, or `channel` alone without an address: the `who` of events.
    #[must_use]
    pub fn who(&self, channel: &str) -> String {
        match self.0 {
            Some(addr) => format!("{channel} {addr}"),
            None => channel.to_owned(),
        }
    }
}

impl FromRequestParts<Arc<AppState>> for Peer {
    type Rejection = ApiError;

    async fn from_request_parts(
        parts: &mut Parts,
        _state: &Arc<AppState>,
    ) -> Result<Self, Self::Rejection> {
        Ok(Self::of(parts))
    }
}

/// The token of an `Authorization: Bearer <token>` value: the scheme is case-insensitive and
/// may be followed by several spaces (RFC 9110 §11.1, §11.4; RFC 6750 §2.1).
fn bearer_token(value: &str) -> Option<&str> {
    let (scheme, token) = value.split_once(' ')?;
    scheme
        .eq_ignore_ascii_case("bearer")
        .then(|| token.trim_start_matches(' '))
}

/// A request that carried the operator token; holds who sent it (`rest 127.0.0.1:51234`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Operator(pub String);

impl FromRequestParts<Arc<AppState>> for Operator {
    type Rejection = ApiError;

    async fn from_request_parts(
        parts: &mut Parts,
        state: &Arc<AppState>,
    ) -> Result<Self, Self::Rejection> {
        let token = parts
            .headers
            .get(AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(bearer_token);
        let peer = Peer::of(parts);
        let ip = peer.0.map(|a| a.ip());
        let now = std::time::Instant::now();
        if let (Some(ip), Some(_)) = (ip, token)
            && let Verdict::LockedOut(wait) = state.auth_guard.verdict(ip, now)
        {
            // Whole seconds, rounded up (Retry-After has no fractions).
            let seconds = wait.as_secs() + u64::from(wait.subsec_nanos() > 0);
            return Err(ApiError(ErrorBody {
                retry_after_s: Some(seconds.max(1)),
                ..ErrorBody::new(
                    ErrorCode::TooManyAttempts,
                    format!(
                        "too many wrong operator tokens from {ip}: try again in {} s; nothing \
                         was changed",
                        seconds.max(1)
                    ),
                )
            }));
        }
        match token {
            Some(t) if state.hub.is_operator_token(t.trim()) => {
                if let Some(ip) = ip {
                    state.auth_guard.succeeded(ip);
                }
                Ok(Self(peer.who("rest")))
            }
            Some(_) => {
                if let Some(ip) = ip
                    && let Some(backoff) =
                        state
                            .auth_guard
                            .failed(ip, now, state.limits.rest_auth_backoff_after)
                {
                    state.hub.emit_now(
                        &peer.who("rest"),
                        EventKind::Warning {
                            message: format!(
                                "{} wrong operator tokens in a row from {ip}: refused for {} s",
                                state.limits.rest_auth_backoff_after,
                                backoff.as_secs()
                            ),
                        },
                    );
                }
                Err(ApiError::new(
                    ErrorCode::Unauthorized,
                    "wrong operator token; nothing was changed",
                ))
            }
            None => Err(ApiError::new(
                ErrorCode::Unauthorized,
                "writes need the operator token as `Authorization: Bearer <token>`; nothing was changed",
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::bearer_token;

    #[test]
    fn the_bearer_scheme_is_read_whatever_its_case_and_other_schemes_carry_no_token() {
        for value in ["Bearer abc", "bearer abc", "BEARER  abc"] {
            assert_eq!(bearer_token(value), Some("abc"), "{value}");
        }
        for value in ["Basic abc", "Bearerabc", "Bearer", ""] {
            assert_eq!(bearer_token(value), None, "{value}");
        }
    }
}
