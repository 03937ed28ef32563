//! The VRPN byte layer against byte strings written out by hand from the protocol (VRPN 07.35,
//! `vrpn_Connection.C` and `vrpn_Tracker.C`): cookie, header, descriptions, Pos_Quat, padding,
//! the mapping of ids by name, and refusals of what is malformed.
#![expect(
    clippy::float_cmp,
    reason = "numbers cross the wire bit for bit: exact comparison is the point"
)]

use vrpn::cookie::{self, CookieError};
use vrpn::message::{self, FrameError, Framer, Timestamp};
use vrpn::system::{self, DescriptionError};
use vrpn::tracker::{POS_QUAT, PosQuat, TrackerError};
use vrpn::{Address, Session, SessionError, SessionEvent, Transport};

/// 1 700 000 000 s and 500 000 µs.
const TIME: Timestamp = Timestamp {
    seconds: 0x6553_F100,
    microseconds: 0x0007_A120,
};

fn hex(text: &str) -> Vec<u8> {
    text.split_whitespace()
        .map(|b| u8::from_str_radix(b, 16).expect("hex byte"))
        .collect()
}

/// The cookie of VRPN 07.35 asking for no logging.
const COOKIE: &str = "76 72 70 6e 3a 20 76 65 72 2e 20 30 37 2e 33 35 20 20 30 00 00 00 00 00";

/// A sender description of "Bee" as id 1: length 32, the id in the sender field, type −1.
const BEE_AS_SENDER_1: &str =
    "00 00 00 20  65 53 f1 00  00 07 a1 20  00 00 00 01  ff ff ff ff  00 00 00 00
     00 00 00 04  42 65 65 00";

/// A type description of "vrpn_Tracker Pos_Quat" as id 4: length 50 (24 + 4 + 22), 6 pad bytes.
const POS_QUAT_AS_TYPE_4: &str =
    "00 00 00 32  65 53 f1 00  00 07 a1 20  00 00 00 04  ff ff ff fe  00 00 00 00
     00 00 00 16  76 72 70 6e 5f 54 72 61 63 6b 65 72  20 50 6f 73 5f 51 75 61 74  00
     00 00 00 00 00 00";

/// Sensor 2 of sender 1 at (1, 2, −1.5) m, identity orientation (x, y, z, w = 0, 0, 0, 1).
const REPORT: &str = "00 00 00 58  65 53 f1 00  00 07 a1 20  00 00 00 01  00 00 00 04  00 00 00 00
     00 00 00 02  00 00 00 02
     3f f0 00 00 00 00 00 00  40 00 00 00 00 00 00 00  bf f8 00 00 00 00 00 00
     00 00 00 00 00 00 00 00  00 00 00 00 00 00 00 00  00 00 00 00 00 00 00 00
     3f f0 00 00 00 00 00 00";

#[test]
fn the_cookie_is_the_magic_two_spaces_the_log_mode_and_nuls() {
    assert_eq!(cookie::encode().to_vec(), hex(COOKIE));
    let peer = cookie::check(&cookie::encode()).expect("our own cookie");
    assert_eq!((peer.minor, peer.log_mode), (Some(35), 0));
}

#[test]
fn another_minor_version_is_accepted_and_another_major_refused() {
    let mut older = cookie::encode();
    older[14..16].copy_from_slice(b"33");
    older[18] = b'2';
    let peer = cookie::check(&older).expect("07.33 speaks the same protocol");
    assert_eq!((peer.minor, peer.log_mode), (Some(33), 2));
    let mut v8 = cookie::encode();
    v8[11..13].copy_from_slice(b"08");
    assert!(matches!(
        cookie::check(&v8),
        Err(CookieError::NotVrpn07 { .. })
    ));
    let mut http = [0u8; 24];
    http[..16].copy_from_slice(b"GET / HTTP/1.1\r\n");
    assert!(matches!(
        cookie::check(&http),
        Err(CookieError::NotVrpn07 { .. })
    ));
    let mut bad_log = cookie::encode();
    bad_log[18] = b'7';
    assert_eq!(cookie::check(&bad_log), Err(CookieError::BadLogMode(b'7')));
}

