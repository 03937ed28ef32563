//! Handing commands to the loop, and the one truth about what it did with them.
//!
//! A write takes the write lock, validates against the mirror, and queues one command with an
//! expiry. The lock and what the reply means for the mirror and the audit log are kept in the
//! hub's [`Pending`] entry, not in the requester's future: the pump settles the entry when the
//! loop's reply arrives — mirror updated, event emitted — whether or not the requester is still
//! there (an HTTP client that hangs up drops its future). At the deadline the pump withdraws a
//! command the loop has not taken; the loop can no longer apply it then (the claim in
//! [`crate::flight_loop::LoopChannels`]), so a write reported as failed has not happened.
//!
//! Kill takes none of this: it bumps a counter the loop reads at its next tick, without a lock
//! or an await, and its confirmation is the loop's own counter.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use controller::flight::{CommandError, FlightConfig, FlightState, Mode, StateCommand};
use controller::trajectory::Trajectory;
use protocol::api::{ErrorBody, ErrorCode, FlightCommandReply, MocapBlock};
use tokio::sync::{OwnedMutexGuard, oneshot};

use super::{Hub, lock};
use crate::flight_loop::{Envelope, LoopCommand, LoopReply, Outcome, Refusal};

/// A command tied to the outcome that answers it, so that a reply answering another command is
/// caught once, in [`Hub::submit`], and each operation reads its own answer's type.
pub(super) trait Request: Send + 'static {
    /// What the loop's reply to it carries.
    type Answer;
    /// The command the loop takes.
    fn into_command(self) -> LoopCommand;
    /// The answer in `outcome`; `None` when `outcome` answers another kind of command.
    fn answer(outcome: Outcome) -> Option<Self::Answer>;
}

impl Request for StateCommand {
    /// The state before, and the state after or why it was refused.
    type Answer = (FlightState, Result<FlightState, CommandError>);
    fn into_command(self) -> LoopCommand {
        LoopCommand::State(self)
    }
    fn answer(outcome: Outcome) -> Option<Self::Answer> {
        match outcome {
            Outcome::State { from, result } => Some((from, result)),
            _ => None,
        }
    }
}

/// A certified configuration to swap in.
pub(super) struct ConfigSwap {
    /// The configuration.
    pub config: FlightConfig,
    /// It changes parameters that may not change in flight.
    pub ground_only: bool,
}

impl Request for ConfigSwap {
    /// `Ok(the replaced configuration)`, or `Err(the refused one)`.
    type Answer = Result<FlightConfig, FlightConfig>;
    fn into_command(self) -> LoopCommand {
        LoopCommand::Config {
            config: self.config,
            ground_only: self.ground_only,
        }
    }
    fn answer(outcome: Outcome) -> Option<Self::Answer> {
        match outcome {
            Outcome::Config(result) => Some(result),
            _ => None,
        }
    }
}

impl Request for Trajectory {
    /// The mission trajectory replaced, if the controller handed one back.
    type Answer = Option<Trajectory>;
    fn into_command(self) -> LoopCommand {
        LoopCommand::Trajectory(self)
    }
    fn answer(outcome: Outcome) -> Option<Self::Answer> {
        match outcome {
            Outcome::Trajectory(replaced) => Some(replaced),
            _ => None,
        }
    }
}

impl Request for Mode {
    /// The mode before.
    type Answer = Mode;
    fn into_command(self) -> LoopCommand {
        LoopCommand::Mode(self)
    }
    fn answer(outcome: Outcome) -> Option<Self::Answer> {
        match outcome {
            Outcome::Mode(old) => Some(old),
            _ => None,
        }
    }
}

impl Request for MocapBlock {
    /// The block flag now in force.
    type Answer = bool;
    fn into_command(self) -> LoopCommand {
        LoopCommand::MocapBlocked(self.blocked)
    }
    fn answer(outcome: Outcome) -> Option<Self::Answer> {
        match outcome {
            Outcome::MocapBlocked(blocked) => Some(blocked),
            _ => None,
        }
    }
}

/// A command the loop applied: where, and its answer.
pub(super) struct Applied<A> {
    /// The tick at whose start it was applied.
    pub tick: u64,
    /// Flight-clock time of that tick, s.
    pub time_s: f64,
    /// What applying it did.
    pub answer: A,
}

/// How long a command may wait for the loop before it expires (the loop refuses it after) and
/// the hub withdraws it.
pub const COMMAND_TTL: Duration = Duration::from_secs(1);
/// How long a write waits for the one before it to be settled.
const WRITER_WAIT: Duration = Duration::from_secs(3);
/// How long a kill's requester waits for the loop's confirmation.
const KILL_CONFIRM_WAIT: Duration = Duration::from_secs(2);
/// How long a requester waits for the pump beyond the command's expiry (only a stopped pump
/// takes this long: it settles every command at its reply or at its deadline).
const SETTLE_WAIT: Duration = Duration::from_secs(5);

/// How a pending command ended.
pub(super) enum Settled {
    /// The loop's reply (boxed: the async side may allocate, and the other cases are empty).
    Reply(Box<LoopReply>),
    /// The deadline passed and the hub withdrew it: the loop never applied it and never will.
    Withdrawn,
    /// The loop thread ended after taking it and before replying.
    LoopEnded,
}

