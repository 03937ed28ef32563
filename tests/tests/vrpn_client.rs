//! The station's VRPN client against a VRPN publisher over real loopback sockets, in both of
//! VRPN's modes: poses arrive mapped and gated (a NaN, a 180° flip and a 5-cm jump refused and
//! counted), the client reconnects when the server goes away, and garbage ends a connection,
//! never the client.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use controller::mocap::convention::FrameConvention;
use controller::mocap::gate::GateLimits;
use crossbeam_queue::ArrayQueue;
use server::arena::vrpn_client::{LinkHealth, ReceivedPose, VrpnClientConfig, run};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::watch;
use vrpn::message::Timestamp;
use vrpn::publisher::ClientEvent;
use vrpn::{PosQuat, Publisher};

const HOVER_M: [f64; 3] = [0.0, 0.0, 0.1];
const LEVEL: [f64; 4] = [0.0, 0.0, 0.0, 1.0];

fn stamp(k: u32) -> Timestamp {
    // 500 Hz from 1.7e9 s.
    Timestamp {
        seconds: 1_700_000_000 + i32::try_from(k / 500).expect("small"),
        microseconds: i32::try_from((k % 500) * 2000).expect("small"),
    }
}

fn at(position: [f64; 3], quaternion_xyzw: [f64; 4]) -> PosQuat {
    PosQuat {
        sensor: 0,
        position,
        quaternion_xyzw,
    }
}

struct Client {
    poses: Arc<ArrayQueue<ReceivedPose>>,
    health: Arc<Mutex<LinkHealth>>,
    stop: watch::Sender<bool>,
    task: tokio::task::JoinHandle<()>,
}

fn start_client(address: &str) -> Client {
    start_client_on(address, 0)
}

/// A client flying sensor `sensor` of the tracker at `address`.
fn start_client_on(address: &str, sensor: i32) -> Client {
    let poses = Arc::new(ArrayQueue::new(1024));
    let health = Arc::new(Mutex::new(LinkHealth::default()));
    let (stop, stopped) = watch::channel(false);
    let config = VrpnClientConfig {
        address: address.parse().expect("an address"),
        convention: FrameConvention::default(),
        gate: GateLimits::default(),
        sensor,
        backoff_min: Duration::from_millis(20),
        backoff_max: Duration::from_millis(200),
    };
    let task = tokio::spawn(run(config, poses.clone(), health.clone(), None, stopped));
    Client {
        poses,
        health,
        stop,
        task,
    }
}

impl Client {
    fn health(&self) -> LinkHealth {
        *self.health.lock().expect("not poisoned")
    }

