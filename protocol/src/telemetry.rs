//! The telemetry sample and its binary frame.
//!
//! A binary telemetry frame (a WebSocket binary message) is little-endian throughout:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 4 | magic `BLT1` |
//! | 4 | 2 | `u16` number of samples N |
//! | 6 | 2 | `u16` record size R (256 in protocol version 1; a reader skips bytes it does not know) |
//! | 8 | 8 | `u64` samples this client skipped since its previous frame (slow client) |
//! | 16 | N·R | the records |
//!
//! One record (R = 256 bytes):
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0 | u64 | `tick` |
//! | 8 | f64 | `time_s`, flight clock |
//! | 16 | u64 | `unix_time_ns`, wall clock when the loop produced the sample |
//! | 24 | u8 | state: 0 disarmed, 1 armed, 2 taking_off, 3 flying, 4 landing, 5 landed, 6 failsafe, 7 killed |
//! | 25 | u8 | failsafe: 0 none, 1 mocap_stale, 2 geofence, 3 tilt, 4 non_finite |
//! | 26 | u8 | controller: 0 mrac, 1 benchmark |
//! | 27 | u8 | estimator: 0 ekf, 1 lpf |
//! | 28 | u16 | `flags`, bits [`flags`] |
//! | 30 | u16 | reserved, 0 |
//! | 32 | 56 × f32 | in this order: `position_m`\[3\], `velocity_m_s`\[3\], `reference_m`\[3\], `reference_velocity_m_s`\[3\], `reference_yaw_rad`, `attitude_wxyz`\[4\], `attitude_rpy_rad`\[3\], `desired_attitude_wxyz`\[4\], `rate_rad_s`\[3\], `desired_rate_rad_s`\[3\], `ekf_rate_rad_s`\[3\], `lpf_rate_rad_s`\[3\], `desired_force_n`\[3\], `adaptive_force_n`\[3\], `thrust_n`, `torque_nm`\[3\], `voltages_v`\[4\], `mocap_age_s` (NaN: no frame yet), `true_position_m`\[3\] (NaN: not simulated) |
//!
//! The JSON form (for clients that ask for it) is the serde form of [`TelemetrySample`], the
//! same fields by name. JSON has no NaN: a value that is not finite (during a `non_finite`
//! failsafe) is `null` there, and NaN in the binary record ([`crate::nullable`]).

use controller::flight::{
    FailsafeReason, FlightSample, FlightState, Mode, PositionController, RateEstimator,
};
use controller::math::quat::euler_zyx;
use controller::math::{Quat, Vec3};
use serde::{Deserialize, Serialize};

/// Magic bytes opening a binary telemetry frame.
pub const FRAME_MAGIC: [u8; 4] = *b"BLT1";
/// Bytes of the frame header.
pub const FRAME_HEADER_BYTES: usize = 16;
/// Bytes of one record in protocol version 1.
pub const RECORD_BYTES: usize = 256;
const FIXED_BYTES: usize = 32;
const FLOATS: usize = 56;

/// Bits of [`TelemetrySample::flags`].
pub mod flags {
    /// A new mocap frame was consumed this tick.
    pub const NEW_FRAME: u16 = 1 << 0;
    /// A trajectory blend is in progress.
    pub const BLENDING: u16 = 1 << 1;
    /// The MRAC has engaged (lift-off detected).
    pub const MRAC_ENGAGED: u16 = 1 << 2;
    /// The MEKF is warmed up.
    pub const EKF_RUNNING: u16 = 1 << 3;
    /// The MEKF's gate rejected this tick's frame.
    pub const EKF_REJECTED: u16 = 1 << 4;
    /// Thrust saturated.
    pub const SATURATED_THRUST: u16 = 1 << 5;
    /// A torque axis saturated.
    pub const SATURATED_TORQUE: u16 = 1 << 6;
    /// The desired force was tilt-limited.
    pub const SATURATED_TILT: u16 = 1 << 7;
    /// The mixer scaled or clipped.
    pub const SATURATED_MIXER: u16 = 1 << 8;
}

