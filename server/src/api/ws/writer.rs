//! The writing side of a connection: replies first, then events, then telemetry decimated to
//! the client's rate, each write with a time-out.

use std::sync::Arc;
use std::time::Duration;

use axum::extract::ws::{CloseFrame, Message, WebSocket};
use futures_util::SinkExt;
use protocol::telemetry::encode_frames;
use protocol::ws::TelemetrySubscription;
use protocol::{ServerMessage, TelemetryFormat};
use tokio::sync::broadcast::error::{RecvError, TryRecvError};
use tokio::sync::{mpsc, oneshot, watch};

use crate::api::limits::ConnectionLimits;
use crate::hub::TelemetryBatch;

use super::{
    CLOSE_GRACE, FRAME_SAMPLES, MAX_SERVER_MESSAGE_BYTES, TICKS_PER_S, WRITE_TIMEOUT, ping_interval,
};

pub(super) type Sink = futures_util::stream::SplitSink<WebSocket, Message>;

/// The writing side and its telemetry decimation.
pub(super) struct Writer {
    subscription: watch::Receiver<TelemetrySubscription>,
    /// Next tick to send (decimation by tick index, so every client sees the same ticks).
    next_tick: u64,
    /// Last tick received from the hub, to count gaps.
    last_seen: Option<u64>,
    skipped: u64,
    picked: Vec<protocol::TelemetrySample>,
    pub(super) who: String,
    /// A real vehicle's links, sent once a second ([`LINKS_EVERY`]) while telemetry is taken.
    pub(super) links: Option<crate::arena::links::ArenaLinks>,
    /// How often the client is pinged (a third of the idle time-out the reader enforces).
    pub(super) ping_every: Duration,
}

/// How often a connection that takes telemetry is sent a real vehicle's links.
const LINKS_EVERY: Duration = Duration::from_secs(1);

/// A write that failed or timed out: the connection ends.
pub(super) struct WriteFailed;

pub(super) async fn send(sink: &mut Sink, m: Message) -> Result<(), WriteFailed> {
    match tokio::time::timeout(WRITE_TIMEOUT, sink.send(m)).await {
        Ok(Ok(())) => Ok(()),
        _ => Err(WriteFailed),
    }
}

/// The JSON telemetry message of the first samples of `samples` that fit in
/// [`MAX_SERVER_MESSAGE_BYTES`] (at least one, at most [`FRAME_SAMPLES`]), and how many it holds.
fn json_message(samples: &[protocol::TelemetrySample], skipped: u64) -> (String, usize) {
    let mut n = samples.len().min(FRAME_SAMPLES);
    loop {
        let m = ServerMessage::Telemetry {
            skipped,
            samples: samples[..n].to_vec(),
        };
        let text = serde_json::to_string(&m).unwrap_or_default();
        if text.len() <= MAX_SERVER_MESSAGE_BYTES || n == 1 {
            return (text, n);
        }
        // Scaled to the size it came to, with a margin for samples longer than these.
        n = (n * (MAX_SERVER_MESSAGE_BYTES / 10 * 9) / text.len()).clamp(1, n - 1);
    }
}

pub(super) async fn send_json(sink: &mut Sink, m: &ServerMessage) -> Result<(), WriteFailed> {
    let text = serde_json::to_string(m).unwrap_or_default();
    send(sink, Message::Text(text.into())).await
}

impl Writer {
    pub(super) fn new(subscription: watch::Receiver<TelemetrySubscription>, who: &str) -> Self {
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

    pub(super) async fn run(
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
                // A client that takes nothing takes no close frame either: the connection ends
                // when the attempt runs out.
                let _ = tokio::time::timeout(CLOSE_GRACE, sink.close()).await;
                return;
            }
        }
    }

    pub(super) fn period_ticks(&self) -> Option<u64> {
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
    pub(super) fn pick_history(&mut self, history: &[protocol::TelemetrySample]) {
        let (Some(period), Some(last)) = (self.period_ticks(), history.last()) else {
            return;
        };
        for s in history {
            if s.tick >= self.next_tick {
                self.picked.push(*s);
                self.next_tick = s.tick.saturating_add(period);
            }
        }
        // Ticks up to the history's last are not sent again; the ones between its samples were
        // before this client joined, and are not counted as skipped.
        self.next_tick = self.next_tick.max(last.tick + 1);
    }

    /// Adds the samples of `batch` this client's rate asks for, counting the ones it missed.
    pub(super) fn pick(&mut self, batch: &[protocol::TelemetrySample]) {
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
                self.next_tick = s.tick.saturating_add(period);
            }
        }
    }

    /// Sends `s` whatever the client's rate (a replay's position after a control: the sample
    /// a seek or step landed on), and goes on from it.
    pub(super) fn include(&mut self, s: &protocol::TelemetrySample) {
        if self.picked.last().is_none_or(|p| p.tick != s.tick) {
            self.picked.push(*s);
        }
        self.next_tick = self
            .next_tick
            .max(s.tick.saturating_add(self.period_ticks().unwrap_or(1)));
        self.last_seen = Some(s.tick);
    }

    /// Forgets what was sent: the samples that follow start afresh (a replay's seek).
    pub(super) fn restart(&mut self) {
        self.next_tick = 0;
        self.last_seen = None;
        self.skipped = 0;
        self.picked.clear();
    }

    /// Sends the picked samples (in frames of at most [`FRAME_SAMPLES`]).
    pub(super) async fn flush(&mut self, sink: &mut Sink) -> Result<(), WriteFailed> {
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
                let mut rest = &picked[..];
                let mut skipped = skipped;
                while !rest.is_empty() {
                    let (text, n) = json_message(rest, std::mem::take(&mut skipped));
                    send(sink, Message::Text(text.into())).await?;
                    rest = &rest[n..];
                }
            }
        }
        self.picked = picked;
        self.picked.clear();
        Ok(())
    }
}
