//! The writing side of a Foxglove connection: `serverInfo` and `advertise`, then the
//! subscriptions' Message Data (decimated by tick), the events, the parameter updates and the
//! `status` answers the reader hands over as [`Control`]s.

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Arc;
use std::time::Instant;

use axum::extract::ws::{Message, WebSocket};
use futures_util::SinkExt;
use recorder::scene::{Scene, SceneCursor};
use tokio::sync::broadcast::error::RecvError;
use tokio::sync::mpsc;

use super::channels::Source;
use super::{
    CLOSE_GRACE, Control, ERROR, MAX_SUBSCRIPTIONS, SKIP_REPORT_EVERY, SLOW_CLIENT_STATUS_ID,
    TICKS_PER_S, WARNING, WRITE_TIMEOUT, params, status,
};
use crate::hub::Hub;

/// One subscription's decimation.
#[derive(Debug, Clone, Copy)]
struct Subscription {
    source: Source,
    /// Ticks between messages (`None`: every message, the events).
    period_ticks: Option<u64>,
    next_tick: u64,
    /// What it has of the scene's world part (the scene's subscriptions).
    scene: SceneCursor,
}

/// The writing side: the subscriptions and the socket.
pub(super) struct Writer {
    hub: Arc<Hub>,
    subscriptions: BTreeMap<u32, Subscription>,
    /// The parameters whose updates the client follows.
    parameters: BTreeSet<String>,
    /// The 3D scene.
    scene: Scene,
    last_skip_report: Option<Instant>,
    skipped: u64,
    /// How often the client is pinged (a third of the reader's idle time-out).
    ping_every: std::time::Duration,
}

/// The write failed or timed out: the connection ends.
struct Closed;

/// The socket's sending half.
pub(super) type Sink = futures_util::stream::SplitSink<WebSocket, Message>;

async fn send(sink: &mut Sink, m: Message) -> Result<(), Closed> {
    match tokio::time::timeout(WRITE_TIMEOUT, sink.send(m)).await {
        Ok(Ok(())) => Ok(()),
        _ => Err(Closed),
    }
}

async fn send_json(sink: &mut Sink, v: &serde_json::Value) -> Result<(), Closed> {
    send(sink, Message::Text(v.to_string().into())).await
}

/// A Message Data frame: opcode 0x01, the subscription id, the time stamp, the payload.
fn message_data(subscription: u32, timestamp_ns: u64, payload: &[u8]) -> Message {
    let mut frame = Vec::with_capacity(13 + payload.len());
    frame.push(0x01);
    frame.extend_from_slice(&subscription.to_le_bytes());
    frame.extend_from_slice(&timestamp_ns.to_le_bytes());
    frame.extend_from_slice(payload);
    Message::Binary(frame.into())
}

impl Writer {
    /// A writer with no subscriptions yet.
    pub(super) fn new(hub: Arc<Hub>, ping_every: std::time::Duration) -> Self {
        let scene = hub.scene();
        Self {
            hub,
            subscriptions: BTreeMap::new(),
            parameters: BTreeSet::new(),
            scene,
            last_skip_report: None,
            skipped: 0,
            ping_every,
        }
    }

    /// Serves the connection until the client or the station goes away.
    pub(super) async fn run(mut self, mut sink: Sink, mut controls: mpsc::Receiver<Control>) {
        let mut events = self.hub.subscribe_events();
        let mut telemetry = self.hub.subscribe_telemetry();
        let info = serde_json::json!({
            "op": "serverInfo",
            "name": format!("beeline {}", env!("CARGO_PKG_VERSION")),
            "capabilities": params::CAPABILITIES,
            "metadata": {
                "vehicle": self.hub.status().vehicle,
                "git_commit": env!("BEELINE_GIT_COMMIT"),
            },
            "sessionId": self.hub.session_id(),
        });
        let channels: Vec<_> = Source::ALL.iter().map(|s| s.advertised()).collect();
        let advertise = serde_json::json!({"op": "advertise", "channels": channels});
        if send_json(&mut sink, &info).await.is_err()
            || send_json(&mut sink, &advertise).await.is_err()
        {
            return;
        }
        let mut pings = crate::api::ws::ping_interval(self.ping_every);
        loop {
            let done = tokio::select! {
                biased;
                c = controls.recv() => match c {
                    Some(c) => self.control(&mut sink, c).await,
                    None => return,
                },
                _ = pings.tick() => send(&mut sink, Message::Ping(axum::body::Bytes::new())).await,
                e = events.recv() => match e {
                    Ok(e) => self.event(&mut sink, &e).await,
                    Err(RecvError::Lagged(_)) => {
                        // A missed change must not leave the scene's world behind.
                        self.scene.set_world(self.hub.scene_world());
                        Ok(())
                    }
                    Err(RecvError::Closed) => return,
                },
                b = telemetry.recv() => match b {
                    Ok(batch) => self.samples(&mut sink, &batch).await,
                    Err(RecvError::Lagged(n)) => self.lagged(&mut sink, n).await,
                    Err(RecvError::Closed) => return,
                },
            };
            if done.is_err() {
                // Bounded: a client that takes nothing takes no close frame either.
                let _ = tokio::time::timeout(CLOSE_GRACE, sink.close()).await;
                return;
            }
        }
    }

