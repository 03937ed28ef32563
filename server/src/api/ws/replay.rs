//! A replay connection (`GET /api/ws?replay=NAME`, and every connection of `beeline replay
//! FILE`): the live connection's reader and telemetry decimation, with a [`Player`] as the
//! source instead of the hub's broadcast. The writing task owns the player: every
//! [`REPLAY_PERIOD`] it sends what the playback clock has made due, and it carries out the
//! controls the reader passes on, each answered with the new state. File reads run on the
//! blocking pool.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::extract::ws::{CloseFrame, Message, WebSocket};
use futures_util::{SinkExt, StreamExt};
use protocol::api::{ErrorBody, ErrorCode};
use protocol::ws::TelemetrySubscription;
use protocol::{ClientRequest, PROTOCOL_VERSION, ServerMessage};
use recorder::ReplayError;
use tokio::sync::{mpsc, oneshot, watch};

use super::{
    REPLY_QUEUE, REQUEST_QUEUE, Reader, Sink, Writer, bad, reply, send, send_json, to_json,
};
use crate::api::AppState;
use crate::api::auth::Peer;
use crate::api::error::ApiError;
use crate::api::recordings;
use crate::hub::{Hub, ReplayGuard};
use crate::replay::{Played, Player};

/// How often the playback sends what is due (50 Hz: smooth plots, few wake-ups).
const REPLAY_PERIOD: Duration = Duration::from_millis(20);

/// The recording a connection replays, if it does: on `beeline replay FILE` that file (or the
/// name asked for, if it is that file's), elsewhere the recording `name` asked for.
///
/// # Errors
/// 404 for a name that is no recording here, 409 for the one being written.
pub(super) fn source(
    app: &AppState,
    name: Option<&str>,
) -> Result<Option<(PathBuf, String)>, ApiError> {
    if let Some(path) = app.hub.replay_source() {
        let own = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        return match name {
            Some(n) if n != own => Err(ApiError::new(
                ErrorCode::NotFound,
                format!("this station replays {own} only, not {n}"),
            )),
            _ => Ok(Some((path.to_path_buf(), own))),
        };
    }
    let Some(name) = name else {
        return Ok(None);
    };
    let path = recordings::path_of(app, name)?;
    if recordings::is_live(&app.hub, name) {
        return Err(ApiError::new(
            ErrorCode::Replaying,
            format!("{name} is still being recorded; it can be replayed once the flight ends"),
        ));
    }
    Ok(Some((path, name.to_owned())))
}

/// A replay being opened, counted among the station's replays.
pub(super) struct Opened {
    player: Player,
    name: String,
    _guard: ReplayGuard,
}

/// Opens `path` for a replay (off the async workers).
///
/// # Errors
/// 503 when too many replays are open; 404 for a file that has gone; 422 for a file that
/// cannot be replayed (not MCAP, cut short, no records), saying why.
pub(super) async fn open(hub: &Arc<Hub>, path: PathBuf, name: String) -> Result<Opened, ApiError> {
    let guard = hub.replay_started().ok_or_else(|| {
        ApiError::new(
            ErrorCode::Unavailable,
            format!(
                "{} replays are open on this station, the most it serves at once; close one",
                crate::hub::MAX_REPLAYS
            ),
        )
    })?;
    let shown = name.clone();
    let opened = tokio::task::spawn_blocking(move || Player::open(&path, &shown))
        .await
        .map_err(|e| ApiError::new(ErrorCode::Internal, e.to_string()))?;
    match opened {
        Ok(player) => Ok(Opened {
            player,
            name,
            _guard: guard,
        }),
        Err(ReplayError::Io(e)) if e.kind() == std::io::ErrorKind::NotFound => Err(ApiError::new(
            ErrorCode::NotFound,
            format!("no recording {name}"),
        )),
        Err(e) => Err(ApiError::new(
            ErrorCode::Invalid,
            format!("{name} cannot be replayed: {e}"),
        )),
    }
}

fn hello(hub: &Hub, who: &str, subscription: TelemetrySubscription, p: &Player) -> ServerMessage {
    let params = p.params();
    ServerMessage::Hello {
        protocol_version: PROTOCOL_VERSION,
        server: format!("beeline {}", env!("CARGO_PKG_VERSION")),
        client: who.to_owned(),
        schema: hub.schema(),
        params: if params.is_empty() {
            hub.params()
        } else {
            params
        },
        status: Box::new(p.status(hub.status())),
        trajectory: p.trajectory().unwrap_or_else(|| hub.trajectory()),
        vehicle: p.vehicle().unwrap_or_else(|| hub.vehicle()),
        telemetry: subscription,
        operator: false,
        // The recording's events come with the replay itself.
        recent_events: Vec::new(),
    }
}