/// What a pending command's outcome does.
type Settle = Box<dyn FnOnce(&Hub, Settled) + Send>;

/// The command the loop has been handed and not yet answered.
pub(super) struct Pending {
    /// Its id.
    pub id: u64,
    /// Monotonic time after which the hub withdraws it, ns (the channels' clock).
    pub deadline_ns: u64,
    /// What its outcome means for the mirror, the audit log and the requester.
    settle: Settle,
    /// The write lock, held until the command is settled.
    _writer: OwnedMutexGuard<()>,
}

impl std::fmt::Debug for Pending {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pending")
            .field("id", &self.id)
            .field("deadline_ns", &self.deadline_ns)
            .finish_non_exhaustive()
    }
}

impl Pending {
    /// Applies the outcome.
    pub fn settle(self, hub: &Hub, how: Settled) {
        (self.settle)(hub, how);
    }
}

fn unavailable(message: impl Into<String>) -> ErrorBody {
    ErrorBody::new(ErrorCode::Unavailable, message)
}

/// The error for a command the loop refused without applying it.
fn refused(reason: Refusal) -> ErrorBody {
    match reason {
        Refusal::Expired | Refusal::Withdrawn => unavailable(format!(
            "the flight loop did not take the command within {} s; it expired and will not be \
             applied",
            COMMAND_TTL.as_secs_f64()
        )),
        Refusal::KilledAfter => ErrorBody {
            state: Some(FlightState::Killed),
            ..ErrorBody::new(
                ErrorCode::InvalidTransition,
                "a kill arrived after this command was sent; the kill stands and the command was \
                 not applied",
            )
        },
    }
}

/// The error for a reply that does not answer the command it settles (a bug, never expected).
fn mismatched() -> ErrorBody {
    ErrorBody::new(
        ErrorCode::Internal,
        "the flight loop's reply does not match the command",
    )
}

impl Hub {
    /// Waits for the write lock: one command is with the loop at a time.
    pub(super) async fn writer(&self) -> Result<OwnedMutexGuard<()>, ErrorBody> {
        self.refuse_on_replay()?;
        tokio::time::timeout(WRITER_WAIT, Arc::clone(&self.write_lock).lock_owned())
            .await
            .map_err(|_| unavailable("another change is still waiting for the flight loop"))
    }

