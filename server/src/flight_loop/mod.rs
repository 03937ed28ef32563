//! The real-time flight loop (DESIGN §2–3): one named OS thread that runs the `controller`
//! flight step against the simulated Bee++ at 2 kHz.
//!
//! The loop talks to the async side only through bounded lock-free queues ([`LoopChannels`]):
//! commands in (drained at the start of a tick), replies, telemetry and timing out. After
//! start-up it allocates nothing, takes no lock and never waits on anything but its own
//! deadline: a full output queue drops and counts. Kill has its own flag, checked before the
//! queue, so it never waits behind other commands. Replaced values (a configuration, a
//! trajectory) travel back inside the reply, so they are freed on the async side.

mod core;
mod pacing;
mod realtime;
mod timing;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;

use controller::flight::{CommandError, FlightConfig, FlightState, Mode, StateCommand};
use controller::trajectory::Trajectory;
use crossbeam_queue::ArrayQueue;
use protocol::TelemetrySample;
use protocol::api::LoopTiming;

pub use self::core::LoopCore;
pub use pacing::{Pacing, PacingError};
pub use realtime::last_core;
pub use realtime::{Placement, RealtimeOutcome};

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

/// What applying a command did; replaced values ride back to be freed off the loop.
#[expect(
    clippy::large_enum_variant,
    reason = "inline on purpose: no allocation in the loop"
)]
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
    /// A kill took effect (from the kill flag), with the state before.
    Killed {
        /// State before.
        from: FlightState,
    },
}

/// A command with its correlation id.
#[derive(Debug, Clone)]
pub struct Envelope {
    /// Correlation id (the hub's).
    pub id: u64,
    /// The command.
    pub command: LoopCommand,
}

/// The loop's answer to one command (or to the kill flag, with id 0).
#[derive(Debug, Clone)]
pub struct LoopReply {
    /// The command's id; 0 for a kill.
    pub id: u64,
    /// The tick at whose start it was applied.
    pub tick: u64,
    /// Flight-clock time of that tick, s.
    pub time_s: f64,
    /// What happened.
    pub outcome: Outcome,
}

/// Id of the replies that report a kill.
pub const KILL_REPLY_ID: u64 = 0;

/// The queues and flags shared between the loop and the async side.
#[derive(Debug)]
pub struct LoopChannels {
    /// Commands in.
    pub commands: ArrayQueue<Envelope>,
    /// Replies out.
    pub replies: ArrayQueue<LoopReply>,
    /// Telemetry out, one sample per tick.
    pub telemetry: ArrayQueue<TelemetrySample>,
    /// Timing figures out, one per window.
    pub timing: ArrayQueue<LoopTiming>,
    /// Set to kill at the next tick, whatever is queued.
    pub kill: AtomicBool,
    /// Set to end the loop thread.
    pub stop: AtomicBool,
    /// Telemetry samples dropped because the ring was full.
    pub telemetry_drops: AtomicU64,
    /// Replies dropped because their queue was full (the replaced value was freed in the loop).
    pub reply_drops: AtomicU64,
}

impl LoopChannels {
    /// Queues with room for `commands` commands and replies and `telemetry` samples.
    #[must_use]
    pub fn new(commands: usize, telemetry: usize) -> Self {
        Self {
            commands: ArrayQueue::new(commands.max(1)),
            replies: ArrayQueue::new(2 * commands.max(1)),
            telemetry: ArrayQueue::new(telemetry.max(1)),
            timing: ArrayQueue::new(64),
            kill: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            telemetry_drops: AtomicU64::new(0),
            reply_drops: AtomicU64::new(0),
        }
    }

    /// Asks the loop to kill at its next tick.
    pub fn request_kill(&self) {
        self.kill.store(true, Ordering::Release);
    }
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
