//! The drive link: what the station sends the wings' high-voltage amplifiers every tick, and
//! what the drive side may send back. One UDP datagram per packet (a serial link carries the
//! same bytes, framed by the link). Little-endian, packed, with a CRC-32 (IEEE 802.3, as in
//! zlib and Ethernet) over everything before it. The layout tables below are the definition;
//! `protocol/DRIVE.md` is generated from them and checked by a test.
//!
//! # What the drive side must do
//! * Apply a [`DrivePacket`] only if its magic, version and CRC are right and its sequence is
//!   newer than the last one applied (wrapping u32 comparison); otherwise ignore it. After a
//!   timeout (below) the next valid packet is applied whatever its sequence: a station that
//!   restarted counts from 1 again.
//! * Apply the amplitudes only while the packet is armed; a disarmed or killed packet carries
//!   zeros and means *outputs off*.
//! * **Zero every output when no valid packet arrived for [`DRIVE_TIMEOUT_S`]** (20 ms, 40 ticks
//!   of the 2-kHz loop), and count it. This is a requirement on the electronics: it is what makes
//!   a dead station, a pulled cable or a crashed network safe.
//!
//! The station sends a packet every tick while the vehicle is armed, and a burst of
//! [`ZERO_BURST`] zero-output packets on kill, disarm and shutdown.

use controller::flight::FlightState;

use crate::record::Code;

/// Magic of a station → drive packet (Beeline Drive Link).
pub const DRIVE_MAGIC: [u8; 4] = *b"BDL1";
/// Magic of a drive → station acknowledgement.
pub const ACK_MAGIC: [u8; 4] = *b"BDA1";
/// Layout version of both packets.
pub const DRIVE_VERSION: u16 = 1;
/// Length of a [`DrivePacket`], bytes.
pub const DRIVE_LEN: usize = 64;
/// Length of a [`DriveAck`], bytes.
pub const ACK_LEN: usize = 32;
/// The drive side zeroes its outputs when no valid packet arrived for this long, s (the
/// simulated Bee++ holds a command no longer either).
pub use controller::vehicle::DRIVE_TIMEOUT_S;
/// Zero-output packets the station sends on kill, disarm and shutdown.
pub const ZERO_BURST: usize = 8;
/// Wings, in the mixer's order.
pub const WINGS: usize = 4;

/// Bits of [`DrivePacket::flags`].
pub mod flags {
    /// The vehicle is armed: the amplitudes may be non-zero.
    pub const ARMED: u16 = 1 << 0;
    /// The kill is latched: outputs off until a reset.
    pub const KILLED: u16 = 1 << 1;
    /// One of the zero-output packets sent on kill, disarm or shutdown.
    pub const ZERO_BURST: u16 = 1 << 2;
    /// Every bit defined.
    pub const ALL: u16 = ARMED | KILLED | ZERO_BURST;
}

/// Bits of [`DriveAck::faults`] (the drive side's own report).
pub mod faults {
    /// An amplifier reports over-current or over-temperature.
    pub const AMPLIFIER: u16 = 1 << 0;
    /// The supply is below what the amplifiers need.
    pub const UNDERVOLTAGE: u16 = 1 << 1;
    /// The outputs are zeroed because packets stopped ([`super::DRIVE_TIMEOUT_S`]).
    pub const TIMED_OUT: u16 = 1 << 2;
}

