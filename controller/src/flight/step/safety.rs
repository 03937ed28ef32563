//! The flight step's protection: the mocap intake with its outlier gate, the failsafe checks
//! (stage 3) and what a failsafe does when it fires (DESIGN §3).

use super::{
    BlendDuration, Estimate, FailsafeAction, FailsafeReason, FlightController, FlightState,
    MAX_BODY_RATE_RAD_S, MocapFrame, OUTLIER_ANGLE_MARGIN_RAD, TOUCHDOWN_HEIGHT_M, Trajectory,
    TrajectoryPlayer, Vec3,
};
use crate::math::is_finite3;

impl FlightController {
    /// Stage 3: while powered, a stalled loop, a stale mocap, the geofence, the tilt limit, a
    /// non-finite estimate or a lost yaw fires the failsafe; during a failsafe descent, losing the mocap makes it blind
    /// and a non-finite estimate kills.
    pub(super) fn check_failsafes(&mut self, t: f64, est: &Estimate) {
        let (position, velocity, w_hat) = (&est.position_m, &est.velocity_m_s, &est.rate_rad_s);
        let finite = is_finite3(position) && is_finite3(velocity) && is_finite3(w_hat);
        let touching_down = self.state == FlightState::Landing && position.z < TOUCHDOWN_HEIGHT_M;
        if self.state.is_powered() && self.failsafe.is_none() && !touching_down {
            let fs = &self.config.failsafe;
            // A stall is checked first: whatever else is wrong after it, it is the cause.
            let reason = if self.tick_gap_s > fs.loop_stall_s {
                Some(FailsafeReason::LoopStalled)
            } else if self.mocap_age_s(t) > fs.mocap_stale_s {
                Some(FailsafeReason::MocapStale)
            } else if (0..3)
                .any(|i| position[i] < fs.geofence_min_m[i] || position[i] > fs.geofence_max_m[i])
            {
                Some(FailsafeReason::Geofence)
            } else if (est.attitude * Vec3::z()).z < self.tilt_cosines.failsafe {
                Some(FailsafeReason::Tilt)
            } else if !finite {
                Some(FailsafeReason::NonFinite)
            } else if self.yaw_lost(t, est) {
                Some(FailsafeReason::YawLost)
            } else {
                None
            };
            if let Some(reason) = reason {
                self.enter_failsafe(reason, t, position);
            }
        } else if self.state == FlightState::Failsafe {
            // A position-controlled descent still needs the mocap and finite numbers: losing
            // either turns it into the blind descent, or a kill.
            if !finite {
                self.failsafe = Some(FailsafeReason::NonFinite);
                self.state = FlightState::Killed;
            } else if !self.failsafe_blind
                && self.mocap_age_s(t) > self.config.failsafe.mocap_stale_s
            {
                self.failsafe = Some(FailsafeReason::MocapStale);
                self.failsafe_blind = true;
                self.failsafe_started_s = t;
            }
        }
        if matches!(self.state, FlightState::Killed | FlightState::Landed) {
            // Back on the ground (or falling): the estimators use their ground models again.
            self.airborne = false;
        }
    }

    /// Whether the yaw error has stayed beyond its limit for the configured time while airborne.
    ///
    /// The error is followed through whole turns (unwrapped): a vehicle that spins passes the
    /// reference yaw once a turn, and the wrapped error alone would restart the timer there.
    /// It is re-based to the wrapped error when the vehicle is settled (inside the limit, the
    /// body yaw rate under 1 rad/s), so a vehicle that recovered after a turn is not failed for
    /// it; the timer restarts whenever the error comes back inside, and on the ground.
    fn yaw_lost(&mut self, t: f64, est: &Estimate) -> bool {
        use std::f64::consts::{PI, TAU};
        let wrap = |a: f64| (a + PI).rem_euclid(TAU) - PI;
        let limit = self.config.failsafe.yaw_error_limit_rad;
        if !self.airborne {
            self.yaw_error_rad = 0.0;
            self.yaw_error_since_s = None;
            return false;
        }
        let wrapped = wrap(crate::math::quat::yaw_zyx(&est.attitude) - self.reference_yaw_rad);
        self.yaw_error_rad += wrap(wrapped - wrap(self.yaw_error_rad));
        if wrapped.abs() <= limit && est.rate_rad_s.z.abs() < 1.0 {
            self.yaw_error_rad = wrapped;
        }
        if self.yaw_error_rad.abs() <= limit {
            self.yaw_error_since_s = None;
            return false;
        }
        let since = *self.yaw_error_since_s.get_or_insert(t);
        t - since >= self.config.failsafe.yaw_lost_s
    }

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
            // A flying vehicle never holds still to the last bit, and a tracker's noise never
            // repeats: a pose repeated exactly is a tracker that lost the body and sends its
            // last pose again. It is not a measurement, so it does not refresh the frame's age
            // and the stale-mocap failsafe fires as for a dropout. (On the ground a noiseless
            // tracker may repeat a resting pose.)
            if self.state.is_powered() && repeats(&frame, &last) {
                self.frozen_rejected += 1;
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

    /// Mocap frames dropped in flight because they repeated the previous pose exactly (a
    /// frozen tracker).
    #[must_use]
    pub fn frozen_rejected(&self) -> u64 {
        self.frozen_rejected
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

/// Whether `frame` repeats `last`'s pose bit for bit.
fn repeats(frame: &MocapFrame, last: &MocapFrame) -> bool {
    let bits = |f: &MocapFrame| {
        let q = f.attitude.quaternion();
        [
            f.position_m.x,
            f.position_m.y,
            f.position_m.z,
            q.w,
            q.i,
            q.j,
            q.k,
        ]
        .map(f64::to_bits)
    };
    bits(frame) == bits(last)
}
