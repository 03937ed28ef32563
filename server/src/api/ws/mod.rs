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
use controller::flight::StateCommand;
use futures_util::{SinkExt, StreamExt};
use protocol::api::{ControlState, ErrorBody, ErrorCode, MocapBlock};
use protocol::telemetry::encode_frames;
use protocol::ws::{DEFAULT_TELEMETRY_RATE_HZ, MAX_TELEMETRY_RATE_HZ, TelemetrySubscription};
use protocol::{ClientMessage, ClientRequest, PROTOCOL_VERSION, ServerMessage, TelemetryFormat};
use serde::Deserialize;
use tokio::sync::broadcast::error::{RecvError, TryRecvError};
use tokio::sync::{mpsc, oneshot, watch};

mod replay;

use replay::ReplayAnswer;

use super::AppState;
use super::auth::Peer;
use super::error::ApiError;
use super::limits::{ConnectionLimits, MessageRate};
use crate::hub::{Hub, TelemetryBatch};

/// A client that accepts nothing for this long is disconnected.
pub const WRITE_TIMEOUT: Duration = Duration::from_secs(10);
/// Replies waiting for the writer (a client that sends this many requests without reading the
/// replies is disconnected).
const REPLY_QUEUE: usize = 64;
/// Writes waiting for the executor on one connection.
const REQUEST_QUEUE: usize = 32;
/// Most samples in one telemetry frame (about 1 MB in binary).
const FRAME_SAMPLES: usize = 4096;
/// Largest client message accepted, bytes.
const MAX_CLIENT_MESSAGE_BYTES: usize = 64 * 1024;
/// How long a connection closed for a broken limit waits for its close frame to go out.
const CLOSE_GRACE: Duration = Duration::from_millis(500);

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

/// The reading side: never waits for the loop or the writer.
struct Reader {
    hub: Arc<Hub>,
    who: String,
    operator: bool,
    /// Counts this connection among the operators while it holds the token.
    operator_guard: Option<crate::hub::OperatorGuard>,
    /// What this client may send.
    limits: ConnectionLimits,
    /// Its messages in the current second.
    rate: MessageRate,
    /// Its wrong `auth` messages so far.
    failed_auth: u32,
    /// Set when a message broke a limit: the connection closes with this frame.
    closing: Option<CloseFrame>,
    /// The recording this connection replays: its controls and status requests go to the
    /// player (through `requests`), and flight commands are refused.
    replay: Option<String>,
    subscription: watch::Sender<TelemetrySubscription>,
    replies: mpsc::Sender<ServerMessage>,
    requests: mpsc::Sender<(Option<u64>, ClientRequest)>,
}

impl Reader {
    fn new(
        hub: Arc<Hub>,
        who: String,
        replay: Option<String>,
        limits: ConnectionLimits,
        (subscription, replies, requests): ReaderChannels,
    ) -> Self {
        Self {
            hub,
            who,
            operator: false,
            operator_guard: None,
            limits,
            rate: MessageRate::new(),
            failed_auth: 0,
            closing: None,
            replay,
            subscription,
            replies,
            requests,
        }
    }

    /// Reads until the client goes or breaks a limit; then returns the close frame to send (and
    /// the stream, to read the client's answer to it).
    async fn run(mut self, mut stream: Stream) -> (Option<CloseFrame>, Stream) {
        let idle = self.limits.ws_idle_timeout;
        loop {
            // The writer pings every third of the idle time-out: a live client answers.
            let Ok(next) = tokio::time::timeout(idle, stream.next()).await else {
                let why = format!(
                    "nothing received for {:.0} s, not even an answer to a ping \
                     (server.ws_idle_timeout_s)",
                    idle.as_secs_f64()
                );
                let frame = CloseFrame {
                    code: axum::extract::ws::close_code::AWAY,
                    ..self.close_for(why)
                };
                return (Some(frame), stream);
            };
            let Some(incoming) = next else { break };
            if !matches!(incoming, Ok(Message::Ping(_) | Message::Pong(_)))
                && !self.rate.admit(self.limits.max_ws_messages_per_s)
            {
                let frame = self.close_for(format!(
                    "more than {} messages in a second (server.max_ws_messages_per_s)",
                    self.limits.max_ws_messages_per_s
                ));
                return (Some(frame), stream);
            }
            let answer = match incoming {
                Ok(Message::Text(text)) => self.on_text(text.as_str()),
                Ok(Message::Binary(_)) => Some(reply(
                    None,
                    Err(bad(
                        "binary client messages are not accepted; send JSON text",
                    )),
                )),
                Ok(Message::Close(_)) | Err(_) => break,
                Ok(_) => None, // ping/pong: answered by the library
            };
            if let Some(m) = answer
                && self.replies.try_send(m).is_err()
            {
                tracing::warn!(who = %self.who, "client reads no replies; disconnecting");
                break;
            }
            if self.closing.is_some() {
                return (self.closing.take(), stream);
            }
        }
        (None, stream)
    }

