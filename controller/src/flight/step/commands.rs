//! Operator commands of the flight step (applied by the caller at a tick boundary): state
//! transitions, take-off and landing, and the bumpless trajectory, mode and configuration
//! changes.

#[allow(
    clippy::wildcard_imports,
    reason = "a child module of the flight step, sharing its imports"
)]
use super::*;

impl FlightController {
    /// Applies an operator command at `time_s` (a tick boundary).
    ///
    /// # Errors
    /// [`CommandError`] when the transition is invalid or the vehicle is not ready; nothing
    /// changes then.
    pub fn command(
        &mut self,
        command: StateCommand,
        time_s: f64,
    ) -> Result<FlightState, CommandError> {
        let next = next_state(self.state, command, self.on_ground())?;
        match command {
            StateCommand::Arm | StateCommand::Takeoff => {
                let failing = self.pre_arm(time_s);
                if !failing.is_ready() {
                    return Err(CommandError::NotReady(failing));
                }
            }
            _ => {}
        }
        if command == StateCommand::Takeoff {
            self.begin_takeoff(time_s);
        }
        if command == StateCommand::Land {
            self.begin_landing(time_s);
        }
        if matches!(command, StateCommand::Reset) {
            self.failsafe = None;
        }
        self.state = next;
        Ok(next)
    }

    fn begin_takeoff(&mut self, time_s: f64) {
        let ground = self.last_frame.map_or(Vec3::zeros(), |f| f.position_m);
        let start = self.mission().sample(0.0);
        let takeoff = Trajectory::vertical_takeoff(
            ground,
            start.position_m.z,
            self.config.phases.takeoff_duration_s,
            start.yaw_rad,
        );
        // A zero-length switch starts the take-off afresh; a mission the player still held (after
        // a kill or a failsafe) is kept for this flight.
        let previous = self.player.switch_to(time_s, takeoff, BlendDuration::ZERO);
        self.park(previous);
        self.position = PositionState::default();
        self.attitude = AttitudeState::default();
        self.pending_gain_rebase = None;
        self.pending_mrac_toggle = None;
        self.mrac
            .restart(!self.config.reset_weights_between_flights);
        self.weight_norms_n = None;
        self.airborne = false;
    }

    fn begin_landing(&mut self, time_s: f64) {
        let sp = self.current_setpoint(time_s);
        let landing = Trajectory::landing_to_ground(
            sp.position_m,
            self.config.phases.landing_duration_s,
            sp.yaw_rad,
        );
        let previous = self
            .player
            .switch_to(time_s, landing, self.config.phases.transfer);
        self.park(previous);
        self.resync_reference();
    }

    /// Replaces the mission trajectory (validated by the caller against
    /// `config().trajectory_limits`). While flying the change takes effect at once with a smooth
    /// blend; before, it is what the take-off leads to. Returns the replaced trajectory so that
    /// a real-time caller can drop it (and free its waypoints) off the loop.
    pub fn set_trajectory(&mut self, trajectory: Trajectory, time_s: f64) -> Option<Trajectory> {
        if self.mission.is_none() {
            let previous = self
                .player
                .switch_to(time_s, trajectory, self.config.phases.transfer);
            self.resync_reference();
            Some(previous)
        } else {
            self.mission.replace(trajectory)
        }
    }

    /// Switches controller and/or estimator, bumplessly: the integrator absorbs the change of
    /// f_ad so the commanded force does not step, and the MRAC reference model re-syncs.
    pub fn set_mode(&mut self, mode: Mode) {
        let was_mrac = self.mode.controller == PositionController::Mrac;
        let is_mrac = mode.controller == PositionController::Mrac;
        if was_mrac != is_mrac {
            // f_d contains K_i ξ − f_ad: the next step re-bases ξ with that tick's f_ad.
            self.pending_mrac_toggle = Some(is_mrac);
            self.resync_reference();
        }
        self.mode = mode;
    }

    /// Swaps in a new configuration at a tick boundary. A change of position gains is
    /// bumpless: ξ is re-based so the commanded force is continuous. Returns the old one.
    pub fn set_config(&mut self, config: FlightConfig) -> FlightConfig {
        if config.position.gains != self.config.position.gains {
            // The next step re-bases ξ with that tick's errors, so f_d does not step.
            if self.pending_gain_rebase.is_none() {
                self.pending_gain_rebase = Some(self.config.position.gains);
            }
            self.resync_reference();
        }
        self.features_ready = false;
        // The network's size may have changed, and with it the rows the norms sum.
        self.weight_norms_n = None;
        self.tilt_cosines = TiltCosines::of(&config);
        std::mem::replace(&mut self.config, config)
    }

    fn resync_reference(&mut self) {
        if self.config.mrac.params.resync_on_mode_change && self.mrac.engaged {
            self.mrac.request_resync();
        }
    }
}