#[test]
fn descriptions_carry_the_described_id_in_the_sender_field_and_pad_the_body_to_8() {
    let mut out = Vec::new();
    message::write(
        &mut out,
        TIME,
        1,
        system::SENDER_DESCRIPTION,
        0,
        &system::description_body("Bee"),
    );
    assert_eq!(out, hex(BEE_AS_SENDER_1));
    let mut out = Vec::new();
    message::write(
        &mut out,
        TIME,
        4,
        system::TYPE_DESCRIPTION,
        0,
        &system::description_body(POS_QUAT),
    );
    assert_eq!(out, hex(POS_QUAT_AS_TYPE_4));
    assert_eq!(out.len(), 56, "24 header + 26 body padded to 32");
}

#[test]
fn a_pos_quat_report_is_sensor_twice_then_position_then_quaternion_xyzw() {
    let pose = PosQuat {
        sensor: 2,
        position: [1.0, 2.0, -1.5],
        quaternion_xyzw: [0.0, 0.0, 0.0, 1.0],
    };
    let mut out = Vec::new();
    message::write(&mut out, TIME, 1, 4, 0, &pose.encode());
    assert_eq!(out, hex(REPORT));
    let header = message::read_header(&out).expect("a header");
    assert_eq!((header.body_len, header.sender, header.type_id), (64, 1, 4));
    assert_eq!(header.time, TIME);
    assert_eq!(PosQuat::decode(&out[24..]), Ok(pose));
}

#[test]
fn a_pos_quat_body_of_another_length_or_a_negative_sensor_is_refused() {
    let body = PosQuat {
        sensor: 0,
        position: [0.0; 3],
        quaternion_xyzw: [0.0, 0.0, 0.0, 1.0],
    }
    .encode();
    assert_eq!(PosQuat::decode(&body[..63]), Err(TrackerError::Length(63)));
    let mut negative = body;
    negative[..4].copy_from_slice(&(-1i32).to_be_bytes());
    assert_eq!(
        PosQuat::decode(&negative),
        Err(TrackerError::NegativeSensor(-1))
    );
}

#[test]
fn the_framer_cuts_a_stream_at_any_split_into_the_same_messages() {
    let stream = [hex(BEE_AS_SENDER_1), hex(POS_QUAT_AS_TYPE_4), hex(REPORT)].concat();
    for split in 0..stream.len() {
        let mut framer = Framer::new();
        let mut seen = Vec::new();
        for chunk in [&stream[..split], &stream[split..]] {
            framer.push(chunk);
            while let Some(m) = framer.next_message().expect("well-formed") {
                seen.push((m.header.type_id, m.body.len()));
            }
        }
        assert_eq!(seen, [(-1, 8), (-2, 26), (4, 64)], "split at {split}");
    }
}

#[test]
fn a_length_below_the_header_or_beyond_the_limit_is_refused() {
    let mut short = hex(REPORT);
    short[..4].copy_from_slice(&23i32.to_be_bytes());
    assert_eq!(
        message::read_header(&short),
        Err(FrameError::LengthBelowHeader(23))
    );
    let mut negative = hex(REPORT);
    negative[..4].copy_from_slice(&(-8i32).to_be_bytes());
    assert_eq!(
        message::read_header(&negative),
        Err(FrameError::LengthBelowHeader(-8))
    );
    let mut huge = hex(REPORT);
    huge[..4].copy_from_slice(&70_000i32.to_be_bytes());
    assert_eq!(
        message::read_header(&huge),
        Err(FrameError::TooLong(70_000 - 24))
    );
}

#[test]
fn a_datagram_holds_whole_messages_and_one_cut_short_is_refused() {
    let datagram = [hex(REPORT), hex(REPORT)].concat();
    assert_eq!(
        message::split_datagram(&datagram)
            .expect("two reports")
            .len(),
        2
    );
    assert_eq!(
        message::split_datagram(&datagram[..100]),
        Err(FrameError::Truncated {
            needed: 24,
            left: 12
        }),
        "cut in the second header"
    );
    assert_eq!(
        message::split_datagram(&datagram[..150]),
        Err(FrameError::Truncated {
            needed: 88,
            left: 62
        }),
        "cut in the second body"
    );
}

