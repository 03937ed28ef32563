//! `GET /foxglove`: a live flight in Foxglove and Lichtblick, through the Foxglove WebSocket
//! protocol (`foxglove/ws-protocol`'s spec; subprotocol `foxglove.sdk.v1` or
//! `foxglove.websocket.v1`, whichever the client offers) on the station's own port.
//!
//! The server speaks first: `serverInfo`, then one `advertise` of the recorder's channels
//! ([`channels`]: the per-tick record, the measured and reference poses, the `world` → `body`
//! transform, the events, the 3D scene; CDR with `ros2msg` schemas, the topics and schemas a
//! recording has). The parameters capability (`params.rs`) serves the parameter registry.
//! A client `subscribe`s to channels (and `unsubscribe`s); each subscription gets the channel's
//! messages as binary frames (opcode 0x01, the subscription's id, the nanosecond time stamp —
//! the sample's wall clock at the source —, the CDR payload), decimated by tick to its own rate:
//! the URL's `rate_hz`, or the channel's default (record 100 Hz, poses and transform 200 Hz,
//! scene 10 Hz),
//! or the subscription's own `rateHz` (a Beeline extension other clients need not send). Bad
//! input — malformed JSON, an unknown op, an unknown channel, a reused subscription id, a
//! binary frame — is answered with a `status` error and changes nothing; the connection goes
//! on. Like the native WebSocket, telemetry comes from the hub's bounded broadcast: a slow
//! client skips (and is told in a `status` warning), never slowing the loop or another client.

pub mod channels;
mod params;
mod writer;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Query, State};
use axum::http::HeaderMap;
use axum::response::{IntoResponse, Response};
use futures_util::StreamExt;
use protocol::api::{ErrorBody, ErrorCode};
use protocol::ws::MAX_TELEMETRY_RATE_HZ;
use serde::Deserialize;
use tokio::sync::mpsc;

use super::AppState;
use super::auth::Peer;
use super::error::ApiError;
use crate::hub::Hub;
use channels::Source;
use writer::Writer;

/// The subprotocols served (the client's first offered one is spoken).
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];
/// Ticks per flight second.
const TICKS_PER_S: f64 = 2000.0;
/// Subscriptions one connection may hold.
const MAX_SUBSCRIPTIONS: usize = 64;
/// Largest client message accepted, bytes.
const MAX_CLIENT_MESSAGE_BYTES: usize = 64 * 1024;
/// Requests from the reader to the writer waiting at once.
const CONTROL_QUEUE: usize = 64;
/// A client that accepts nothing for this long is disconnected.
const WRITE_TIMEOUT: Duration = Duration::from_secs(10);
/// How long the answer to a client's Close, or a close to a client that reads nothing, may take.
const CLOSE_GRACE: Duration = crate::api::ws::CLOSE_GRACE;
/// Skipped telemetry is reported at most this often.
const SKIP_REPORT_EVERY: Duration = Duration::from_secs(1);
/// The `id` of the slow-client warning, so that each one replaces the one before.
const SLOW_CLIENT_STATUS_ID: &str = "beeline.slow_client";

/// Optional query of `GET /foxglove`.
#[derive(Debug, Clone, Default, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct FoxgloveQuery {
    /// Messages per second of every sample channel a subscription does not give its own rate
    /// (default: the record 100, the poses and the transform 200, the scene 10).
    #[param(exclusive_minimum = 0, maximum = 2000)]
    rate_hz: Option<f64>,
    /// The operator token: a connection that gives it may set parameters (`setParameters`).
    token: Option<String>,
}

fn bad(message: impl Into<String>) -> ApiError {
    ApiError(ErrorBody::new(ErrorCode::BadRequest, message))
}

