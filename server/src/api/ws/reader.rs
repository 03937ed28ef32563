//! The reading side of a connection: the client's messages, the answers that need no loop
//! (auth, subscribe, status, control), the kill the moment it is read, and the executor that
//! carries the other writes to the hub one after another.

use std::sync::Arc;

use axum::extract::ws::{CloseFrame, Message};
use controller::flight::StateCommand;
use futures_util::StreamExt;
use protocol::api::{ControlState, ErrorBody, ErrorCode, MocapBlock};
use protocol::ws::TelemetrySubscription;
use protocol::{ClientMessage, ClientRequest, ServerMessage};
use tokio::sync::{mpsc, watch};

use crate::api::limits::{ConnectionLimits, MessageRate};
use crate::hub::Hub;

use super::replay::ReplayAnswer;
use super::{ReaderChannels, Stream, bad, checked_rate, reply, to_json};

/// The reading side: never waits for the loop or the writer.
pub(super) struct Reader {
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
    pub(super) replay: Option<String>,
    subscription: watch::Sender<TelemetrySubscription>,
    replies: mpsc::Sender<ServerMessage>,
    pub(super) requests: mpsc::Sender<(Option<u64>, ClientRequest)>,
}

impl Reader {
    pub(super) fn new(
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

    /// Reads until the client goes, closes or breaks a limit; then returns the close frame to
    /// send (the answer to the client's, or the limit's reason) and the stream, to read the
    /// client's answer to it.
    pub(super) async fn run(mut self, mut stream: Stream) -> (Option<CloseFrame>, Stream) {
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
                Ok(Message::Close(frame)) => {
                    // The client closes: answer its Close (RFC 6455 §5.5.1) before going. The
                    // library queues the echo of its code; the writer's close flushes it.
                    let echo = frame.unwrap_or(CloseFrame {
                        code: axum::extract::ws::close_code::NORMAL,
                        reason: "".into(),
                    });
                    return (Some(echo), stream);
                }
                Err(_) => break,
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
                    let answer = crate::api::recordings::listing(&hub)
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
pub(super) async fn execute_all(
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
