//! `GET /api/ws`: hello, telemetry decimated to the client's rate (binary frames or JSON),
//! events, and commands with replies correlated by id (DESIGN §5).
//!
//! Each connection is one task that selects over the client's messages, the event stream and
//! the telemetry stream. Telemetry is a broadcast ring: a client that falls behind skips
//! batches and is told how many samples it missed (`skipped` in the next frame); it never slows
//! the loop or another client. Events have their own, much deeper ring.

use std::sync::Arc;

use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Query, State};
use axum::response::{IntoResponse, Response};
use futures_util::{SinkExt, StreamExt};
use protocol::api::{ErrorBody, ErrorCode, MocapBlock};
use protocol::telemetry::encode_frame;
use protocol::ws::{DEFAULT_TELEMETRY_RATE_HZ, MAX_TELEMETRY_RATE_HZ, TelemetrySubscription};
use protocol::{ClientMessage, ClientRequest, PROTOCOL_VERSION, ServerMessage, TelemetryFormat};
use serde::Deserialize;
use tokio::sync::broadcast::error::RecvError;

use super::AppState;
use super::auth::Peer;
use super::error::ApiError;
use crate::hub::Hub;

/// Largest client message accepted, bytes.
const MAX_CLIENT_MESSAGE_BYTES: usize = 64 * 1024;
/// Ticks per flight second (the loop's 2 kHz).
const TICKS_PER_S: f64 = 2000.0;

/// Optional query of `GET /api/ws`: the initial telemetry subscription.
#[derive(Debug, Clone, Copy, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WsQuery {
    /// Samples per second (default 50).
    rate_hz: Option<f64>,
    /// `binary` (default) or `json`.
    format: Option<TelemetryFormat>,
}

fn bad(message: impl Into<String>) -> ErrorBody {
    ErrorBody::new(ErrorCode::BadRequest, message)
}

fn checked_rate(rate_hz: f64) -> Result<f64, ErrorBody> {
    if rate_hz.is_finite() && (0.0..=MAX_TELEMETRY_RATE_HZ).contains(&rate_hz) {
        Ok(rate_hz)
    } else {
        Err(ErrorBody {
            details: vec![controller::params::ParamError {
                min: Some(0.0),
                max: Some(MAX_TELEMETRY_RATE_HZ),
                ..controller::params::ParamError::new("rate_hz", rate_hz, "out of range")
            }],
            ..ErrorBody::new(ErrorCode::Invalid, "rate_hz must be in [0, 2000]")
        })
    }
}

/// The upgrade handler.
///
/// # Errors
/// 400 for a request that is not an upgrade or has a bad query, 422 for a bad rate.
pub async fn upgrade(
    State(app): State<Arc<AppState>>,
    peer: Peer,
    query: Result<Query<WsQuery>, axum::extract::rejection::QueryRejection>,
    ws: Result<WebSocketUpgrade, axum::extract::ws::rejection::WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    let ws =
        ws.map_err(|e| ApiError(bad(format!("GET /api/ws needs a WebSocket upgrade: {e}"))))?;
    let Query(q) = query.map_err(|e| ApiError(bad(format!("bad query: {}", e.body_text()))))?;
    let rate_hz = checked_rate(q.rate_hz.unwrap_or(DEFAULT_TELEMETRY_RATE_HZ))?;
    let subscription = TelemetrySubscription {
        rate_hz,
        format: q.format.unwrap_or_default(),
    };
    let hub = Arc::clone(&app.hub);
    Ok(ws
        .max_message_size(MAX_CLIENT_MESSAGE_BYTES)
        .on_upgrade(move |socket| async move {
            Box::pin(Connection::new(hub, peer, subscription).run(socket)).await;
        })
        .into_response())
}

/// One connection's state.
struct Connection {
    hub: Arc<Hub>,
    who: String,
    operator: bool,
    subscription: TelemetrySubscription,
    /// Next tick to send (decimation by tick index, so every client sees the same ticks).
    next_tick: u64,
    /// Last tick received from the hub, to count gaps.
    last_seen: Option<u64>,
    skipped: u64,
    frame: Vec<u8>,
    picked: Vec<protocol::TelemetrySample>,
    _guard: crate::hub::ClientGuard,
}

