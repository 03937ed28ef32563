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
#![doc = include_str!("../RECORD.md")]

use controller::flight::{FailsafeReason, FlightSample, FlightState, Mode, PreArm, PreArmCheck};
use controller::math::quat::euler_zyx;
use controller::math::{Quat, Vec3};
use controller::vehicle::RigidBodyState;

use crate::record::parts::{MODE, RPY, SCALAR, WINGS, WXYZ, XYZ};
use crate::record::{BadCode, Code, Unit};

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

/// A malformed binary telemetry frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TelemetryDecodeError {
    /// Shorter than its header says.
    #[error("frame of {len} bytes is shorter than the {needed} its header announces")]
    Truncated {
        /// Bytes received.
        len: usize,
        /// Bytes needed.
        needed: usize,
    },
    /// Does not start with `BLT`.
    #[error("not a telemetry frame (bad magic)")]
    BadMagic,
    /// A telemetry frame of another record layout version.
    #[error("telemetry frame of layout version {found:?}; this reader reads version {}", char::from(FRAME_MAGIC[3]))]
    OtherVersion {
        /// The version byte found (ASCII).
        found: char,
    },
    /// The record size is smaller than this version's record.
    #[error("record size {0} is smaller than {RECORD_BYTES}")]
    RecordTooSmall(usize),
    /// An enum byte has no meaning.
    #[error("byte {offset} of record {record} holds {value}, which names no {what}")]
    BadCode {
        /// Record index.
        record: usize,
        /// Byte offset in the record.
        offset: usize,
        /// The value.
        value: u8,
        /// What it should name.
        what: &'static str,
    },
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

fn names<T: Code>() -> Vec<&'static str> {
    T::TABLE.iter().map(|(_, n)| *n).collect()
}

/// The record layout's documentation (`protocol/RECORD.md`), generated from the declaration:
/// the field table, the code tables and the flag bits.
#[must_use]
pub fn layout_markdown() -> String {
    use std::fmt::Write as _;
    let mut out = format!(
        "### Record, layout version {} ({RECORD_BYTES} bytes)\n\n{}",
        char::from(FRAME_MAGIC[3]),
        crate::record::layout_table(TelemetrySample::FIELDS)
    );
    let mut codes = |title: &str, names: Vec<&str>, first: usize| {
        let _ = write!(out, "\n**{title}:**");
        for (i, name) in names.iter().enumerate() {
            let _ = write!(out, " {} `{name}`", i + first);
        }
        out.push('\n');
    };
    codes("`state`", names::<FlightState>(), 0);
    codes("`failsafe`", names::<FailsafeReason>(), 1);
    codes(
        "`mode` controller",
        names::<controller::flight::PositionController>(),
        0,
    );
    codes(
        "`mode` estimator",
        names::<controller::flight::RateEstimator>(),
        0,
    );
    out.push_str("\n**`flags` bits:**\n\n| bit | name | meaning |\n|---:|---|---|\n");
    for (bit, name, doc) in flags::ALL {
        let _ = writeln!(
            out,
            "| {} | `{name}` | {} |",
            bit.trailing_zeros(),
            doc.trim()
        );
    }
    out.push_str("\n**`pre_arm` bits** (set: the check fails):\n\n| bit | name | fails when |\n|---:|---|---|\n");
    for c in PreArmCheck::ALL {
        let _ = writeln!(
            out,
            "| {} | `{}` | {} |",
            c.bit().trailing_zeros(),
            c.name(),
            c.failure()
        );
    }
    out
}

/// Most samples one frame can hold (its count is 16-bit).
pub const MAX_FRAME_SAMPLES: usize = u16::MAX as usize;

/// `samples` had more than [`MAX_FRAME_SAMPLES`] for one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{0} samples do not fit one frame (at most {MAX_FRAME_SAMPLES}); use encode_frames")]
pub struct FrameTooLong(pub usize);

