//! The drive side of the drive link, as `protocol/DRIVE.md` requires it of the electronics: a
//! packet is applied only when it decodes (length, magic, version, CRC, flags, amplitudes),
//! its sequence is newer than the last applied, and its limit is within the amplifiers'; the
//! amplitudes drive the wings only while the packet is armed; and when no valid packet arrived
//! for the timeout, every output is zeroed and the timeout counted. Time is the arena's plant
//! clock, so the timeout fires on the first tick past it.
//!
//! A station that restarts counts its sequence from 1 again: after a timeout (or before the
//! first packet) the next valid packet is applied whatever its sequence.

use std::net::SocketAddr;

use controller::vehicle::WING_COUNT;
use protocol::drive::{DriveAck, DriveError, DrivePacket, faults, flags};

/// Why a datagram was not applied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// It is not a valid drive packet.
    #[error(transparent)]
    Malformed(#[from] DriveError),
    /// Its sequence is not newer than the last applied (a duplicate or a late packet).
    #[error("sequence {got} is not newer than {last}")]
    Stale {
        /// The packet's sequence.
        got: u32,
        /// The last applied.
        last: u32,
    },
    /// Its `v_max` is above what the amplifiers can give.
    #[error("v_max {got} V is above the amplifiers' {limit} V")]
    AboveHardware {
        /// The packet's limit.
        got: f32,
        /// The amplifiers' limit.
        limit: f32,
    },
}

/// What the drive side counted.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriveCounts {
    /// Packets applied.
    pub applied: u64,
    /// Datagrams that were not valid packets.
    pub malformed: u64,
    /// Valid packets refused as not newer than the last applied.
    pub stale: u64,
    /// Valid packets refused for a limit above the amplifiers'.
    pub above_hardware: u64,
    /// Times the outputs were zeroed for want of packets.
    pub timeouts: u64,
    /// Packets applied with the *killed* flag.
    pub killed: u64,
}

/// The newest applied packet.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Applied {
    sequence: u32,
    received_s: f64,
    from: SocketAddr,
    /// Armed and not killed: its amplitudes drive the wings.
    live: bool,
    /// The outputs it asks for (zeros unless live).
    outputs_v: [f64; WING_COUNT],
}

/// The drive side's state.
#[derive(Debug, Clone)]
pub struct DriveInput {
    timeout_s: f64,
    limit_v: f32,
    supply_v: f32,
    last: Option<Applied>,
    /// The outputs were zeroed by a timeout and no packet has been applied since.
    timed_out: bool,
    counts: DriveCounts,
    /// Silence when the last timeout fired, s.
    last_timeout_silence_s: Option<f64>,
}

/// What a timeout did, for the log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timeout {
    /// Time since the last applied packet, s.
    pub silence_s: f64,
    /// The outputs that were live, V.
    pub outputs_v: [f64; WING_COUNT],
}

impl DriveInput {
    /// A drive side that zeroes its outputs after `timeout_s` without a packet, with amplifiers
    /// that give at most `limit_v` from a `supply_v` supply.
    #[must_use]
    pub fn new(timeout_s: f64, limit_v: f64, supply_v: f64) -> Self {
        #[expect(clippy::cast_possible_truncation, reason = "hundreds of volts")]
        Self {
            timeout_s,
            limit_v: limit_v as f32,
            supply_v: supply_v as f32,
            last: None,
            timed_out: false,
            counts: DriveCounts::default(),
            last_timeout_silence_s: None,
        }
    }

    /// Takes one datagram from `from` received at `now_s`.
    ///
    /// # Errors
    /// A [`Refusal`]; the outputs are unchanged.
    pub fn take(&mut self, bytes: &[u8], from: SocketAddr, now_s: f64) -> Result<(), Refusal> {
        let packet = DrivePacket::decode(bytes).inspect_err(|_| self.counts.malformed += 1)?;
        if packet.v_max > self.limit_v {
            self.counts.above_hardware += 1;
            return Err(Refusal::AboveHardware {
                got: packet.v_max,
                limit: self.limit_v,
            });
        }
        // Within the timeout a packet must be newer than the last; after it, a station that
        // restarted (and counts from 1 again) is heard.
        if let Some(last) = self.last
            && now_s - last.received_s <= self.timeout_s
            && !packet.is_newer_than(last.sequence)
        {
            self.counts.stale += 1;
            return Err(Refusal::Stale {
                got: packet.sequence,
                last: last.sequence,
            });
        }
        let live = packet.flags & flags::ARMED != 0 && packet.flags & flags::KILLED == 0;
        if packet.flags & flags::KILLED != 0 {
            self.counts.killed += 1;
        }
        let outputs_v = if live {
            packet.amplitude_v.map(f64::from)
        } else {
            [0.0; WING_COUNT]
        };
        self.last = Some(Applied {
            sequence: packet.sequence,
            received_s: now_s,
            from,
            live,
            outputs_v,
        });
        self.timed_out = false;
        self.counts.applied += 1;
        Ok(())
    }

    /// The outputs at `now_s`, V; zeroes live outputs (once, returning what it did) when the
    /// newest packet is older than the timeout.
    pub fn outputs(&mut self, now_s: f64) -> ([f64; WING_COUNT], Option<Timeout>) {
        let Some(last) = self.last.filter(|_| !self.timed_out) else {
            return ([0.0; WING_COUNT], None);
        };
        let silence_s = now_s - last.received_s;
        if silence_s <= self.timeout_s {
            return (last.outputs_v, None);
        }
        if !last.live {
            // Silence after the outputs were turned off (disarmed, killed) is no fault.
            return ([0.0; WING_COUNT], None);
        }
        self.timed_out = true;
        self.counts.timeouts += 1;
        self.last_timeout_silence_s = Some(silence_s);
        let timeout = Timeout {
            silence_s,
            outputs_v: last.outputs_v,
        };
        ([0.0; WING_COUNT], Some(timeout))
    }

