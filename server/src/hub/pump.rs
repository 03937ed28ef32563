//! The hub's pump: every millisecond it drains the loop's queues — replies, the loop's own
//! events, telemetry, timing — in tick order, settles the command with the loop (or withdraws it
//! at its deadline), turns the loop's events (kills, phase changes, failsafes, estimator health)
//! into the event log, watches the loop's heartbeat and a real vehicle's links, and publishes
//! telemetry batches to the clients. Events never come from comparing telemetry samples, which a slow reader may drop.

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Duration;

use controller::flight::FlightState;
use protocol::api::LoopHealth;
use protocol::links::LinkName;
use protocol::{EventKind, TelemetrySample};

use super::{Hub, lock};
use crate::arena::links::{LinkStates, drive_fault_sentence};
use crate::flight_loop::{LoopEvent, LoopEventKind, LoopReply};

/// Overrun warnings are summed up over at least this much flight time, s (one per second would
/// drown the event log on a machine that stalls often).
const WARNING_PERIOD_S: f64 = 10.0;
/// Who the loop's own decisions are attributed to in events.
const LOOP_WHO: &str = "loop";
/// Who link changes are attributed to in events.
const LINK_WHO: &str = "links";

struct Pump {
    hub: Arc<Hub>,
    replies: VecDeque<LoopReply>,
    events: VecDeque<LoopEvent>,
    /// Loop events lost so far (the loop's count), as last reported.
    events_lost: u64,
    /// The flight so far, from every sample.
    flight: crate::flight_tally::FlightTally,
    batch: Vec<TelemetrySample>,
    /// Overruns since the last warning event, and the worst lateness among them.
    overruns_unreported: u64,
    worst_lateness_us: f64,
    last_warning_s: f64,
    /// The loop's health as last reported in events.
    health: LoopHealth,
    /// The newest heartbeat seen while the loop ran (to measure a stall once it ends).
    last_beat_ns: u64,
    /// The newest sample's tick and time (events about the loop carry them).
    newest: (u64, f64),
    /// A real vehicle's links as last reported in events.
    links: LinkStates,
    /// The recorder's drops as last reported in events.
    recorder_drops: crate::recording::DropReporter,
}

/// Runs the pump until the task is aborted.
pub async fn run_pump(hub: Arc<Hub>) {
    let mut interval = tokio::time::interval(Duration::from_millis(1));
    interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut pump = Pump {
        hub,
        replies: VecDeque::new(),
        events: VecDeque::new(),
        events_lost: 0,
        flight: crate::flight_tally::FlightTally::default(),
        batch: Vec::with_capacity(256),
        overruns_unreported: 0,
        worst_lateness_us: 0.0,
        last_warning_s: 0.0,
        health: LoopHealth::Running,
        last_beat_ns: 0,
        newest: (0, 0.0),
        links: LinkStates::default(),
        recorder_drops: crate::recording::DropReporter::default(),
    };
    loop {
        interval.tick().await;
        pump.drain();
    }
}

impl Pump {
    fn drain(&mut self) {
        let hub = Arc::clone(&self.hub);
        let ch = &hub.channels;
        while let Some(e) = ch.events.pop() {
            self.events.push_back(e);
        }
        while let Some(r) = ch.replies.pop() {
            self.replies.push_back(r);
        }
        while let Some(s) = ch.telemetry.pop() {
            self.batch.push(s);
        }
        let batch = std::mem::take(&mut self.batch);
        for s in &batch {
            self.settle_until(Some(s.tick));
            self.flight.push(s);
        }
        // What the telemetry did not cover (it was dropped, or the loop has stopped).
        self.settle_until(None);
        hub.expire_pending();
        let mut timings = Vec::new();
        while let Some(t) = ch.timing.pop() {
            timings.push(t);
        }
        {
            let mut latest = lock(&hub.latest);
            if let Some(s) = batch.last() {
                latest.sample = Some(*s);
            }
            if let Some(t) = timings.last() {
                latest.timing = *t;
            }
            latest.flight = self.flight;
        }
        if let Some(s) = batch.last() {
            self.newest = (s.tick, s.time_s);
        }
        self.watch_loop();
        self.watch_links();
        self.report_lost_events();
        self.warn_overruns(&timings);
        if !batch.is_empty() {
            let shared: Arc<[TelemetrySample]> = Arc::from(batch.as_slice());
            // Remembered before it is sent: a client that subscribes in between finds the
            // batch both in the history and in its queue (it keeps one of each tick).
            hub.remember(&shared);
            if let Some(recorder) = &hub.info.recorder {
                recorder.offer_samples(&shared);
                let due = self.recorder_drops.due(
                    recorder.dropped_samples(),
                    recorder.dropped_events(),
                    std::time::Instant::now(),
                );
                if let Some(message) = due {
                    tracing::warn!("{message}");
                    let (tick, time_s) = self.newest;
                    hub.emit(tick, time_s, "recorder", EventKind::Warning { message });
                }
            }
            // No receiver is not an error: nobody is watching.
            let _ = hub.telemetry.send(shared);
        }
        self.batch = batch;
        self.batch.clear();
    }

    /// Settles the replies and reports the loop's events of the ticks up to `tick` (all of them
    /// for `None`), in the order they happened within a tick (kill, commands, flight step).
    fn settle_until(&mut self, tick: Option<u64>) {
        let due = |t: u64| tick.is_none_or(|limit| t <= limit);
        loop {
            let event = self
                .events
                .front()
                .map(|e| (e.tick, e.kind.phase()))
                .filter(|&(t, _)| due(t));
            let reply = self
                .replies
                .front()
                .map(|r| (r.tick, 1))
                .filter(|&(t, _)| due(t));
            match (event, reply) {
                (Some(e), r) if r.is_none_or(|r| e <= r) => {
                    if let Some(e) = self.events.pop_front() {
                        self.loop_event(&e);
                    }
                }
                (_, Some(_)) => {
                    if let Some(r) = self.replies.pop_front() {
                        self.hub.settle_reply(r);
                    }
                }
                _ => return,
            }
        }
    }

