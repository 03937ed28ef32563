//! Operator access: every write needs the operator token (`Authorization: Bearer …`); reads are
//! open. The extractor also names the client for the audit trail.

use std::net::SocketAddr;
use std::sync::Arc;

use axum::extract::{ConnectInfo, FromRequestParts};
use axum::http::header::AUTHORIZATION;
use axum::http::request::Parts;
use protocol::api::ErrorCode;

use super::AppState;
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
            .and_then(|v| v.strip_prefix("Bearer "));
        match token {
            Some(t) if state.hub.is_operator_token(t.trim()) => {
                Ok(Self(Peer::of(parts).who("rest")))
            }
            Some(_) => Err(ApiError::new(
                ErrorCode::Unauthorized,
                "wrong operator token; nothing was changed",
            )),
            None => Err(ApiError::new(
                ErrorCode::Unauthorized,
                "writes need the operator token as `Authorization: Bearer <token>`; nothing was changed",
            )),
        }
    }
}
