//! `GET /api/ws`: hello, telemetry decimated to the client's rate (binary frames or JSON),
//! events, and commands with replies correlated by id (DESIGN §5). With `?replay=NAME` (and on
//! every connection of `beeline replay FILE`) the same protocol plays a recording instead
//! ([`replay`], `protocol::replay`).
//!
//! Each connection is three tasks, so that nothing the client does or fails to do on one side
//! holds up the other:
//! * the **reader** reads the client's messages and answers what needs no loop (auth,
//!   subscribe, status) itself; a `kill` reaches the loop's kill counter the moment it is read,
//!   without a lock or an await, however far behind the client's telemetry is;
//! * the **executor** carries the other writes to the hub one after another;
//! * the **writer** owns the socket's sending half: replies first, then events, then telemetry,
//!   each write with a time-out (a client that takes nothing for [`WRITE_TIMEOUT`] is
//!   disconnected). Telemetry comes from a bounded broadcast ring that drops the oldest for a
//!   client that falls behind; the client is told how many samples it missed (`skipped` in the
//!   next frame), and it never slows the loop or another client. Events have their own, much
//!   deeper ring.

use std::sync::Arc;
use std::time::Duration;

use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Query, State};
use axum::response::{IntoResponse, Response};
use futures_util::StreamExt;
use protocol::api::{ErrorBody, ErrorCode};
use protocol::ws::{DEFAULT_TELEMETRY_RATE_HZ, MAX_TELEMETRY_RATE_HZ, TelemetrySubscription};
use protocol::{ClientRequest, PROTOCOL_VERSION, ServerMessage, TelemetryFormat};
use serde::Deserialize;
use tokio::sync::{mpsc, oneshot, watch};

mod reader;
mod replay;
mod writer;

use reader::{Reader, execute_all};
use writer::{Sink, Writer, send, send_json};

use super::AppState;
use super::auth::Peer;
use super::error::ApiError;
use super::limits::ConnectionLimits;
use crate::hub::Hub;

/// A client that accepts nothing for this long is disconnected.
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(10);
/// Replies waiting for the writer (a client that sends this many requests without reading the
/// replies is disconnected).
const REPLY_QUEUE: usize = 64;
/// Writes waiting for the executor on one connection.
const REQUEST_QUEUE: usize = 32;
/// Largest message the server sends, bytes: the default limit of Python's `websockets` (2²⁰),
/// so that a script with the library's defaults takes every message, the late joiner's
/// history included.
pub const MAX_SERVER_MESSAGE_BYTES: usize = 1 << 20;
/// Most samples in one telemetry frame (740 kB in binary; a JSON frame holds fewer, to stay
/// within [`MAX_SERVER_MESSAGE_BYTES`]).
const FRAME_SAMPLES: usize = 2048;
/// Largest client message accepted, bytes.
const MAX_CLIENT_MESSAGE_BYTES: usize = 64 * 1024;
/// How long a connection closed for a broken limit waits for its close frame to go out.
pub(crate) const CLOSE_GRACE: Duration = Duration::from_millis(500);

/// The receiving half of a connection.
type Stream = futures_util::stream::SplitStream<WebSocket>;

/// Closes a connection with `frame` (RFC 6455 §7.1.2): the writer `writer` sends it after the
/// replies already queued, then the client's own close is awaited on `stream`, so that the
/// socket is not dropped with the client's unread messages in it (a reset that would lose the
/// frame); all within [`CLOSE_GRACE`].
async fn close_with<T>(
    frame: CloseFrame,
    close: oneshot::Sender<CloseFrame>,
    writer: &mut tokio::task::JoinHandle<T>,
    mut stream: Stream,
) {
    let _ = close.send(frame);
    let _ = tokio::time::timeout(CLOSE_GRACE, async {
        let _ = writer.await;
        while let Some(Ok(m)) = stream.next().await {
            if matches!(m, Message::Close(_)) {
                break;
            }
        }
    })
    .await;
}