    /// One of the loop's own events, as the event log says it.
    fn loop_event(&self, e: &LoopEvent) {
        let hub = &self.hub;
        match e.kind {
            LoopEventKind::Killed { from } => {
                if from != FlightState::Killed {
                    let who = lock(&hub.kill_who).clone();
                    let to = FlightState::Killed;
                    hub.emit(e.tick, e.time_s, &who, EventKind::StateChanged { from, to });
                }
            }
            LoopEventKind::StateChanged { from, to, failsafe } => {
                hub.emit(
                    e.tick,
                    e.time_s,
                    LOOP_WHO,
                    EventKind::StateChanged { from, to },
                );
                if let Some(reason) = failsafe
                    && matches!(to, FlightState::Failsafe | FlightState::Killed)
                {
                    let kind = EventKind::Failsafe { reason, state: to };
                    hub.emit(e.tick, e.time_s, LOOP_WHO, kind);
                }
            }
            LoopEventKind::Estimator { issue, count } => {
                hub.emit(
                    e.tick,
                    e.time_s,
                    LOOP_WHO,
                    EventKind::Estimator { issue, count },
                );
            }
        }
    }

    /// Says so when the loop had to drop events (its queue was full).
    fn report_lost_events(&mut self) {
        let lost = self
            .hub
            .channels
            .event_drops
            .load(std::sync::atomic::Ordering::Relaxed);
        if lost > self.events_lost {
            let (tick, time_s) = self.newest;
            let count = lost - self.events_lost;
            self.hub
                .emit(tick, time_s, LOOP_WHO, EventKind::EventsLost { count });
            self.events_lost = lost;
        }
    }

    /// Reports a loop that stopped ticking, ticks again, or whose thread ended.
    fn watch_loop(&mut self) {
        let hub = Arc::clone(&self.hub);
        let health = hub.loop_health();
        let beat = hub.channels.heartbeat_ns().unwrap_or(0);
        let (tick, time_s) = self.newest;
        let silent_s = |from_ns: u64, to_ns: u64| to_ns.saturating_sub(from_ns) as f64 * 1e-9;
        if health != self.health {
            let kind = match health {
                LoopHealth::Stalled => Some(EventKind::LoopStalled {
                    silent_s: silent_s(beat, hub.channels.mono_ns()),
                }),
                LoopHealth::Running => Some(EventKind::LoopResumed {
                    silent_s: silent_s(self.last_beat_ns, beat),
                }),
                LoopHealth::Stopped | LoopHealth::Panicked if self.health.is_alive() => {
                    Some(EventKind::LoopEnded {
                        panicked: health == LoopHealth::Panicked,
                    })
                }
                _ => None,
            };
            if let Some(kind) = kind {
                if health == LoopHealth::Running {
                    tracing::info!("the flight loop ticks again");
                } else {
                    tracing::warn!("the flight loop is {health:?}");
                }
                hub.emit(tick, time_s, LOOP_WHO, kind);
            }
            self.health = health;
        }
        if health == LoopHealth::Running {
            self.last_beat_ns = beat;
        }
    }

    /// Reports a real vehicle's links going up or down: the VRPN connection, and the faults
    /// the drive side acknowledges.
    fn watch_links(&mut self) {
        let Some(links) = &self.hub.info.links else {
            return;
        };
        let now = links.states();
        let (tick, time_s) = self.newest;
        let emit = |link, up, detail: String| {
            if up {
                tracing::info!("{link:?} link: {detail}");
            } else {
                tracing::warn!("{link:?} link: {detail}");
            }
            let kind = EventKind::LinkChanged { link, up, detail };
            self.hub.emit(tick, time_s, LINK_WHO, kind);
        };
        if now.mocap_connected != self.links.mocap_connected {
            let detail = if now.mocap_connected {
                format!("connected to {}", links.mocap_address)
            } else {
                format!("lost {}; reconnecting", links.mocap_address)
            };
            emit(LinkName::Mocap, now.mocap_connected, detail);
        }
        if now.drive_faults != self.links.drive_faults {
            let timeouts = lock(&links.acks).newest.map_or(0, |(_, a)| a.timeouts);
            let detail = drive_fault_sentence(now.drive_faults, timeouts);
            emit(LinkName::Drive, now.drive_faults == 0, detail);
        }
        self.links = now;
    }

    fn warn_overruns(&mut self, timings: &[protocol::api::LoopTiming]) {
        for t in timings {
            self.overruns_unreported += u64::from(t.overruns);
            self.worst_lateness_us = self.worst_lateness_us.max(t.lateness_max_us);
        }
        let (tick, time_s) = self.newest;
        if self.overruns_unreported > 0 && time_s - self.last_warning_s >= WARNING_PERIOD_S {
            self.hub.emit(
                tick,
                time_s,
                LOOP_WHO,
                EventKind::Warning {
                    message: format!(
                        "{} loop overruns in the last {:.0} s (worst lateness {:.1} ms)",
                        self.overruns_unreported,
                        time_s - self.last_warning_s,
                        self.worst_lateness_us * 1e-3
                    ),
                },
            );
            self.last_warning_s = time_s;
            self.overruns_unreported = 0;
            self.worst_lateness_us = 0.0;
        }
    }
}