    async fn control(&mut self, sink: &mut Sink, c: Control) -> Result<(), Closed> {
        match c {
            Control::Close => Err(Closed),
            Control::Batch(controls) => {
                for c in controls {
                    Box::pin(self.control(sink, c)).await?;
                }
                Ok(())
            }
            Control::ParameterValues { id, values } => {
                send_json(sink, &params::values_message(id.as_deref(), &values)).await
            }
            Control::SubscribeParams(names) => {
                self.parameters.extend(names);
                Ok(())
            }
            Control::UnsubscribeParams(names) => {
                if names.is_empty() {
                    self.parameters.clear();
                }
                for n in &names {
                    self.parameters.remove(n);
                }
                Ok(())
            }
            Control::Status { level, message } => {
                send_json(
                    sink,
                    &serde_json::json!({"op": "status", "level": level, "message": message}),
                )
                .await
            }
            Control::Subscribe {
                id,
                source,
                rate_hz,
            } => {
                let refusal = if self.subscriptions.contains_key(&id) {
                    Some(format!(
                        "subscription id {id} is in use; nothing was changed"
                    ))
                } else if self.subscriptions.len() >= MAX_SUBSCRIPTIONS {
                    Some(format!(
                        "at most {MAX_SUBSCRIPTIONS} subscriptions per connection; {id} was not added"
                    ))
                } else {
                    None
                };
                if let Some(message) = refusal {
                    return Box::pin(self.control(sink, status(ERROR, message))).await;
                }
                #[expect(
                    clippy::cast_possible_truncation,
                    clippy::cast_sign_loss,
                    reason = "a small positive tick count"
                )]
                let period_ticks = (source != Source::Events)
                    .then(|| ((TICKS_PER_S / rate_hz).round() as u64).max(1));
                self.subscriptions.insert(
                    id,
                    Subscription {
                        source,
                        period_ticks,
                        next_tick: 0,
                        scene: SceneCursor::default(),
                    },
                );
                Ok(())
            }
            Control::Unsubscribe(ids) => {
                let unknown: Vec<String> = ids
                    .iter()
                    .filter(|&&id| self.subscriptions.remove(&id).is_none())
                    .map(ToString::to_string)
                    .collect();
                if unknown.is_empty() {
                    Ok(())
                } else {
                    let message = format!("no subscription {}", unknown.join(", "));
                    Box::pin(self.control(sink, status(WARNING, message))).await
                }
            }
        }
    }

    async fn event(&mut self, sink: &mut Sink, e: &protocol::Event) -> Result<(), Closed> {
        if let protocol::EventKind::ParamsChanged { changes } = &e.kind
            && let Some(update) = params::update(&self.parameters, changes)
        {
            send_json(sink, &update).await?;
        }
        if recorder::scene::changes_world(e) {
            self.scene.set_world(self.hub.scene_world());
        }
        let subscribers: Vec<u32> = self
            .subscriptions
            .iter()
            .filter(|(_, s)| s.source == Source::Events)
            .map(|(id, _)| *id)
            .collect();
        if subscribers.is_empty() {
            return Ok(());
        }
        let payload = Source::event_message(e);
        let stamp = e.unix_ms.saturating_mul(1_000_000);
        for id in subscribers {
            send(sink, message_data(id, stamp, &payload)).await?;
        }
        Ok(())
    }

    async fn samples(
        &mut self,
        sink: &mut Sink,
        batch: &[protocol::TelemetrySample],
    ) -> Result<(), Closed> {
        for s in batch {
            for (id, sub) in &mut self.subscriptions {
                let Some(period) = sub.period_ticks else {
                    continue;
                };
                if s.tick < sub.next_tick {
                    continue;
                }
                sub.next_tick = s.tick.saturating_add(period);
                let payload = match sub.source {
                    Source::Scene => Some(self.scene.message(s, s.unix_time_ns, &mut sub.scene)),
                    other => other.sample_message(s),
                };
                if let Some(payload) = payload {
                    send(sink, message_data(*id, s.unix_time_ns, &payload)).await?;
                }
            }
        }
        Ok(())
    }

    /// The client fell behind the broadcast by `n` batches: it skips them, and hears of it at
    /// most once a second.
    async fn lagged(&mut self, sink: &mut Sink, n: u64) -> Result<(), Closed> {
        self.skipped += n;
        if self
            .last_skip_report
            .is_some_and(|t| t.elapsed() < SKIP_REPORT_EVERY)
        {
            return Ok(());
        }
        self.last_skip_report = Some(Instant::now());
        tracing::debug!(skipped = self.skipped, "a Foxglove client reads too slowly");
        // One text and one id each time, so that a viewer shows one alert that stays, not a
        // new one every second (the spec: newer statuses with the same id replace older ones;
        // some viewers key their alerts by the text).
        send_json(
            sink,
            &serde_json::json!({
                "op": "status",
                "level": WARNING,
                "id": SLOW_CLIENT_STATUS_ID,
                "message": "this client reads too slowly: telemetry is being skipped to keep up \
                            (each skipped batch is about a millisecond of flight)",
            }),
        )
        .await
    }
}
