//! Tracker reports (`vrpn_Tracker::encode_to`, `vrpn_Tracker_Remote::handle_change_message`):
//! type `vrpn_Tracker Pos_Quat`, sender the tracker's name (`Bee` of `Bee@host`), a 64-byte body:
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0 | i32 | sensor |
//! | 4 | i32 | padding (VRPN repeats the sensor; ignored) |
//! | 8 | f64 × 3 | position x, y, z (m, in the tracker's frame) |
//! | 32 | f64 × 4 | orientation quaternion x, y, z, w |
//!
//! Big-endian. VRPN itself drops a connection whose Pos_Quat body is not exactly 64 bytes.

/// The type name of a position-and-orientation report.
pub const POS_QUAT: &str = "vrpn_Tracker Pos_Quat";
/// Length of a Pos_Quat body, bytes.
pub const POS_QUAT_LEN: usize = 64;

/// One sensor's pose, as on the wire.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PosQuat {
    /// Sensor index (0 for a single rigid body).
    pub sensor: i32,
    /// Position, m, in the tracker's frame.
    pub position: [f64; 3],
    /// Orientation as a quaternion in x, y, z, w order (the scalar last), tracker frame.
    pub quaternion_xyzw: [f64; 4],
}

/// Why a body is not a Pos_Quat report.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TrackerError {
    /// The body is not 64 bytes.
    #[error("a Pos_Quat body is {POS_QUAT_LEN} bytes, this one {0}")]
    Length(usize),
    /// The sensor index is negative.
    #[error("Pos_Quat for the negative sensor {0}")]
    NegativeSensor(i32),
}

fn be_f64(bytes: &[u8], at: usize) -> f64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&bytes[at..at + 8]);
    f64::from_be_bytes(b)
}

impl PosQuat {
    /// Reads a body. The numbers are taken as they are: whether they are finite or plausible is
    /// for the caller's gate to judge.
    ///
    /// # Errors
    /// A body that is not 64 bytes, or a negative sensor.
    pub fn decode(body: &[u8]) -> Result<Self, TrackerError> {
        if body.len() != POS_QUAT_LEN {
            return Err(TrackerError::Length(body.len()));
        }
        let sensor = i32::from_be_bytes([body[0], body[1], body[2], body[3]]);
        if sensor < 0 {
            return Err(TrackerError::NegativeSensor(sensor));
        }
        Ok(Self {
            sensor,
            position: std::array::from_fn(|i| be_f64(body, 8 + 8 * i)),
            quaternion_xyzw: std::array::from_fn(|i| be_f64(body, 32 + 8 * i)),
        })
    }

    /// The body, 64 bytes.
    #[must_use]
    pub fn encode(&self) -> [u8; POS_QUAT_LEN] {
        let mut body = [0u8; POS_QUAT_LEN];
        body[..4].copy_from_slice(&self.sensor.to_be_bytes());
        body[4..8].copy_from_slice(&self.sensor.to_be_bytes());
        for (i, x) in self
            .position
            .iter()
            .chain(&self.quaternion_xyzw)
            .enumerate()
        {
            body[8 + 8 * i..16 + 8 * i].copy_from_slice(&x.to_be_bytes());
        }
        body
    }
}
