//! The telemetry sample (the per-tick record) and its binary frame.
//!
//! A binary telemetry frame (a WebSocket binary message) is little-endian throughout:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 4 | magic `BLT3` (the `3` is the record layout version) |
//! | 4 | 2 | `u16` number of samples N |
//! | 6 | 2 | `u16` record size R ([`TelemetrySample::BYTES`] in version 3; a reader skips bytes past the fields it knows, so that a later version may append fields) |
//! | 8 | 8 | `u64` samples this client skipped since its previous frame (slow client) |
//! | 16 | N·R | the records |
//!
//! The record is declared once ([`TelemetrySample`]); its layout, generated from that
//! declaration and checked by a test, is in `protocol/RECORD.md`, included below. Fields are
//! packed (no padding). The JSON form (for clients that ask for it) is the serde form of
//! [`TelemetrySample`], the same fields by name. JSON has no NaN: a value that is not finite
//! (during a `non_finite` failsafe) is `null` there, and NaN in the binary record
//! ([`crate::nullable`]). A vector that is NaN throughout reads back as absent.
#![doc = include_str!("../../RECORD.md")]

use controller::flight::{FailsafeReason, FlightSample, FlightState, Mode, PreArm};
use controller::math::quat::euler_zyx;
use controller::math::{Quat, Vec3};
use controller::vehicle::RigidBodyState;

use crate::record::Unit;
use crate::record::parts::{MODE, RPY, SCALAR, WINGS, WXYZ, XYZ};

mod frame;
mod layout;

pub use frame::{
    FrameTooLong, MAX_FRAME_SAMPLES, TelemetryDecodeError, TelemetryFrame, decode_frame,
    encode_frame, encode_frames,
};
pub use layout::layout_markdown;

/// Magic bytes opening a binary telemetry frame: `BLT` and the record layout version.
pub const FRAME_MAGIC: [u8; 4] = *b"BLT3";
/// Bytes of the frame header.
pub const FRAME_HEADER_BYTES: usize = 16;
/// Bytes of one record in this layout version.
pub const RECORD_BYTES: usize = TelemetrySample::BYTES;

