//! One tick of the loop: kill flag, commands, the simulated vehicle with its flight step, and
//! the telemetry push. Kept free of time so that it can be driven paced, unpaced, or by a test.

use std::sync::Arc;
use std::sync::atomic::Ordering;

use controller::flight::StateCommand;
use controller::sim::Simulation;
use protocol::TelemetrySample;

use super::{Envelope, KILL_REPLY_ID, LoopChannels, LoopCommand, LoopReply, Outcome};

/// The loop's state: the simulated vehicle and the queues.
#[derive(Debug)]
pub struct LoopCore {
    sim: Simulation,
    channels: Arc<LoopChannels>,
}

impl LoopCore {
    /// A loop over `sim`, talking through `channels`.
    #[must_use]
    pub fn new(sim: Simulation, channels: Arc<LoopChannels>) -> Self {
        Self { sim, channels }
    }

    /// The shared queues.
    #[must_use]
    pub fn channels(&self) -> &Arc<LoopChannels> {
        &self.channels
    }

    /// The simulation (for tests between ticks).
    #[must_use]
    pub fn sim(&self) -> &Simulation {
        &self.sim
    }

    /// Runs one tick stamped `unix_time_ns`: kill flag → queued commands → flight step and
    /// plant → telemetry. Allocates nothing and never blocks.
    pub fn tick(&mut self, unix_time_ns: u64) {
        let tick = self.sim.tick();
        let time_s = self.sim.time_s();
        if self.channels.kill.swap(false, Ordering::AcqRel) {
            let from = self.sim.flight().state();
            // Kill is valid from every state.
            let _ = self.sim.command(StateCommand::Kill);
            self.reply(LoopReply {
                id: KILL_REPLY_ID,
                tick,
                time_s,
                outcome: Outcome::Killed { from },
            });
        }
        while let Some(Envelope { id, command }) = self.channels.commands.pop() {
            let outcome = self.apply(command, time_s);
            self.reply(LoopReply {
                id,
                tick,
                time_s,
                outcome,
            });
        }
        let s = self.sim.step();
        let sample =
            TelemetrySample::from_flight(&s.flight, unix_time_ns, Some(&s.truth.position_m));
        if self.channels.telemetry.push(sample).is_err() {
            self.channels
                .telemetry_drops
                .fetch_add(1, Ordering::Relaxed);
        }
    }

    fn apply(&mut self, command: LoopCommand, time_s: f64) -> Outcome {
        let flight = self.sim.flight_mut();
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
                self.sim.set_mocap_blocked(b);
                Outcome::MocapBlocked(b)
            }
        }
    }

    fn reply(&self, reply: LoopReply) {
        if self.channels.replies.push(reply).is_err() {
            // The replaced value is freed here; never expected (the hub bounds the commands
            // in flight to the reply queue's size).
            self.channels.reply_drops.fetch_add(1, Ordering::Relaxed);
        }
    }
}
