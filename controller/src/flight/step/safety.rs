//! The flight step's protection: the mocap intake with its outlier gate, and what a failsafe
//! does when it fires (DESIGN §3).

use super::{
    BlendDuration, FailsafeAction, FailsafeReason, FlightController, FlightState,
    MAX_BODY_RATE_RAD_S, MocapFrame, OUTLIER_ANGLE_MARGIN_RAD, Trajectory, TrajectoryPlayer, Vec3,
};

impl FlightController {
    pub(super) fn ingest(&mut self, frame: Option<MocapFrame>) -> Option<MocapFrame> {
        let frame = frame.filter(MocapFrame::is_well_formed)?;
        if let Some(last) = self.last_frame {
            if frame.sequence <= last.sequence {
                return None;
            }
            // An attitude that turned faster than any body can (a marker swap, or Tracker's
            // 180° flip) is an outlier. The MEKF's χ² gate would catch it too, but the D(s)
            // path uses the measured attitude directly.
            let gap_s = (frame.capture_time_s - last.capture_time_s).max(0.0);
            let bound_rad = OUTLIER_ANGLE_MARGIN_RAD + MAX_BODY_RATE_RAD_S * gap_s;
            if frame.attitude.angle_to(&last.attitude) > bound_rad {
                self.outliers_rejected += 1;
                return None;
            }
        }
        self.last_frame = Some(frame);
        Some(frame)
    }

    /// The body-rate MEKF's health: this tick's flags and the running counts.
    #[must_use]
    pub fn estimator_health(&self) -> &crate::estimate::Health {
        self.ekf.health()
    }

    /// Mocap frames dropped because their attitude jumped more than a body can turn.
    #[must_use]
    pub fn outliers_rejected(&self) -> u64 {
        self.outliers_rejected
    }

    pub(super) fn enter_failsafe(&mut self, reason: FailsafeReason, time_s: f64, position: &Vec3) {
        self.failsafe = Some(reason);
        self.failsafe_started_s = time_s;
        if self.config.failsafe.action(reason) == FailsafeAction::Kill {
            self.state = FlightState::Killed;
            return;
        }
        self.state = FlightState::Failsafe;
        self.failsafe_blind = reason == FailsafeReason::MocapStale;
        if !self.failsafe_blind {
            let yaw = self.current_setpoint(time_s).yaw_rad;
            let height = (position.z + crate::trajectory::LANDING_SINK_M).max(0.0);
            let duration = (height / self.config.failsafe.descent_rate_m_s).max(0.5);
            let start = Vec3::new(position.x, position.y, position.z);
            let descent = Trajectory::landing_to_ground(start, duration, yaw);
            let previous = self.player.switch_to(time_s, descent, failsafe_blend());
            self.park(previous);
        }
    }
}

/// True when the reference height at `t_s` is below `height_m` (the descent has reached it).
pub(super) fn setpoint_z_below(player: &TrajectoryPlayer, t_s: f64, height_m: f64) -> bool {
    player.sample(t_s).position_m.z < height_m
}

/// The blend used when a failsafe takes over the reference (0.5 s).
pub(super) fn failsafe_blend() -> BlendDuration {
    BlendDuration::new(0.5).unwrap_or_else(|_| unreachable!("0.5 s is a valid blend"))
}