/// Runs one replay connection until either side closes.
pub(super) async fn run_connection(
    hub: Arc<Hub>,
    peer: Peer,
    subscription: TelemetrySubscription,
    (opened, limits): (Opened, crate::api::limits::ConnectionLimits),
    socket: WebSocket,
) {
    let Opened {
        player,
        name,
        _guard,
    } = opened;
    let (n, client) = hub.client_connected();
    let who = peer.who(&format!("ws#{n}"));
    let (sink, stream) = socket.split();
    let hello = hello(&hub, &who, subscription, &player);
    let (replies_tx, replies_rx) = mpsc::channel(REPLY_QUEUE);
    let (requests_tx, requests_rx) = mpsc::channel(REQUEST_QUEUE);
    let (subscription_tx, subscription_rx) = watch::channel(subscription);
    tracing::info!(who = %who, "WebSocket client connected, replaying {name}");
    let mut writer = Writer::new(subscription_rx, &who);
    writer.ping_every = limits.ws_idle_timeout / 3;
    let playback = Playback {
        writer,
        hub: Arc::clone(&hub),
        player: Some(player),
        seeks: 0,
    };
    let (close_tx, close_rx) = oneshot::channel();
    let mut playing = tokio::spawn(playback.run(sink, hello, (replies_rx, close_rx), requests_rx));
    let replies_open = replies_tx.clone();
    let reader = Reader::new(
        hub,
        who.clone(),
        Some(name),
        limits,
        (subscription_tx, replies_tx, requests_tx),
    );
    tokio::select! {
        (closing, stream) = reader.run(stream) => {
            if let Some(frame) = closing {
                super::close_with(frame, close_tx, &mut playing, stream).await;
            }
        }
        _ = &mut playing => {}
    }
    playing.abort();
    drop(replies_open);
    drop(client);
    tracing::info!(who = %who, "WebSocket client disconnected (replay)");
}

/// The writing side of a replay connection, which owns the player.
struct Playback {
    writer: Writer,
    hub: Arc<Hub>,
    /// `None` only while the blocking pool has it.
    player: Option<Player>,
    /// The seeks the client has been sent samples for.
    seeks: u64,
}

/// The write failed, or the replay cannot go on: the connection ends.
struct Ended;