/// One control tick as the ground station publishes it (single precision for the physics,
/// exact tick and times).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TelemetrySample {
    /// Control tick index.
    pub tick: u64,
    /// Flight-clock time of the tick, s.
    pub time_s: f64,
    /// Wall-clock time at which the loop produced the sample, ns since the Unix epoch.
    pub unix_time_ns: u64,
    /// Flight state after the tick.
    pub state: FlightState,
    /// Why the failsafe fired, while it holds.
    pub failsafe: Option<FailsafeReason>,
    /// Controller and estimator in use.
    pub mode: Mode,
    /// Bits of [`flags`].
    pub flags: u16,
    /// Measured position, 𝒩, m.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub position_m: [f32; 3],
    /// Estimated velocity, 𝒩, m/s.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub velocity_m_s: [f32; 3],
    /// Reference position, 𝒩, m.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub reference_m: [f32; 3],
    /// Reference velocity, 𝒩, m/s.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub reference_velocity_m_s: [f32; 3],
    /// Reference yaw, rad.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub reference_yaw_rad: f32,
    /// Attitude estimate q_NB as w, x, y, z.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub attitude_wxyz: [f32; 4],
    /// Roll, pitch, yaw (Z-Y-X) of the attitude estimate, rad.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub attitude_rpy_rad: [f32; 3],
    /// Desired attitude q_d as w, x, y, z.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub desired_attitude_wxyz: [f32; 4],
    /// Body rate used by the attitude law, rad/s.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub rate_rad_s: [f32; 3],
    /// Desired body rate ω_d, rad/s.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub desired_rate_rad_s: [f32; 3],
    /// The MEKF's body rate, rad/s.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub ekf_rate_rad_s: [f32; 3],
    /// The D(s) body rate, rad/s.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub lpf_rate_rad_s: [f32; 3],
    /// Desired force f_d, 𝒩, N.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub desired_force_n: [f32; 3],
    /// Adaptive force f_ad, 𝒩, N.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub adaptive_force_n: [f32; 3],
    /// Commanded thrust, N.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub thrust_n: f32,
    /// Commanded body torque, N·m.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub torque_nm: [f32; 3],
    /// Commanded wing voltage amplitudes, V.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub voltages_v: [f32; 4],
    /// Age of the newest mocap frame, s; `None` before the first.
    pub mocap_age_s: Option<f32>,
    /// True position of the simulated vehicle, 𝒩, m; `None` for a real vehicle.
    #[serde(deserialize_with = "crate::nullable::deserialize")]
    pub true_position_m: Option<[f32; 3]>,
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
    /// Does not start with `BLT1`.
    #[error("not a telemetry frame (bad magic)")]
    BadMagic,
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

/// The state codes of the record (byte 24) are the indices in this list.
const STATES: [FlightState; 8] = FlightState::ALL;
const REASONS: [FailsafeReason; 4] = [
    FailsafeReason::MocapStale,
    FailsafeReason::Geofence,
    FailsafeReason::Tilt,
    FailsafeReason::NonFinite,
];