/// Encodes `samples` as one binary frame into `out` (cleared first), announcing `skipped`
/// samples missed since the previous frame.
///
/// # Errors
/// [`FrameTooLong`] for more than [`MAX_FRAME_SAMPLES`] samples (`out` is left empty).
pub fn encode_frame(
    samples: &[TelemetrySample],
    skipped: u64,
    out: &mut Vec<u8>,
) -> Result<(), FrameTooLong> {
    out.clear();
    let count = u16::try_from(samples.len()).map_err(|_| FrameTooLong(samples.len()))?;
    out.reserve(FRAME_HEADER_BYTES + samples.len() * RECORD_BYTES);
    out.extend_from_slice(&FRAME_MAGIC);
    out.extend_from_slice(&count.to_le_bytes());
    #[expect(clippy::cast_possible_truncation, reason = "256 fits")]
    out.extend_from_slice(&(RECORD_BYTES as u16).to_le_bytes());
    out.extend_from_slice(&skipped.to_le_bytes());
    for s in samples {
        s.write_record(out);
    }
    Ok(())
}

/// Encodes any number of `samples` as consecutive frames of at most `per_frame` samples
/// (clamped to 1..=[`MAX_FRAME_SAMPLES`]); the first frame announces `skipped`.
#[must_use]
pub fn encode_frames(samples: &[TelemetrySample], skipped: u64, per_frame: usize) -> Vec<Vec<u8>> {
    let per_frame = per_frame.clamp(1, MAX_FRAME_SAMPLES);
    samples
        .chunks(per_frame)
        .enumerate()
        .map(|(i, chunk)| {
            let mut out = Vec::new();
            // A chunk never exceeds the limit.
            let _ = encode_frame(chunk, if i == 0 { skipped } else { 0 }, &mut out);
            out
        })
        .collect()
}

/// A decoded binary frame.
#[derive(Debug, Clone, PartialEq)]
pub struct TelemetryFrame {
    /// Samples the client skipped before this frame.
    pub skipped: u64,
    /// The samples, oldest first.
    pub samples: Vec<TelemetrySample>,
}

