//! `beeline-arena` as its users meet it: flags refused by name, a VRPN tracker served over TCP
//! with the vehicle resting on the ground, a clean stop on SIGTERM; and its VRPN server
//! dropping a client that sends garbage while it serves the others.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use arena::{Arena, ArenaConfig};
use sim::scenario::Scenario;
use vrpn::message::Timestamp;
use vrpn::{Session, SessionEvent};

const WAIT: Duration = Duration::from_secs(20);

fn beeline_arena(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_beeline-arena"));
    c.args(args).stdin(Stdio::null());
    c
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

#[test]
fn bad_flags_are_refused_by_name_before_anything_starts() {
    for (args, named) in [
        (&["--drive", "127.0.0.1:9000"][..], "--drive 127.0.0.1:9000"),
        (&["--mocap", "127.0.0.1:3883"][..], "--mocap 127.0.0.1:3883"),
        (&["--scenario", "stormy"][..], "--scenario stormy"),
        (&["--drive-timeout-ms", "0"][..], "--drive-timeout-ms 0"),
    ] {
        let out = beeline_arena(args).output().expect("runs");
        assert!(!out.status.success(), "{args:?} was accepted");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(named), "{args:?}: {stderr}");
    }
}

/// Reads from `tcp` into `session` until `done` holds for an event, or [`WAIT`] passes.
fn read_until(tcp: &mut TcpStream, session: &mut Session, done: impl Fn(&SessionEvent) -> bool) {
    let deadline = Instant::now() + WAIT;
    let mut buf = [0u8; 4096];
    while Instant::now() < deadline {
        let n = tcp.read(&mut buf).expect("the arena writes");
        assert!(n > 0, "the arena hung up");
        session.push_stream(&buf[..n]);
        while let Some(event) = session.next_event().expect("well-formed VRPN") {
            if done(&event) {
                return;
            }
        }
    }
    panic!("nothing of the kind within {WAIT:?}");
}

#[test]
fn the_binary_publishes_the_resting_vehicle_over_vrpn_and_stops_cleanly_on_sigterm() {
    let port = free_port();
    let mut child = beeline_arena(&[
        "--mocap",
        &format!("Bee@tcp://127.0.0.1:{port}"),
        "--drive",
        &format!("udp://127.0.0.1:{}", free_port()),
        "--scenario",
        "calm",
    ])
    .stdout(Stdio::null())
    .stderr(Stdio::null())
    .spawn()
    .expect("starts");
    let started = Instant::now();
    let mut tcp = loop {
        if let Ok(tcp) = TcpStream::connect(("127.0.0.1", port)) {
            break tcp;
        }
        assert!(started.elapsed() < WAIT, "the arena never listened");
        std::thread::sleep(Duration::from_millis(50));
    };
    tcp.set_read_timeout(Some(WAIT)).expect("a timeout");
    let mut session = Session::new("Bee");
    tcp.write_all(&session.greeting(Timestamp::default()))
        .expect("greets");
    read_until(&mut tcp, &mut session, |e| {
        matches!(e, SessionEvent::Connected(_))
    });
    // The calm scenario's vehicle stands level at the origin.
    read_until(&mut tcp, &mut session, |e| match e {
        SessionEvent::Report { pose, .. } => {
            let [x, y, z] = pose.position;
            let [qx, qy, qz, qw] = pose.quaternion_xyzw;
            assert!(
                x.abs() < 1e-3 && y.abs() < 1e-3 && z.abs() < 1e-3,
                "{pose:?}"
            );
            assert!((qw.abs() - 1.0).abs() < 1e-6 && qx.abs() + qy.abs() + qz.abs() < 1e-3);
            true
        }
        _ => false,
    });
    let term = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(term.success());
    let deadline = Instant::now() + WAIT;
    let status = loop {
        if let Some(status) = child.try_wait().expect("waits") {
            break status;
        }
        assert!(Instant::now() < deadline, "no exit after SIGTERM");
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "{status:?}");
}

#[test]
fn a_vrpn_client_that_sends_garbage_is_dropped_and_the_next_one_is_served() {
    let any: SocketAddr = "127.0.0.1:0".parse().expect("an address");
    let arena = Arena::start(&ArenaConfig::new(any, any, Scenario::calm(), 1)).expect("starts");
    let mut bad = TcpStream::connect(arena.mocap_addr).expect("connects");
    bad.set_read_timeout(Some(WAIT)).expect("a timeout");
    bad.write_all(&[0xff; 64]).expect("writes");
    let mut buf = [0u8; 4096];
    let deadline = Instant::now() + WAIT;
    loop {
        match bad.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(_) => assert!(Instant::now() < deadline, "still connected"),
        }
    }
    // The stats are published at the end of the arena's tick, after the socket closed.
    while arena.stats().vrpn.dropped == 0 {
        assert!(Instant::now() < deadline, "{:?}", arena.stats().vrpn);
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(arena.stats().vrpn.dropped, 1, "{:?}", arena.stats().vrpn);
    let mut good = TcpStream::connect(arena.mocap_addr).expect("connects");
    good.set_read_timeout(Some(WAIT)).expect("a timeout");
    let mut session = Session::new("Bee");
    good.write_all(&session.greeting(Timestamp::default()))
        .expect("greets");
    read_until(&mut good, &mut session, |e| {
        matches!(e, SessionEvent::Report { .. })
    });
    assert!(arena.is_running());
    arena.stop();
}