type Sink = futures_util::stream::SplitSink<WebSocket, Message>;

impl Connection {
    fn new(hub: Arc<Hub>, peer: Peer, subscription: TelemetrySubscription) -> Self {
        let (n, guard) = hub.client_connected();
        Self {
            hub,
            who: peer.who(&format!("ws#{n}")),
            operator: false,
            subscription,
            next_tick: 0,
            last_seen: None,
            skipped: 0,
            frame: Vec::new(),
            picked: Vec::new(),
            _guard: guard,
        }
    }

    async fn run(mut self, socket: WebSocket) {
        let (mut tx, mut rx) = socket.split();
        let mut events = self.hub.subscribe_events();
        let mut telemetry = self.hub.subscribe_telemetry();
        tracing::info!(who = %self.who, "WebSocket client connected");
        if send_json(&mut tx, &self.hello()).await.is_err() {
            return;
        }
        loop {
            tokio::select! {
                biased;
                incoming = rx.next() => match incoming {
                    Some(Ok(Message::Text(text))) => {
                        let reply = self.handle(text.as_str()).await;
                        if send_json(&mut tx, &reply).await.is_err() { break; }
                    }
                    Some(Ok(Message::Binary(_))) => {
                        let reply = ServerMessage::Reply {
                            id: None, ok: false, result: None,
                            error: Some(bad("binary client messages are not accepted; send JSON text")),
                        };
                        if send_json(&mut tx, &reply).await.is_err() { break; }
                    }
                    Some(Ok(Message::Close(_)) | Err(_)) | None => break,
                    Some(Ok(_)) => {} // ping/pong: answered by the library
                },
                event = events.recv() => match event {
                    Ok(event) => {
                        let m = ServerMessage::Event { event: (*event).clone() };
                        if send_json(&mut tx, &m).await.is_err() { break; }
                    }
                    Err(RecvError::Lagged(n)) => {
                        tracing::warn!(who = %self.who, missed = n, "client missed events");
                    }
                    Err(RecvError::Closed) => break,
                },
                batch = telemetry.recv() => match batch {
                    Ok(batch) => {
                        if self.send_telemetry(&mut tx, &batch).await.is_err() { break; }
                    }
                    Err(RecvError::Lagged(_)) => {} // counted from the tick gap on the next batch
                    Err(RecvError::Closed) => break,
                },
            }
        }
        tracing::info!(who = %self.who, "WebSocket client disconnected");
    }