/// The subprotocol to speak with a client that offered `headers`' `Sec-WebSocket-Protocol`.
fn chosen_subprotocol(headers: &HeaderMap) -> Result<&'static str, ApiError> {
    let offered: Vec<String> = headers
        .get_all(axum::http::header::SEC_WEBSOCKET_PROTOCOL)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .map(|p| p.trim().to_owned())
        .filter(|p| !p.is_empty())
        .collect();
    // The client's order of preference (Lichtblick offers `foxglove.websocket.v1` first, and
    // older builds accept no other).
    offered
        .iter()
        .find_map(|o| SUBPROTOCOLS.into_iter().find(|p| p == o))
        .ok_or_else(|| {
            bad(format!(
                "GET /foxglove speaks the Foxglove WebSocket protocol: offer the subprotocol {} \
                 (offered: {})",
                SUBPROTOCOLS.join(" or "),
                if offered.is_empty() {
                    "none".to_owned()
                } else {
                    offered.join(", ")
                }
            ))
        })
}

fn checked_rate(rate_hz: f64) -> Option<f64> {
    (rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= MAX_TELEMETRY_RATE_HZ).then_some(rate_hz)
}

/// Foxglove WebSocket protocol (Foxglove, Lichtblick): the recorder's channels, live
///
/// `GET /foxglove` with subprotocol `foxglove.sdk.v1` or `foxglove.websocket.v1`: `serverInfo`,
/// `advertise`, then the subscribed channels' messages (binary, CDR with `ros2msg` schemas).
#[utoipa::path(get, path = "/foxglove",
    operation_id = "foxglove_upgrade",
    params(FoxgloveQuery, crate::api::upgrade_headers::FoxgloveHeaders),
    responses(
        (status = 101, description = "Switching protocols (to the subprotocol chosen)"),
        (status = 400, description = "Not a WebSocket upgrade, neither subprotocol offered, or a bad query", body = ErrorBody),
        (status = 401, description = "A wrong operator token", body = ErrorBody),
        (status = 422, description = "rate_hz out of (0, 2000]", body = ErrorBody),
        (status = 503, description = "server.max_ws_clients connected", body = ErrorBody),
    ))]
pub(crate) async fn upgrade(
    State(app): State<Arc<AppState>>,
    peer: Peer,
    headers: HeaderMap,
    query: Result<Query<FoxgloveQuery>, axum::extract::rejection::QueryRejection>,
    ws: Result<WebSocketUpgrade, axum::extract::ws::rejection::WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    let ws = ws.map_err(|e| bad(format!("GET /foxglove needs a WebSocket upgrade: {e}")))?;
    crate::api::origins::check_foxglove_origin(&app, &headers)?;
    let Query(q) = query.map_err(|e| bad(format!("bad query: {}", e.body_text())))?;
    app.admit_ws_client()?;
    let rate_hz = match q.rate_hz {
        None => None,
        Some(r) => Some(checked_rate(r).ok_or_else(|| {
            ApiError(ErrorBody::new(
                ErrorCode::Invalid,
                format!("rate_hz must be in (0, 2000], not {r}"),
            ))
        })?),
    };
    let operator = match q.token.as_deref() {
        None => false,
        Some(t) if app.hub.is_operator_token(t) => true,
        Some(_) => {
            return Err(ApiError::new(
                ErrorCode::Unauthorized,
                "wrong operator token in the URL (token=…); connect without it to watch",
            ));
        }
    };
    let subprotocol = chosen_subprotocol(&headers)?;
    let hub = Arc::clone(&app.hub);
    let access = Access {
        rate_hz,
        operator,
        max_messages_per_s: app.limits.max_ws_messages_per_s,
        idle_timeout: app.limits.ws_idle_timeout,
    };
    Ok(ws
        .protocols([subprotocol])
        .max_message_size(MAX_CLIENT_MESSAGE_BYTES)
        .max_frame_size(MAX_CLIENT_MESSAGE_BYTES)
        .on_upgrade(move |socket| async move {
            Box::pin(run_connection(hub, peer, access, socket)).await;
        })
        .into_response())
}

/// What a connection was opened with.
#[derive(Debug, Clone, Copy)]
struct Access {
    /// The URL's `rate_hz`.
    rate_hz: Option<f64>,
    /// Whether the URL carried the operator token.
    operator: bool,
    /// Messages the client may send in a second (`server.max_ws_messages_per_s`).
    max_messages_per_s: u32,
    /// How long the client may stay silent, not even answering a ping
    /// (`server.ws_idle_timeout_s`).
    idle_timeout: std::time::Duration,
}