#[expect(clippy::cast_possible_truncation, reason = "wire precision is f32")]
fn f32s<const N: usize>(v: impl Iterator<Item = f64>) -> [f32; N] {
    let mut out = [0.0_f32; N];
    for (o, x) in out.iter_mut().zip(v) {
        *o = x as f32;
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
    /// The wire form of one flight-step record, stamped with the wall clock at the source and,
    /// for the simulator, the true position.
    #[must_use]
    pub fn from_flight(
        s: &FlightSample,
        unix_time_ns: u64,
        true_position_m: Option<&Vec3>,
    ) -> Self {
        let bit = |on: bool, b: u16| if on { b } else { 0 };
        let flags = bit(s.new_frame, flags::NEW_FRAME)
            | bit(s.blending, flags::BLENDING)
            | bit(s.mrac_engaged, flags::MRAC_ENGAGED)
            | bit(s.ekf_running, flags::EKF_RUNNING)
            | bit(s.ekf_rejected, flags::EKF_REJECTED)
            | bit(s.saturation.thrust, flags::SATURATED_THRUST)
            | bit(s.saturation.torque, flags::SATURATED_TORQUE)
            | bit(s.saturation.tilt, flags::SATURATED_TILT)
            | bit(s.saturation.mixer, flags::SATURATED_MIXER);
        #[expect(clippy::cast_possible_truncation, reason = "wire precision is f32")]
        let narrow = |x: f64| x as f32;
        Self {
            tick: s.tick,
            time_s: s.time_s,
            unix_time_ns,
            state: s.state,
            failsafe: s.failsafe,
            mode: s.mode,
            flags,
            position_m: vec3(&s.position_m),
            velocity_m_s: vec3(&s.velocity_m_s),
            reference_m: vec3(&s.setpoint.position_m),
            reference_velocity_m_s: vec3(&s.setpoint.velocity_m_s),
            reference_yaw_rad: narrow(s.setpoint.yaw_rad),
            attitude_wxyz: wxyz(&s.attitude),
            attitude_rpy_rad: vec3(&euler_zyx(&s.attitude)),
            desired_attitude_wxyz: wxyz(&s.desired_attitude),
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
            true_position_m: true_position_m.map(vec3),
        }
    }

    /// True when the given bit of [`flags`] is set.
    #[must_use]
    pub fn flag(&self, bit: u16) -> bool {
        self.flags & bit != 0
    }

    /// The 56 single-precision fields in wire order (absent options as NaN).
    fn floats(&self) -> [f32; FLOATS] {
        let mut out = [0.0; FLOATS];
        let nan3 = [f32::NAN; 3];
        let parts: [&[f32]; 19] = [
            &self.position_m,
            &self.velocity_m_s,
            &self.reference_m,
            &self.reference_velocity_m_s,
            std::slice::from_ref(&self.reference_yaw_rad),
            &self.attitude_wxyz,
            &self.attitude_rpy_rad,
            &self.desired_attitude_wxyz,
            &self.rate_rad_s,
            &self.desired_rate_rad_s,
            &self.ekf_rate_rad_s,
            &self.lpf_rate_rad_s,
            &self.desired_force_n,
            &self.adaptive_force_n,
            std::slice::from_ref(&self.thrust_n),
            &self.torque_nm,
            &self.voltages_v,
            &[self.mocap_age_s.unwrap_or(f32::NAN)],
            self.true_position_m.as_ref().unwrap_or(&nan3),
        ];
        let mut i = 0;
        for part in parts {
            out[i..i + part.len()].copy_from_slice(part);
            i += part.len();
        }
        out
    }

    fn set_floats(&mut self, f: &[f32; FLOATS]) {
        let mut i = 0;
        let mut take = |dst: &mut [f32]| {
            dst.copy_from_slice(&f[i..i + dst.len()]);
            i += dst.len();
        };
        take(&mut self.position_m);
        take(&mut self.velocity_m_s);
        take(&mut self.reference_m);
        take(&mut self.reference_velocity_m_s);
        take(std::slice::from_mut(&mut self.reference_yaw_rad));
        take(&mut self.attitude_wxyz);
        take(&mut self.attitude_rpy_rad);
        take(&mut self.desired_attitude_wxyz);
        take(&mut self.rate_rad_s);
        take(&mut self.desired_rate_rad_s);
        take(&mut self.ekf_rate_rad_s);
        take(&mut self.lpf_rate_rad_s);
        take(&mut self.desired_force_n);
        take(&mut self.adaptive_force_n);
        take(std::slice::from_mut(&mut self.thrust_n));
        take(&mut self.torque_nm);
        take(&mut self.voltages_v);
        let mut age = [0.0];
        take(&mut age);
        let mut truth = [0.0; 3];
        take(&mut truth);
        self.mocap_age_s = (!age[0].is_nan()).then_some(age[0]);
        self.true_position_m = (!truth[0].is_nan()).then_some(truth);
    }

    /// Appends this sample's record to `out`.
    pub fn write_record(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.tick.to_le_bytes());
        out.extend_from_slice(&self.time_s.to_le_bytes());
        out.extend_from_slice(&self.unix_time_ns.to_le_bytes());
        out.push(code_of(&STATES, self.state));
        out.push(self.failsafe.map_or(0, |r| code_of(&REASONS, r) + 1));
        out.push(match self.mode.controller {
            PositionController::Mrac => 0,
            PositionController::Benchmark => 1,
        });
        out.push(match self.mode.estimator {
            RateEstimator::Ekf => 0,
            RateEstimator::Lpf => 1,
        });
        out.extend_from_slice(&self.flags.to_le_bytes());
        out.extend_from_slice(&[0, 0]);
        for x in self.floats() {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }

    fn read_record(record: usize, b: &[u8]) -> Result<Self, TelemetryDecodeError> {
        let u64_at = |o: usize| u64::from_le_bytes(array(&b[o..o + 8]));
        let bad = |offset: usize, what: &'static str| TelemetryDecodeError::BadCode {
            record,
            offset,
            value: b[offset],
            what,
        };
        let state = *STATES
            .get(usize::from(b[24]))
            .ok_or_else(|| bad(24, "flight state"))?;
        let failsafe = match b[25] {
            0 => None,
            c => Some(
                *REASONS
                    .get(usize::from(c) - 1)
                    .ok_or_else(|| bad(25, "failsafe reason"))?,
            ),
        };
        let controller = match b[26] {
            0 => PositionController::Mrac,
            1 => PositionController::Benchmark,
            _ => return Err(bad(26, "controller")),
        };
        let estimator = match b[27] {
            0 => RateEstimator::Ekf,
            1 => RateEstimator::Lpf,
            _ => return Err(bad(27, "estimator")),
        };
        let mut floats = [0.0_f32; FLOATS];
        for (i, x) in floats.iter_mut().enumerate() {
            let o = FIXED_BYTES + 4 * i;
            *x = f32::from_le_bytes(array(&b[o..o + 4]));
        }
        let mut s = Self {
            tick: u64_at(0),
            time_s: f64::from_bits(u64_at(8)),
            unix_time_ns: u64_at(16),
            state,
            failsafe,
            mode: Mode {
                controller,
                estimator,
            },
            flags: u16::from_le_bytes([b[28], b[29]]),
            ..Self::default_record()
        };
        s.set_floats(&floats);
        Ok(s)
    }

    fn default_record() -> Self {
        Self {
            tick: 0,
            time_s: 0.0,
            unix_time_ns: 0,
            state: FlightState::Disarmed,
            failsafe: None,
            mode: Mode::PAPER,
            flags: 0,
            position_m: [0.0; 3],
            velocity_m_s: [0.0; 3],
            reference_m: [0.0; 3],
            reference_velocity_m_s: [0.0; 3],
            reference_yaw_rad: 0.0,
            attitude_wxyz: [1.0, 0.0, 0.0, 0.0],
            attitude_rpy_rad: [0.0; 3],
            desired_attitude_wxyz: [1.0, 0.0, 0.0, 0.0],
            rate_rad_s: [0.0; 3],
            desired_rate_rad_s: [0.0; 3],
            ekf_rate_rad_s: [0.0; 3],
            lpf_rate_rad_s: [0.0; 3],
            desired_force_n: [0.0; 3],
            adaptive_force_n: [0.0; 3],
            thrust_n: 0.0,
            torque_nm: [0.0; 3],
            voltages_v: [0.0; 4],
            mocap_age_s: None,
            true_position_m: None,
        }
    }
}