/// One row of a layout table: offset, wire type, field, meaning.
pub type LayoutRow = (usize, &'static str, &'static str, &'static str);

/// The layout of a [`DrivePacket`].
pub const DRIVE_LAYOUT: &[LayoutRow] = &[
    (0, "u8×4", "magic", "`BDL1`"),
    (4, "u16", "version", "layout version, 1"),
    (
        6,
        "u16",
        "flags",
        "bit 0 armed, bit 1 killed, bit 2 zero burst; others 0",
    ),
    (8, "u32", "sequence", "+1 per packet sent, wrapping"),
    (12, "u64", "tick", "the flight loop's tick (0.5 ms)"),
    (
        20,
        "u64",
        "sent_unix_ns",
        "station wall clock when sent, ns since the Unix epoch",
    ),
    (
        28,
        "u8",
        "flight_state",
        "flight state code (disarmed 0 … killed 7, as in the telemetry record)",
    ),
    (29, "u8×3", "reserved", "0"),
    (
        32,
        "f32×4",
        "amplitude_v",
        "drive amplitude of wings FL, BL, BR, FR, V, in [0, v_max]; all 0 unless armed",
    ),
    (
        48,
        "f32",
        "v_max",
        "the largest amplitude the station may command, V",
    ),
    (52, "u8×8", "reserved", "0"),
    (60, "u32", "crc32", "CRC-32 (IEEE 802.3) of bytes 0–59"),
];

/// The layout of a [`DriveAck`].
pub const ACK_LAYOUT: &[LayoutRow] = &[
    (0, "u8×4", "magic", "`BDA1`"),
    (4, "u16", "version", "layout version, 1"),
    (
        6,
        "u16",
        "faults",
        "bit 0 amplifier, bit 1 undervoltage, bit 2 timed out",
    ),
    (
        8,
        "u32",
        "sequence",
        "the sequence of the newest packet applied",
    ),
    (12, "f32", "supply_v", "high-voltage supply, V"),
    (
        16,
        "u32",
        "timeouts",
        "times the outputs were zeroed for want of packets, since power-up",
    ),
    (20, "u8×8", "reserved", "0"),
    (28, "u32", "crc32", "CRC-32 (IEEE 802.3) of bytes 0–27"),
];

/// A station → drive packet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DrivePacket {
    /// [`flags`] bits.
    pub flags: u16,
    /// Packet counter, wrapping.
    pub sequence: u32,
    /// The loop's tick.
    pub tick: u64,
    /// Wall clock when sent, ns since the Unix epoch.
    pub sent_unix_ns: u64,
    /// The flight state.
    pub state: FlightState,
    /// Drive amplitude per wing, V.
    pub amplitude_v: [f32; WINGS],
    /// The amplitude limit, V.
    pub v_max: f32,
}

/// A drive → station acknowledgement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveAck {
    /// [`faults`] bits.
    pub faults: u16,
    /// The newest sequence applied.
    pub sequence: u32,
    /// Supply voltage, V.
    pub supply_v: f32,
    /// Output timeouts since power-up.
    pub timeouts: u32,
}

/// Why bytes are not a packet.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DriveError {
    /// Not the packet's length.
    #[error("a {what} is {expected} bytes, got {got}")]
    Length {
        /// Which packet.
        what: &'static str,
        /// Its length.
        expected: usize,
        /// What arrived.
        got: usize,
    },
    /// Another magic.
    #[error("bad magic {0:02x?}")]
    Magic([u8; 4]),
    /// Another layout version.
    #[error("layout version {0}, this station speaks {DRIVE_VERSION}")]
    Version(u16),
    /// The checksum does not match.
    #[error("CRC mismatch: packet says {stated:#010x}, bytes give {computed:#010x}")]
    Crc {
        /// The packet's CRC field.
        stated: u32,
        /// The CRC of its bytes.
        computed: u32,
    },
    /// Flag bits that mean nothing.
    #[error("undefined flag bits {0:#06x}")]
    Flags(u16),
    /// A flight-state code that names nothing.
    #[error("byte 28 is {0}, which names no flight state")]
    State(u8),
    /// An amplitude that is not finite, negative or above `v_max`, or non-zero while not armed.
    #[error("wing {wing} amplitude {value} V is not allowed ({why})")]
    Amplitude {
        /// Wing index (FL 0, BL 1, BR 2, FR 3).
        wing: usize,
        /// The value.
        value: f32,
        /// Which rule it breaks.
        why: &'static str,
    },
    /// A limit that is not finite and positive.
    #[error("v_max {0} V is not a finite positive limit")]
    Limit(f32),
    /// Fault bits that mean nothing.
    #[error("undefined fault bits {0:#06x}")]
    Faults(u16),
    /// A supply voltage that is not finite or is negative.
    #[error("supply_v {0} V is not a finite, non-negative voltage")]
    Supply(f32),
    /// A reserved byte that is not 0.
    #[error("reserved byte {0} is not 0")]
    Reserved(usize),
}

/// The first of `bytes[range]` that is not 0, as an error naming its offset.
fn reserved_zero(bytes: &[u8], range: std::ops::Range<usize>) -> Result<(), DriveError> {
    match bytes[range.clone()].iter().position(|b| *b != 0) {
        Some(i) => Err(DriveError::Reserved(range.start + i)),
        None => Ok(()),
    }
}

fn crc(bytes: &[u8]) -> u32 {
    crc32fast::hash(bytes)
}

/// A packet of `N` bytes with its magic and version written (the rest zero).
fn framed<const N: usize>(magic: [u8; 4]) -> [u8; N] {
    let mut b = [0u8; N];
    b[0..4].copy_from_slice(&magic);
    b[4..6].copy_from_slice(&DRIVE_VERSION.to_le_bytes());
    b
}

