//! The real-time flight loop (DESIGN §2–3): one named OS thread that runs the `controller`
//! flight step against the simulated Bee++ at 2 kHz.
//!
//! The loop talks to the async side only through [`LoopChannels`]: bounded lock-free queues
//! (commands in, drained at the start of a tick; replies, telemetry, timing and kill reports
//! out) and a few atomics. After start-up it allocates nothing, takes no lock and never waits on
//! anything but its own deadline: a full telemetry ring drops and counts, and a command is taken
//! only while its reply has room. Kill is a counter checked before the queue, so it never waits
//! behind other commands, and state commands queued before a kill are refused after it.
//! Replaced values (a configuration, a trajectory, a refused command) travel back inside the
//! reply, so they are freed on the async side.

mod link;
mod pacing;
mod realtime;
mod tick;
mod timing;

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::thread::JoinHandle;

use controller::flight::{
    CommandError, FailsafeReason, FlightConfig, FlightState, Mode, StateCommand,
};
use controller::trajectory::Trajectory;
use protocol::EstimatorIssue;

pub use link::{LoopChannels, LoopLife, TickClock};
pub use pacing::wait_until;
pub use pacing::{Pacing, PacingError};
pub use realtime::last_core;
pub use realtime::{Placement, RealtimeOutcome, apply as apply_placement};
pub use tick::{FlownVehicle, LoopCore};

/// A command for the loop, applied at the start of the next tick. A configuration travels
/// inline (about 7.5 kB): the queue's slots are allocated once, and nothing is boxed or freed
/// on the loop.
#[expect(
    clippy::large_enum_variant,
    reason = "inline on purpose: no allocation in the loop"
)]
#[derive(Debug, Clone)]
pub enum LoopCommand {
    /// A flight-state command.
    State(StateCommand),
    /// Swap in a certified configuration, bumplessly.
    Config {
        /// The configuration.
        config: FlightConfig,
        /// It changes parameters that may not change in flight: refused if the vehicle flies.
        ground_only: bool,
    },
    /// Replace the mission trajectory (validated by the sender).
    Trajectory(Trajectory),
    /// Switch controller and estimator.
    Mode(Mode),
    /// Block or restore the simulated mocap.
    MocapBlocked(bool),
}

/// What applying a command did; replaced values ride back to be freed off the loop (inline:
/// the loop allocates no box).
#[derive(Debug, Clone)]
pub enum Outcome {
    /// The state command's result, with the state before it.
    State {
        /// State before.
        from: FlightState,
        /// State after, or why it was refused.
        result: Result<FlightState, CommandError>,
    },
    /// `Ok(the replaced configuration)`, or `Err(the refused one)` when it changed ground-only
    /// parameters while the vehicle flew (inline: the loop must not allocate a box).
    Config(Result<FlightConfig, FlightConfig>),
    /// The mission trajectory before, if the controller handed one back.
    Trajectory(Option<Trajectory>),
    /// The mode before.
    Mode(Mode),
    /// The mocap block flag now in force.
    MocapBlocked(bool),
    /// The loop did not apply the command, for `reason`; the command rides back to be freed.
    Refused {
        /// Why.
        reason: Refusal,
        /// The command, unapplied.
        command: LoopCommand,
    },
}

/// Why the loop refused a command without applying it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// It reached the loop after its expiry.
    Expired,
    /// The hub withdrew it (its deadline passed) before the loop took it.
    Withdrawn,
    /// A state command queued before a kill: the kill came after it and stands.
    KilledAfter,
}

/// Something the loop itself did or noticed in a tick, reported where it happened instead of
/// being reconstructed from telemetry (which a slow reader may drop).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopEvent {
    /// The tick.
    pub tick: u64,
    /// Flight-clock time of that tick, s.
    pub time_s: f64,
    /// What happened.
    pub kind: LoopEventKind,
}

/// What a [`LoopEvent`] reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopEventKind {
    /// A requested kill took effect at the start of the tick.
    Killed {
        /// The state before.
        from: FlightState,
    },
    /// The flight step changed the state on its own: a phase ended, or a failsafe fired.
    StateChanged {
        /// The state before.
        from: FlightState,
        /// The state after.
        to: FlightState,
        /// The failsafe that fired, when one did.
        failsafe: Option<FailsafeReason>,
    },
    /// The body-rate estimator reset, re-initialised or refused its input.
    Estimator {
        /// What it did.
        issue: EstimatorIssue,
        /// How often it has done so since start-up.
        count: u64,
    },
}

impl LoopEventKind {
    /// Where in its tick the event happened: a kill before the tick's commands (0), the flight
    /// step's own changes after them (2); commands' replies are 1.
    #[must_use]
    pub fn phase(&self) -> u8 {
        match self {
            Self::Killed { .. } => 0,
            Self::StateChanged { .. } | Self::Estimator { .. } => 2,
        }
    }
}

/// A command with its correlation id and expiry.
#[derive(Debug, Clone)]
pub struct Envelope {
    /// Correlation id (the hub's, increasing from 1).
    pub id: u64,
    /// The loop refuses the command at a tick that starts after this time (monotonic ns of
    /// [`LoopChannels::mono_ns`]).
    pub expires_ns: u64,
    /// The command.
    pub command: LoopCommand,
}

/// The loop's answer to one command.
#[derive(Debug, Clone)]
pub struct LoopReply {
    /// The command's id.
    pub id: u64,
    /// The tick at whose start it was applied.
    pub tick: u64,
    /// Flight-clock time of that tick, s.
    pub time_s: f64,
    /// What happened.
    pub outcome: Outcome,
}

/// The running loop thread.
#[derive(Debug)]
pub struct LoopHandle {
    channels: Arc<LoopChannels>,
    thread: Option<JoinHandle<()>>,
    /// What the OS granted for priority and pinning.
    pub realtime: RealtimeOutcome,
}

impl LoopHandle {
    /// The shared queues.
    #[must_use]
    pub fn channels(&self) -> &Arc<LoopChannels> {
        &self.channels
    }

    /// Stops the loop and waits for the thread to end.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        self.channels.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for LoopHandle {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// Starts the loop thread `beeline-flight` running `core` with `pacing` and `placement`.
///
/// # Errors
/// When the OS cannot create the thread.
pub fn spawn(
    mut core: LoopCore,
    pacing: Pacing,
    placement: Placement,
) -> std::io::Result<LoopHandle> {
    let channels = Arc::clone(core.channels());
    let (tx, rx) = std::sync::mpsc::sync_channel(1);
    let thread = std::thread::Builder::new()
        .name("beeline-flight".to_owned())
        .spawn(move || {
            let _end = EndGuard(Arc::clone(core.channels()));
            let outcome = realtime::apply(placement);
            let _ = tx.send(outcome);
            pacing.run(&mut core);
        })?;
    let realtime = rx.recv().unwrap_or_default();
    Ok(LoopHandle {
        channels,
        thread: Some(thread),
        realtime,
    })
}

/// Marks the loop thread's end in the channels, in a panic too (it is dropped while unwinding).
struct EndGuard(Arc<LoopChannels>);

impl Drop for EndGuard {
    fn drop(&mut self) {
        self.0.ended(std::thread::panicking());
    }
}
