//! Arbitrary bytes from the network never panic the decoders; what they refuse they name.

use proptest::prelude::*;
use vrpn::{Address, Session, cookie, lob, message, system, tracker::PosQuat};

proptest! {
    #[test]
    fn a_session_fed_any_bytes_in_any_chunks_never_panics(
        chunks in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..200), 0..12),
        with_cookie in any::<bool>(),
    ) {
        let mut session = Session::new("Bee");
        if with_cookie {
            session.push_stream(&cookie::encode());
        }
        'feed: for chunk in &chunks {
            session.push_stream(chunk);
            loop {
                match session.next_event() {
                    Ok(Some(_)) => {}
                    Ok(None) => break,
                    Err(e) => {
                        prop_assert!(!e.to_string().is_empty());
                        break 'feed;
                    }
                }
            }
        }
        let _ = session.datagram(&chunks.concat());
    }

    #[test]
    fn the_other_decoders_take_any_bytes(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
        let _ = message::split_datagram(&bytes);
        let _ = system::description_name(&bytes);
        let _ = system::udp_description(3883, &bytes);
        let _ = PosQuat::decode(&bytes);
        let _ = lob::decode(&bytes);
        if let Ok(text) = std::str::from_utf8(&bytes) {
            let _ = text.parse::<Address>();
        }
    }

    #[test]
    fn every_pose_survives_encoding(sensor in 0..i32::MAX, v in prop::array::uniform7(any::<f64>())) {
        let pose = PosQuat { sensor, position: [v[0], v[1], v[2]], quaternion_xyzw: [v[3], v[4], v[5], v[6]] };
        let back = PosQuat::decode(&pose.encode()).expect("64 bytes");
        prop_assert_eq!(back.sensor, sensor);
        for (a, b) in back.position.iter().chain(&back.quaternion_xyzw).zip(pose.position.iter().chain(&pose.quaternion_xyzw)) {
            prop_assert_eq!(a.to_bits(), b.to_bits());
        }
    }
}
