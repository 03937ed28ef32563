//! What the loop thread and the async side share: bounded lock-free queues, the kill counters,
//! the claim that decides whether a command is applied or withdrawn, the heartbeat and the
//! thread's end. Nothing here blocks or allocates after construction.
//!
//! * **Kill** is two counters: a requester bumps `kill_requested` (after raising the watermark
//!   to the newest command id handed out), the loop applies the kill at the start of its next
//!   tick and stores the count it applied in `kill_applied`. A confirmation is a comparison of
//!   two numbers, so it cannot be lost, and nothing waits in a list.
//! * **Claim**: before it applies a command the loop must win a compare-and-swap on the command's
//!   id; the hub withdraws a command whose deadline passed with the same swap. Exactly one of
//!   them wins, so a command reported as withdrawn is never applied.

use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64, Ordering};
use std::time::Instant;

use crossbeam_queue::ArrayQueue;
use protocol::TelemetrySample;
use protocol::api::LoopTiming;

use super::{Envelope, LoopEvent, LoopReply};

/// Claim states, in the low two bits of the claim word (the command id is above them).
const OFFERED: u64 = 1;
const TAKEN: u64 = 2;
const WITHDRAWN: u64 = 3;

/// How the loop thread ended.
const RUNNING: u8 = 0;
const STOPPED: u8 = 1;
const PANICKED: u8 = 2;

/// Where the loop thread is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopLife {
    /// The thread runs (it may still be stalled: see the heartbeat).
    Running,
    /// The thread ended after a stop request.
    Stopped,
    /// The thread ended in a panic.
    Panicked,
}

/// The two clocks of one tick: the wall clock for stamping samples, the monotonic clock for
/// deadlines and the heartbeat.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickClock {
    /// Wall-clock time, ns since the Unix epoch.
    pub unix_time_ns: u64,
    /// Monotonic time, ns since the channels were made.
    pub mono_ns: u64,
}

/// The queues and flags shared between the loop and the async side.
#[derive(Debug)]
pub struct LoopChannels {
    /// Commands in.
    pub commands: ArrayQueue<Envelope>,
    /// Replies out. The loop takes a command only while this queue has room for its reply, so no
    /// reply is ever dropped.
    pub replies: ArrayQueue<LoopReply>,
    /// Telemetry out, one sample per tick.
    pub telemetry: ArrayQueue<TelemetrySample>,
    /// Timing figures out, one per window.
    pub timing: ArrayQueue<LoopTiming>,
    /// What the loop did or noticed on its own, for the event log; when full, an event is
    /// dropped and counted in `event_drops` (the kill confirmation counters are unaffected).
    pub events: ArrayQueue<LoopEvent>,
    /// Loop events dropped because their queue was full.
    pub event_drops: AtomicU64,
    /// Set to end the loop thread.
    pub stop: AtomicBool,
    /// Telemetry samples dropped because the ring was full.
    pub telemetry_drops: AtomicU64,
    kill_requested: AtomicU64,
    kill_applied: AtomicU64,
    kill_watermark: AtomicU64,
    claim: AtomicU64,
    epoch: Instant,
    heartbeat_ns: AtomicU64,
    wall_period_ns: AtomicU64,
    life: AtomicU8,
    /// A stall the next tick suffers, µs (0: none): a fault-injection hook for tests.
    stall_next_tick_us: AtomicU64,
}

impl LoopChannels {
    /// Queues with room for `commands` commands and replies and `telemetry` samples.
    #[must_use]
    pub fn new(commands: usize, telemetry: usize) -> Self {
        Self {
            commands: ArrayQueue::new(commands.max(1)),
            replies: ArrayQueue::new(commands.max(1)),
            telemetry: ArrayQueue::new(telemetry.max(1)),
            timing: ArrayQueue::new(64),
            events: ArrayQueue::new(1024),
            event_drops: AtomicU64::new(0),
            stop: AtomicBool::new(false),
            telemetry_drops: AtomicU64::new(0),
            kill_requested: AtomicU64::new(0),
            kill_applied: AtomicU64::new(0),
            kill_watermark: AtomicU64::new(0),
            claim: AtomicU64::new(0),
            epoch: Instant::now(),
            heartbeat_ns: AtomicU64::new(0),
            wall_period_ns: AtomicU64::new(0),
            life: AtomicU8::new(RUNNING),
            stall_next_tick_us: AtomicU64::new(0),
        }
    }

    /// Fault injection for tests: the next paced tick is held `d` before it runs, as when the
    /// machine takes the CPU away from the loop thread.
    pub fn stall_next_tick(&self, d: std::time::Duration) {
        let us = u64::try_from(d.as_micros()).unwrap_or(u64::MAX);
        self.stall_next_tick_us.store(us, Ordering::Release);
    }