/// The reader's ends of a connection's channels: the subscription it changes, the replies it
/// queues and the writes it hands on.
type ReaderChannels = (
    watch::Sender<TelemetrySubscription>,
    mpsc::Sender<ServerMessage>,
    mpsc::Sender<(Option<u64>, ClientRequest)>,
);
/// Ticks per flight second (the loop's 2 kHz).
const TICKS_PER_S: f64 = 2000.0;

/// Optional query of `GET /api/ws`: the initial telemetry subscription.
#[derive(Debug, Clone, Default, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct WsQuery {
    /// Telemetry samples per second (default 50).
    #[param(minimum = 0, maximum = 2000)]
    rate_hz: Option<f64>,
    /// `binary` (default) or `json`.
    format: Option<TelemetryFormat>,
    /// Send the flight so far first — every 20th tick of the last 60 s, at most at `rate_hz` —
    /// so that a client joining mid-flight has full plots at once (default `true`).
    history: Option<bool>,
    /// Replay this recording (a name from `GET /api/recordings`) instead of the live flight;
    /// flight commands are refused on the connection.
    replay: Option<String>,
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

/// WebSocket upgrade: hello, telemetry (binary or JSON, `?rate_hz=…&format=binary|json`), events, commands with ids
///
/// `GET /api/ws`: the station speaks first (the hello), telemetry follows at the chosen rate;
/// writes need the operator token (`auth`). The messages are `protocol::ws`'s.
#[utoipa::path(get, path = "/api/ws",
    params(WsQuery, crate::api::upgrade_headers::WebSocketHeaders),
    responses(
        (status = 101, description = "Switching protocols"),
        (status = 400, description = "Not a WebSocket upgrade, or a bad query", body = ErrorBody),
        (status = 404, description = "No such recording to replay", body = ErrorBody),
        (status = 409, description = "The recording to replay is still being written", body = ErrorBody),
        (status = 422, description = "rate_hz out of range, or a recording that cannot be replayed (no index: recover it first)", body = ErrorBody),
        (status = 403, description = "A browser page of another origin (server.allowed_origins)", body = ErrorBody),
        (status = 503, description = "Too many replays open, or server.max_ws_clients connected", body = ErrorBody),
    ))]
pub(crate) async fn upgrade(
    State(app): State<Arc<AppState>>,
    peer: Peer,
    headers: axum::http::HeaderMap,
    query: Result<Query<WsQuery>, axum::extract::rejection::QueryRejection>,
    ws: Result<WebSocketUpgrade, axum::extract::ws::rejection::WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    let ws =
        ws.map_err(|e| ApiError(bad(format!("GET /api/ws needs a WebSocket upgrade: {e}"))))?;
    let Query(q) = query.map_err(|e| ApiError(bad(format!("bad query: {}", e.body_text()))))?;
    super::origins::check_origin(&app, &headers)?;
    app.admit_ws_client()?;
    let limits = app.limits;
    let rate_hz = checked_rate(q.rate_hz.unwrap_or(DEFAULT_TELEMETRY_RATE_HZ))?;
    let subscription = TelemetrySubscription {
        rate_hz,
        format: q.format.unwrap_or_default(),
    };
    let hub = Arc::clone(&app.hub);
    let history = q.history.unwrap_or(true);
    let replay = match replay::source(&app, q.replay.as_deref())? {
        Some((path, name)) => Some(replay::open(&hub, path, name).await?),
        None => None,
    };
    Ok(ws
        .max_message_size(MAX_CLIENT_MESSAGE_BYTES)
        .max_frame_size(MAX_CLIENT_MESSAGE_BYTES)
        .on_upgrade(move |socket| async move {
            match replay {
                None => {
                    Box::pin(run_connection(
                        hub,
                        peer,
                        (subscription, history),
                        limits,
                        socket,
                    ))
                    .await;
                }
                Some(replay) => {
                    Box::pin(replay::run_connection(
                        hub,
                        peer,
                        subscription,
                        (replay, limits),
                        socket,
                    ))
                    .await;
                }
            }
        })
        .into_response())
}

