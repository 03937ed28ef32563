//! The health of a real vehicle's links, in the status of a station that flies one
//! (`[vehicle] kind = "arena"`): motion capture in (the VRPN client) and the drive link out
//! (the packets sent, and the drive side's acknowledgements when it sends them).

use serde::{Deserialize, Serialize};

/// The links of a real vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Links {
    /// Motion capture in.
    pub mocap: MocapLinkStatus,
    /// The drive link out.
    pub drive: DriveLinkStatus,
}

/// The motion-capture link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct MocapLinkStatus {
    /// The tracker, as configured (`Bee@host:3883`, `Bee@tcp://host:3883`).
    pub address: String,
    /// A connection is up and the server's greeting was accepted.
    pub connected: bool,
    /// Accepted frames per second over the last full second (0 when none arrived for a
    /// second).
    pub frame_rate_hz: f64,
    /// Age of the newest accepted frame, s; `None` before the first.
    pub newest_age_s: Option<f64>,
    /// Receive time minus the sender's time stamp of the newest report, s (meaningful when the
    /// two clocks are synchronised); `None` before the first.
    pub latency_s: Option<f64>,
    /// Frames accepted by the plausibility gate since start.
    pub accepted: u64,
    /// Frames the gate refused since start, by reason.
    pub rejected: MocapRejections,
    /// Connections lost or refused since start.
    pub reconnects: u64,
    /// Accepted frames dropped because the flight loop had not taken the older ones.
    pub queue_drops: u64,
    /// UDP datagrams that came from another host than the tracker's server, dropped unread
    /// (VRPN's default mode: only the server the TCP connection goes to may send poses).
    #[serde(default)]
    pub foreign_datagrams: u64,
}

/// Frames the plausibility gate refused, by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct MocapRejections {
    /// A number that is not finite.
    pub non_finite: u64,
    /// A quaternion far from unit norm.
    pub quaternion_norm: u64,
    /// The same capture time as the previous frame.
    pub duplicate: u64,
    /// Captured before the previous frame.
    pub out_of_order: u64,
    /// Moved further than the vehicle can in the time elapsed.
    pub position_jump: u64,
    /// Turned further than the vehicle can in the time elapsed (a 180° flip).
    pub attitude_jump: u64,
}

impl From<&controller::mocap::gate::GateCounts> for MocapRejections {
    /// The gate's refusals (its `accepted` is reported beside them).
    fn from(g: &controller::mocap::gate::GateCounts) -> Self {
        Self {
            non_finite: g.non_finite,
            quaternion_norm: g.quaternion_norm,
            duplicate: g.duplicate,
            out_of_order: g.out_of_order,
            position_jump: g.position_jump,
            attitude_jump: g.attitude_jump,
        }
    }
}

impl MocapRejections {
    /// Every refusal.
    #[must_use]
    pub fn total(&self) -> u64 {
        self.non_finite
            + self.quaternion_norm
            + self.duplicate
            + self.out_of_order
            + self.position_jump
            + self.attitude_jump
    }
}

/// The drive link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct DriveLinkStatus {
    /// Where the packets go (`udp://host:port`).
    pub address: String,
    /// Packets handed to the socket since start.
    pub packets_sent: u64,
    /// Packets the socket would not take (dropped; the drive side's timeout covers the gap).
    pub send_failures: u64,
    /// Valid acknowledgements received since start.
    pub acks: u64,
    /// Datagrams on the drive socket that were not valid acknowledgements.
    pub bad_acks: u64,
    /// The newest acknowledgement; `None` before the first (the drive side may not send any).
    pub ack: Option<DriveAckStatus>,
    /// From a pose's receipt by the VRPN client to the drive packet computed from it leaving
    /// the station, over every armed tick since start; `None` before the first.
    pub pose_to_drive: Option<LatencySummary>,
}

/// A latency distribution's summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct LatencySummary {
    /// How many were measured.
    pub samples: u64,
    /// Median, µs (the upper edge of its 10-µs bin).
    pub p50_us: f64,
    /// 99th percentile, µs (the upper edge of its 10-µs bin).
    pub p99_us: f64,
    /// The largest, µs.
    pub max_us: f64,
}

/// The drive side's newest acknowledgement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct DriveAckStatus {
    /// How long ago it arrived, s.
    pub age_s: f64,
    /// The newest packet sequence the drive side applied.
    pub sequence: u32,
    /// Its high-voltage supply, V.
    pub supply_v: f32,
    /// Times it zeroed its outputs for want of packets, since its power-up.
    pub timeouts: u32,
    /// The faults it reports.
    pub faults: Vec<DriveFault>,
}

/// A fault the drive side reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum DriveFault {
    /// An amplifier fault.
    Amplifier,
    /// The supply is below what the amplifiers need.
    Undervoltage,
    /// Its outputs are zeroed: no valid packet arrived within the timeout.
    TimedOut,
}

impl DriveFault {
    /// The faults set in an acknowledgement's `faults` bits.
    #[must_use]
    pub fn from_bits(bits: u16) -> Vec<Self> {
        use crate::drive::faults;
        [
            (faults::AMPLIFIER, Self::Amplifier),
            (faults::UNDERVOLTAGE, Self::Undervoltage),
            (faults::TIMED_OUT, Self::TimedOut),
        ]
        .into_iter()
        .filter(|(bit, _)| bits & bit != 0)
        .map(|(_, f)| f)
        .collect()
    }
}

/// Which link an event is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum LinkName {
    /// Motion capture in.
    Mocap,
    /// The drive link out.
    Drive,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_bits_name_their_faults_in_order() {
        assert_eq!(DriveFault::from_bits(0), vec![]);
        assert_eq!(
            DriveFault::from_bits(0b101),
            vec![DriveFault::Amplifier, DriveFault::TimedOut]
        );
        assert_eq!(
            serde_json::to_string(&DriveFault::TimedOut).expect("serialises"),
            "\"timed_out\""
        );
    }
}