    fn period_ticks(&self) -> Option<u64> {
        (self.subscription.rate_hz > 0.0).then(|| {
            #[expect(
                clippy::cast_possible_truncation,
                clippy::cast_sign_loss,
                reason = "a small positive tick count"
            )]
            let p = (TICKS_PER_S / self.subscription.rate_hz).round() as u64;
            p.max(1)
        })
    }

    async fn send_telemetry(
        &mut self,
        tx: &mut Sink,
        batch: &[protocol::TelemetrySample],
    ) -> Result<(), axum::Error> {
        let (Some(first), Some(last)) = (batch.first(), batch.last()) else {
            return Ok(());
        };
        let Some(period) = self.period_ticks() else {
            self.last_seen = Some(last.tick);
            return Ok(());
        };
        if let Some(seen) = self.last_seen
            && first.tick > seen + 1
        {
            // Ticks this client never received (it lagged behind the ring): the ones of them
            // its rate would have sent.
            let missing_from = self.next_tick.max(seen + 1);
            if first.tick > missing_from {
                self.skipped += (first.tick - missing_from).div_ceil(period);
                self.next_tick = first.tick;
            }
        }
        self.last_seen = Some(last.tick);
        self.picked.clear();
        for s in batch {
            if s.tick >= self.next_tick {
                self.picked.push(*s);
                self.next_tick = s.tick + period;
            }
        }
        if self.picked.is_empty() {
            return Ok(());
        }
        let skipped = std::mem::take(&mut self.skipped);
        match self.subscription.format {
            TelemetryFormat::Binary => {
                encode_frame(&self.picked, skipped, &mut self.frame);
                tx.send(Message::Binary(self.frame.clone().into())).await
            }
            TelemetryFormat::Json => {
                let m = ServerMessage::Telemetry {
                    skipped,
                    samples: self.picked.clone(),
                };
                send_json(tx, &m).await
            }
        }
    }

    fn hello(&self) -> ServerMessage {
        ServerMessage::Hello {
            protocol_version: PROTOCOL_VERSION,
            server: format!("beeline {}", env!("CARGO_PKG_VERSION")),
            client: self.who.clone(),
            schema: self.hub.schema(),
            params: self.hub.params(),
            status: Box::new(self.hub.status()),
            trajectory: self.hub.trajectory(),
            telemetry: self.subscription,
            operator: self.operator,
        }
    }

    async fn handle(&mut self, text: &str) -> ServerMessage {
        let (id, result) = match ClientMessage::parse(text) {
            Ok(m) => (m.id, self.execute(m.request).await),
            Err((id, e)) => (id, Err(e)),
        };
        match result {
            Ok(value) => ServerMessage::Reply {
                id,
                ok: true,
                result: Some(value),
                error: None,
            },
            Err(e) => ServerMessage::Reply {
                id,
                ok: false,
                result: None,
                error: Some(e),
            },
        }
    }

    fn require_operator(&self) -> Result<(), ErrorBody> {
        if self.operator {
            Ok(())
        } else {
            Err(ErrorBody::new(
                ErrorCode::Unauthorized,
                "writes need the operator token: send {\"type\": \"auth\", \"token\": …} first; nothing was changed",
            ))
        }
    }

    async fn execute(&mut self, request: ClientRequest) -> Result<serde_json::Value, ErrorBody> {
        let hub = Arc::clone(&self.hub);
        match request {
            ClientRequest::Auth { token } => {
                if hub.is_operator_token(&token) {
                    self.operator = true;
                    Ok(serde_json::json!({"operator": true}))
                } else {
                    self.operator = false;
                    Err(ErrorBody::new(
                        ErrorCode::Unauthorized,
                        "wrong operator token",
                    ))
                }
            }
            ClientRequest::Subscribe { rate_hz, format } => {
                if let Some(r) = rate_hz {
                    self.subscription.rate_hz = checked_rate(r)?;
                }
                if let Some(f) = format {
                    self.subscription.format = f;
                }
                Ok(to_json(&self.subscription))
            }
            ClientRequest::GetStatus {} => Ok(to_json(&hub.status())),
            ClientRequest::Command { command } => {
                self.require_operator()?;
                Ok(to_json(&hub.flight_command(command, &self.who).await?))
            }
            ClientRequest::SetParams { params } => {
                self.require_operator()?;
                Ok(to_json(&hub.patch_params(params, &self.who).await?))
            }
            ClientRequest::SetTrajectory { trajectory } => {
                self.require_operator()?;
                Ok(to_json(&hub.set_trajectory(trajectory, &self.who).await?))
            }
            ClientRequest::SetMode { mode } => {
                self.require_operator()?;
                Ok(to_json(&hub.set_mode(mode, &self.who).await?))
            }
            ClientRequest::SetMocapBlocked { blocked } => {
                self.require_operator()?;
                Ok(to_json(
                    &hub.set_mocap_blocked(MocapBlock { blocked }, &self.who)
                        .await?,
                ))
            }
        }
    }
}

fn to_json<T: serde::Serialize>(v: &T) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

async fn send_json(tx: &mut Sink, m: &ServerMessage) -> Result<(), axum::Error> {
    let text = serde_json::to_string(m).unwrap_or_default();
    tx.send(Message::Text(text.into())).await
}
