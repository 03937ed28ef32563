//! What clients may change: flight commands, parameters, the trajectory, the mode and the
//! mocap drill. Each is validated against the mirror, handed to the loop as a typed request
//! ([`super::requests::Request`]) and mirrored and audited when the loop's answer arrives.

use std::collections::BTreeMap;

use controller::flight::{CommandError, Mode, PreArm, StateCommand};
use controller::params::{ParamError, ParamValue};
use controller::trajectory::Trajectory;
use protocol::EventKind;
use protocol::api::{ErrorBody, ErrorCode, FlightCommandReply, MocapBlock, ParamsApplied};

use super::requests::ConfigSwap;
use super::{Hub, invalid, lock};

impl Hub {
    /// A flight command (`kill` takes its own path and never waits behind other commands).
    ///
    /// # Errors
    /// 409 for an invalid transition, a vehicle that is not ready, or a command a kill
    /// overtook; 503 when the loop did not take it in time (it was not applied) or has ended.
    pub async fn flight_command(
        &self,
        command: StateCommand,
        who: &str,
    ) -> Result<FlightCommandReply, ErrorBody> {
        if command == StateCommand::Kill {
            return self.kill(who).await;
        }
        let writer = self.writer().await?;
        self.in_control(who)?;
        let who = who.to_owned();
        self.submit(writer, command, move |hub, reply| {
            let (from, result) = reply.answer;
            match result {
                Ok(to) => {
                    if to != from {
                        hub.emit(
                            reply.tick,
                            reply.time_s,
                            &who,
                            EventKind::StateChanged { from, to },
                        );
                    }
                    Ok(FlightCommandReply { state: to })
                }
                Err(e) => {
                    let (code, details) = match e {
                        CommandError::Transition(_) => (ErrorCode::InvalidTransition, Vec::new()),
                        CommandError::NotReady(failing) => {
                            (ErrorCode::NotReady, pre_arm_details(failing))
                        }
                    };
                    Err(ErrorBody {
                        state: Some(from),
                        details,
                        ..ErrorBody::new(code, e.to_string())
                    })
                }
            }
        })
        .await
    }

    /// Applies a batch of parameter changes atomically, certifying the position gains.
    ///
    /// # Errors
    /// 422 with one detail per bad entry (unknown key, wrong type, out of bounds, ground-only in
    /// flight, uncertifiable gains); nothing changes then. 503 as [`Self::flight_command`].
    pub async fn patch_params(
        &self,
        changes: BTreeMap<String, ParamValue>,
        who: &str,
    ) -> Result<ParamsApplied, ErrorBody> {
        let writer = self.writer().await?;
        self.in_control(who)?;
        let list: Vec<(String, ParamValue)> = changes.into_iter().collect();
        let in_flight = self.flight_state().is_in_flight();
        let (current, dt_s) = {
            let s = lock(&self.settings);
            (s.params.clone(), s.config.dt_s)
        };
        let (next, applied) = current
            .with_changes(&list, in_flight)
            .map_err(|d| invalid("parameters refused; nothing was changed", d))?;
        let config = self.info.flight_config(&next, dt_s).map_err(|d| {
            invalid(
                "the new parameter set does not certify; nothing was changed",
                d,
            )
        })?;
        let answer = ParamsApplied {
            applied: list
                .iter()
                .filter_map(|(k, _)| next.get(k).map(|v| (k.clone(), v)))
                .collect(),
            changes: applied.clone(),
        };
        if applied.is_empty() {
            return Ok(answer);
        }
        let ground_only = applied
            .iter()
            .any(|c| controller::params::spec(&c.key).is_some_and(|(_, s)| !s.in_flight));
        let command = ConfigSwap {
            config: config.clone(),
            ground_only,
        };
        let who = who.to_owned();
        // Boxed: the configuration travels inline in the command and the closure (~15 kB).
        Box::pin(self.submit(writer, command, move |hub, reply| {
            match reply.answer {
                Ok(old) => {
                    drop(old);
                    {
                        let mut s = lock(&hub.settings);
                        s.params = next;
                        s.config = config;
                    }
                    hub.emit(
                        reply.tick,
                        reply.time_s,
                        &who,
                        EventKind::ParamsChanged { changes: applied },
                    );
                    Ok(answer)
                }
                Err(_refused) => Err(invalid(
                    "the vehicle took off meanwhile; ground-only parameters were not changed",
                    applied
                        .iter()
                        .map(|c| ParamError::new(&c.key, &c.new, "cannot be changed in flight"))
                        .collect(),
                )),
            }
        }))
        .await
    }

    /// Replaces the mission trajectory after validating it against the geofence and the
    /// vehicle's limits; mid-flight it blends in smoothly.
    ///
    /// # Errors
    /// 422 naming the offending field; 503 as [`Self::flight_command`].
    pub async fn set_trajectory(
        &self,
        trajectory: Trajectory,
        who: &str,
    ) -> Result<Trajectory, ErrorBody> {
        let writer = self.writer().await?;
        self.in_control(who)?;
        let limits = lock(&self.settings).config.trajectory_limits;
        trajectory.validate(&limits).map_err(|e| {
            invalid(
                "trajectory refused; nothing was changed",
                vec![ParamError::new(e.field(), trajectory.kind(), e.to_string())],
            )
        })?;
        let who = who.to_owned();
        self.submit(writer, trajectory.clone(), move |hub, reply| {
            drop(reply.answer);
            let old = std::mem::replace(&mut lock(&hub.settings).trajectory, trajectory.clone());
            hub.emit(
                reply.tick,
                reply.time_s,
                &who,
                EventKind::TrajectoryChanged {
                    old,
                    new: trajectory.clone(),
                },
            );
            Ok(trajectory)
        })
        .await
    }

    /// Switches controller and estimator, bumplessly.
    ///
    /// # Errors
    /// 503 as [`Self::flight_command`].
    pub async fn set_mode(&self, mode: Mode, who: &str) -> Result<Mode, ErrorBody> {
        let writer = self.writer().await?;
        self.in_control(who)?;
        let who = who.to_owned();
        self.submit(writer, mode, move |hub, reply| {
            let old = reply.answer;
            lock(&hub.settings).mode = mode;
            if old != mode {
                hub.emit(
                    reply.tick,
                    reply.time_s,
                    &who,
                    EventKind::ModeChanged { old, new: mode },
                );
            }
            Ok(mode)
        })
        .await
    }

    /// Blocks or restores the simulated mocap (a dropout drill).
    ///
    /// # Errors
    /// 503 as [`Self::flight_command`].
    pub async fn set_mocap_blocked(
        &self,
        block: MocapBlock,
        who: &str,
    ) -> Result<MocapBlock, ErrorBody> {
        let writer = self.writer().await?;
        self.in_control(who)?;
        let who = who.to_owned();
        self.submit(writer, block, move |hub, reply| {
            let blocked = reply.answer;
            let changed =
                std::mem::replace(&mut lock(&hub.settings).mocap_blocked, blocked) != blocked;
            if changed {
                hub.emit(
                    reply.tick,
                    reply.time_s,
                    &who,
                    EventKind::MocapBlocked { blocked },
                );
            }
            Ok(MocapBlock { blocked })
        })
        .await
    }
}

/// One detail per failing pre-arm check: the check's name under `pre_arm.` and why it fails.
fn pre_arm_details(failing: PreArm) -> Vec<ParamError> {
    failing
        .iter()
        .map(|c| ParamError::new(&format!("pre_arm.{}", c.name()), "failing", c.failure()))
        .collect()
}
