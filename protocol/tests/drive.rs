//! The drive link against bytes written out by hand from its layout (the CRCs from Python's
//! `zlib.crc32`, an independent implementation): encoding, decoding, and every refusal a drive
//! side relies on.

use controller::flight::FlightState;
use protocol::drive::{self, DRIVE_LEN, DriveAck, DriveError, DrivePacket, flags, layout_markdown};

fn hex(text: &str) -> Vec<u8> {
    text.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).expect("hex byte"))
        .collect()
}

/// Armed, sequence 7, tick 123 456, sent at 1.7e18 ns, flying, 150/151.5/149.25/152 V of 250 V.
const FLYING: &str =
    "42 44 4c 31 01 00 01 00 07 00 00 00 40 e2 01 00 00 00 00 00 00 00 2a 36 fe 9c 97 17
    03 00 00 00 00 00 16 43 00 80 17 43 00 40 15 43 00 00 18 43 00 00 7a 43 00 00 00 00 00 00 00 00
    68 da 42 13";

/// Faults: timed out; sequence 7; supply 280.5 V; two timeouts.
const ACK: &str =
    "42 44 41 31 01 00 04 00 07 00 00 00 00 40 8c 43 02 00 00 00 00 00 00 00 00 00 00 00
    37 04 32 f0";

fn flying() -> DrivePacket {
    DrivePacket {
        flags: flags::ARMED,
        sequence: 7,
        tick: 123_456,
        sent_unix_ns: 1_700_000_000_000_000_000,
        state: FlightState::Flying,
        amplitude_v: [150.0, 151.5, 149.25, 152.0],
        v_max: 250.0,
    }
}

#[test]
fn a_drive_packet_is_the_documented_64_bytes_with_its_crc() {
    assert_eq!(flying().encode().to_vec(), hex(FLYING));
    assert_eq!(DrivePacket::decode(&hex(FLYING)), Ok(flying()));
}

#[test]
fn an_acknowledgement_is_the_documented_32_bytes_with_its_crc() {
    let ack = DriveAck {
        faults: drive::faults::TIMED_OUT,
        sequence: 7,
        supply_v: 280.5,
        timeouts: 2,
    };
    assert_eq!(ack.encode().to_vec(), hex(ACK));
    assert_eq!(DriveAck::decode(&hex(ACK)), Ok(ack));
}

#[test]
fn a_corrupted_truncated_or_foreign_packet_is_refused_by_name() {
    let good = hex(FLYING);
    for bit in [0, 8 * 33 + 3, 8 * 59 + 7] {
        let mut flipped = good.clone();
        flipped[bit / 8] ^= 1 << (bit % 8);
        assert!(
            matches!(
                DrivePacket::decode(&flipped),
                Err(DriveError::Crc { .. } | DriveError::Magic(_))
            ),
            "bit {bit}"
        );
    }
    assert_eq!(
        DrivePacket::decode(&good[..63]),
        Err(DriveError::Length {
            what: "drive packet",
            expected: 64,
            got: 63
        })
    );
    assert_eq!(
        DrivePacket::decode(&hex(ACK)),
        Err(DriveError::Length {
            what: "drive packet",
            expected: 64,
            got: 32
        })
    );
    let mut v2 = good.clone();
    v2[4] = 2;
    assert_eq!(DrivePacket::decode(&v2), Err(DriveError::Version(2)));
}

#[test]
fn amplitudes_outside_the_rules_are_refused_not_clamped() {
    type Change = fn(&mut DrivePacket);
    let cases: [(Change, &str); 5] = [
        (|p| p.amplitude_v[1] = f32::NAN, "not finite"),
        (|p| p.amplitude_v[2] = -1.0, "negative"),
        (|p| p.amplitude_v[3] = 250.5, "above v_max"),
        (|p| p.flags = 0, "non-zero while not armed"),
        (
            |p| p.flags = flags::ARMED | flags::KILLED,
            "non-zero while not armed",
        ),
    ];
    for (change, why) in cases {
        let mut packet = flying();
        change(&mut packet);
        // encode() writes what it is given; the decoder's rules are what refuse it.
        match DrivePacket::decode(&packet.encode()) {
            Err(DriveError::Amplitude { why: w, .. }) => assert_eq!(w, why),
            other => panic!("{why}: {other:?}"),
        }
    }
    let mut unknown_flag = flying();
    unknown_flag.flags |= 1 << 9;
    assert_eq!(
        DrivePacket::decode(&unknown_flag.encode()),
        Err(DriveError::Flags(1 << 9))
    );
    let mut state = flying().encode();
    state[28] = 8;
    let crc = crc32_bitwise(&state[..60]);
    state[60..].copy_from_slice(&crc.to_le_bytes());
    assert_eq!(DrivePacket::decode(&state), Err(DriveError::State(8)));
    assert_eq!(DRIVE_LEN, state.len());
}

/// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320) the slow way, bit by bit.
fn crc32_bitwise(bytes: &[u8]) -> u32 {
    let mut crc = 0xffff_ffffu32;
    for &b in bytes {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 == 0 {
                crc >> 1
            } else {
                (crc >> 1) ^ 0xedb8_8320
            };
        }
    }
    !crc
}

#[test]
fn a_zero_packet_carries_no_output_and_is_never_armed() {
    let zero = DrivePacket::zero(
        flags::ARMED | flags::KILLED | flags::ZERO_BURST,
        9,
        10,
        11,
        FlightState::Killed,
        250.0,
    );
    assert_eq!(zero.flags, flags::KILLED | flags::ZERO_BURST);
    assert!(
        zero.amplitude_v.iter().all(|a| a.to_bits() == 0),
        "+0.0 exactly"
    );
    assert_eq!(DrivePacket::decode(&zero.encode()), Ok(zero));
}

#[test]
fn sequence_numbers_compare_across_the_wrap() {
    let at = |sequence| DrivePacket {
        sequence,
        ..flying()
    };
    assert!(at(8).is_newer_than(7));
    assert!(!at(7).is_newer_than(7));
    assert!(!at(6).is_newer_than(7));
    assert!(at(2).is_newer_than(u32::MAX - 1));
}

#[test]
fn drive_md_is_generated_from_the_layout_tables() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("DRIVE.md");
    let generated = layout_markdown();
    if std::env::var_os("BEELINE_BLESS").is_some() {
        std::fs::write(&path, &generated).expect("write DRIVE.md");
    }
    let on_disk = std::fs::read_to_string(&path).unwrap_or_default();
    assert_eq!(
        on_disk, generated,
        "protocol/DRIVE.md is stale: BEELINE_BLESS=1 cargo test -p protocol"
    );
    // Each table starts at 0, runs in order without gaps, and ends with the 4-byte CRC.
    let widths = |ty: &str| -> usize {
        let (base, count) = ty
            .split_once('×')
            .map_or((ty, 1), |(b, n)| (b, n.parse().expect("a count")));
        count
            * match base {
                "u8" => 1,
                "u16" => 2,
                "u32" | "f32" => 4,
                "u64" => 8,
                other => panic!("unknown type {other}"),
            }
    };
    for (rows, len) in [
        (drive::DRIVE_LAYOUT, drive::DRIVE_LEN),
        (drive::ACK_LAYOUT, drive::ACK_LEN),
    ] {
        let mut at = 0;
        for (offset, ty, name, _) in rows {
            assert_eq!(*offset, at, "{name}");
            at += widths(ty);
        }
        assert_eq!(at, len);
        assert_eq!(rows.last().map(|r| r.2), Some("crc32"));
    }
}
