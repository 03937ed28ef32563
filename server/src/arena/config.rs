//! `[arena]`: the real vehicle's wires, read when `[vehicle] kind = "arena"`.
//!
//! ```toml
//! [arena]
//! mocap = "Bee@192.168.1.10:3883"     # VRPN's name@host:port; "Bee@tcp://…" for TCP only
//! mocap_sensor = 0                    # the tracker's sensor that is the vehicle
//! drive = "udp://192.168.1.20:9000"   # where the drive packets go
//! axes = ["x", "y", "z"]              # the mocap axes giving n1, n2, n3 (y-up: ["x", "-z", "y"])
//! metres_per_unit = 1.0               # 0.001 for a system that reports mm
//! body_offset_rpy_deg = [0.0, 0.0, 0.0]
//! ```
//!
//! Keys not given take their defaults; unknown keys and bad values are refused by name.

use std::net::{SocketAddr, ToSocketAddrs};

use controller::math::quat::from_euler_zyx;
use controller::mocap::convention::{FrameConvention, SignedAxis};
use controller::mocap::gate::GateLimits;
use serde::{Deserialize, Serialize};

use crate::config::ConfigError;

/// `[arena]` as written.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArenaSection {
    /// The tracker's VRPN address.
    pub mocap: String,
    /// The tracker's sensor that is the vehicle (0 for a single rigid body; a tracker with
    /// several, e.g. a skeleton's segments, reports each under its own index).
    pub mocap_sensor: u32,
    /// The drive link, `udp://HOST:PORT`.
    pub drive: String,
    /// The mocap axes that give n1, n2, n3.
    pub axes: [String; 3],
    /// Metres per mocap length unit.
    pub metres_per_unit: f64,
    /// Roll, pitch, yaw (Z-Y-X) from the vehicle's body frame to the tracked body, degrees.
    pub body_offset_rpy_deg: [f64; 3],
    /// Fastest plausible speed for the gate, m/s.
    pub gate_max_speed_m_s: f64,
    /// Fastest plausible rotation for the gate, rad/s.
    pub gate_max_rate_rad_s: f64,
    /// Where a frame's capture time comes from: `sender` (the tracker's time stamp, when it
    /// is 0–50 ms before receipt: the clocks are synchronised) or `receipt`.
    pub capture_time: CaptureTime,
}

/// Where a motion-capture frame's capture time comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CaptureTime {
    /// The tracker's time stamp, when plausible (else the receipt).
    #[default]
    Sender,
    /// The receipt (the MEKF's latency parameter covers the delay before it).
    Receipt,
}

impl Default for ArenaSection {
    fn default() -> Self {
        let gate = GateLimits::default();
        Self {
            mocap: "Bee@127.0.0.1:3883".to_owned(),
            mocap_sensor: 0,
            drive: "udp://127.0.0.1:9000".to_owned(),
            axes: ["x".to_owned(), "y".to_owned(), "z".to_owned()],
            metres_per_unit: 1.0,
            body_offset_rpy_deg: [0.0; 3],
            gate_max_speed_m_s: gate.max_speed_m_s,
            gate_max_rate_rad_s: gate.max_rate_rad_s,
            capture_time: CaptureTime::Sender,
        }
    }
}

/// `[arena]`, validated.
#[derive(Debug, Clone)]
pub struct ArenaSettings {
    /// The tracker and its server.
    pub mocap: vrpn::Address,
    /// The tracker's sensor that is the vehicle.
    pub mocap_sensor: i32,
    /// Where the drive packets go.
    pub drive: SocketAddr,
    /// The mocap frame convention.
    pub convention: FrameConvention,
    /// The gate's limits.
    pub gate: GateLimits,
    /// Capture times from the sender's time stamps.
    pub capture_from_sender: bool,
}

fn invalid(
    key: &'static str,
    value: impl std::fmt::Display,
    reason: impl Into<String>,
) -> ConfigError {
    ConfigError::Invalid {
        key,
        value: value.to_string(),
        reason: reason.into(),
    }
}

/// A drive link's address, `udp://HOST:PORT`.
///
/// # Errors
/// What is wrong with it.
pub fn parse_drive(text: &str) -> Result<SocketAddr, String> {
    text.strip_prefix("udp://")
        .ok_or_else(|| "must be udp://HOST:PORT".to_owned())?
        .to_socket_addrs()
        .map_err(|e| format!("not HOST:PORT ({e})"))?
        .next()
        .ok_or_else(|| "names no address".to_owned())
}

impl ArenaSection {
    /// Validates every key.
    ///
    /// # Errors
    /// The first bad key, by name.
    pub fn resolve(&self) -> Result<ArenaSettings, ConfigError> {
        let mocap: vrpn::Address =
            self.mocap
                .parse()
                .map_err(|e: vrpn::address::AddressError| {
                    invalid("arena.mocap", &self.mocap, e.to_string())
                })?;
        let mocap_sensor = i32::try_from(self.mocap_sensor).map_err(|_| {
            invalid(
                "arena.mocap_sensor",
                self.mocap_sensor,
                format!("VRPN's sensor indices are 0–{}", i32::MAX),
            )
        })?;
        let drive = parse_drive(&self.drive)
            .map_err(|reason| invalid("arena.drive", &self.drive, reason))?;
        let mut axes = [SignedAxis { axis: 0, sign: 1 }; 3];
        for (slot, text) in axes.iter_mut().zip(&self.axes) {
            *slot = text
                .parse()
                .map_err(|e: String| invalid("arena.axes", text, e))?;
        }
        let [roll, pitch, yaw] = self.body_offset_rpy_deg.map(f64::to_radians);
        let convention = FrameConvention {
            axes,
            metres_per_unit: self.metres_per_unit,
            body_offset: from_euler_zyx(roll, pitch, yaw),
        };
        if !(self.metres_per_unit.is_finite() && self.metres_per_unit > 0.0) {
            return Err(invalid(
                "arena.metres_per_unit",
                self.metres_per_unit,
                "must be finite and positive (1 for m, 0.001 for mm)",
            ));
        }
        convention.validate().map_err(|e| {
            invalid(
                "arena.axes",
                format!("{:?} / {}", self.axes, self.metres_per_unit),
                e.to_string(),
            )
        })?;
        if self.body_offset_rpy_deg.iter().any(|a| !a.is_finite()) {
            return Err(invalid(
                "arena.body_offset_rpy_deg",
                format!("{:?}", self.body_offset_rpy_deg),
                "must be finite",
            ));
        }
        let gate = GateLimits {
            max_speed_m_s: self.gate_max_speed_m_s,
            max_rate_rad_s: self.gate_max_rate_rad_s,
            ..GateLimits::default()
        };
        for (key, value) in [
            ("arena.gate_max_speed_m_s", self.gate_max_speed_m_s),
            ("arena.gate_max_rate_rad_s", self.gate_max_rate_rad_s),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(invalid(key, value, "must be finite and positive"));
            }
        }
        gate.validate()
            .map_err(|e| invalid("arena.gate", &e, "must be finite and positive"))?;
        Ok(ArenaSettings {
            mocap,
            mocap_sensor,
            drive,
            convention,
            gate,
            capture_from_sender: self.capture_time == CaptureTime::Sender,
        })
    }
}
