//! Stage 4 of the flight step: the automatic phase changes — take-off ends in flight on the
//! mission, a landing ends at touchdown, a failsafe descent ends when it has reached the ground.

use super::safety::setpoint_z_below;
use super::{BLIND_DESCENT_DURATION_S, FlightController, FlightState, TOUCHDOWN_HEIGHT_M, Vec3};

impl FlightController {
    /// Applies this tick's automatic phase change; true when a failsafe descent is over (the
    /// actuators stay off from now on).
    pub(super) fn advance_phases(&mut self, t: f64, position: &Vec3) -> bool {
        let cfg = &self.config;
        if self.state == FlightState::TakingOff && self.player.is_finished(t) {
            self.state = FlightState::Flying;
            if let Some(mission) = self.mission.take() {
                // The take-off trajectory it replaces holds no heap memory.
                drop(self.player.switch_to(t, mission, cfg.phases.transfer));
            }
            if cfg.mrac.params.resync_on_mode_change && self.mrac.engaged {
                self.mrac.request_resync();
            }
        } else if self.state == FlightState::Landing
            && (self.player.is_finished(t)
                || (position.z < TOUCHDOWN_HEIGHT_M
                    && setpoint_z_below(&self.player, t, TOUCHDOWN_HEIGHT_M)))
        {
            // Touchdown: the legs carry the weight, so the motors stop (and a tilt on the ground
            // is not a flight failsafe).
            self.state = FlightState::Landed;
        }
        self.state == FlightState::Failsafe
            && if self.failsafe_blind {
                t - self.failsafe_started_s >= BLIND_DESCENT_DURATION_S
            } else {
                self.player.is_finished(t)
            }
    }
}