impl Playback {
    /// Runs `f` on the player on the blocking pool (file reads), and takes the player back.
    async fn on_pool<T: Send + 'static>(
        &mut self,
        f: impl FnOnce(&mut Player) -> T + Send + 'static,
    ) -> Result<T, Ended> {
        let mut player = self.player.take().ok_or(Ended)?;
        let (player, out) = tokio::task::spawn_blocking(move || {
            let out = f(&mut player);
            (player, out)
        })
        .await
        .map_err(|_| Ended)?;
        self.player = Some(player);
        Ok(out)
    }

    async fn run(
        mut self,
        mut sink: Sink,
        hello: ServerMessage,
        (mut replies, mut close): (mpsc::Receiver<ServerMessage>, oneshot::Receiver<CloseFrame>),
        mut requests: mpsc::Receiver<(Option<u64>, ClientRequest)>,
    ) {
        let Some(info) = self.player.as_ref().map(Player::info) else {
            return;
        };
        let opened = ServerMessage::ReplayOpened {
            replay: Box::new(info),
        };
        if send_json(&mut sink, &hello).await.is_err()
            || send_json(&mut sink, &opened).await.is_err()
        {
            return;
        }
        // It plays from the start at once.
        let started = self
            .on_pool(|p| p.control(&ClientRequest::ReplayPlay {}, Instant::now()))
            .await;
        let Ok(Ok(played)) = started else { return };
        if self.send_played(&mut sink, played).await.is_err() {
            return;
        }
        let mut clock = tokio::time::interval(REPLAY_PERIOD);
        clock.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
        let mut pings = super::ping_interval(self.writer.ping_every);
        loop {
            let done = tokio::select! {
                biased;
                m = replies.recv() => match m {
                    Some(m) => send_json(&mut sink, &m).await.map_err(|_| Ended),
                    None => return,
                },
                frame = &mut close => {
                    if let Ok(frame) = frame {
                        let _ = sink.send(Message::Close(Some(frame))).await;
                    }
                    return;
                }
                r = requests.recv() => match r {
                    Some((id, request)) => self.control(&mut sink, id, request).await,
                    None => return,
                },
                _ = clock.tick() => self.play_on(&mut sink).await,
                _ = pings.tick() => sink
                    .send(Message::Ping(axum::body::Bytes::new()))
                    .await
                    .map_err(|_| Ended),
            };
            if done.is_err() {
                let _ = tokio::time::timeout(super::CLOSE_GRACE, sink.close()).await;
                return;
            }
        }
    }

    /// One control (or a status request) from the reader, answered.
    async fn control(
        &mut self,
        sink: &mut Sink,
        id: Option<u64>,
        request: ClientRequest,
    ) -> Result<(), Ended> {
        if request == (ClientRequest::GetStatus {}) {
            let status = self.player.as_ref().ok_or(Ended)?.status(self.hub.status());
            return send_json(sink, &reply(id, Ok(to_json(&status))))
                .await
                .map_err(|_| Ended);
        }
        match self
            .on_pool(move |p| p.control(&request, Instant::now()))
            .await?
        {
            Ok(played) => {
                let answer = reply(id, Ok(to_json(&played.state)));
                send_json(sink, &answer).await.map_err(|_| Ended)?;
                self.send_played(sink, played).await
            }
            Err(e) => send_json(sink, &reply(id, Err(e))).await.map_err(|_| Ended),
        }
    }

    /// What the playback clock has made due, if it plays.
    async fn play_on(&mut self, sink: &mut Sink) -> Result<(), Ended> {
        if !self.player.as_ref().is_some_and(|p| p.state().playing) {
            return Ok(());
        }
        match self.on_pool(|p| p.advance(Instant::now())).await? {
            Ok(played) => self.send_played(sink, played).await,
            Err(e) => {
                tracing::warn!(who = %self.writer.who, "replay stopped: {e}");
                let error = ErrorBody::new(ErrorCode::Internal, format!("the replay stopped: {e}"));
                let _ = send_json(sink, &reply(None, Err(error))).await;
                let _ = send(
                    sink,
                    Message::Close(Some(CloseFrame {
                        code: 1011,
                        reason: "the recording cannot be read on".into(),
                    })),
                )
                .await;
                Err(Ended)
            }
        }
    }

    /// Sends a step of the playback: its state, then (after a seek) the plots afresh from the
    /// history, the events, the records at the client's rate.
    async fn send_played(&mut self, sink: &mut Sink, played: Played) -> Result<(), Ended> {
        if let Some(state) = played.state {
            let m = ServerMessage::ReplayState { replay: state };
            send_json(sink, &m).await.map_err(|_| Ended)?;
            if state.seeks != self.seeks {
                self.seeks = state.seeks;
                self.writer.restart();
                self.writer.pick_history(&played.history);
            }
        }
        for event in played.events {
            send_json(sink, &ServerMessage::Event { event })
                .await
                .map_err(|_| Ended)?;
        }
        self.writer.pick(&played.samples);
        // After a control (a seek, a step, the end) the client sees where the playback is,
        // whatever its rate would have picked.
        if played.state.is_some()
            && let Some(last) = played.samples.last()
            && self.writer.period_ticks().is_some()
        {
            self.writer.include(last);
        }
        self.writer.flush(sink).await.map_err(|_| Ended)
    }
}

/// How the reader answers a request because the connection replays (or does not).
pub(super) enum ReplayAnswer {
    /// With this reply, now.
    Now(Box<ServerMessage>),
    /// Later: the player answers it.
    Later,
    /// As a live connection would.
    NotAffected,
}

impl Reader {
    /// How a request is answered because this connection replays, or does not.
    pub(super) fn replay_answer(&self, id: Option<u64>, request: &ClientRequest) -> ReplayAnswer {
        let control = matches!(
            request,
            ClientRequest::ReplayPlay {}
                | ClientRequest::ReplayPause {}
                | ClientRequest::ReplaySpeed { .. }
                | ClientRequest::ReplayStep { .. }
                | ClientRequest::ReplaySeek { .. }
        );
        let write = matches!(
            request,
            ClientRequest::Command { .. }
                | ClientRequest::SetParams { .. }
                | ClientRequest::SetTrajectory { .. }
                | ClientRequest::SetMode { .. }
                | ClientRequest::SetMocapBlocked { .. }
        );
        let Some(name) = &self.replay else {
            return if control {
                ReplayAnswer::Now(Box::new(reply(
                    id,
                    Err(bad(
                        "replay controls work on a replay connection (GET /api/ws?replay=NAME); this one is live",
                    )),
                )))
            } else {
                ReplayAnswer::NotAffected
            };
        };
        if write {
            return ReplayAnswer::Now(Box::new(reply(
                id,
                Err(ErrorBody::new(
                    ErrorCode::Replaying,
                    format!(
                        "this connection replays {name}: it flies nothing, and flight commands go to a live connection; nothing was changed"
                    ),
                )),
            )));
        }
        if control || matches!(request, ClientRequest::GetStatus {}) {
            return if self.requests.try_send((id, request.clone())).is_err() {
                ReplayAnswer::Now(Box::new(reply(
                    id,
                    Err(ErrorBody::new(
                        ErrorCode::Unavailable,
                        "too many replay controls waiting on this connection; nothing was changed",
                    )),
                )))
            } else {
                ReplayAnswer::Later
            };
        }
        ReplayAnswer::NotAffected
    }
}
