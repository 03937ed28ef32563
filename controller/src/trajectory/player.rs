//! Plays a [`Trajectory`] on the flight clock and switches to another mid-flight with a C² blend.
//!
//! At a switch at time t_s the new trajectory starts (its own t = 0 is t_s) and the player adds
//! to it an offset `e(t)` that decays from the difference "current setpoint − new setpoint" at
//! t_s (position, velocity, acceleration; yaw, yaw rate, yaw acceleration) to zero over the blend
//! duration T along a quintic with zero rate and acceleration at its end. The commanded
//! position, velocity and acceleration are therefore continuous at t_s and at t_s + T, and from
//! t_s + T on the output is exactly the new trajectory. The blended motion is not re-validated
//! against [`super::TrajectoryLimits`]: a blend much shorter than the jump it smooths commands
//! large accelerations.
//!
//! Yaw: the new trajectory's yaw is shifted by the multiple of 2π nearest to the current yaw, so
//! the output yaw is continuous and the robot turns the short way; see [`TrajectoryPlayer::yaw_offset_rad`].

use serde::{Deserialize, Serialize};

use super::quintic::{Kinematics, Quintic};
use super::validate::non_negative;
use super::{FullSample, Setpoint, Trajectory, TrajectoryError};
use crate::math::Vec3;

/// A validated blend duration, s (finite, ≥ 0; 0 switches with no blend).
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize)]
#[serde(try_from = "f64", into = "f64")]
pub struct BlendDuration(f64);

impl BlendDuration {
    /// No blend: the setpoint jumps to the new trajectory.
    pub const ZERO: Self = Self(0.0);

    /// A blend of `seconds` s.
    ///
    /// # Errors
    /// [`TrajectoryError::Field`] naming `blend_s` when it is not finite or negative.
    pub fn new(seconds: f64) -> Result<Self, TrajectoryError> {
        non_negative("blend_s", seconds)?;
        Ok(Self(seconds))
    }

    /// The duration, s.
    #[must_use]
    pub fn seconds(self) -> f64 {
        self.0
    }
}

impl TryFrom<f64> for BlendDuration {
    type Error = TrajectoryError;

    fn try_from(seconds: f64) -> Result<Self, Self::Error> {
        Self::new(seconds)
    }
}

impl From<BlendDuration> for f64 {
    fn from(blend: BlendDuration) -> Self {
        blend.0
    }
}

/// The decaying offset added to the new trajectory during a blend.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Blend {
    /// Flight-clock time of the switch, s.
    start_s: f64,
    /// Position offset in 𝒩, m, from the jump at the switch to 0.
    position: Quintic<Vec3>,
    /// Yaw offset, rad, from the jump at the switch to 0.
    yaw: Quintic<f64>,
}

/// Plays one trajectory at a time on the flight clock; serde-able so a flight can be resumed.
/// It trusts its trajectories: validate them off the loop with [`Trajectory::validate`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryPlayer {
    /// The trajectory being played.
    active: Trajectory,
    /// Flight-clock time of the active trajectory's t = 0, s.
    start_time_s: f64,
    /// Multiple of 2π added to the active trajectory's yaw, rad.
    yaw_offset_rad: f64,
    /// The blend started at the last switch, if it had a duration.
    blend: Option<Blend>,
}

impl TrajectoryPlayer {
    /// Plays `trajectory` from flight-clock time `start_time_s` (s), with no blend.
    #[must_use]
    pub fn new(trajectory: Trajectory, start_time_s: f64) -> Self {
        Self {
            active: trajectory,
            start_time_s,
            yaw_offset_rad: 0.0,
            blend: None,
        }
    }

    /// The setpoint at flight-clock time `t_s` (s); no allocation, safe in the 2 kHz loop.
    #[must_use]
    pub fn sample(&self, t_s: f64) -> Setpoint {
        self.sample_full(t_s).setpoint
    }

