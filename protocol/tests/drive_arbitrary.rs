//! The drive link's decoders against arbitrary input: any bytes are refused or read, never a
//! panic, and a refusal says what was wrong; every valid packet reads back as it was written,
//! and any single flipped bit of it is refused.

use controller::flight::FlightState;
use proptest::prelude::*;
use protocol::drive::{DriveAck, DriveError, DrivePacket, flags};
use protocol::record::Code;

fn state() -> impl Strategy<Value = FlightState> {
    (0u8..8).prop_map(|c| FlightState::from_code(c).expect("codes 0–7 name states"))
}

/// Packets the rules allow: armed with amplitudes in [0, v_max], or unarmed with zeros.
fn valid_packet() -> impl Strategy<Value = DrivePacket> {
    (
        any::<bool>(),
        any::<bool>(),
        any::<u32>(),
        any::<u64>(),
        any::<u64>(),
        state(),
        1.0f32..400.0,
        prop::array::uniform4(0.0f32..=1.0),
    )
        .prop_map(
            |(armed, killed, sequence, tick, sent, state, v_max, fractions)| {
                let live = armed && !killed;
                let mut f = 0;
                if armed {
                    f |= flags::ARMED;
                }
                if killed {
                    f |= flags::KILLED;
                }
                DrivePacket {
                    flags: f,
                    sequence,
                    tick,
                    sent_unix_ns: sent,
                    state,
                    amplitude_v: if live {
                        fractions.map(|x| (x * v_max).min(v_max))
                    } else {
                        [0.0; 4]
                    },
                    v_max,
                }
            },
        )
}

proptest! {
    #[test]
    fn any_bytes_are_read_or_refused_with_a_reason(
        bytes in prop::collection::vec(any::<u8>(), 0..100)
    ) {
        for result in [DrivePacket::decode(&bytes).map(|_| ()), DriveAck::decode(&bytes).map(|_| ())] {
            if let Err(e) = result {
                prop_assert!(!e.to_string().is_empty());
            }
        }
    }

    #[test]
    fn a_valid_packet_reads_back_and_any_flipped_bit_is_refused(
        packet in valid_packet(),
        bit in 0usize..(64 * 8),
    ) {
        let bytes = packet.encode();
        prop_assert_eq!(DrivePacket::decode(&bytes), Ok(packet));
        let mut flipped = bytes;
        flipped[bit / 8] ^= 1 << (bit % 8);
        prop_assert!(DrivePacket::decode(&flipped).is_err(), "bit {} flipped was read", bit);
    }

    #[test]
    fn an_acknowledgement_reads_back_and_any_flipped_bit_is_refused(
        faults in 0u16..8,
        sequence in any::<u32>(),
        supply in 0.0f32..1e4,
        timeouts in any::<u32>(),
        bit in 0usize..(32 * 8),
    ) {
        let ack = DriveAck { faults, sequence, supply_v: supply, timeouts };
        let bytes = ack.encode();
        prop_assert_eq!(DriveAck::decode(&bytes), Ok(ack));
        let mut flipped = bytes;
        flipped[bit / 8] ^= 1 << (bit % 8);
        prop_assert!(DriveAck::decode(&flipped).is_err(), "bit {} flipped was read", bit);
    }

    #[test]
    fn an_acknowledgement_with_an_undefined_fault_or_an_impossible_supply_is_refused(
        faults in 8u16..,
        supply in any::<f32>().prop_filter("not a voltage", |v| !(v.is_finite() && *v >= 0.0)),
    ) {
        let with_faults = DriveAck { faults, sequence: 1, supply_v: 12.0, timeouts: 0 };
        prop_assert!(
            matches!(DriveAck::decode(&with_faults.encode()), Err(DriveError::Faults(_))),
            "faults {:#06x}", faults
        );
        let with_supply = DriveAck { faults: 0, sequence: 1, supply_v: supply, timeouts: 0 };
        prop_assert!(
            matches!(DriveAck::decode(&with_supply.encode()), Err(DriveError::Supply(_))),
            "supply {}", supply
        );
    }
}
