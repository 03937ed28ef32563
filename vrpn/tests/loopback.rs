//! A client session and a publisher talking over real loopback sockets: TCP only, and with the
//! reports over UDP to the port the client announces; a ping answered by a pong.

use std::io::{Read, Write};
use std::net::{Ipv4Addr, TcpListener, TcpStream, UdpSocket};
use std::time::Duration;

use vrpn::message::{self, Timestamp};
use vrpn::publisher::{ClientEvent, PING, PONG};
use vrpn::system;
use vrpn::{PosQuat, Publisher, Session, SessionEvent};

const REPORTS: usize = 50;

fn time(k: usize) -> Timestamp {
    Timestamp {
        seconds: 1_700_000_000,
        microseconds: i32::try_from(k * 2000).expect("small"),
    }
}

fn pose(k: usize) -> PosQuat {
    let x = k as f64 * 1e-3;
    PosQuat {
        sensor: 0,
        position: [x, -x, 0.1],
        quaternion_xyzw: [0.0, 0.0, 0.0, 1.0],
    }
}

/// Reads from `socket` until `session` has yielded `want` reports (or the peer closes).
fn read_reports(socket: &mut TcpStream, session: &mut Session, want: usize) -> Vec<SessionEvent> {
    socket
        .set_read_timeout(Some(Duration::from_secs(10)))
        .expect("timeout");
    let mut events = Vec::new();
    let mut buf = [0u8; 4096];
    while events
        .iter()
        .filter(|e| matches!(e, SessionEvent::Report { .. }))
        .count()
        < want
    {
        let n = socket.read(&mut buf).expect("the publisher sends");
        assert!(n > 0, "the publisher closed early: {events:?}");
        session.push_stream(&buf[..n]);
        while let Some(e) = session.next_event().expect("well-formed") {
            events.push(e);
        }
    }
    events
}

/// The server's side of a new connection: accept it and write the publisher's greeting.
fn accept_and_greet(listener: &TcpListener) -> (TcpStream, Publisher) {
    let (mut socket, _) = listener.accept().expect("accept");
    let mut publisher = Publisher::new("Bee");
    socket
        .write_all(&publisher.greeting(time(0)))
        .expect("greet");
    (socket, publisher)
}

#[test]
fn over_tcp_only_every_report_arrives_in_order() {
    let listener = TcpListener::bind((Ipv4Addr::LOCALHOST, 0)).expect("bind");
    let address = listener.local_addr().expect("address");
    let server = std::thread::spawn(move || {
        let (mut socket, mut publisher) = accept_and_greet(&listener);
        for k in 0..REPORTS {
            let mut out = Vec::new();
            publisher.report(time(k), &pose(k), &mut out);
            socket.write_all(&out).expect("report");
        }
        // Read what the client sent until it hangs up (closing with its greeting unread would
        // reset the connection under the client's reads).
        let _ = socket.read_to_end(&mut Vec::new());
    });
    let mut socket = TcpStream::connect(address).expect("connect");
    let mut session = Session::new("Bee");
    socket.write_all(&session.greeting(time(0))).expect("greet");
    let events = read_reports(&mut socket, &mut session, REPORTS);
    drop(socket);
    server.join().expect("the publisher ran");
    assert!(matches!(events[0], SessionEvent::Connected(_)));
    let reports: Vec<(Timestamp, PosQuat)> = events
        .iter()
        .filter_map(|e| match e {
            SessionEvent::Report { time, pose } => Some((*time, *pose)),
            _ => None,
        })
        .collect();
    assert_eq!(reports.len(), REPORTS);
    for (k, (t, p)) in reports.iter().enumerate() {
        assert_eq!((*t, *p), (time(k), pose(k)), "report {k}");
    }
}

