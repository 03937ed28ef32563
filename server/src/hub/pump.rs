//! The hub's pump: every millisecond it drains the loop's queues — replies, telemetry, timing —
//! in tick order, resolves the writers waiting for replies, notices the state changes the loop
//! made itself (phase changes, failsafes), and publishes telemetry batches to the clients.

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Duration;

use controller::flight::FlightState;
use protocol::{EventKind, TelemetrySample};

use super::{Hub, lock};
use crate::flight_loop::{KILL_REPLY_ID, LoopReply, Outcome};

/// Overrun warnings are summed up over at least this much flight time, s (one per second would
/// drown the event log on a machine that stalls often).
const WARNING_PERIOD_S: f64 = 10.0;
/// Who the loop's own decisions are attributed to in events.
const LOOP_WHO: &str = "loop";

struct Pump {
    hub: Arc<Hub>,
    pending: VecDeque<LoopReply>,
    /// The state events have reported so far (replies and samples, in tick order).
    state: FlightState,
    /// The state of the newest sample (for the take-off time).
    sample_state: FlightState,
    batch: Vec<TelemetrySample>,
    /// Overruns since the last warning event, and the worst lateness among them.
    overruns_unreported: u64,
    worst_lateness_us: f64,
    last_warning_s: f64,
}

/// Runs the pump until the task is aborted.
pub async fn run_pump(hub: Arc<Hub>) {
    let mut interval = tokio::time::interval(Duration::from_millis(1));
    interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut pump = Pump {
        hub,
        pending: VecDeque::new(),
        state: FlightState::Disarmed,
        sample_state: FlightState::Disarmed,
        batch: Vec::with_capacity(256),
        overruns_unreported: 0,
        worst_lateness_us: 0.0,
        last_warning_s: 0.0,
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
        while let Some(r) = ch.replies.pop() {
            self.pending.push_back(r);
        }
        while let Some(s) = ch.telemetry.pop() {
            self.batch.push(s);
        }
        let batch = std::mem::take(&mut self.batch);
        let mut takeoff = None;
        for s in &batch {
            while self.pending.front().is_some_and(|r| r.tick <= s.tick) {
                if let Some(r) = self.pending.pop_front() {
                    self.resolve(r);
                }
            }
            if s.state != self.state {
                self.loop_changed_state(s);
            }
            if s.state == FlightState::TakingOff && self.sample_state != FlightState::TakingOff {
                takeoff = Some(s.time_s);
            }
            self.sample_state = s.state;
        }
        if batch.is_empty() {
            // No telemetry (it was dropped, or the loop has stopped): answer the writers anyway.
            while let Some(r) = self.pending.pop_front() {
                self.resolve(r);
            }
        }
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
            if takeoff.is_some() {
                latest.takeoff_time_s = takeoff;
            }
        }
        for t in &timings {
            self.overruns_unreported += u64::from(t.overruns);
            self.worst_lateness_us = self.worst_lateness_us.max(t.lateness_max_us);
        }
        let (tick, time_s) = batch.last().map_or((0, 0.0), |s| (s.tick, s.time_s));
        if self.overruns_unreported > 0 && time_s - self.last_warning_s >= WARNING_PERIOD_S {
            hub.emit(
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
        if !batch.is_empty() {
            let shared: Arc<[TelemetrySample]> = Arc::from(batch.as_slice());
            // No receiver is not an error: nobody is watching.
            let _ = hub.telemetry.send(shared);
        }
        self.batch = batch;
        self.batch.clear();
    }

    fn resolve(&mut self, reply: LoopReply) {
        let hub = Arc::clone(&self.hub);
        if reply.id == KILL_REPLY_ID {
            let waiters = std::mem::take(&mut *lock(&hub.kill_waiters));
            if let Outcome::Killed { from } = reply.outcome
                && from != FlightState::Killed
            {
                let who = waiters.first().map_or(LOOP_WHO, |(w, _)| w.as_str());
                hub.emit(
                    reply.tick,
                    reply.time_s,
                    who,
                    EventKind::StateChanged {
                        from,
                        to: FlightState::Killed,
                    },
                );
            }
            self.state = FlightState::Killed;
            for (_, tx) in waiters {
                let _ = tx.send(reply.clone());
            }
            return;
        }
        if let Outcome::State { result: Ok(to), .. } = reply.outcome {
            self.state = to;
        }
        if let Some(tx) = lock(&hub.pending).remove(&reply.id) {
            // The writer may have given up (timeout): the reply, and what it carries, drop here.
            let _ = tx.send(reply);
        }
    }

    fn loop_changed_state(&mut self, s: &TelemetrySample) {
        let from = std::mem::replace(&mut self.state, s.state);
        self.hub.emit(
            s.tick,
            s.time_s,
            LOOP_WHO,
            EventKind::StateChanged { from, to: s.state },
        );
        if let Some(reason) = s.failsafe
            && matches!(s.state, FlightState::Failsafe | FlightState::Killed)
        {
            self.hub.emit(
                s.tick,
                s.time_s,
                LOOP_WHO,
                EventKind::Failsafe {
                    reason,
                    state: s.state,
                },
            );
        }
    }
}
