//! A motion-capture sample as the flight step receives it, whatever produced it (the simulated
//! mocap model of the `sim` crate, a VRPN client, a replayed log), and what a real stream passes
//! before it is one: its frame convention ([`convention`]) and a plausibility gate ([`gate`]).

pub mod convention;
pub mod gate;

use serde::{Deserialize, Serialize};

use crate::math::{Quat, Vec3};

/// One pose of the rigid body reported by the motion-capture system.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MocapFrame {
    /// Frame counter of the mocap system (consecutive frames differ by 1; gaps are dropouts).
    pub sequence: u64,
    /// Time at which the cameras captured the pose, s, on the flight clock.
    pub capture_time_s: f64,
    /// Time at which the frame reached the controller, s (`capture_time_s` + latency).
    pub arrival_time_s: f64,
    /// Position of the body origin in 𝒩, m.
    pub position_m: Vec3,
    /// Attitude `q_NB` as reported (may be the other hemisphere, or an outlier).
    pub attitude: Quat,
}

impl MocapFrame {
    /// True when every number in the frame is finite and the quaternion has unit norm to 1e-6.
    #[must_use]
    pub fn is_well_formed(&self) -> bool {
        self.capture_time_s.is_finite()
            && self.arrival_time_s.is_finite()
            && crate::math::is_finite3(&self.position_m)
            && self.attitude.coords.iter().all(|x| x.is_finite())
            && (self.attitude.coords.norm() - 1.0).abs() < 1e-6
    }

    /// Latency of this frame, s.
    #[must_use]
    pub fn latency_s(&self) -> f64 {
        self.arrival_time_s - self.capture_time_s
    }
}