    async fn wait_for(&self, what: &str, done: impl Fn(&LinkHealth) -> bool) {
        for _ in 0..500 {
            if done(&self.health()) {
                return;
            }
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        panic!("{what}: {:?}", self.health());
    }

    async fn stop(self) {
        let _ = self.stop.send(true);
        tokio::time::timeout(Duration::from_secs(5), self.task)
            .await
            .expect("the client stops when told")
            .expect("the client did not panic");
    }
}

/// Accepts one connection, greets, reads the client's greeting, sends `reports`.
async fn publish(listener: &TcpListener, reports: &[PosQuat], first: u32) -> TcpStream {
    let (mut socket, _) = listener.accept().await.expect("the client connects");
    let mut publisher = Publisher::new("Bee");
    socket
        .write_all(&publisher.greeting(stamp(0)))
        .await
        .expect("greet");
    let mut out = Vec::new();
    for (k, pose) in (first..).zip(reports) {
        publisher.report(stamp(k), pose, &mut out);
    }
    socket.write_all(&out).await.expect("reports");
    socket
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn over_tcp_poses_arrive_and_a_nan_a_flip_and_a_jump_are_refused_and_counted() {
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind");
    let port = listener.local_addr().expect("address").port();
    let client = start_client(&format!("Bee@tcp://127.0.0.1:{port}"));
    let mut reports = vec![at(HOVER_M, LEVEL); 100];
    reports.push(at([f64::NAN, 0.0, 0.1], LEVEL));
    reports.push(at(HOVER_M, [1.0, 0.0, 0.0, 0.0]));
    reports.push(at([0.05, 0.0, 0.1], LEVEL));
    reports.extend(vec![at(HOVER_M, LEVEL); 20]);
    // Each report a distinct 2-ms capture (a repeated time stamp would be a duplicate).
    let _socket = publish(&listener, &reports, 0).await;
    client
        .wait_for("120 accepted", |h| h.gate.accepted == 120)
        .await;
    let h = client.health();
    assert!(h.connected);
    assert_eq!(
        (
            h.gate.non_finite,
            h.gate.attitude_jump,
            h.gate.position_jump
        ),
        (1, 1, 1)
    );
    let mut n = 0;
    while let Some(pose) = client.poses.pop() {
        assert!((pose.position_m - controller::math::Vec3::new(0.0, 0.0, 0.1)).norm() < 1e-12);
        n += 1;
    }
    assert_eq!(n, 120);
    client.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn of_a_tracker_with_several_sensors_only_the_configured_sensor_is_the_vehicle() {
    // A skeleton-like tracker: sensor 0 hovers, sensor 1 (another segment) is 50 cm away.
    let elsewhere = |sensor: i32| PosQuat {
        sensor,
        ..at([0.5, 0.0, 0.1], LEVEL)
    };
    let mut reports = Vec::new();
    for _ in 0..40 {
        reports.push(at(HOVER_M, LEVEL));
        reports.push(elsewhere(1));
    }
    for (sensor, position_m) in [(0, [0.0, 0.0, 0.1]), (1, [0.5, 0.0, 0.1])] {
        let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind");
        let port = listener.local_addr().expect("address").port();
        let client = start_client_on(&format!("Bee@tcp://127.0.0.1:{port}"), sensor);
        let _socket = publish(&listener, &reports, 0).await;
        client
            .wait_for("40 of each", |h| {
                h.gate.accepted == 40 && h.other_sensor_reports == 40
            })
            .await;
        let h = client.health();
        // The other segment's poses neither reach the loop nor trip the gate as jumps.
        assert_eq!(
            (h.gate.position_jump, h.gate.attitude_jump),
            (0, 0),
            "{h:?}"
        );
        let mut n = 0;
        while let Some(pose) = client.poses.pop() {
            let expected = controller::math::Vec3::from(position_m);
            assert!(
                (pose.position_m - expected).norm() < 1e-12,
                "sensor {sensor}"
            );
            n += 1;
        }
        assert_eq!(n, 40);
        client.stop().await;
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_client_reconnects_when_the_server_goes_away_or_sends_garbage() {
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind");
    let port = listener.local_addr().expect("address").port();
    let client = start_client(&format!("Bee@tcp://127.0.0.1:{port}"));
    let socket = publish(&listener, &[at(HOVER_M, LEVEL); 10], 0).await;
    client
        .wait_for("10 accepted", |h| h.gate.accepted == 10)
        .await;
    drop(socket);
    // The server comes back: a fresh session, and the same vehicle further on.
    let mut socket = publish(&listener, &[at(HOVER_M, LEVEL); 10], 1000).await;
    client
        .wait_for("20 accepted after a reconnect", |h| {
            h.gate.accepted == 20 && h.reconnects == 1
        })
        .await;
    // Garbage: a length field of −1. The connection ends; the next one works.
    socket.write_all(&[0xff; 24]).await.expect("garbage");
    let _socket = publish(&listener, &[at(HOVER_M, LEVEL); 10], 2000).await;
    client
        .wait_for("30 accepted after garbage", |h| {
            h.gate.accepted == 30 && h.reconnects == 2
        })
        .await;
    client.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn in_vrpns_default_mode_the_server_connects_back_and_sends_by_udp() {
    // The "server": its UDP port takes the connection request.
    let requests = UdpSocket::bind("127.0.0.1:0").await.expect("bind");
    let port = requests.local_addr().expect("address").port();
    let client = start_client(&format!("Bee@127.0.0.1:{port}"));
    let mut buf = [0u8; 256];
    let n = tokio::time::timeout(Duration::from_secs(10), requests.recv(&mut buf))
        .await
        .expect("a request within 10 s")
        .expect("a datagram");
    let (host, tcp_port) = vrpn::lob::decode(&buf[..n]).expect("a connection request");
    let mut socket = TcpStream::connect((host, tcp_port))
        .await
        .expect("connect back");
    let mut publisher = Publisher::new("Bee");
    socket
        .write_all(&publisher.greeting(stamp(0)))
        .await
        .expect("greet");
    // The client announces its UDP port over TCP.
    let udp = 'read: loop {
        let n = socket.read(&mut buf).await.expect("the client writes");
        assert!(n > 0, "the client hung up");
        publisher.push_stream(&buf[..n]);
        let mut out = Vec::new();
        while let Some(event) = publisher
            .next_event(stamp(0), &mut out)
            .expect("well-formed")
        {
            if let ClientEvent::Udp(udp) = event {
                break 'read udp;
            }
        }
    };
    let sender = UdpSocket::bind("127.0.0.1:0").await.expect("bind");
    for chunk in 0..10u32 {
        let mut datagram = Vec::new();
        for k in 0..5 {
            publisher.report(stamp(chunk * 5 + k), &at(HOVER_M, LEVEL), &mut datagram);
        }
        sender
            .send_to(&datagram, (udp.host.as_str(), udp.port))
            .await
            .expect("send");
        tokio::time::sleep(Duration::from_millis(2)).await;
    }
    client
        .wait_for("50 accepted by UDP", |h| h.gate.accepted == 50)
        .await;
    // A datagram from another host (127.0.0.2 is this machine's loopback too, but not the
    // server's address) is dropped unread and counted: it could carry any pose.
    let stranger = UdpSocket::bind("127.0.0.2:0").await.expect("bind");
    let mut forged = Vec::new();
    publisher.report(stamp(50), &at([0.0, 0.0, 0.12], LEVEL), &mut forged);
    stranger
        .send_to(&forged, (udp.host.as_str(), udp.port))
        .await
        .expect("send");
    client
        .wait_for("the stranger's datagram counted", |h| {
            h.foreign_datagrams == 1
        })
        .await;
    // The server's own next datagram is taken as before.
    let mut datagram = Vec::new();
    publisher.report(stamp(51), &at(HOVER_M, LEVEL), &mut datagram);
    sender
        .send_to(&datagram, (udp.host.as_str(), udp.port))
        .await
        .expect("send");
    client
        .wait_for("the server's next one accepted", |h| h.gate.accepted == 51)
        .await;
    assert_eq!(client.health().foreign_datagrams, 1);
    drop(socket);
    client.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connections_that_fail_wait_twice_as_long_each_time_up_to_the_cap_and_a_good_one_resets_it()
{
    // A server that takes each connection and hangs up at once, without a greeting.
    let listener = TcpListener::bind("127.0.0.1:0").await.expect("bind");
    let port = listener.local_addr().expect("address").port();
    let client = start_client(&format!("Bee@tcp://127.0.0.1:{port}"));
    let mut accepted = Vec::new();
    for _ in 0..7 {
        let (socket, _) = listener.accept().await.expect("the client connects");
        accepted.push(tokio::time::Instant::now());
        drop(socket);
    }
    // The waits between them: 40, 80, 160 ms, then the cap of 200 ms (from 20 ms, doubled
    // after each connection that delivered nothing). A sleep never ends early, so each gap
    // is at least its wait (1 ms for the timer's granularity).
    let gaps: Vec<Duration> = accepted.windows(2).map(|w| w[1] - w[0]).collect();
    let waits_ms = [40, 80, 160, 200, 200, 200];
    for (gap, wait_ms) in gaps.iter().zip(waits_ms) {
        assert!(
            *gap + Duration::from_millis(1) >= Duration::from_millis(wait_ms),
            "gaps {gaps:?}, waits {waits_ms:?} ms"
        );
    }
    // A connection that delivers a pose: the next wait is the shortest again (20 ms instead
    // of the cap's 200).
    let socket = publish(&listener, &[at(HOVER_M, LEVEL)], 0).await;
    client.wait_for("the pose", |h| h.gate.accepted == 1).await;
    let good_ended = tokio::time::Instant::now();
    drop(socket);
    let (_socket, _) = listener.accept().await.expect("the client connects again");
    let gap = good_ended.elapsed();
    assert!(
        gap < Duration::from_millis(200),
        "after a good connection the client waited {gap:?}, as long as the cap"
    );
    assert!(client.health().reconnects >= 7, "{:?}", client.health());
    client.stop().await;
}
