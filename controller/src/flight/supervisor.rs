//! Flight states and the operator-command transitions between them (DESIGN §3).
//!
//! `Disarmed → Armed → TakingOff → Flying → Landing → Landed`, plus `Failsafe` (entered by the
//! flight step's own checks: mocap stale, geofence, tilt, non-finite estimate or command) and
//! `Killed` (latched: actuators zero until an explicit reset). Kill is accepted from every state.

use serde::{Deserialize, Serialize};

/// The flight state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum FlightState {
    /// Actuators off; commands other than Arm are refused.
    Disarmed,
    /// Ready on the ground; actuators still off.
    Armed,
    /// Climbing along the take-off ramp.
    TakingOff,
    /// Following the trajectory.
    Flying,
    /// Descending along the landing ramp.
    Landing,
    /// On the ground after a landing; actuators off.
    Landed,
    /// A failsafe fired: controlled descent (or kill, per configuration).
    Failsafe,
    /// Killed: actuators zero, latched until Reset.
    Killed,
}

impl FlightState {
    /// Every state, in the order of the flight.
    pub const ALL: [Self; 8] = [
        Self::Disarmed,
        Self::Armed,
        Self::TakingOff,
        Self::Flying,
        Self::Landing,
        Self::Landed,
        Self::Failsafe,
        Self::Killed,
    ];

    /// True in the states where the actuators are driven.
    #[must_use]
    pub fn is_powered(self) -> bool {
        matches!(
            self,
            Self::TakingOff | Self::Flying | Self::Landing | Self::Failsafe
        )
    }

    /// True while airborne or trying to be (parameters marked ground-only are locked).
    #[must_use]
    pub fn is_in_flight(self) -> bool {
        self.is_powered()
    }

    /// Stable lower-case name (the serde name).
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Disarmed => "disarmed",
            Self::Armed => "armed",
            Self::TakingOff => "taking_off",
            Self::Flying => "flying",
            Self::Landing => "landing",
            Self::Landed => "landed",
            Self::Failsafe => "failsafe",
            Self::Killed => "killed",
        }
    }
}

/// Why the failsafe fired.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum FailsafeReason {
    /// No mocap frame for longer than `failsafe.mocap_stale_s` (TRACKING_LOST).
    MocapStale,
    /// The position left the arena box.
    Geofence,
    /// The tilt exceeded `failsafe.tilt_limit_rad`.
    Tilt,
    /// The yaw error stayed beyond `failsafe.yaw_error_limit_rad` for `failsafe.yaw_lost_s`:
    /// the vehicle spins, its yaw authority lost.
    YawLost,
    /// The control loop did not run for longer than `failsafe.loop_stall_s`: the vehicle flew
    /// unattended, on its last command until the drive's timeout and with the wings off after
    /// it (a stalled computer; only a vehicle whose world moves on while the loop stalls, a
    /// real one, can see it).
    LoopStalled,
    /// An estimate or a command was not finite.
    NonFinite,
}

/// Operator commands that change the flight state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum StateCommand {
    /// Disarmed or Landed → Armed.
    Arm,
    /// Armed or Landed → Disarmed.
    Disarm,
    /// Armed or Landed → TakingOff.
    Takeoff,
    /// TakingOff or Flying → Landing.
    Land,
    /// Any → Killed.
    Kill,
    /// Killed, or Failsafe/Landed on the ground → Disarmed.
    Reset,
}

/// A command that is not valid in the current state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error, Serialize, Deserialize)]
#[error("cannot {command:?} while {state:?}")]
pub struct TransitionError {
    /// The state the vehicle is in.
    pub state: FlightState,
    /// The refused command.
    pub command: StateCommand,
}

/// The state a command leads to; `on_ground` tells whether a reset from Failsafe is safe.
///
/// # Errors
/// [`TransitionError`] when the command is not valid in `state`.
pub fn next_state(
    state: FlightState,
    command: StateCommand,
    on_ground: bool,
) -> Result<FlightState, TransitionError> {
    use FlightState as S;
    use StateCommand as C;
    let next = match (command, state) {
        (C::Kill, _) => Some(S::Killed),
        (C::Arm, S::Disarmed | S::Landed) => Some(S::Armed),
        (C::Disarm, S::Armed | S::Landed) => Some(S::Disarmed),
        (C::Takeoff, S::Armed | S::Landed) => Some(S::TakingOff),
        (C::Land, S::TakingOff | S::Flying) => Some(S::Landing),
        (C::Reset, S::Killed | S::Failsafe) if state == S::Killed || on_ground => Some(S::Disarmed),
        _ => None,
    };
    next.ok_or(TransitionError { state, command })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kill_is_accepted_from_every_state() {
        for s in FlightState::ALL {
            assert_eq!(
                next_state(s, StateCommand::Kill, false),
                Ok(FlightState::Killed)
            );
        }
    }

    #[test]
    fn killed_stays_killed_until_reset() {
        for c in [
            StateCommand::Arm,
            StateCommand::Takeoff,
            StateCommand::Land,
            StateCommand::Disarm,
        ] {
            assert!(next_state(FlightState::Killed, c, true).is_err());
        }
        assert_eq!(
            next_state(FlightState::Killed, StateCommand::Reset, false),
            Ok(FlightState::Disarmed)
        );
    }

    #[test]
    fn takeoff_needs_arming_first() {
        assert!(next_state(FlightState::Disarmed, StateCommand::Takeoff, true).is_err());
        assert_eq!(
            next_state(FlightState::Armed, StateCommand::Takeoff, true),
            Ok(FlightState::TakingOff)
        );
    }

    #[test]
    fn failsafe_reset_only_on_the_ground() {
        assert!(next_state(FlightState::Failsafe, StateCommand::Reset, false).is_err());
        assert!(next_state(FlightState::Failsafe, StateCommand::Reset, true).is_ok());
    }
}