macro_rules! flag_bits {
    ($( $(#[doc = $doc:literal])+ $name:ident = $bit:literal; )*) => {
        /// Bits of [`TelemetrySample::flags`].
        pub mod flags {
            $( $(#[doc = $doc])+ pub const $name: u16 = 1 << $bit; )*

            /// Every bit with its name and meaning, for the layout documentation.
            pub const ALL: &[(u16, &str, &str)] = &[
                $( ($name, stringify!($name), concat!($($doc),+)), )*
            ];
        }
    };
}

flag_bits! {
    /// A new mocap frame was consumed this tick.
    NEW_FRAME = 0;
    /// A trajectory blend is in progress.
    BLENDING = 1;
    /// The MRAC has engaged (lift-off detected).
    MRAC_ENGAGED = 2;
    /// The MEKF is warmed up.
    EKF_RUNNING = 3;
    /// The MEKF's gate rejected this tick's frame.
    EKF_REJECTED = 4;
    /// Thrust saturated.
    SATURATED_THRUST = 5;
    /// A torque axis saturated.
    SATURATED_TORQUE = 6;
    /// The desired force was tilt-limited.
    SATURATED_TILT = 7;
    /// The mixer scaled or clipped.
    SATURATED_MIXER = 8;
    /// The MEKF ignored a non-finite or out-of-domain input this tick.
    EKF_INPUT_REJECTED = 9;
    /// The MEKF's covariance was reset to P₀ this tick.
    EKF_COVARIANCE_RESET = 10;
    /// The MEKF re-seeded from a measurement this tick.
    EKF_REINITIALISED = 11;
}

crate::record! {
    /// One control tick as the ground station publishes it, streams and records: single
    /// precision for the physics, exact tick and times. Declared once; the binary layout, the
    /// JSON keys, the CSV columns and the dashboard's plot channels all come from this list.
    pub struct TelemetrySample names TelemetryField {
        tick: u64 => Unit::None, SCALAR, "Control tick index.";
        time_s: f64 => Unit::Second, SCALAR, "Flight-clock time of the tick.";
        unix_time_ns: u64 => Unit::Nanosecond, SCALAR,
            "Wall clock when the loop produced the sample, since the Unix epoch (0 for a headless flight, which has no wall clock).";
        state: FlightState => Unit::None, SCALAR,
            "Flight state after the tick (codes below).";
        failsafe: Option<FailsafeReason> => Unit::None, SCALAR,
            "Why the failsafe fired, while it holds (0: none; codes below, plus one).";
        mode: Mode => Unit::None, MODE,
            "Controller and estimator in use (codes below).";
        flags: u16 => Unit::None, SCALAR, "Bits (below).";
        ekf_gate_rejections: u64 => Unit::None, SCALAR,
            "Measurements the body-rate MEKF's χ² gate rejected while running, since start.";
        ekf_input_rejections: u64 => Unit::None, SCALAR,
            "Non-finite or out-of-domain MEKF inputs ignored, since start.";
        ekf_covariance_resets: u64 => Unit::None, SCALAR,
            "MEKF covariance resets to P₀, since start.";
        ekf_reinitialisations: u64 => Unit::None, SCALAR,
            "MEKF re-seeds after repeated gate rejections, since start.";
        position_m: [f32; 3] => Unit::Metre, XYZ, "Measured position (newest mocap frame), 𝒩.";
        mocap_attitude_wxyz: Option<[f32; 4]> => Unit::None, WXYZ,
            "Measured attitude q_NB of the newest mocap frame, as reported, scalar first (NaN, null, empty: no frame yet).";
        velocity_m_s: [f32; 3] => Unit::MetrePerSecond, XYZ, "Estimated velocity, 𝒩.";
        reference_m: [f32; 3] => Unit::Metre, XYZ, "Reference position, 𝒩.";
        reference_velocity_m_s: [f32; 3] => Unit::MetrePerSecond, XYZ, "Reference velocity, 𝒩.";
        reference_yaw_rad: f32 => Unit::Radian, SCALAR, "Reference yaw.";
        position_error_m: [f32; 3] => Unit::Metre, XYZ,
            "Position error r_d − r (reference minus measured), 𝒩.";
        attitude_wxyz: [f32; 4] => Unit::None, WXYZ, "Attitude estimate q_NB, scalar first.";
        attitude_rpy_rad: [f32; 3] => Unit::Radian, RPY,
            "Roll, pitch, yaw (intrinsic Z-Y-X) of the attitude estimate.";
        desired_attitude_wxyz: [f32; 4] => Unit::None, WXYZ, "Desired attitude q_d, scalar first.";
        desired_rpy_rad: [f32; 3] => Unit::Radian, RPY,
            "Roll, pitch, yaw (intrinsic Z-Y-X) of the desired attitude.";
        rate_rad_s: [f32; 3] => Unit::RadianPerSecond, XYZ, "Body rate used by the attitude law, ℬ.";
        desired_rate_rad_s: [f32; 3] => Unit::RadianPerSecond, XYZ,
            "Desired body rate ω_d used by the attitude law.";
        ekf_rate_rad_s: [f32; 3] => Unit::RadianPerSecond, XYZ, "The MEKF's body rate (whatever the mode).";
        lpf_rate_rad_s: [f32; 3] => Unit::RadianPerSecond, XYZ, "The D(s) body rate (whatever the mode).";
        desired_force_n: [f32; 3] => Unit::Newton, XYZ, "Desired force f_d (eq. 4), 𝒩.";
        adaptive_force_n: [f32; 3] => Unit::Newton, XYZ, "Adaptive force f_ad, 𝒩 (0 with the benchmark).";
        thrust_n: f32 => Unit::Newton, SCALAR, "Commanded thrust.";
        torque_nm: [f32; 3] => Unit::NewtonMetre, XYZ, "Commanded body torque, ℬ.";
        voltages_v: [f32; 4] => Unit::Volt, WINGS, "Commanded wing drive amplitudes.";
        mocap_age_s: Option<f32> => Unit::Second, SCALAR,
            "Age of the newest mocap frame (NaN, JSON null, empty CSV cell: no frame yet).";
        true_position_m: Option<[f32; 3]> => Unit::Metre, XYZ,
            "True position of a simulated vehicle, 𝒩 (NaN, null, empty: a real vehicle).";
        true_velocity_m_s: Option<[f32; 3]> => Unit::MetrePerSecond, XYZ,
            "True velocity of a simulated vehicle, 𝒩.";
        true_attitude_wxyz: Option<[f32; 4]> => Unit::None, WXYZ,
            "True attitude q_NB of a simulated vehicle, scalar first.";
        true_rate_rad_s: Option<[f32; 3]> => Unit::RadianPerSecond, XYZ,
            "True body rate of a simulated vehicle, ℬ.";
        pre_arm: u16 => Unit::None, SCALAR,
            "Pre-arm checks that fail after the tick: arm and take-off are refused unless it is 0 (bits below; appended in layout version 3, so a reader of the shorter record skips it).";
    }
}

fn narrow(x: f64) -> f32 {
    #[expect(clippy::cast_possible_truncation, reason = "wire precision is f32")]
    let y = x as f32;
    y
}

fn f32s<const N: usize>(v: impl Iterator<Item = f64>) -> [f32; N] {
    let mut out = [0.0_f32; N];
    for (o, x) in out.iter_mut().zip(v) {
        *o = narrow(x);
    }
    out
}

fn vec3(v: &Vec3) -> [f32; 3] {
    f32s(v.iter().copied())
}

fn wxyz(q: &Quat) -> [f32; 4] {
    f32s([q.w, q.i, q.j, q.k].into_iter())
}

impl TelemetrySample {
    /// The record of one flight-step tick, stamped with the wall clock at the source and, for a
    /// simulated vehicle, its true state.
    #[must_use]
    pub fn from_flight(
        s: &FlightSample,
        unix_time_ns: u64,
        truth: Option<&RigidBodyState>,
    ) -> Self {
        let bit = |on: bool, b: u16| if on { b } else { 0 };
        let health = &s.ekf_health;
        let flags = bit(s.new_frame, flags::NEW_FRAME)
            | bit(s.blending, flags::BLENDING)
            | bit(s.mrac_engaged, flags::MRAC_ENGAGED)
            | bit(s.ekf_running, flags::EKF_RUNNING)
            | bit(s.ekf_rejected, flags::EKF_REJECTED)
            | bit(s.saturation.thrust, flags::SATURATED_THRUST)
            | bit(s.saturation.torque, flags::SATURATED_TORQUE)
            | bit(s.saturation.tilt, flags::SATURATED_TILT)
            | bit(s.saturation.mixer, flags::SATURATED_MIXER)
            | bit(health.input_rejected, flags::EKF_INPUT_REJECTED)
            | bit(health.covariance_reset, flags::EKF_COVARIANCE_RESET)
            | bit(health.reinitialised, flags::EKF_REINITIALISED);
        Self {
            tick: s.tick,
            time_s: s.time_s,
            unix_time_ns,
            state: s.state,
            failsafe: s.failsafe,
            mode: s.mode,
            flags,
            ekf_gate_rejections: health.gate_rejections,
            ekf_input_rejections: health.input_rejections,
            ekf_covariance_resets: health.covariance_resets,
            ekf_reinitialisations: health.reinitialisations,
            position_m: vec3(&s.position_m),
            mocap_attitude_wxyz: s.mocap_attitude.as_ref().map(wxyz),
            velocity_m_s: vec3(&s.velocity_m_s),
            reference_m: vec3(&s.setpoint.position_m),
            reference_velocity_m_s: vec3(&s.setpoint.velocity_m_s),
            reference_yaw_rad: narrow(s.setpoint.yaw_rad),
            position_error_m: vec3(&(s.setpoint.position_m - s.position_m)),
            attitude_wxyz: wxyz(&s.attitude),
            attitude_rpy_rad: vec3(&euler_zyx(&s.attitude)),
            desired_attitude_wxyz: wxyz(&s.desired_attitude),
            desired_rpy_rad: vec3(&euler_zyx(&s.desired_attitude)),
            rate_rad_s: vec3(&s.rate_rad_s),
            desired_rate_rad_s: vec3(&s.desired_rate_rad_s),
            ekf_rate_rad_s: vec3(&s.ekf_rate_rad_s),
            lpf_rate_rad_s: vec3(&s.lpf_rate_rad_s),
            desired_force_n: vec3(&s.desired_force_n),
            adaptive_force_n: vec3(&s.adaptive_force_n),
            thrust_n: narrow(s.thrust_n),
            torque_nm: vec3(&s.torque_nm),
            voltages_v: f32s(s.voltages_v.iter().copied()),
            mocap_age_s: s.mocap_age_s.is_finite().then(|| narrow(s.mocap_age_s)),
            true_position_m: truth.map(|t| vec3(&t.position_m)),
            true_velocity_m_s: truth.map(|t| vec3(&t.velocity_m_s)),
            true_attitude_wxyz: truth.map(|t| wxyz(&t.attitude)),
            true_rate_rad_s: truth.map(|t| vec3(&t.body_rate_rad_s)),
            pre_arm: s.pre_arm.bits(),
        }
    }

    /// A record of a vehicle at rest at the origin, level, with nothing commanded and no mocap
    /// frame yet: a starting point for tests and tools that fill in what they need.
    #[must_use]
    pub fn resting(tick: u64, time_s: f64, state: FlightState) -> Self {
        const LEVEL: [f32; 4] = [1.0, 0.0, 0.0, 0.0];
        Self {
            tick,
            time_s,
            state,
            attitude_wxyz: LEVEL,
            desired_attitude_wxyz: LEVEL,
            mocap_age_s: None,
            mocap_attitude_wxyz: None,
            true_position_m: None,
            true_velocity_m_s: None,
            true_attitude_wxyz: None,
            true_rate_rad_s: None,
            // Every other field is zero in an all-zero record, whose codes all name values.
            ..Self::read_record(&[0; RECORD_BYTES]).unwrap_or_else(|_| unreachable!())
        }
    }

    /// The pre-arm checks that fail after the tick.
    #[must_use]
    pub fn pre_arm(&self) -> PreArm {
        PreArm::from_bits(self.pre_arm)
    }

    /// True when the given bit of [`flags`] is set.
    #[must_use]
    pub fn flag(&self, bit: u16) -> bool {
        self.flags & bit != 0
    }
}

#[cfg(test)]
mod tests;