#[test]
fn description_names_are_read_as_vrpn_reads_them_and_only_a_body_that_lies_is_refused() {
    let name = |body: &[u8]| system::description_name(body).map(std::borrow::Cow::into_owned);
    assert_eq!(name(&system::description_body("Bee")), Ok("Bee".to_owned()));
    // The length says 10 bytes, the body has 4.
    let short = [0, 0, 0, 10, b'B', b'e', b'e', 0];
    assert_eq!(
        name(&short),
        Err(DescriptionError::Short {
            body: 8,
            needed: 14
        })
    );
    let huge_length = [0xff, 0xff, 0xff, 0xff, b'B', 0];
    assert!(matches!(
        name(&huge_length),
        Err(DescriptionError::Short { .. })
    ));
    // VRPN's name buffer is 100 bytes, length field included.
    let mut long = 96u32.to_be_bytes().to_vec();
    long.extend([b'x'; 96]);
    assert_eq!(name(&long), Ok("x".repeat(96)));
    long.push(0);
    assert_eq!(name(&long), Err(DescriptionError::TooLong { body: 101 }));
    // What VRPN takes as it comes: a length without the NUL, an empty name, a Windows-1252
    // name (not UTF-8), bytes past a NUL inside the length.
    assert_eq!(name(&[0, 0, 0, 3, b'B', b'e', b'e']), Ok("Bee".to_owned()));
    assert_eq!(name(&[0, 0, 0, 1, 0]), Ok(String::new()));
    assert_eq!(
        name(&[0, 0, 0, 6, b'D', b'r', b'o', 0xfc, b'x', 0]),
        Ok("Dro\u{fffd}x".to_owned())
    );
    assert_eq!(
        name(&[0, 0, 0, 5, b'B', b'e', 0, b'e', 0]),
        Ok("Be".to_owned())
    );
}

/// A server's stream: cookie, its descriptions (with ids other than the client's), a report.
fn server_stream(tracker: &str, sender_id: i32, type_id: i32) -> Vec<u8> {
    let mut out = cookie::encode().to_vec();
    message::write(
        &mut out,
        TIME,
        0,
        system::SENDER_DESCRIPTION,
        0,
        &system::description_body("VRPN Control"),
    );
    message::write(
        &mut out,
        TIME,
        sender_id,
        system::SENDER_DESCRIPTION,
        1,
        &system::description_body(tracker),
    );
    message::write(
        &mut out,
        TIME,
        0,
        system::TYPE_DESCRIPTION,
        2,
        &system::description_body("VRPN_Connection_Got_First_Connection"),
    );
    message::write(
        &mut out,
        TIME,
        type_id,
        system::TYPE_DESCRIPTION,
        3,
        &system::description_body(POS_QUAT),
    );
    let pose = PosQuat {
        sensor: 0,
        position: [0.1, 0.2, 0.3],
        quaternion_xyzw: [0.0, 0.0, 0.6, 0.8],
    };
    message::write(&mut out, TIME, sender_id, type_id, 4, &pose.encode());
    out
}

fn events(session: &mut Session, stream: &[u8]) -> Result<Vec<SessionEvent>, SessionError> {
    session.push_stream(stream);
    let mut events = Vec::new();
    while let Some(e) = session.next_event()? {
        events.push(e);
    }
    Ok(events)
}

#[test]
fn a_session_maps_the_servers_ids_by_name_and_yields_the_trackers_reports() {
    for (sender, type_id) in [(1, 4), (7, 11), (0, 0)] {
        let mut session = Session::new("Bee");
        let got =
            events(&mut session, &server_stream("Bee", sender, type_id)).expect("well-formed");
        assert!(matches!(got[0], SessionEvent::Connected(_)), "{got:?}");
        let [SessionEvent::Report { time, pose }] = &got[1..] else {
            panic!("one report expected: {got:?}");
        };
        assert_eq!(*time, TIME);
        assert_eq!(pose.position, [0.1, 0.2, 0.3]);
        assert_eq!(pose.quaternion_xyzw, [0.0, 0.0, 0.6, 0.8]);
    }
}

#[test]
fn another_trackers_reports_and_undescribed_ids_are_skipped() {
    let mut session = Session::new("Bee");
    let got = events(&mut session, &server_stream("Wasp", 1, 4)).expect("well-formed");
    assert_eq!(got.len(), 1, "only the cookie: {got:?}");
    // A report before any description: skipped, not an error.
    let mut session = Session::new("Bee");
    let mut stream = cookie::encode().to_vec();
    stream.extend_from_slice(&hex(REPORT));
    assert_eq!(events(&mut session, &stream).expect("well-formed").len(), 1);
}