/// Writes the CRC of everything before the last four bytes into them.
fn seal<const N: usize>(mut b: [u8; N]) -> [u8; N] {
    let crc = crc(&b[..N - 4]);
    b[N - 4..].copy_from_slice(&crc.to_le_bytes());
    b
}

fn check_frame(
    bytes: &[u8],
    what: &'static str,
    expected: usize,
    magic: [u8; 4],
) -> Result<(), DriveError> {
    if bytes.len() != expected {
        return Err(DriveError::Length {
            what,
            expected,
            got: bytes.len(),
        });
    }
    let found = [bytes[0], bytes[1], bytes[2], bytes[3]];
    if found != magic {
        return Err(DriveError::Magic(found));
    }
    let version = u16::from_le_bytes([bytes[4], bytes[5]]);
    if version != DRIVE_VERSION {
        return Err(DriveError::Version(version));
    }
    let body = expected - 4;
    let stated = u32::from_le_bytes([
        bytes[body],
        bytes[body + 1],
        bytes[body + 2],
        bytes[body + 3],
    ]);
    let computed = crc(&bytes[..body]);
    if stated != computed {
        return Err(DriveError::Crc { stated, computed });
    }
    Ok(())
}

fn le_u32(bytes: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]])
}

fn le_u64(bytes: &[u8], at: usize) -> u64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&bytes[at..at + 8]);
    u64::from_le_bytes(b)
}

fn le_f32(bytes: &[u8], at: usize) -> f32 {
    f32::from_bits(le_u32(bytes, at))
}

impl DrivePacket {
    /// A zero-output packet (disarmed, killed or part of a burst, as `flags` say).
    #[must_use]
    pub fn zero(
        flags: u16,
        sequence: u32,
        tick: u64,
        sent_unix_ns: u64,
        state: FlightState,
        v_max: f32,
    ) -> Self {
        Self {
            flags: flags & !self::flags::ARMED,
            sequence,
            tick,
            sent_unix_ns,
            state,
            amplitude_v: [0.0; WINGS],
            v_max,
        }
    }

    /// Checks the rules a drive side applies ([`Self::decode`] checks them too).
    ///
    /// # Errors
    /// Undefined flags, a limit that is not finite and positive, an amplitude that is not
    /// finite, negative, above the limit, or non-zero while not armed.
    pub fn validate(&self) -> Result<(), DriveError> {
        if self.flags & !flags::ALL != 0 {
            return Err(DriveError::Flags(self.flags & !flags::ALL));
        }
        if !(self.v_max.is_finite() && self.v_max > 0.0) {
            return Err(DriveError::Limit(self.v_max));
        }
        let armed = self.flags & flags::ARMED != 0 && self.flags & flags::KILLED == 0;
        for (wing, &value) in self.amplitude_v.iter().enumerate() {
            let why = if !value.is_finite() {
                "not finite"
            } else if value < 0.0 {
                "negative"
            } else if value > self.v_max {
                "above v_max"
            } else if !armed && value != 0.0 {
                "non-zero while not armed"
            } else {
                continue;
            };
            return Err(DriveError::Amplitude { wing, value, why });
        }
        Ok(())
    }

    /// The packet's bytes.
    #[must_use]
    pub fn encode(&self) -> [u8; DRIVE_LEN] {
        let mut b: [u8; DRIVE_LEN] = framed(DRIVE_MAGIC);
        b[6..8].copy_from_slice(&self.flags.to_le_bytes());
        b[8..12].copy_from_slice(&self.sequence.to_le_bytes());
        b[12..20].copy_from_slice(&self.tick.to_le_bytes());
        b[20..28].copy_from_slice(&self.sent_unix_ns.to_le_bytes());
        b[28] = self.state.code();
        for (i, a) in self.amplitude_v.iter().enumerate() {
            b[32 + 4 * i..36 + 4 * i].copy_from_slice(&a.to_le_bytes());
        }
        b[48..52].copy_from_slice(&self.v_max.to_le_bytes());
        seal(b)
    }

    /// Reads and checks a packet.
    ///
    /// # Errors
    /// Wrong length, magic, version or CRC; then what [`Self::validate`] refuses.
    pub fn decode(bytes: &[u8]) -> Result<Self, DriveError> {
        check_frame(bytes, "drive packet", DRIVE_LEN, DRIVE_MAGIC)?;
        reserved_zero(bytes, 29..32)?;
        reserved_zero(bytes, 52..60)?;
        let packet = Self {
            flags: u16::from_le_bytes([bytes[6], bytes[7]]),
            sequence: le_u32(bytes, 8),
            tick: le_u64(bytes, 12),
            sent_unix_ns: le_u64(bytes, 20),
            state: FlightState::from_code(bytes[28]).map_err(|_| DriveError::State(bytes[28]))?,
            amplitude_v: std::array::from_fn(|i| le_f32(bytes, 32 + 4 * i)),
            v_max: le_f32(bytes, 48),
        };
        packet.validate()?;
        Ok(packet)
    }