    /// The close frame for a broken limit (policy violation, RFC 6455 §7.4.1), reported as a
    /// warning event.
    fn close_for(&self, why: String) -> CloseFrame {
        tracing::warn!(who = %self.who, "closing the connection: {why}");
        self.hub.emit_now(
            &self.who,
            protocol::EventKind::Warning {
                message: format!("{} closed: {why}", self.who),
            },
        );
        CloseFrame {
            code: axum::extract::ws::close_code::POLICY,
            reason: why.into(),
        }
    }

    /// Handles one message; returns the reply to send now, if any (writes answer later).
    fn on_text(&mut self, text: &str) -> Option<ServerMessage> {
        let (id, request) = match ClientMessage::parse(text) {
            Ok(m) => (m.id, m.request),
            Err((id, e)) => return Some(reply(id, Err(e))),
        };
        let hub = &self.hub;
        match self.replay_answer(id, &request) {
            ReplayAnswer::Now(m) => return Some(*m),
            ReplayAnswer::Later => return None,
            ReplayAnswer::NotAffected => {}
        }
        let answer = match request {
            ClientRequest::Auth { token } => {
                self.operator = hub.is_operator_token(&token);
                self.operator_guard = if self.operator {
                    self.operator_guard
                        .take()
                        .or_else(|| Some(hub.operator_connected()))
                } else {
                    None
                };
                if self.operator {
                    Ok(serde_json::json!({"operator": true}))
                } else {
                    self.failed_auth += 1;
                    if self.failed_auth >= self.limits.max_failed_auth {
                        self.closing = Some(self.close_for(format!(
                            "{} wrong auth messages (server.max_failed_auth)",
                            self.failed_auth
                        )));
                    }
                    Err(ErrorBody::new(
                        ErrorCode::Unauthorized,
                        "wrong operator token",
                    ))
                }
            }
            ClientRequest::Subscribe { rate_hz, format } => {
                let mut next = *self.subscription.borrow();
                if let Some(r) = rate_hz {
                    match checked_rate(r) {
                        Ok(r) => next.rate_hz = r,
                        Err(e) => return Some(reply(id, Err(e))),
                    }
                }
                if let Some(f) = format {
                    next.format = f;
                }
                self.subscription.send_replace(next);
                Ok(to_json(&next))
            }
            ClientRequest::GetStatus {} => Ok(to_json(&hub.status())),
            ClientRequest::ListRecordings {} => {
                // The folder is read off this task; the reply follows.
                let (hub, replies) = (Arc::clone(hub), self.replies.clone());
                tokio::spawn(async move {
                    let answer = super::recordings::listing(&hub)
                        .await
                        .map(|l| to_json(&l))
                        .map_err(|e| e.0);
                    let _ = replies.send(reply(id, answer)).await;
                });
                return None;
            }
            _ if !self.operator => Err(ErrorBody::new(
                ErrorCode::Unauthorized,
                "writes need the operator token: send {\"type\": \"auth\", \"token\": …} first; nothing was changed",
            )),
            ClientRequest::TakeControl {} => Ok(to_json(&ControlState {
                holder: Some(hub.take_control(&self.who)),
            })),
            ClientRequest::ReleaseControl {} => {
                hub.release_control(&self.who);
                Ok(to_json(&ControlState {
                    holder: hub.control_holder(),
                }))
            }
            ClientRequest::Command {
                command: StateCommand::Kill,
            } => {
                // The kill is in the loop's counter before anything else happens.
                let ticket = hub.request_kill(&self.who);
                let (hub, replies) = (Arc::clone(hub), self.replies.clone());
                tokio::spawn(async move {
                    let answer = hub.confirm_kill(ticket).await.map(|r| to_json(&r));
                    let _ = replies.send(reply(id, answer)).await;
                });
                return None;
            }
            write => {
                if self.requests.try_send((id, write)).is_err() {
                    Err(ErrorBody::new(
                        ErrorCode::Unavailable,
                        "too many writes waiting on this connection; nothing was changed",
                    ))
                } else {
                    return None;
                }
            }
        };
        Some(reply(id, answer))
    }
}