    /// The stall injected for this tick, taken (it happens once).
    pub(super) fn take_stall(&self) -> Option<std::time::Duration> {
        // A plain load on every tick; the read-modify-write only when a stall was asked for.
        if self.stall_next_tick_us.load(Ordering::Relaxed) == 0 {
            return None;
        }
        match self.stall_next_tick_us.swap(0, Ordering::AcqRel) {
            0 => None,
            us => Some(std::time::Duration::from_micros(us)),
        }
    }

    /// Both clocks now.
    #[must_use]
    pub fn clock(&self) -> TickClock {
        TickClock {
            unix_time_ns: crate::wall_clock::unix_ns(),
            mono_ns: self.mono_ns(),
        }
    }

    /// Monotonic time, ns since the channels were made.
    #[must_use]
    pub fn mono_ns(&self) -> u64 {
        u64::try_from(self.epoch.elapsed().as_nanos()).unwrap_or(u64::MAX)
    }

    /// Asks the loop to kill at its next tick, ahead of every queued command; every state
    /// command with an id up to `newest_command_id` is refused after it. Returns the ticket that
    /// [`Self::kill_confirmed`] compares with. Never blocks.
    pub fn request_kill(&self, newest_command_id: u64) -> u64 {
        self.kill_watermark
            .fetch_max(newest_command_id, Ordering::SeqCst);
        self.kill_requested.fetch_add(1, Ordering::SeqCst) + 1
    }

    /// True when the loop has applied the kill of `ticket` (or a later one).
    #[must_use]
    pub fn kill_confirmed(&self, ticket: u64) -> bool {
        self.kill_applied.load(Ordering::Acquire) >= ticket
    }

    /// The loop: kills requested so far, and the newest command id a kill refuses.
    pub(super) fn kills_requested(&self) -> (u64, u64) {
        let n = self.kill_requested.load(Ordering::SeqCst);
        (n, self.kill_watermark.load(Ordering::SeqCst))
    }

    /// The loop: the kills up to `n` are applied.
    pub(super) fn kills_applied(&self, n: u64) {
        self.kill_applied.store(n, Ordering::Release);
    }

    /// The hub: command `id` is about to be queued and may be taken.
    pub fn offer(&self, id: u64) {
        self.claim.store(id << 2 | OFFERED, Ordering::SeqCst);
    }

    /// The loop: takes command `id` for a decision; false when it was withdrawn (or another
    /// command was offered since).
    pub(super) fn take(&self, id: u64) -> bool {
        self.claim
            .compare_exchange(
                id << 2 | OFFERED,
                id << 2 | TAKEN,
                Ordering::SeqCst,
                Ordering::SeqCst,
            )
            .is_ok()
    }

    /// The hub: withdraws command `id`; true when the loop had not taken it (it never will),
    /// false when the loop has decided on it (its reply is on the way).
    pub fn withdraw(&self, id: u64) -> bool {
        self.claim
            .compare_exchange(
                id << 2 | OFFERED,
                id << 2 | WITHDRAWN,
                Ordering::SeqCst,
                Ordering::SeqCst,
            )
            .is_ok()
    }

    /// The loop: a tick started at `mono_ns`.
    pub(super) fn beat(&self, mono_ns: u64) {
        // 0 means "never ticked".
        self.heartbeat_ns.store(mono_ns.max(1), Ordering::Release);
    }

    /// Monotonic time of the newest tick's start, ns since the channels were made; `None`
    /// before the first tick.
    #[must_use]
    pub fn heartbeat_ns(&self) -> Option<u64> {
        match self.heartbeat_ns.load(Ordering::Acquire) {
            0 => None,
            t => Some(t),
        }
    }

    /// The loop: it ticks every `period` of wall-clock time (zero: unpaced).
    pub(super) fn set_wall_period(&self, period: std::time::Duration) {
        let ns = u64::try_from(period.as_nanos()).unwrap_or(u64::MAX);
        self.wall_period_ns.store(ns, Ordering::Release);
    }

    /// Wall-clock time between ticks, s (zero when unpaced or not started).
    #[must_use]
    pub fn wall_period_s(&self) -> f64 {
        self.wall_period_ns.load(Ordering::Acquire) as f64 * 1e-9
    }

    /// Whether the loop thread still runs.
    #[must_use]
    pub fn life(&self) -> LoopLife {
        match self.life.load(Ordering::Acquire) {
            RUNNING => LoopLife::Running,
            STOPPED => LoopLife::Stopped,
            _ => LoopLife::Panicked,
        }
    }

    /// The loop thread: it ends now, in a panic or not.
    pub(super) fn ended(&self, panicked: bool) {
        let life = if panicked { PANICKED } else { STOPPED };
        self.life.store(life, Ordering::Release);
    }
}
