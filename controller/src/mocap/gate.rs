//! The plausibility gate a real motion-capture stream passes before the flight step sees it
//! (the arena's VRPN client runs it off the loop thread). A frame is refused when its numbers
//! are not finite, its quaternion is not a unit quaternion, it repeats or precedes the last
//! accepted frame, or it moved further than the vehicle can in the time since the last accepted
//! frame (a position jump, or an attitude jump such as a 180° flip of the marker fit). Refused
//! frames are counted by reason, never passed on, never "corrected". The allowance grows with
//! the time since the last accepted frame, so after a dropout the vehicle's true pose is
//! accepted again.

use crate::math::{Quat, Vec3};
use crate::validate::{Bound, FieldError, check_bound};

/// One pose as the motion-capture system reported it, already in 𝒩 and SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReportedPose {
    /// The sender's time stamp of the capture, s (its own clock).
    pub capture_time_s: f64,
    /// Position in 𝒩, m.
    pub position_m: Vec3,
    /// Attitude quaternion `q_NB` as reported, w, x, y, z (not yet normalised).
    pub attitude_wxyz: [f64; 4],
}

/// What the vehicle can do between two frames, and the noise allowed on top.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GateLimits {
    /// Fastest plausible speed, m/s.
    pub max_speed_m_s: f64,
    /// Fastest plausible rotation, rad/s.
    pub max_rate_rad_s: f64,
    /// Position change always allowed (measurement noise), m.
    pub position_noise_m: f64,
    /// Rotation always allowed (measurement noise), rad.
    pub attitude_noise_rad: f64,
    /// Largest |‖q‖ − 1| accepted.
    pub quaternion_norm_tolerance: f64,
}

impl Default for GateLimits {
    /// For the Bee++ [EST]: well above its flight envelope (trajectory limits 0.5 m/s, body
    /// rates of a few rad/s in hover), well below a marker swap or a flip at 500 Hz.
    fn default() -> Self {
        Self {
            max_speed_m_s: 2.0,
            max_rate_rad_s: 30.0,
            position_noise_m: 0.005,
            attitude_noise_rad: 0.05,
            quaternion_norm_tolerance: 1e-3,
        }
    }
}

impl GateLimits {
    /// Checks every limit.
    ///
    /// # Errors
    /// The first limit that is not finite and positive.
    pub fn validate(&self) -> Result<(), FieldError> {
        check_bound("max_speed_m_s", self.max_speed_m_s, Bound::Above(0.0))?;
        check_bound("max_rate_rad_s", self.max_rate_rad_s, Bound::Above(0.0))?;
        check_bound("position_noise_m", self.position_noise_m, Bound::Above(0.0))?;
        check_bound(
            "attitude_noise_rad",
            self.attitude_noise_rad,
            Bound::Above(0.0),
        )?;
        check_bound(
            "quaternion_norm_tolerance",
            self.quaternion_norm_tolerance,
            Bound::Above(0.0),
        )
    }
}

/// Why a frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// A number is not finite.
    NonFinite,
    /// The quaternion's norm is not 1 within the tolerance.
    QuaternionNorm,
    /// The same capture time as the last accepted frame.
    Duplicate,
    /// An earlier capture time than the last accepted frame.
    OutOfOrder,
    /// Moved further than the vehicle can in the elapsed time.
    PositionJump,
    /// Rotated further than the vehicle can in the elapsed time.
    AttitudeJump,
}

/// Frames seen, by outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GateCounts {
    /// Passed on.
    pub accepted: u64,
    /// Refused: not finite.
    pub non_finite: u64,
    /// Refused: quaternion norm.
    pub quaternion_norm: u64,
    /// Refused: duplicate.
    pub duplicate: u64,
    /// Refused: out of order.
    pub out_of_order: u64,
    /// Refused: position jump.
    pub position_jump: u64,
    /// Refused: attitude jump.
    pub attitude_jump: u64,
}

impl GateCounts {
    /// Every refusal.
    #[must_use]
    pub fn rejected(&self) -> u64 {
        self.non_finite
            + self.quaternion_norm
            + self.duplicate
            + self.out_of_order
            + self.position_jump
            + self.attitude_jump
    }
}

/// The gate: the last accepted frame and the counts.
#[derive(Debug, Clone)]
pub struct MocapGate {
    limits: GateLimits,
    last: Option<(f64, Vec3, Quat)>,
    counts: GateCounts,
}

impl MocapGate {
    /// A gate with `limits` that has seen nothing.
    #[must_use]
    pub fn new(limits: GateLimits) -> Self {
        Self {
            limits,
            last: None,
            counts: GateCounts::default(),
        }
    }

    /// The counts so far.
    #[must_use]
    pub fn counts(&self) -> GateCounts {
        self.counts
    }

    /// Forgets the last accepted frame (a new connection: the next frame is taken as it is,
    /// once finite and normalised).
    pub fn restart(&mut self) {
        self.last = None;
    }

    /// Judges one frame: the unit attitude when accepted, the reason when refused.
    ///
    /// # Errors
    /// The reason the frame is refused (also counted).
    pub fn check(&mut self, pose: &ReportedPose) -> Result<Quat, Rejection> {
        let verdict = self.judge(pose);
        let c = &mut self.counts;
        match verdict {
            Ok(_) => c.accepted += 1,
            Err(Rejection::NonFinite) => c.non_finite += 1,
            Err(Rejection::QuaternionNorm) => c.quaternion_norm += 1,
            Err(Rejection::Duplicate) => c.duplicate += 1,
            Err(Rejection::OutOfOrder) => c.out_of_order += 1,
            Err(Rejection::PositionJump) => c.position_jump += 1,
            Err(Rejection::AttitudeJump) => c.attitude_jump += 1,
        }
        verdict
    }

    fn judge(&mut self, pose: &ReportedPose) -> Result<Quat, Rejection> {
        let [w, x, y, z] = pose.attitude_wxyz;
        let finite = pose.capture_time_s.is_finite()
            && crate::math::is_finite3(&pose.position_m)
            && pose.attitude_wxyz.iter().all(|v| v.is_finite());
        if !finite {
            return Err(Rejection::NonFinite);
        }
        let q = nalgebra::Quaternion::new(w, x, y, z);
        if (q.norm() - 1.0).abs() > self.limits.quaternion_norm_tolerance {
            return Err(Rejection::QuaternionNorm);
        }
        let attitude = Quat::from_quaternion(q);
        if let Some((t, p, a)) = self.last {
            let dt = pose.capture_time_s - t;
            if dt == 0.0 {
                return Err(Rejection::Duplicate);
            }
            if dt < 0.0 {
                return Err(Rejection::OutOfOrder);
            }
            let l = &self.limits;
            if (pose.position_m - p).norm() > l.max_speed_m_s * dt + l.position_noise_m {
                return Err(Rejection::PositionJump);
            }
            // The rotation between the two, whichever hemisphere each was reported in.
            let angle = 2.0 * a.coords.dot(&attitude.coords).abs().min(1.0).acos();
            if angle > l.max_rate_rad_s * dt + l.attitude_noise_rad {
                return Err(Rejection::AttitudeJump);
            }
        }
        self.last = Some((pose.capture_time_s, pose.position_m, attitude));
        Ok(attitude)
    }
}
