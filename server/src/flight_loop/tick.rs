//! One tick of the loop: the kill counter, the queued commands, the flight step over the vehicle
//! seam, and the telemetry push. The loop does not know what it flies (the simulated Bee++, the
//! arena, a script: any [`Vehicle`]). Time comes in as an argument, so the same tick runs paced,
//! unpaced, or driven by a test.

use std::sync::Arc;
use std::sync::atomic::Ordering;

use controller::flight::{FlightLoop, StateCommand, Vehicle};
use protocol::TelemetrySample;

use controller::estimate::Health;
use protocol::EstimatorIssue;

use super::{
    Envelope, LoopChannels, LoopCommand, LoopEvent, LoopEventKind, LoopReply, Outcome, Refusal,
    TickClock,
};

/// What the loop flies: the flight step closed over a vehicle behind the seam.
pub type FlownVehicle = FlightLoop<Box<dyn Vehicle + Send>>;

/// The loop's state: the flight over its vehicle, and the queues.
#[derive(Debug)]
pub struct LoopCore {
    flight: FlownVehicle,
    channels: Arc<LoopChannels>,
    /// Kill requests applied so far.
    kills_seen: u64,
    /// State commands with an id up to this one were queued before the newest kill: refused.
    refuse_state_up_to: u64,
    /// Per estimator issue: the count last reported and when, flight clock, s.
    estimator_reported: [(u64, f64); 4],
}

/// Estimator events of one kind are reported at most this often, each with the running count,
/// so that a run of them (a warm-up restarting at every frame) does not flood the log, s.
const ESTIMATOR_REPORT_PERIOD_S: f64 = 1.0;

impl LoopCore {
    /// A loop flying `flight`, talking through `channels`.
    #[must_use]
    pub fn new(flight: FlownVehicle, channels: Arc<LoopChannels>) -> Self {
        Self {
            flight,
            channels,
            kills_seen: 0,
            refuse_state_up_to: 0,
            estimator_reported: [(0, f64::NEG_INFINITY); 4],
        }
    }

    /// The shared queues.
    #[must_use]
    pub fn channels(&self) -> &Arc<LoopChannels> {
        &self.channels
    }

    /// Tells the flight whether the loop has kept time lately (the pre-arm check
    /// `loop_on_time`); a loop that nobody paces is on time.
    pub fn set_on_time(&mut self, on_time: bool) {
        self.flight.set_loop_on_time(on_time);
    }

    /// The loop missed `periods` ticks (it stalled): see [`FlownVehicle::stalled_for`].
    /// Returns whether the flight clock moved on (a vehicle whose world did not wait).
    pub fn stalled_for(&mut self, periods: u64) -> bool {
        self.flight.stalled_for(periods)
    }

    /// The flight and its vehicle (for tests between ticks).
    #[must_use]
    pub fn flight(&self) -> &FlownVehicle {
        &self.flight
    }

    /// Runs one tick at `clock`: heartbeat → kill → queued commands → flight step and plant →
    /// telemetry. Allocates nothing and never blocks.
    pub fn tick(&mut self, clock: TickClock) {
        self.channels.beat(clock.mono_ns);
        let tick = self.flight.tick();
        let time_s = self.flight.time_s();
        let (requested, watermark) = self.channels.kills_requested();
        if requested > self.kills_seen {
            self.kills_seen = requested;
            self.refuse_state_up_to = self.refuse_state_up_to.max(watermark);
            let from = self.flight.flight().state();
            // Kill is valid from every state.
            let _ = self.flight.command(StateCommand::Kill);
            self.report(tick, time_s, LoopEventKind::Killed { from });
            self.channels.kills_applied(requested);
        }
        // Take a command only while its reply has room: the loop is the only producer of
        // replies, so the push below cannot fail.
        while self.channels.replies.len() < self.channels.replies.capacity() {
            let Some(envelope) = self.channels.commands.pop() else {
                break;
            };
            let id = envelope.id;
            let outcome = self.decide(envelope, clock.mono_ns, time_s);
            let _ = self.channels.replies.push(LoopReply {
                id,
                tick,
                time_s,
                outcome,
            });
        }
        // Where the vehicle truly is at the tick (a simulator knows), before it moves.
        let truth = self.flight.vehicle().truth();
        let before = self.flight.flight().state();
        let s = self.flight.step();
        if s.state != before {
            let kind = LoopEventKind::StateChanged {
                from: before,
                to: s.state,
                failsafe: s.failsafe,
            };
            self.report(tick, time_s, kind);
        }
        self.report_estimator(tick, time_s, &s.ekf_health);
        let sample = TelemetrySample::from_flight(&s, clock.unix_time_ns, truth.as_ref());
        if self.channels.telemetry.push(sample).is_err() {
            self.channels
                .telemetry_drops
                .fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Reports an event; a full queue drops it and counts the drop.
    fn report(&self, tick: u64, time_s: f64, kind: LoopEventKind) {
        if self
            .channels
            .events
            .push(LoopEvent { tick, time_s, kind })
            .is_err()
        {
            self.channels.event_drops.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Reports each estimator counter that grew since it was last reported, at most once per
    /// [`ESTIMATOR_REPORT_PERIOD_S`] per kind (the count says how many there were).
    fn report_estimator(&mut self, tick: u64, time_s: f64, h: &Health) {
        let counts = [
            (EstimatorIssue::CovarianceReset, h.covariance_resets),
            (EstimatorIssue::Reinitialised, h.reinitialisations),
            (EstimatorIssue::WarmupRestarted, h.warmup_restarts),
            (EstimatorIssue::InputRejected, h.input_rejections),
        ];
        for (i, (issue, count)) in counts.into_iter().enumerate() {
            let (reported, at_s) = self.estimator_reported[i];
            if count > reported && time_s - at_s >= ESTIMATOR_REPORT_PERIOD_S {
                self.report(tick, time_s, LoopEventKind::Estimator { issue, count });
                self.estimator_reported[i] = (count, time_s);
            }
        }
    }

    /// Applies or refuses one command. The claim is taken first, so that the hub's withdrawal
    /// and the loop's decision can never both happen.
    fn decide(&mut self, envelope: Envelope, now_ns: u64, time_s: f64) -> Outcome {
        let Envelope {
            id,
            expires_ns,
            command,
        } = envelope;
        let refused = |reason, command| Outcome::Refused { reason, command };
        if !self.channels.take(id) {
            return refused(Refusal::Withdrawn, command);
        }
        if now_ns > expires_ns {
            return refused(Refusal::Expired, command);
        }
        if matches!(command, LoopCommand::State(_)) && id <= self.refuse_state_up_to {
            return refused(Refusal::KilledAfter, command);
        }
        self.apply(command, time_s)
    }

    fn apply(&mut self, command: LoopCommand, time_s: f64) -> Outcome {
        let flight = self.flight.flight_mut();
        match command {
            LoopCommand::State(c) => {
                let from = flight.state();
                Outcome::State {
                    from,
                    result: flight.command(c, time_s),
                }
            }
            LoopCommand::Config {
                config,
                ground_only,
            } => Outcome::Config(if ground_only && flight.state().is_in_flight() {
                Err(config)
            } else {
                Ok(flight.set_config(config))
            }),
            LoopCommand::Trajectory(t) => Outcome::Trajectory(flight.set_trajectory(t, time_s)),
            LoopCommand::Mode(m) => {
                let old = flight.mode();
                flight.set_mode(m);
                Outcome::Mode(old)
            }
            LoopCommand::MocapBlocked(b) => {
                self.flight.set_mocap_blocked(b);
                Outcome::MocapBlocked(b)
            }
        }
    }
}