/// Carries a connection's writes to the hub, one after another, and queues their replies.
async fn execute_all(
    hub: Arc<Hub>,
    who: String,
    mut requests: mpsc::Receiver<(Option<u64>, ClientRequest)>,
    replies: mpsc::Sender<ServerMessage>,
) {
    while let Some((id, request)) = requests.recv().await {
        let answer = match request {
            ClientRequest::Command { command } => {
                hub.flight_command(command, &who).await.map(|r| to_json(&r))
            }
            ClientRequest::SetParams { params } => {
                hub.patch_params(params, &who).await.map(|r| to_json(&r))
            }
            ClientRequest::SetTrajectory { trajectory } => hub
                .set_trajectory(trajectory, &who)
                .await
                .map(|r| to_json(&r)),
            ClientRequest::SetMode { mode } => hub.set_mode(mode, &who).await.map(|r| to_json(&r)),
            ClientRequest::SetMocapBlocked { blocked } => hub
                .set_mocap_blocked(MocapBlock { blocked }, &who)
                .await
                .map(|r| to_json(&r)),
            // Answered by the reader (replay controls too, on a live connection).
            ClientRequest::Auth { .. }
            | ClientRequest::Subscribe { .. }
            | ClientRequest::GetStatus {}
            | ClientRequest::ListRecordings {}
            | ClientRequest::TakeControl {}
            | ClientRequest::ReleaseControl {}
            | ClientRequest::ReplayPlay {}
            | ClientRequest::ReplayPause {}
            | ClientRequest::ReplaySpeed { .. }
            | ClientRequest::ReplayStep { .. }
            | ClientRequest::ReplaySeek { .. } => continue,
        };
        if replies.send(reply(id, answer)).await.is_err() {
            return;
        }
    }
}

type Sink = futures_util::stream::SplitSink<WebSocket, Message>;

/// The writing side and its telemetry decimation.
struct Writer {
    subscription: watch::Receiver<TelemetrySubscription>,
    /// Next tick to send (decimation by tick index, so every client sees the same ticks).
    next_tick: u64,
    /// Last tick received from the hub, to count gaps.
    last_seen: Option<u64>,
    skipped: u64,
    picked: Vec<protocol::TelemetrySample>,
    who: String,
    /// A real vehicle's links, sent once a second ([`LINKS_EVERY`]) while telemetry is taken.
    links: Option<crate::arena::links::ArenaLinks>,
    /// How often the client is pinged (a third of the idle time-out the reader enforces).
    pub(super) ping_every: Duration,
}

/// How often a connection that takes telemetry is sent a real vehicle's links.
const LINKS_EVERY: Duration = Duration::from_secs(1);

/// A write that failed or timed out: the connection ends.
struct WriteFailed;

async fn send(sink: &mut Sink, m: Message) -> Result<(), WriteFailed> {
    match tokio::time::timeout(WRITE_TIMEOUT, sink.send(m)).await {
        Ok(Ok(())) => Ok(()),
        _ => Err(WriteFailed),
    }
}

async fn send_json(sink: &mut Sink, m: &ServerMessage) -> Result<(), WriteFailed> {
    let text = serde_json::to_string(m).unwrap_or_default();
    send(sink, Message::Text(text.into())).await
}

impl Writer {
    fn new(subscription: watch::Receiver<TelemetrySubscription>, who: &str) -> Self {
        Self {
            subscription,
            next_tick: 0,
            last_seen: None,
            skipped: 0,
            picked: Vec::new(),
            who: who.to_owned(),
            links: None,
            ping_every: ConnectionLimits::default().ws_idle_timeout / 3,
        }
    }

    /// The links message, when this connection is due one.
    fn links_message(&self) -> Option<ServerMessage> {
        let links = self.links.as_ref()?;
        self.period_ticks().map(|_| ServerMessage::Links {
            links: Box::new(links.status()),
        })
    }