    fn sample_full(&self, t_s: f64) -> FullSample {
        let mut out = self.active.sample_full(t_s - self.start_time_s);
        out.setpoint.yaw_rad += self.yaw_offset_rad;
        if let Some(blend) = &self.blend {
            let since_s = t_s - blend.start_s;
            if since_s < blend.position.duration_s() {
                let p = blend.position.evaluate(since_s);
                let y = blend.yaw.evaluate(since_s);
                let s = &mut out.setpoint;
                s.position_m += p.value;
                s.velocity_m_s += p.rate;
                s.acceleration_m_s2 += p.acceleration;
                s.yaw_rad += y.value;
                s.yaw_rate_rad_s += y.rate;
                out.yaw_acceleration_rad_s2 += y.acceleration;
            }
        }
        out
    }

    /// Switches to `next` at flight-clock time `t_s` (s, finite), blending from the current
    /// setpoint over `blend`. Returns the replaced trajectory, so that a real-time caller can
    /// drop it (and free its waypoints) off the loop.
    pub fn switch_to(&mut self, t_s: f64, next: Trajectory, blend: BlendDuration) -> Trajectory {
        debug_assert!(t_s.is_finite(), "switch time must be finite");
        let current = self.sample_full(t_s);
        let target = next.sample_full(0.0);
        let turns =
            ((current.setpoint.yaw_rad - target.setpoint.yaw_rad) / std::f64::consts::TAU).round();
        let yaw_offset_rad = turns * std::f64::consts::TAU;
        let (c, n) = (&current.setpoint, &target.setpoint);
        let position_jump = Kinematics {
            value: c.position_m - n.position_m,
            rate: c.velocity_m_s - n.velocity_m_s,
            acceleration: c.acceleration_m_s2 - n.acceleration_m_s2,
        };
        let yaw_jump = Kinematics {
            value: c.yaw_rad - (n.yaw_rad + yaw_offset_rad),
            rate: c.yaw_rate_rad_s - n.yaw_rate_rad_s,
            acceleration: current.yaw_acceleration_rad_s2 - target.yaw_acceleration_rad_s2,
        };
        let zero3 = Kinematics {
            value: Vec3::zeros(),
            rate: Vec3::zeros(),
            acceleration: Vec3::zeros(),
        };
        let zero = Kinematics {
            value: 0.0,
            rate: 0.0,
            acceleration: 0.0,
        };
        let duration_s = blend.seconds();
        self.blend = Quintic::new(&position_jump, &zero3, duration_s)
            .zip(Quintic::new(&yaw_jump, &zero, duration_s))
            .map(|(position, yaw)| Blend {
                start_s: t_s,
                position,
                yaw,
            });
        self.start_time_s = t_s;
        self.yaw_offset_rad = yaw_offset_rad;
        std::mem::replace(&mut self.active, next)
    }

    /// The trajectory being played (without the yaw offset and the blend).
    #[must_use]
    pub fn active(&self) -> &Trajectory {
        &self.active
    }

    /// Flight-clock time at which the active trajectory started, s.
    #[must_use]
    pub fn start_time_s(&self) -> f64 {
        self.start_time_s
    }

    /// Multiple of 2π (rad) added to the active trajectory's yaw to keep the output continuous.
    #[must_use]
    pub fn yaw_offset_rad(&self) -> f64 {
        self.yaw_offset_rad
    }

    /// True while the blend of the last switch is still applied at `t_s` (s).
    #[must_use]
    pub fn is_blending(&self, t_s: f64) -> bool {
        self.blend
            .as_ref()
            .is_some_and(|b| t_s < b.start_s + b.position.duration_s())
    }

    /// Flight-clock time (s) at which the active trajectory ends and any blend is over; `None`
    /// for a periodic or endless one.
    #[must_use]
    pub fn end_time_s(&self) -> Option<f64> {
        let end_s = self.start_time_s + self.active.duration_s()?;
        let blend_end_s = self
            .blend
            .as_ref()
            .map_or(end_s, |b| b.start_s + b.position.duration_s());
        Some(end_s.max(blend_end_s))
    }

    /// True when a finite trajectory has ended (and its blend is over) at `t_s` (s).
    #[must_use]
    pub fn is_finished(&self, t_s: f64) -> bool {
        self.end_time_s().is_some_and(|end_s| t_s >= end_s)
    }
}