#[test]
fn garbage_after_the_cookie_ends_the_session_with_a_reason() {
    let mut session = Session::new("Bee");
    let mut stream = cookie::encode().to_vec();
    stream.extend_from_slice(&[0xff; 24]);
    let error = events(&mut session, &stream).expect_err("a length of -1");
    assert_eq!(
        error,
        SessionError::Frame(FrameError::LengthBelowHeader(-1))
    );
    let mut session = Session::new("Bee");
    let error = events(&mut session, b"SSH-2.0-OpenSSH_9.2p1 Debian-2\r\n").expect_err("not VRPN");
    assert!(matches!(error, SessionError::Cookie(_)), "{error}");
}

#[test]
fn the_clients_greeting_is_its_cookie_and_its_own_descriptions() {
    let greeting = Session::new("Bee").greeting(TIME);
    assert_eq!(&greeting[..24], hex(COOKIE).as_slice());
    let mut framer = Framer::new();
    framer.push(&greeting[24..]);
    let first = framer
        .next_message()
        .expect("ok")
        .expect("a sender description");
    assert_eq!(
        (first.header.type_id, system::description_name(first.body)),
        (-1, Ok("Bee".into()))
    );
    let second = framer
        .next_message()
        .expect("ok")
        .expect("a type description");
    assert_eq!(
        (second.header.type_id, system::description_name(second.body)),
        (-2, Ok(POS_QUAT.into()))
    );
    assert_eq!(framer.next_message(), Ok(None));
}

#[test]
fn addresses_are_read_as_vrpn_users_write_them() {
    let a: Address = "Bee@192.168.1.10:3883".parse().expect("the usual form");
    assert_eq!(
        (a.tracker.as_str(), a.host.as_str(), a.port, a.transport),
        ("Bee", "192.168.1.10", 3883, Transport::Udp)
    );
    let a: Address = "Bee@tcp://mocap-pc:4000".parse().expect("TCP only");
    assert_eq!(
        (a.host.as_str(), a.port, a.transport),
        ("mocap-pc", 4000, Transport::Tcp)
    );
    let a: Address = "Bee@x-vrpn://10.0.0.5"
        .parse()
        .expect("explicit default mode");
    assert_eq!((a.port, a.transport), (3883, Transport::Udp));
    assert_eq!(a.to_string(), "Bee@10.0.0.5:3883");
    assert_eq!(
        "Tracker0@tcp:localhost"
            .parse::<Address>()
            .map(|a| a.to_string()),
        Ok("Tracker0@tcp://localhost:3883".to_owned())
    );
    for bad in [
        "192.168.1.10:3883",
        "@host",
        "Bee@",
        "Bee@host:0",
        "Bee@host:70000",
        "Bee@host:38x3",
        "Bee@ho st",
    ] {
        assert!(bad.parse::<Address>().is_err(), "{bad} accepted");
    }
    // The transport before the tracker would make a tracker named `tcp://Bee` that never
    // reports: refused, saying where the transport goes.
    for transport_first in [
        "tcp://Bee@127.0.0.1:3883",
        "x-vrpn://Bee@host",
        "tcp:Bee@host",
    ] {
        let e = transport_first
            .parse::<Address>()
            .expect_err(transport_first);
        assert!(
            matches!(e, vrpn::address::AddressError::TransportFirst(_))
                && e.to_string().contains("Bee@tcp://"),
            "{transport_first}: {e}"
        );
    }
}

#[test]
fn a_lob_request_is_the_dotted_address_a_space_the_port_and_a_nul() {
    let datagram = vrpn::lob::encode(std::net::Ipv4Addr::new(192, 168, 1, 20), 50123);
    assert_eq!(
        datagram,
        hex("31 39 32 2e 31 36 38 2e 31 2e 32 30 20 35 30 31 32 33 00")
    );
    assert_eq!(
        vrpn::lob::decode(&datagram),
        Ok((std::net::Ipv4Addr::new(192, 168, 1, 20), 50123))
    );
    assert_eq!(
        vrpn::lob::decode(b"127.0.0.1 80\0"),
        Err(vrpn::lob::LobError::LowPort(80))
    );
    assert!(vrpn::lob::decode(b"127.0.0.1 5000").is_err(), "no NUL");
    assert!(
        vrpn::lob::decode(b"localhost 5000\0").is_err(),
        "not dotted IPv4"
    );
}