fn code_of<T: PartialEq + Copy>(table: &[T], value: T) -> u8 {
    let i = table.iter().position(|v| *v == value).unwrap_or(0);
    u8::try_from(i).unwrap_or(0)
}

fn array<const N: usize>(b: &[u8]) -> [u8; N] {
    let mut out = [0; N];
    out.copy_from_slice(b);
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
    if b[0..4] != FRAME_MAGIC {
        return Err(TelemetryDecodeError::BadMagic);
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
    let skipped = u64::from_le_bytes(array(&b[8..16]));
    let samples = (0..count)
        .map(|i| {
            let o = FRAME_HEADER_BYTES + i * size;
            TelemetrySample::read_record(i, &b[o..o + size])
        })
        .collect::<Result<_, _>>()?;
    Ok(TelemetryFrame { skipped, samples })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(tick: u64) -> TelemetrySample {
        let mut s = TelemetrySample::default_record();
        s.tick = tick;
        s.time_s = tick as f64 * 5e-4;
        s.unix_time_ns = 1_800_000_000_000_000_000 + tick;
        s.state = FlightState::Failsafe;
        s.failsafe = Some(FailsafeReason::NonFinite);
        s.mode.controller = PositionController::Benchmark;
        s.mode.estimator = RateEstimator::Lpf;
        s.flags = flags::NEW_FRAME | flags::SATURATED_MIXER;
        s.position_m = [0.01, -0.02, 0.1];
        s.voltages_v = [180.0, 181.0, 182.0, 183.0];
        s.true_position_m = Some([1.0, 2.0, 3.0]);
        s.mocap_age_s = Some(0.002);
        s.thrust_n = 9.3e-4;
        s
    }

    #[test]
    fn a_record_is_exactly_the_documented_size() {
        let mut out = Vec::new();
        sample(1).write_record(&mut out);
        assert_eq!(out.len(), RECORD_BYTES);
        assert_eq!(FIXED_BYTES + 4 * FLOATS, RECORD_BYTES);
    }

    #[test]
    fn frames_round_trip_every_field() {
        let samples = [sample(7), TelemetrySample::default_record(), sample(9)];
        let mut out = Vec::new();
        encode_frame(&samples, 42, &mut out).expect("a short frame");
        assert_eq!(out.len(), FRAME_HEADER_BYTES + 3 * RECORD_BYTES);
        let frame = decode_frame(&out).unwrap();
        assert_eq!(frame.skipped, 42);
        assert_eq!(frame.samples, samples);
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
        let mut out = Vec::new();
        sample(3).write_record(&mut out);
        assert_eq!(u64::from_le_bytes(array(&out[0..8])), 3);
        assert_eq!(out[24], 6, "failsafe state code");
        assert_eq!(out[25], 4, "non_finite reason code");
        assert_eq!((out[26], out[27]), (1, 1));
        // position_m.z is float 2; thrust_n float 42 (after 42 earlier floats), the voltages
        // follow the three torques, and the true position closes the record.
        let f = |i: usize| f32::from_le_bytes(array(&out[32 + 4 * i..36 + 4 * i]));
        assert!((f(2) - 0.1).abs() < 1e-7);
        assert!((f(42) - 9.3e-4).abs() < 1e-10);
        assert!((f(46) - 180.0).abs() < 1e-6);
        assert!((f(51) - 1.0).abs() < 1e-7 && (f(53) - 3.0).abs() < 1e-7);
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
        let mut bad = out.clone();
        bad[FRAME_HEADER_BYTES + 24] = 99;
        assert!(matches!(
            decode_frame(&bad),
            Err(TelemetryDecodeError::BadCode { offset: 24, .. })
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
}