    /// Hands `request` to the loop; `on_reply` turns its answer into the mirror update, the
    /// audit event and the requester's answer, and runs in the pump whether or not this future
    /// is still polled. A refusal (expired, withdrawn, overtaken by a kill) and a reply that
    /// does not answer the request are answered here and never reach `on_reply`.
    pub(super) async fn submit<R: Request, T: Send + 'static>(
        &self,
        writer: OwnedMutexGuard<()>,
        request: R,
        on_reply: impl FnOnce(&Hub, Applied<R::Answer>) -> Result<T, ErrorBody> + Send + 'static,
    ) -> Result<T, ErrorBody> {
        let command = request.into_command();
        let health = self.loop_health();
        if !health.is_alive() {
            return Err(unavailable(format!(
                "the flight loop has ended ({health:?}); nothing can be flown: restart the station"
            )));
        }
        let id = self.next_id.fetch_add(1, Ordering::SeqCst);
        let now_ns = self.channels.mono_ns();
        let ttl_ns = u64::try_from(COMMAND_TTL.as_nanos()).unwrap_or(u64::MAX);
        let expires_ns = now_ns.saturating_add(ttl_ns);
        let (tx, rx) = oneshot::channel();
        let settle = move |hub: &Hub, how: Settled| {
            let answer = match how {
                // A refusal means the same for every command: not applied, nothing to mirror.
                Settled::Reply(reply) => {
                    let LoopReply {
                        tick,
                        time_s,
                        outcome,
                        ..
                    } = *reply;
                    match outcome {
                        Outcome::Refused { reason, .. } => Err(refused(reason)),
                        outcome => match R::answer(outcome) {
                            Some(answer) => on_reply(
                                hub,
                                Applied {
                                    tick,
                                    time_s,
                                    answer,
                                },
                            ),
                            None => Err(mismatched()),
                        },
                    }
                }
                Settled::Withdrawn => Err(refused(Refusal::Withdrawn)),
                Settled::LoopEnded => Err(unavailable(
                    "the flight loop ended while it handled the command; whether it was applied \
                     is unknown",
                )),
            };
            // The requester may be gone: the mirror and the audit log are already updated.
            let _ = tx.send(answer);
        };
        self.channels.offer(id);
        *lock(&self.pending) = Some(Pending {
            id,
            deadline_ns: expires_ns,
            settle: Box::new(settle),
            _writer: writer,
        });
        let envelope = Envelope {
            id,
            expires_ns,
            command,
        };
        if self.channels.commands.push(envelope).is_err() {
            // Only withdrawn commands of a stalled loop can fill the queue.
            let _ = self.channels.withdraw(id);
            drop(lock(&self.pending).take());
            return Err(unavailable("the flight loop's command queue is full"));
        }
        match tokio::time::timeout(COMMAND_TTL + SETTLE_WAIT, rx).await {
            Ok(Ok(answer)) => answer,
            _ => Err(unavailable(
                "the station did not settle the command (its pump has stopped); whether it was \
                 applied is unknown",
            )),
        }
    }

    /// Asks the loop to kill at its next tick, ahead of anything queued, and refuses the state
    /// commands queued before it. Never blocks and never awaits: callable from a connection's
    /// reader or a signal thread while the rest of the station is busy. Returns the ticket for
    /// [`Self::confirm_kill`].
    pub fn request_kill(&self, who: &str) -> u64 {
        who.clone_into(&mut lock(&self.kill_who));
        let newest = self.next_id.load(Ordering::SeqCst).saturating_sub(1);
        self.channels.request_kill(newest)
    }

    /// A replay station (`beeline replay FILE`) flies nothing: every command and change is
    /// refused, naming the file.
    fn refuse_on_replay(&self) -> Result<(), ErrorBody> {
        match self.replay_source() {
            None => Ok(()),
            Some(path) => Err(ErrorBody::new(
                ErrorCode::Replaying,
                format!(
                    "this station replays {} and flies nothing; nothing was changed",
                    path.display()
                ),
            )),
        }
    }

    /// Waits until the loop has applied the kill of `ticket`.
    ///
    /// # Errors
    /// 503 when the loop has not confirmed within 2 s (it applies the kill at its next tick) or
    /// has ended.
    pub async fn confirm_kill(&self, ticket: u64) -> Result<FlightCommandReply, ErrorBody> {
        self.refuse_on_replay()?;
        let deadline = tokio::time::Instant::now() + KILL_CONFIRM_WAIT;
        loop {
            if self.channels.kill_confirmed(ticket) {
                return Ok(FlightCommandReply {
                    state: FlightState::Killed,
                });
            }
            let health = self.loop_health();
            if !health.is_alive() {
                return Err(unavailable(format!(
                    "the flight loop has ended ({health:?}): it drives nothing any more"
                )));
            }
            if tokio::time::Instant::now() >= deadline {
                return Err(unavailable(format!(
                    "the kill is requested but the flight loop has not confirmed it within {} s \
                     ({health:?}); it applies at the loop's next tick",
                    KILL_CONFIRM_WAIT.as_secs_f64()
                )));
            }
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
    }

    /// Kill: request, then confirmation.
    pub(super) async fn kill(&self, who: &str) -> Result<FlightCommandReply, ErrorBody> {
        let ticket = self.request_kill(who);
        self.confirm_kill(ticket).await
    }

    /// The pump: settles the pending command `reply` answers (a reply to a command withdrawn
    /// earlier has none: what it carries is freed here).
    pub(super) fn settle_reply(&self, reply: LoopReply) {
        let pending = {
            let mut p = lock(&self.pending);
            if p.as_ref().is_some_and(|p| p.id == reply.id) {
                p.take()
            } else {
                None
            }
        };
        if let Some(p) = pending {
            p.settle(self, Settled::Reply(Box::new(reply)));
        }
    }

    /// The pump: withdraws the pending command when its deadline passed and the loop has not
    /// taken it, or settles it when the loop died holding it.
    pub(super) fn expire_pending(&self) {
        let now_ns = self.channels.mono_ns();
        let ended = !self.loop_health().is_alive();
        let pending = {
            let mut p = lock(&self.pending);
            match p.as_ref() {
                Some(q) if now_ns > q.deadline_ns || ended => {
                    if self.channels.withdraw(q.id) {
                        p.take().map(|q| (q, Settled::Withdrawn))
                    } else if ended && self.channels.replies.is_empty() {
                        p.take().map(|q| (q, Settled::LoopEnded))
                    } else {
                        // The loop took it: its reply is on the way.
                        None
                    }
                }
                _ => None,
            }
        };
        if let Some((p, how)) = pending {
            p.settle(self, how);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_request_reads_only_the_outcome_of_its_own_kind() {
        assert_eq!(
            <Mode as Request>::answer(Outcome::Mode(Mode::PAPER)),
            Some(Mode::PAPER)
        );
        assert_eq!(<Mode as Request>::answer(Outcome::MocapBlocked(true)), None);
        assert_eq!(
            <MocapBlock as Request>::answer(Outcome::MocapBlocked(true)),
            Some(true)
        );
        assert_eq!(
            <MocapBlock as Request>::answer(Outcome::Mode(Mode::PAPER)),
            None
        );
        assert!(<Trajectory as Request>::answer(Outcome::Trajectory(None)).is_some());
        assert!(<StateCommand as Request>::answer(Outcome::Trajectory(None)).is_none());
        assert!(<ConfigSwap as Request>::answer(Outcome::Mode(Mode::PAPER)).is_none());
        let state = Outcome::State {
            from: FlightState::Armed,
            result: Ok(FlightState::TakingOff),
        };
        assert_eq!(
            <StateCommand as Request>::answer(state),
            Some((FlightState::Armed, Ok(FlightState::TakingOff)))
        );
    }
}