/// Decodes one binary frame.
///
/// # Errors
/// [`TelemetryDecodeError`] for a truncated frame, bad magic, a too-small record size or an
/// enum byte that names nothing.
pub fn decode_frame(b: &[u8]) -> Result<TelemetryFrame, TelemetryDecodeError> {
    if b.len() < FRAME_HEADER_BYTES {
        return Err(TelemetryDecodeError::Truncated {
            len: b.len(),
            needed: FRAME_HEADER_BYTES,
        });
    }
    if b[0..3] != FRAME_MAGIC[0..3] {
        return Err(TelemetryDecodeError::BadMagic);
    }
    if b[3] != FRAME_MAGIC[3] {
        return Err(TelemetryDecodeError::OtherVersion {
            found: char::from(b[3]),
        });
    }
    let count = usize::from(u16::from_le_bytes([b[4], b[5]]));
    let size = usize::from(u16::from_le_bytes([b[6], b[7]]));
    if size < RECORD_BYTES {
        return Err(TelemetryDecodeError::RecordTooSmall(size));
    }
    let needed = FRAME_HEADER_BYTES + count * size;
    if b.len() < needed {
        return Err(TelemetryDecodeError::Truncated {
            len: b.len(),
            needed,
        });
    }
    let mut skipped = [0; 8];
    skipped.copy_from_slice(&b[8..16]);
    let skipped = u64::from_le_bytes(skipped);
    let samples = (0..count)
        .map(|i| {
            let o = FRAME_HEADER_BYTES + i * size;
            TelemetrySample::read_record(&b[o..o + size]).map_err(
                |BadCode {
                     offset,
                     value,
                     what,
                 }| TelemetryDecodeError::BadCode {
                    record: i,
                    offset,
                    value,
                    what,
                },
            )
        })
        .collect::<Result<_, _>>()?;
    Ok(TelemetryFrame { skipped, samples })
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::flight::{PositionController, RateEstimator};

    fn zeroed() -> TelemetrySample {
        TelemetrySample::resting(0, 0.0, FlightState::Disarmed)
    }

    fn sample(tick: u64) -> TelemetrySample {
        let mut s = TelemetrySample::resting(tick, tick as f64 * 5e-4, FlightState::Failsafe);
        s.unix_time_ns = 1_800_000_000_000_000_000 + tick;
        s.failsafe = Some(FailsafeReason::NonFinite);
        s.pre_arm = 0b10_0101;
        s.mode.controller = PositionController::Benchmark;
        s.mode.estimator = RateEstimator::Lpf;
        s.flags = flags::NEW_FRAME | flags::SATURATED_MIXER | flags::EKF_REINITIALISED;
        s.ekf_gate_rejections = 17;
        s.ekf_reinitialisations = 2;
        s.position_m = [0.01, -0.02, 0.1];
        s.voltages_v = [180.0, 181.0, 182.0, 183.0];
        s.true_position_m = Some([1.0, 2.0, 3.0]);
        s.true_attitude_wxyz = None;
        s.mocap_age_s = Some(0.002);
        s.thrust_n = 9.3e-4;
        s
    }

    #[test]
    fn a_record_is_exactly_the_sum_of_its_fields() {
        let mut out = vec![0xAA];
        sample(1).write_record(&mut out);
        assert_eq!(out.len(), 1 + RECORD_BYTES, "appended, not overwritten");
        assert_eq!(out[0], 0xAA);
        let sum: usize = TelemetrySample::FIELDS.iter().map(|f| f.bytes).sum();
        assert_eq!(sum, RECORD_BYTES);
        assert_eq!(
            RECORD_BYTES, 360,
            "layout version 3 is 360 bytes since `pre_arm` was appended (358 before)"
        );
    }

    #[test]
    fn frames_round_trip_every_field() {
        let samples = [sample(7), zeroed(), sample(9)];
        let mut out = Vec::new();
        encode_frame(&samples, 42, &mut out).expect("a short frame");
        assert_eq!(out.len(), FRAME_HEADER_BYTES + 3 * RECORD_BYTES);
        let frame = decode_frame(&out).unwrap();
        assert_eq!(frame.skipped, 42);
        assert_eq!(frame.samples, samples);
    }

    #[test]
    fn a_longer_record_from_a_later_version_is_read_by_its_known_prefix() {
        let mut out = Vec::new();
        encode_frame(&[sample(3), sample(4)], 0, &mut out).expect("a short frame");
        let size = RECORD_BYTES + 6;
        let mut longer = out[..FRAME_HEADER_BYTES].to_vec();
        longer[6..8].copy_from_slice(&u16::try_from(size).unwrap().to_le_bytes());
        for r in out[FRAME_HEADER_BYTES..].chunks(RECORD_BYTES) {
            longer.extend_from_slice(r);
            longer.extend_from_slice(&[9; 6]);
        }
        let frame = decode_frame(&longer).unwrap();
        assert_eq!(frame.samples, [sample(3), sample(4)]);
    }

    #[test]
    fn more_samples_than_one_frame_holds_are_split_into_frames_not_a_panic() {
        let n = MAX_FRAME_SAMPLES + 10;
        let samples: Vec<TelemetrySample> = (0..n as u64).map(sample).collect();
        let mut out = Vec::new();
        assert_eq!(encode_frame(&samples, 0, &mut out), Err(FrameTooLong(n)));
        let frames = encode_frames(&samples, 5, MAX_FRAME_SAMPLES);
        assert_eq!(frames.len(), 2);
        let decoded: Vec<TelemetryFrame> =
            frames.iter().map(|f| decode_frame(f).unwrap()).collect();
        assert_eq!((decoded[0].skipped, decoded[1].skipped), (5, 0));
        assert_eq!(decoded[1].samples.len(), 10);
        let all: Vec<TelemetrySample> = decoded.into_iter().flat_map(|f| f.samples).collect();
        assert_eq!(all, samples);
    }

    #[test]
    fn documented_offsets_hold_the_documented_fields() {
        use TelemetryField as F;
        let mut out = Vec::new();
        sample(3).write_record(&mut out);
        let u64_at = |o: usize| u64::from_le_bytes(out[o..o + 8].try_into().unwrap());
        let f32_at = |o: usize| f32::from_le_bytes(out[o..o + 4].try_into().unwrap());
        assert_eq!(u64_at(0), 3);
        assert_eq!(out[24], 6, "failsafe state code");
        assert_eq!(out[25], 4, "non_finite reason code");
        assert_eq!((out[26], out[27]), (1, 1), "benchmark, lpf");
        assert_eq!(
            u16::from_le_bytes([out[28], out[29]]),
            flags::NEW_FRAME | flags::SATURATED_MIXER | flags::EKF_REINITIALISED
        );
        assert_eq!(u64_at(30), 17, "gate rejections");
        assert_eq!(u64_at(54), 2, "re-initialisations");
        assert_eq!(TelemetrySample::offset(F::position_m), 62);
        assert!((f32_at(62 + 8) - 0.1).abs() < 1e-7, "position z");
        let thrust = TelemetrySample::offset(F::thrust_n);
        // 48 f32s after the position, the measured attitude's four among them.
        assert_eq!(thrust, 62 + 4 * 52);
        assert!((f32_at(thrust) - 9.3e-4).abs() < 1e-10);
        assert!(
            (f32_at(thrust + 16) - 180.0).abs() < 1e-6,
            "voltage 1 after 3 torques"
        );
        let truth = TelemetrySample::offset(F::true_position_m);
        assert!((f32_at(truth) - 1.0).abs() < 1e-7 && (f32_at(truth + 8) - 3.0).abs() < 1e-7);
        let attitude = TelemetrySample::offset(F::true_attitude_wxyz);
        assert!(f32_at(attitude).is_nan(), "absent truth is NaN");
    }

    #[test]
    fn every_float_field_is_written_at_its_offset() {
        let base = serde_json::to_value(zeroed()).unwrap();
        for (i, field) in TelemetrySample::FIELDS.iter().enumerate() {
            if !field.plotted {
                continue;
            }
            let mut json = base.clone();
            let marker = 100.0 + i as f32;
            json[field.name] = if field.width == 1 {
                serde_json::json!(marker)
            } else {
                serde_json::json!(vec![marker; field.width])
            };
            let s: TelemetrySample = serde_json::from_value(json).unwrap();
            let mut out = Vec::new();
            s.write_record(&mut out);
            let at: usize = TelemetrySample::FIELDS[..i].iter().map(|f| f.bytes).sum();
            for k in 0..field.width {
                let o = at + 4 * k;
                let v = f32::from_le_bytes(out[o..o + 4].try_into().unwrap());
                assert!((v - marker).abs() < 1e-4, "{} component {k}", field.name);
            }
        }
    }

    #[test]
    fn malformed_frames_are_refused_with_the_reason() {
        let mut out = Vec::new();
        encode_frame(&[sample(1)], 0, &mut out).expect("a short frame");
        assert!(matches!(
            decode_frame(&out[..100]),
            Err(TelemetryDecodeError::Truncated { .. })
        ));
        let mut bad = out.clone();
        bad[0] = b'X';
        assert_eq!(decode_frame(&bad), Err(TelemetryDecodeError::BadMagic));
        let mut old = out.clone();
        old[3] = b'1';
        assert_eq!(
            decode_frame(&old),
            Err(TelemetryDecodeError::OtherVersion { found: '1' })
        );
        let mut bad = out.clone();
        bad[FRAME_HEADER_BYTES + 24] = 99;
        assert!(matches!(
            decode_frame(&bad),
            Err(TelemetryDecodeError::BadCode { offset: 24, .. })
        ));
        let mut bad = out.clone();
        bad[FRAME_HEADER_BYTES + 27] = 2;
        assert_eq!(
            decode_frame(&bad),
            Err(TelemetryDecodeError::BadCode {
                record: 0,
                offset: 27,
                value: 2,
                what: "estimator"
            })
        );
        let mut bad = out.clone();
        // Failsafe reasons are 1–6 (0: none).
        bad[FRAME_HEADER_BYTES + 25] = 7;
        assert!(matches!(
            decode_frame(&bad),
            Err(TelemetryDecodeError::BadCode {
                offset: 25,
                value: 7,
                ..
            })
        ));
        assert!(decode_frame(&[]).is_err());
    }

    #[test]
    fn non_finite_values_are_null_in_json_and_read_back_as_nan() {
        let mut s = sample(5);
        s.position_m = [f32::NAN, 0.1, f32::INFINITY];
        s.thrust_n = f32::NAN;
        s.true_position_m = Some([f32::NAN; 3]);
        let json = serde_json::to_value(s).unwrap();
        assert_eq!(json["position_m"], serde_json::json!([null, 0.1_f32, null]));
        assert!(json["thrust_n"].is_null());
        let back: TelemetrySample = serde_json::from_value(json).unwrap();
        assert!(back.position_m[0].is_nan() && back.position_m[2].is_nan());
        assert!((back.position_m[1] - 0.1).abs() < 1e-7);
        assert!(back.thrust_n.is_nan());
        assert!(
            back.true_position_m
                .is_some_and(|p| p.iter().all(|x| x.is_nan()))
        );
        let mut bad = serde_json::to_value(sample(5)).unwrap();
        bad["position_m"] = serde_json::json!([1.0, 2.0]);
        let e = serde_json::from_value::<TelemetrySample>(bad).unwrap_err();
        assert!(e.to_string().contains("3 numbers"), "{e}");
    }

    #[test]
    fn json_form_round_trips() {
        let s = sample(5);
        let json = serde_json::to_string(&s).unwrap();
        let back: TelemetrySample = serde_json::from_str(&json).unwrap();
        assert_eq!(back, s);
    }

    /// The keys of a JSON object, in the order they are written.
    fn keys_in_order(json: &str) -> Vec<String> {
        struct Keys(Vec<String>);
        impl<'de> serde::de::Visitor<'de> for &mut Keys {
            type Value = ();
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("an object")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
                while let Some(k) = map.next_key::<String>()? {
                    map.next_value::<serde::de::IgnoredAny>()?;
                    self.0.push(k);
                }
                Ok(())
            }
        }
        let mut keys = Keys(Vec::new());
        let mut de = serde_json::Deserializer::from_str(json);
        serde::Deserializer::deserialize_map(&mut de, &mut keys).unwrap();
        keys.0
    }

    #[test]
    fn json_keys_csv_columns_and_wire_fields_are_the_declared_fields_in_order() {
        let names: Vec<&str> = TelemetrySample::FIELDS.iter().map(|f| f.name).collect();
        let json = serde_json::to_string(&sample(2)).unwrap();
        assert_eq!(keys_in_order(&json), names);
        let header = TelemetrySample::csv_header();
        let columns: Vec<&str> = header.split(',').collect();
        let mut expected = Vec::new();
        for f in TelemetrySample::FIELDS {
            if f.parts.is_empty() {
                expected.push(f.name.to_owned());
            } else {
                expected.extend(f.parts.iter().map(|p| format!("{}_{p}", f.name)));
            }
            if let Some(suffix) = f.unit.name_suffix() {
                assert!(
                    f.name.ends_with(suffix),
                    "{} is not named in {suffix}",
                    f.name
                );
            }
        }
        assert_eq!(columns, expected);
        assert_eq!(columns[..4], ["tick", "time_s", "unix_time_ns", "state"]);
        assert!(columns.contains(&"position_m_z") && columns.contains(&"voltages_v_4"));
        let mut row = String::new();
        sample(2).write_csv_row(&mut row);
        let cells: Vec<&str> = row.split(',').collect();
        assert_eq!(cells.len(), columns.len());
        let cell = |c: &str| cells[columns.iter().position(|x| *x == c).unwrap()];
        assert_eq!(cell("state"), "failsafe");
        assert_eq!(cell("failsafe"), "non_finite");
        assert_eq!(
            (cell("mode_controller"), cell("mode_estimator")),
            ("benchmark", "lpf")
        );
        assert_eq!(cell("position_m_z"), "0.1");
        assert_eq!(
            cell("true_attitude_wxyz_w"),
            "",
            "absent truth is an empty cell"
        );
        let plotted: usize = TelemetrySample::FIELDS
            .iter()
            .filter(|f| f.plotted)
            .map(|f| f.width)
            .sum();
        assert_eq!(plotted, TelemetrySample::PLOT_CHANNELS);
        let values = sample(2).plot_values();
        let z = TelemetrySample::plot_channel(TelemetryField::position_m, 2);
        assert!((values[z] - 0.1).abs() < 1e-7);
    }

    #[test]
    fn the_layout_document_is_generated_from_the_declaration() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/RECORD.md");
        let now = layout_markdown();
        if std::env::var_os("BEELINE_BLESS").is_some() {
            std::fs::write(path, &now).unwrap();
        }
        let doc = std::fs::read_to_string(path).unwrap_or_default();
        assert!(
            doc == now,
            "protocol/RECORD.md is stale; regenerate it with BEELINE_BLESS=1 cargo test -p protocol"
        );
    }
}