#[test]
fn with_a_udp_port_announced_the_reports_come_by_datagram() {
    let listener = TcpListener::bind((Ipv4Addr::LOCALHOST, 0)).expect("bind");
    let address = listener.local_addr().expect("address");
    let server = std::thread::spawn(move || {
        let (mut socket, mut publisher) = accept_and_greet(&listener);
        socket
            .set_read_timeout(Some(Duration::from_secs(10)))
            .expect("timeout");
        let mut buf = [0u8; 1024];
        let udp = 'read: loop {
            let n = socket.read(&mut buf).expect("the client writes");
            assert!(n > 0, "the client closed");
            publisher.push_stream(&buf[..n]);
            let mut out = Vec::new();
            while let Some(event) = publisher
                .next_event(time(0), &mut out)
                .expect("well-formed")
            {
                if let ClientEvent::Udp(udp) = event {
                    break 'read udp;
                }
            }
        };
        let sender = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0)).expect("bind");
        // Several reports per datagram, as VRPN packs them.
        for chunk in (0..REPORTS).collect::<Vec<_>>().chunks(5) {
            let mut datagram = Vec::new();
            for &k in chunk {
                publisher.report(time(k), &pose(k), &mut datagram);
            }
            sender
                .send_to(&datagram, (udp.host.as_str(), udp.port))
                .expect("send");
        }
        // Keep the TCP connection up until the client has read.
        let _ = socket.read(&mut buf);
    });
    let mut socket = TcpStream::connect(address).expect("connect");
    let udp = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0)).expect("bind");
    udp.set_read_timeout(Some(Duration::from_secs(10)))
        .expect("timeout");
    let port = udp.local_addr().expect("address").port();
    let mut session = Session::new("Bee");
    let mut hello = session.greeting(time(0));
    hello.extend_from_slice(&Session::udp_description(
        time(0),
        Ipv4Addr::LOCALHOST,
        port,
    ));
    socket.write_all(&hello).expect("greet");
    // The descriptions come over TCP first.
    let mut buf = [0u8; 1500];
    socket
        .set_read_timeout(Some(Duration::from_secs(10)))
        .expect("timeout");
    while session.connected_names() < 2 {
        let n = socket.read(&mut buf).expect("the greeting");
        session.push_stream(&buf[..n]);
        while session.next_event().expect("well-formed").is_some() {}
    }
    let mut reports = Vec::new();
    while reports.len() < REPORTS {
        let n = udp.recv(&mut buf).expect("a datagram");
        for e in session.datagram(&buf[..n]).expect("well-formed") {
            if let SessionEvent::Report { pose, .. } = e {
                reports.push(pose);
            }
        }
    }
    drop(socket);
    server.join().expect("the publisher ran");
    assert_eq!(reports, (0..REPORTS).map(pose).collect::<Vec<_>>());
}

#[test]
fn a_ping_is_answered_with_a_pong() {
    let mut publisher = Publisher::new("Bee");
    let greeting = publisher.greeting(time(0));
    // The client: cookie, its sender and the ping type described, then a ping.
    let mut client = vrpn::cookie::encode().to_vec();
    message::write(
        &mut client,
        time(0),
        3,
        system::SENDER_DESCRIPTION,
        0,
        &system::description_body("Bee"),
    );
    message::write(
        &mut client,
        time(0),
        9,
        system::TYPE_DESCRIPTION,
        1,
        &system::description_body(PING),
    );
    message::write(&mut client, time(1), 3, 9, 2, &[]);
    publisher.push_stream(&client);
    let mut out = Vec::new();
    assert_eq!(
        publisher.next_event(time(1), &mut out),
        Ok(Some(ClientEvent::Connected))
    );
    assert_eq!(
        publisher.next_event(time(1), &mut out),
        Ok(Some(ClientEvent::Pinged))
    );
    assert_eq!(publisher.next_event(time(1), &mut out), Ok(None));
    // The pong is the server's PONG type (described in its greeting) from its tracker sender.
    let mut framer = vrpn::Framer::new();
    framer.push(&greeting[24..]);
    let mut pong_type = None;
    while let Some(m) = framer.next_message().expect("well-formed") {
        if m.header.type_id == system::TYPE_DESCRIPTION
            && system::description_name(m.body) == Ok(PONG.into())
        {
            pong_type = Some(m.header.sender);
        }
    }
    let header = message::read_header(&out).expect("a pong");
    assert_eq!((Some(header.type_id), header.body_len), (pong_type, 0));
}
