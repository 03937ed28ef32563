//! One tick's record of the flight step: what it saw, estimated, wanted and commanded. Plain
//! `Copy` data, so the real-time loop can push it into a ring without allocating.

use serde::{Deserialize, Serialize};

use super::config::Mode;
use super::supervisor::{FailsafeReason, FlightState};
use crate::estimate::Health;
use crate::math::{Quat, Vec3};
use crate::trajectory::Setpoint;
use crate::vehicle::WING_COUNT;

/// Saturation flags of one tick.
#[expect(
    clippy::struct_excessive_bools,
    reason = "independent flags, one per limit"
)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct SaturationFlags {
    /// The thrust command hit 0 or T_max.
    pub thrust: bool,
    /// A torque axis hit its limit.
    pub torque: bool,
    /// The desired force was tilt-limited or raised to the minimum thrust.
    pub tilt: bool,
    /// The mixer had to scale or clip.
    pub mixer: bool,
}

impl SaturationFlags {
    /// True when anything saturated.
    #[must_use]
    pub fn any(&self) -> bool {
        self.thrust || self.torque || self.tilt || self.mixer
    }
}

/// Everything the flight step knew and did during one control tick.
#[expect(clippy::struct_excessive_bools, reason = "a flat telemetry record")]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FlightSample {
    /// Control tick index.
    pub tick: u64,
    /// Flight-clock time of the tick, s.
    pub time_s: f64,
    /// Flight state after this tick.
    pub state: FlightState,
    /// Why the failsafe fired, while in `Failsafe`.
    pub failsafe: Option<FailsafeReason>,
    /// Controller and estimator in use.
    pub mode: Mode,
    /// Reference being tracked (𝒩, SI).
    pub setpoint: Setpoint,
    /// Time since the active trajectory started, s.
    pub trajectory_time_s: f64,
    /// A blend from the previous trajectory is still being applied.
    pub blending: bool,
    /// A new mocap frame was consumed this tick.
    pub new_frame: bool,
    /// Time since the newest mocap frame arrived, s (∞ before the first).
    pub mocap_age_s: f64,
    /// Measured position (newest mocap frame), 𝒩, m.
    pub position_m: Vec3,
    /// Measured attitude q_NB of the newest mocap frame, as reported (`None` before the
    /// first): what the paper's vibration metric is computed from.
    pub mocap_attitude: Option<Quat>,
    /// Estimated velocity (D(s) on the mocap position), 𝒩, m/s.
    pub velocity_m_s: Vec3,
    /// Attitude estimate used by the attitude law, q_NB.
    pub attitude: Quat,
    /// Body-rate estimate used by the attitude law, rad/s.
    pub rate_rad_s: Vec3,
    /// Desired attitude q_d.
    pub desired_attitude: Quat,
    /// Desired body rate estimate ω_d used by the attitude law, rad/s (desired body frame).
    pub desired_rate_rad_s: Vec3,
    /// The MEKF's body rate, rad/s (whatever the mode), for comparisons.
    pub ekf_rate_rad_s: Vec3,
    /// The D(s) body rate, rad/s (whatever the mode), for comparisons.
    pub lpf_rate_rad_s: Vec3,
    /// Desired force f_d of eq. 4, 𝒩, N.
    pub desired_force_n: Vec3,
    /// Adaptive force f_ad, 𝒩, N (0 with the benchmark).
    pub adaptive_force_n: Vec3,
    /// MRAC error e = (PB)ᵀ z̃.
    pub mrac_error: Vec3,
    /// Column norms of Ŵ, N.
    pub mrac_weight_norms_n: Vec3,
    /// The MRAC has engaged (lift-off detected).
    pub mrac_engaged: bool,
    /// Integral state ξ, m·s.
    pub position_integral_m_s: Vec3,
    /// Commanded thrust, N.
    pub thrust_n: f64,
    /// Commanded body torque, N·m.
    pub torque_nm: Vec3,
    /// Commanded per-wing voltage amplitudes, V.
    pub voltages_v: [f64; WING_COUNT],
    /// Saturation flags.
    pub saturation: SaturationFlags,
    /// The MEKF is warmed up.
    pub ekf_running: bool,
    /// The MEKF's gate rejected this tick's frame.
    pub ekf_rejected: bool,
    /// The body-rate MEKF's health after this tick: this tick's flags and the running counts of
    /// rejected measurements, covariance resets and re-initialisations.
    pub ekf_health: Health,
    /// The pre-arm checks that fail after this tick (empty: the vehicle may be armed).
    pub pre_arm: super::PreArm,
}