/// What the reader asks of the writer.
#[derive(Debug)]
enum Control {
    Subscribe {
        id: u32,
        source: Source,
        rate_hz: f64,
    },
    Unsubscribe(Vec<u32>),
    Status {
        level: u8,
        message: String,
    },
    /// A `parameterValues` answer.
    ParameterValues {
        id: Option<String>,
        values: Vec<(String, controller::params::ParamValue)>,
    },
    /// Follow these parameters' updates.
    SubscribeParams(Vec<String>),
    /// Stop following these.
    UnsubscribeParams(Vec<String>),
    /// The requests of one client message, in order.
    Batch(Vec<Control>),
    /// The client closed: answer its Close and end.
    Close,
}

/// A `subscribe` op's entry.
#[derive(Debug, Deserialize)]
#[serde(rename_all = "camelCase")]
struct SubscriptionRequest {
    id: u32,
    channel_id: u32,
    #[serde(default)]
    rate_hz: Option<f64>,
}

/// The ops of the spec this server does not offer (no capability declares them).
const UNSUPPORTED_OPS: [&str; 5] = [
    "advertise",
    "unadvertise",
    "subscribeConnectionGraph",
    "unsubscribeConnectionGraph",
    "fetchAsset",
];

/// `status` levels.
const ERROR: u8 = 2;
const WARNING: u8 = 1;

fn status(level: u8, message: String) -> Control {
    Control::Status { level, message }
}

/// Runs one connection until either side closes.
async fn run_connection(hub: Arc<Hub>, peer: Peer, access: Access, socket: WebSocket) {
    let (n, guard) = hub.client_connected();
    let who = peer.who(&format!("foxglove#{n}"));
    tracing::info!(who = %who, "Foxglove client connected");
    let (sink, mut stream) = socket.split();
    let (controls_tx, controls_rx) = mpsc::channel(CONTROL_QUEUE);
    let writer = Writer::new(Arc::clone(&hub), access.idle_timeout / 3);
    let mut writing = tokio::spawn(writer.run(sink, controls_rx));
    let setting = Arc::new(AtomicBool::new(false));
    let reading = async {
        let mut rate = crate::api::limits::MessageRate::new();
        loop {
            let Ok(next) = tokio::time::timeout(access.idle_timeout, stream.next()).await else {
                let message = format!(
                    "{who} closed: nothing received for {:.0} s, not even an answer to a ping \
                     (server.ws_idle_timeout_s)",
                    access.idle_timeout.as_secs_f64()
                );
                tracing::warn!("{message}");
                hub.emit_now(&who, protocol::EventKind::Warning { message });
                break;
            };
            let Some(Ok(message)) = next else { break };
            if !matches!(message, Message::Ping(_) | Message::Pong(_))
                && !rate.admit(access.max_messages_per_s)
            {
                let message = format!(
                    "{who} closed: more than {} messages in a second \
                     (server.max_ws_messages_per_s)",
                    access.max_messages_per_s
                );
                tracing::warn!("{message}");
                hub.emit_now(&who, protocol::EventKind::Warning { message });
                break;
            }
            let control = match message {
                Message::Text(text) => match read_op(&hub, text.as_str(), access) {
                    Read::Now(c) => Some(c),
                    // One at a time per connection.
                    Read::Set(op) if setting.swap(true, Ordering::AcqRel) => {
                        Some(params::refused_while_busy(&hub, &op))
                    }
                    Read::Set(op) => {
                        // Set off the reader: the loop's answer can take a while, and the
                        // client's other requests go on meanwhile.
                        let (hub, tx, who) = (Arc::clone(&hub), controls_tx.clone(), who.clone());
                        let setting = Arc::clone(&setting);
                        tokio::spawn(async move {
                            let c = params::set(&hub, &op, access.operator, &who).await;
                            setting.store(false, Ordering::Release);
                            let _ = tx.send(c).await;
                        });
                        None
                    }
                },
                Message::Binary(_) => Some(status(
                    ERROR,
                    "binary client messages are not accepted: this server offers no clientPublish \
                     or services; nothing was changed"
                        .to_owned(),
                )),
                Message::Close(_) => return true,
                _ => None,
            };
            if let Some(c) = control
                && controls_tx.try_send(c).is_err()
            {
                tracing::warn!(who = %who, "Foxglove client sends faster than it reads; disconnecting");
                break;
            }
        }
        false
    };
    let peer_closed = tokio::select! {
        closed = reading => closed,
        _ = &mut writing => false,
    };
    if peer_closed {
        // Answer the client's Close (RFC 6455 §5.5.1): the writer flushes the library's echo.
        let _ = controls_tx.send(Control::Close).await;
        let _ = tokio::time::timeout(CLOSE_GRACE, &mut writing).await;
    }
    writing.abort();
    drop(guard);
    // A client that set parameters holds control; going away gives it up.
    hub.release_control(&who);
    tracing::info!(who = %who, "Foxglove client disconnected");
}