    /// True when this packet is newer than `last` (sequence numbers wrap).
    #[must_use]
    pub fn is_newer_than(&self, last: u32) -> bool {
        let ahead = self.sequence.wrapping_sub(last);
        ahead != 0 && ahead < u32::MAX / 2
    }
}

impl DriveAck {
    /// The acknowledgement's bytes.
    #[must_use]
    pub fn encode(&self) -> [u8; ACK_LEN] {
        let mut b: [u8; ACK_LEN] = framed(ACK_MAGIC);
        b[6..8].copy_from_slice(&self.faults.to_le_bytes());
        b[8..12].copy_from_slice(&self.sequence.to_le_bytes());
        b[12..16].copy_from_slice(&self.supply_v.to_le_bytes());
        b[16..20].copy_from_slice(&self.timeouts.to_le_bytes());
        seal(b)
    }

    /// Reads and checks an acknowledgement.
    ///
    /// # Errors
    /// Wrong length, magic, version or CRC; fault bits that mean nothing, a supply voltage
    /// that is not finite or is negative, a reserved byte that is not 0.
    pub fn decode(bytes: &[u8]) -> Result<Self, DriveError> {
        check_frame(bytes, "drive acknowledgement", ACK_LEN, ACK_MAGIC)?;
        reserved_zero(bytes, 20..28)?;
        let ack = Self {
            faults: u16::from_le_bytes([bytes[6], bytes[7]]),
            sequence: le_u32(bytes, 8),
            supply_v: le_f32(bytes, 12),
            timeouts: le_u32(bytes, 16),
        };
        let defined = faults::AMPLIFIER | faults::UNDERVOLTAGE | faults::TIMED_OUT;
        if ack.faults & !defined != 0 {
            return Err(DriveError::Faults(ack.faults & !defined));
        }
        if !(ack.supply_v.is_finite() && ack.supply_v >= 0.0) {
            return Err(DriveError::Supply(ack.supply_v));
        }
        Ok(ack)
    }
}

/// `protocol/DRIVE.md`: the two layouts and the drive side's obligations, from the tables.
#[must_use]
pub fn layout_markdown() -> String {
    use std::fmt::Write as _;
    let mut md = String::from(
        "# The drive link\n\n<!-- Generated from protocol/src/drive.rs by \
         `BEELINE_BLESS=1 cargo test -p protocol`; do not edit. -->\n\n\
         Station → drive amplifiers, one UDP datagram per packet, every tick while armed and a \
         burst of zero-output packets on kill, disarm and shutdown. Little-endian, packed; the \
         CRC is CRC-32 (IEEE 802.3, as zlib's `crc32`).\n\n",
    );
    let table = |md: &mut String, title: &str, rows: &[LayoutRow], len: usize| {
        let _ = writeln!(
            md,
            "## {title} ({len} bytes)\n\n| offset | type | field | meaning |\n|---|---|---|---|"
        );
        for (offset, ty, name, meaning) in rows {
            let _ = writeln!(md, "| {offset} | {ty} | `{name}` | {meaning} |");
        }
        md.push('\n');
    };
    table(&mut md, "Drive packet", DRIVE_LAYOUT, DRIVE_LEN);
    table(
        &mut md,
        "Acknowledgement (optional, drive → station)",
        ACK_LAYOUT,
        ACK_LEN,
    );
    let _ = writeln!(
        md,
        "## What the drive side must do\n\n\
         * Apply a packet only if its length, magic, version and CRC are right and its sequence is \
         newer than the last applied (wrapping comparison); ignore it otherwise. After a timeout the \
         next valid packet is applied whatever its sequence (a restarted station counts from 1).\n\
         * Apply the amplitudes only while `armed` is set and `killed` is not; otherwise the outputs \
         are off.\n\
         * **Zero every output when no valid packet arrived for {:.0} ms**, and count it \
         (`timeouts`, fault bit 2). This is a requirement on the electronics: it makes a dead \
         station, a pulled cable or a lost network safe.",
        DRIVE_TIMEOUT_S * 1e3
    );
    md
}