    async fn run(
        mut self,
        mut sink: Sink,
        (hello, history): (ServerMessage, Vec<protocol::TelemetrySample>),
        (mut replies, mut close): (mpsc::Receiver<ServerMessage>, oneshot::Receiver<CloseFrame>),
        mut events: tokio::sync::broadcast::Receiver<Arc<protocol::Event>>,
        mut telemetry: tokio::sync::broadcast::Receiver<TelemetryBatch>,
    ) {
        // An event in the hello that the queue also holds is sent once.
        let seen_seq = match &hello {
            ServerMessage::Hello { recent_events, .. } => recent_events.last().map(|e| e.seq),
            _ => None,
        };
        if send_json(&mut sink, &hello).await.is_err() {
            return;
        }
        self.pick_history(&history);
        if self.flush(&mut sink).await.is_err() {
            return;
        }
        let mut links_every = tokio::time::interval(LINKS_EVERY);
        links_every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut pings = ping_interval(self.ping_every);
        loop {
            let written = tokio::select! {
                biased;
                m = replies.recv() => match m {
                    Some(m) => send_json(&mut sink, &m).await,
                    None => return,
                },
                frame = &mut close => {
                    if let Ok(frame) = frame {
                        let _ = send(&mut sink, Message::Close(Some(frame))).await;
                    }
                    return;
                }
                event = events.recv() => match event {
                    Ok(event) if seen_seq.is_some_and(|seq| event.seq <= seq) => Ok(()),
                    Ok(event) => {
                        let m = ServerMessage::Event { event: (*event).clone() };
                        send_json(&mut sink, &m).await
                    }
                    Err(RecvError::Lagged(n)) => {
                        tracing::warn!(who = %self.who, missed = n, "client missed events");
                        Ok(())
                    }
                    Err(RecvError::Closed) => return,
                },
                _ = pings.tick() => send(&mut sink, Message::Ping(axum::body::Bytes::new())).await,
                _ = links_every.tick(), if self.links.is_some() => match self.links_message() {
                    Some(m) => send_json(&mut sink, &m).await,
                    None => Ok(()),
                },
                batch = telemetry.recv() => match batch {
                    Ok(batch) => {
                        self.pick(&batch);
                        // Everything else already waiting goes into the same frames.
                        loop {
                            match telemetry.try_recv() {
                                Ok(b) => self.pick(&b),
                                Err(TryRecvError::Lagged(_)) => {} // counted from the tick gap
                                Err(_) => break,
                            }
                        }
                        self.flush(&mut sink).await
                    }
                    Err(RecvError::Lagged(_)) => Ok(()), // counted from the tick gap
                    Err(RecvError::Closed) => return,
                },
            };
            if written.is_err() {
                tracing::warn!(who = %self.who, "client takes no data; disconnecting");
                let _ = sink.close().await;
                return;
            }
        }
    }

    fn period_ticks(&self) -> Option<u64> {
        let rate_hz = self.subscription.borrow().rate_hz;
        (rate_hz > 0.0).then(|| {
            #[expect(
                clippy::cast_possible_truncation,
                clippy::cast_sign_loss,
                reason = "a small positive tick count"
            )]
            let p = (TICKS_PER_S / rate_hz).round() as u64;
            p.max(1)
        })
    }

    /// Adds the flight so far (every 20th tick of the last minute) at this client's rate, at
    /// most the history's own; the live stream then goes on after its last tick.
    fn pick_history(&mut self, history: &[protocol::TelemetrySample]) {
        let (Some(period), Some(last)) = (self.period_ticks(), history.last()) else {
            return;
        };
        for s in history {
            if s.tick >= self.next_tick {
                self.picked.push(*s);
                self.next_tick = s.tick + period;
            }
        }
        // Ticks up to the history's last are not sent again; the ones between its samples were
        // before this client joined, and are not counted as skipped.
        self.next_tick = self.next_tick.max(last.tick + 1);
    }

    /// Adds the samples of `batch` this client's rate asks for, counting the ones it missed.
    fn pick(&mut self, batch: &[protocol::TelemetrySample]) {
        let (Some(first), Some(last)) = (batch.first(), batch.last()) else {
            return;
        };
        let Some(period) = self.period_ticks() else {
            self.last_seen = Some(last.tick);
            return;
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
        for s in batch {
            if s.tick >= self.next_tick {
                self.picked.push(*s);
                self.next_tick = s.tick + period;
            }
        }
    }

    /// Sends `s` whatever the client's rate (a replay's position after a control: the sample
    /// a seek or step landed on), and goes on from it.
    fn include(&mut self, s: &protocol::TelemetrySample) {
        if self.picked.last().is_none_or(|p| p.tick != s.tick) {
            self.picked.push(*s);
        }
        self.next_tick = self
            .next_tick
            .max(s.tick + self.period_ticks().unwrap_or(1));
        self.last_seen = Some(s.tick);
    }

    /// Forgets what was sent: the samples that follow start afresh (a replay's seek).
    fn restart(&mut self) {
        self.next_tick = 0;
        self.last_seen = None;
        self.skipped = 0;
        self.picked.clear();
    }

    /// Sends the picked samples (in frames of at most [`FRAME_SAMPLES`]).
    async fn flush(&mut self, sink: &mut Sink) -> Result<(), WriteFailed> {
        if self.picked.is_empty() {
            return Ok(());
        }
        let skipped = std::mem::take(&mut self.skipped);
        let picked = std::mem::take(&mut self.picked);
        let format = self.subscription.borrow().format;
        match format {
            TelemetryFormat::Binary => {
                for frame in encode_frames(&picked, skipped, FRAME_SAMPLES) {
                    send(sink, Message::Binary(frame.into())).await?;
                }
            }
            TelemetryFormat::Json => {
                for (i, chunk) in picked.chunks(FRAME_SAMPLES).enumerate() {
                    let m = ServerMessage::Telemetry {
                        skipped: if i == 0 { skipped } else { 0 },
                        samples: chunk.to_vec(),
                    };
                    send_json(sink, &m).await?;
                }
            }
        }
        self.picked = picked;
        self.picked.clear();
        Ok(())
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