/// What the reader does with one client message.
enum Read {
    /// Hands this to the writer.
    Now(Control),
    /// Sets parameters (`setParameters`, this message).
    Set(serde_json::Value),
}

/// One text message from the client, as a request to the writer (or the `status` error that
/// answers it).
fn read_op(hub: &Hub, text: &str, access: Access) -> Read {
    let value: serde_json::Value = match serde_json::from_str(text) {
        Ok(v) => v,
        Err(e) => return Read::Now(status(ERROR, format!("not JSON: {e}; nothing was changed"))),
    };
    let Some(op) = value.get("op").and_then(serde_json::Value::as_str) else {
        return Read::Now(status(
            ERROR,
            "a message must be a JSON object with a string \"op\"; nothing was changed".to_owned(),
        ));
    };
    Read::Now(match op {
        "setParameters" => return Read::Set(value),
        "getParameters" => params::get(hub, &value),
        "subscribeParameterUpdates" => params::subscription(hub, &value, true),
        "unsubscribeParameterUpdates" => params::subscription(hub, &value, false),
        "subscribe" => {
            #[derive(Deserialize)]
            struct Op {
                subscriptions: Vec<SubscriptionRequest>,
            }
            let subscriptions = match serde_json::from_value::<Op>(value.clone()) {
                Ok(o) => o.subscriptions,
                Err(e) => {
                    return Read::Now(status(
                        ERROR,
                        format!("bad subscribe: {e}; nothing was changed"),
                    ));
                }
            };
            // The writer checks each against the subscriptions it holds.
            let mut out = Vec::new();
            for s in subscriptions {
                let Some(source) = Source::of(s.channel_id) else {
                    out.push(status(
                        ERROR,
                        format!(
                            "subscription {}: no channel {} (the advertised ids are 1–{})",
                            s.id,
                            s.channel_id,
                            Source::ALL.len()
                        ),
                    ));
                    continue;
                };
                let rate_hz = match s.rate_hz {
                    None => access
                        .rate_hz
                        .filter(|_| source != Source::Events)
                        .unwrap_or_else(|| source.default_rate_hz()),
                    Some(r) => {
                        let Some(r) = checked_rate(r) else {
                            out.push(status(
                                ERROR,
                                format!(
                                    "subscription {}: rateHz must be in (0, 2000], not {r}",
                                    s.id
                                ),
                            ));
                            continue;
                        };
                        r
                    }
                };
                out.push(Control::Subscribe {
                    id: s.id,
                    source,
                    rate_hz,
                });
            }
            batch(out)
        }
        "unsubscribe" => {
            #[derive(Deserialize)]
            #[serde(rename_all = "camelCase")]
            struct Op {
                subscription_ids: Vec<u32>,
            }
            match serde_json::from_value::<Op>(value.clone()) {
                Ok(o) => Control::Unsubscribe(o.subscription_ids),
                Err(e) => status(ERROR, format!("bad unsubscribe: {e}; nothing was changed")),
            }
        }
        op if UNSUPPORTED_OPS.contains(&op) => status(
            ERROR,
            format!("op {op:?} is not supported: this server declares no capability for it"),
        ),
        op => status(ERROR, format!("unknown op {op:?}; nothing was changed")),
    })
}

/// Several requests of one client message, in order (a single one as itself).
fn batch(mut controls: Vec<Control>) -> Control {
    if controls.len() == 1 {
        controls.remove(0)
    } else {
        Control::Batch(controls)
    }
}