/// Runs one connection until either side closes.
async fn run_connection(
    hub: Arc<Hub>,
    peer: Peer,
    (subscription, with_history): (TelemetrySubscription, bool),
    limits: ConnectionLimits,
    socket: WebSocket,
) {
    let (n, guard) = hub.client_connected();
    let who = peer.who(&format!("ws#{n}"));
    let hub_for_lease = Arc::clone(&hub);
    let (sink, stream) = socket.split();
    // Subscribed before the hello is built: nothing happens between the two unseen.
    let events = hub.subscribe_events();
    let telemetry = hub.subscribe_telemetry();
    let hello = hello(&hub, &who, subscription);
    // The flight so far, taken after subscribing: what the queue also holds is sent once.
    let history = if with_history {
        hub.history()
    } else {
        Vec::new()
    };
    let (replies_tx, replies_rx) = mpsc::channel(REPLY_QUEUE);
    let (requests_tx, requests_rx) = mpsc::channel(REQUEST_QUEUE);
    let (subscription_tx, subscription_rx) = watch::channel(subscription);
    tracing::info!(who = %who, "WebSocket client connected");
    let mut writer = Writer::new(subscription_rx, &who);
    writer.links = hub.links().cloned();
    writer.ping_every = limits.ws_idle_timeout / 3;
    let (close_tx, close_rx) = oneshot::channel();
    let mut writer = tokio::spawn(writer.run(
        sink,
        (hello, history),
        (replies_rx, close_rx),
        events,
        telemetry,
    ));
    let executor = tokio::spawn(execute_all(
        Arc::clone(&hub),
        who.clone(),
        requests_rx,
        replies_tx.clone(),
    ));
    // Held until the connection ends: the writer must not see the replies end (when the
    // reader and the executor have gone) before it has sent a close frame.
    let replies_open = replies_tx.clone();
    let reader = Reader::new(
        hub,
        who.clone(),
        None,
        limits,
        (subscription_tx, replies_tx, requests_tx),
    );
    tokio::select! {
        (closing, stream) = reader.run(stream) => {
            // A client closed for breaking a limit gets the close frame with the reason.
            if let Some(frame) = closing {
                close_with(frame, close_tx, &mut writer, stream).await;
            }
        }
        _ = &mut writer => {}
    }
    writer.abort();
    drop(replies_open);
    // A connection that goes away gives control up.
    hub_for_lease.release_control(&who);
    // A write the executor was carrying is settled by the hub whether or not it is polled.
    executor.abort();
    drop(guard);
    tracing::info!(who = %who, "WebSocket client disconnected");
}

fn hello(hub: &Hub, who: &str, subscription: TelemetrySubscription) -> ServerMessage {
    ServerMessage::Hello {
        protocol_version: PROTOCOL_VERSION,
        server: format!("beeline {}", env!("CARGO_PKG_VERSION")),
        client: who.to_owned(),
        schema: hub.schema(),
        params: hub.params(),
        status: Box::new(hub.status()),
        trajectory: hub.trajectory(),
        vehicle: hub.vehicle(),
        telemetry: subscription,
        operator: false,
        recent_events: hub.recent_events(),
    }
}

fn reply(id: Option<u64>, result: Result<serde_json::Value, ErrorBody>) -> ServerMessage {
    let result = result.map_err(super::error::capped);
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

/// Pings every `every`, the first one `every` from now.
pub(crate) fn ping_interval(every: Duration) -> tokio::time::Interval {
    let mut pings = tokio::time::interval_at(tokio::time::Instant::now() + every, every);
    pings.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    pings
}

fn to_json<T: serde::Serialize>(v: &T) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}