    /// The counts.
    #[must_use]
    pub fn counts(&self) -> DriveCounts {
        self.counts
    }

    /// Silence when the last timeout fired, s.
    #[must_use]
    pub fn last_timeout_silence_s(&self) -> Option<f64> {
        self.last_timeout_silence_s
    }

    /// Whether the outputs are live (an armed packet applied and not timed out).
    #[must_use]
    pub fn live(&self) -> bool {
        !self.timed_out && self.last.is_some_and(|l| l.live)
    }

    /// The acknowledgement to send now, and where (the newest packet's sender).
    #[must_use]
    pub fn ack(&self) -> Option<(SocketAddr, DriveAck)> {
        let last = self.last?;
        let ack = DriveAck {
            faults: if self.timed_out { faults::TIMED_OUT } else { 0 },
            sequence: last.sequence,
            supply_v: self.supply_v,
            timeouts: u32::try_from(self.counts.timeouts).unwrap_or(u32::MAX),
        };
        Some((last.from, ack))
    }
}

#[cfg(test)]
mod tests {
    #![expect(clippy::float_cmp, reason = "outputs are copied, not computed")]

    use super::*;
    use controller::flight::FlightState;

    const FROM: SocketAddr = SocketAddr::V4(std::net::SocketAddrV4::new(
        std::net::Ipv4Addr::LOCALHOST,
        40_000,
    ));

    fn armed(sequence: u32, v: f32) -> Vec<u8> {
        DrivePacket {
            flags: flags::ARMED,
            sequence,
            tick: u64::from(sequence),
            sent_unix_ns: 0,
            state: FlightState::Flying,
            amplitude_v: [v; 4],
            v_max: 250.0,
        }
        .encode()
        .to_vec()
    }

    fn input() -> DriveInput {
        DriveInput::new(0.020, 250.0, 250.0)
    }

    #[test]
    fn an_armed_packet_drives_the_wings_until_the_timeout_then_every_output_is_zero() {
        let mut d = input();
        assert_eq!(d.outputs(0.0).0, [0.0; 4], "nothing before a packet");
        d.take(&armed(1, 180.0), FROM, 0.0).expect("valid");
        assert_eq!(d.outputs(0.020).0, [180.0; 4], "live up to the timeout");
        let (out, timeout) = d.outputs(0.0205);
        assert_eq!(out, [0.0; 4]);
        let timeout = timeout.expect("the timeout fires");
        assert!((timeout.silence_s - 0.0205).abs() < 1e-12);
        assert_eq!(timeout.outputs_v, [180.0; 4]);
        assert_eq!(d.outputs(0.1), ([0.0; 4], None), "counted once");
        assert_eq!(d.counts().timeouts, 1);
        assert_eq!(d.ack().expect("an ack").1.faults, faults::TIMED_OUT);
    }

    #[test]
    fn duplicates_and_late_packets_are_refused_and_a_restarted_station_is_heard_after_a_timeout() {
        let mut d = input();
        d.take(&armed(10, 100.0), FROM, 0.0).expect("valid");
        assert!(matches!(
            d.take(&armed(10, 120.0), FROM, 0.0005),
            Err(Refusal::Stale { got: 10, last: 10 })
        ));
        assert!(matches!(
            d.take(&armed(9, 120.0), FROM, 0.0005),
            Err(Refusal::Stale { .. })
        ));
        assert_eq!(d.outputs(0.001).0, [100.0; 4], "refusals change nothing");
        let _ = d.outputs(0.1);
        d.take(&armed(1, 150.0), FROM, 0.1).expect("a fresh start");
        assert_eq!(d.outputs(0.1).0, [150.0; 4]);
        assert_eq!(d.counts().stale, 2);
    }

    #[test]
    fn a_killed_packet_turns_the_outputs_off_and_garbage_changes_nothing() {
        let mut d = input();
        d.take(&armed(1, 100.0), FROM, 0.0).expect("valid");
        let mut bad = armed(2, 100.0);
        bad[33] ^= 1;
        assert!(matches!(
            d.take(&bad, FROM, 0.0),
            Err(Refusal::Malformed(DriveError::Crc { .. }))
        ));
        assert!(d.live());
        let kill = DrivePacket::zero(
            flags::KILLED | flags::ZERO_BURST,
            3,
            3,
            0,
            FlightState::Killed,
            250.0,
        );
        d.take(&kill.encode(), FROM, 0.0).expect("valid");
        assert!(!d.live());
        assert_eq!(d.outputs(0.0).0, [0.0; 4]);
        assert_eq!(
            d.outputs(1.0),
            ([0.0; 4], None),
            "silence after a kill is no timeout"
        );
        assert_eq!(
            (d.counts().malformed, d.counts().killed, d.counts().timeouts),
            (1, 1, 0)
        );
    }

    #[test]
    fn a_limit_above_the_amplifiers_is_refused() {
        let mut d = DriveInput::new(0.020, 200.0, 200.0);
        assert!(matches!(
            d.take(&armed(1, 100.0), FROM, 0.0),
            Err(Refusal::AboveHardware { .. })
        ));
        assert!(!d.live());
    }
}
