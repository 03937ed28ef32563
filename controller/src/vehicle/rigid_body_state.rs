//! The kinematic state of a rigid body: what a simulator knows of the vehicle's truth, and what
//! the seam hands out as such ([`crate::flight::Vehicle::truth`]).

use serde::{Deserialize, Serialize};

use crate::math::{Mat3, Quat, Vec3, is_finite3};

/// Kinematic state of the body (SPEC §0 frames).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RigidBodyState {
    /// Position of the CoM in 𝒩, m (n3 up; the ground is z = 0).
    pub position_m: Vec3,
    /// Velocity of the CoM in 𝒩, m/s.
    pub velocity_m_s: Vec3,
    /// Attitude `q_NB` (body → 𝒩), Hamilton, scalar first.
    pub attitude: Quat,
    /// Angular velocity ω in the body frame, rad/s.
    pub body_rate_rad_s: Vec3,
}

impl Default for RigidBodyState {
    fn default() -> Self {
        Self::at_rest(Vec3::zeros())
    }
}

impl RigidBodyState {
    /// Level, motionless, at `position_m` (𝒩, m).
    #[must_use]
    pub fn at_rest(position_m: Vec3) -> Self {
        Self {
            position_m,
            velocity_m_s: Vec3::zeros(),
            attitude: Quat::identity(),
            body_rate_rad_s: Vec3::zeros(),
        }
    }

    /// True when every component is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        is_finite3(&self.position_m)
            && is_finite3(&self.velocity_m_s)
            && is_finite3(&self.body_rate_rad_s)
            && self.attitude.coords.iter().all(|c| c.is_finite())
    }

    /// Rotation matrix `R(q_NB)` (columns: body axes in 𝒩).
    #[must_use]
    pub fn rotation(&self) -> Mat3 {
        self.attitude.to_rotation_matrix().into_inner()
    }
}
