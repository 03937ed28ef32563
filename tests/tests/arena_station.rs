//! A station configured for the arena (`[vehicle] kind = "arena"`) against a VRPN publisher
//! and a drive receiver over loopback: it reports the arena vehicle, becomes ready on the poses
//! it receives, sends armed drive packets every tick once armed, and a burst of zero-output
//! packets flagged *killed* on a kill, on the wire in the tick the kill took effect.

use std::net::UdpSocket;
use std::time::Duration;

use protocol::drive::{DrivePacket, flags};
use server::config::VehicleKind;
use tests::{TOKEN, drive_packets, request, start, test_config};
use tokio::io::AsyncWriteExt;
use tokio::net::TcpListener;
use vrpn::message::Timestamp;
use vrpn::{PosQuat, Publisher};

/// Publishes a vehicle resting level on the ground at 500 Hz until the client hangs up.
async fn publish_resting(listener: TcpListener) {
    let (mut socket, _) = listener.accept().await.expect("the station connects");
    let mut publisher = Publisher::new("Bee");
    let t0 = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .expect("after 1970");
    if socket
        .write_all(&publisher.greeting(Timestamp::default()))
        .await
        .is_err()
    {
        return;
    }
    let mut interval = tokio::time::interval(Duration::from_millis(2));
    for k in 0u32.. {
        interval.tick().await;
        let t = t0 + Duration::from_millis(2 * u64::from(k));
        let stamp = Timestamp {
            seconds: i32::try_from(t.as_secs()).expect("before 2038"),
            microseconds: i32::try_from(t.subsec_micros()).expect("µs"),
        };
        let mut out = Vec::new();
        let pose = PosQuat {
            sensor: 0,
            position: [0.0, 0.0, 0.0],
            quaternion_xyzw: [0.0, 0.0, 0.0, 1.0],
        };
        publisher.report(stamp, &pose, &mut out);
        if socket.write_all(&out).await.is_err() {
            return;
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_arena_station_flies_on_vrpn_poses_and_zeroes_the_drive_on_a_kill() {
    let mocap = TcpListener::bind("127.0.0.1:0").await.expect("bind");
    let mocap_port = mocap.local_addr().expect("address").port();
    let publisher = tokio::spawn(publish_resting(mocap));
    let drive = UdpSocket::bind("127.0.0.1:0").expect("bind");
    // Drained without waiting: armed, the station sends every tick.
    drive.set_nonblocking(true).expect("non-blocking");
    let mut config = test_config(1.0);
    config.vehicle.kind = VehicleKind::Arena;
    // The flight clock of a real vehicle follows the wall (a stall past failsafe.loop_stall_s
    // fails safe): the loop at real-time priority where the OS grants it.
    config.flight_loop.realtime_priority = true;
    config.arena.mocap = format!("Bee@tcp://127.0.0.1:{mocap_port}");
    config.arena.drive = format!("udp://{}", drive.local_addr().expect("address"));
    let station = start(&config).await;
    let status = request(&station, "GET", "/api/status", None, None).await;
    assert_eq!(status.json["vehicle"], "arena");
    // Disarmed: nothing on the drive link.
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert!(
        drive_packets(&drive).is_empty(),
        "a disarmed station drives nothing"
    );
    // Ready once the poses flow and the estimator has them.
    let mut armed = false;
    for _ in 0..250 {
        let a = request(&station, "POST", "/api/flight/arm", Some(TOKEN), None).await;
        if a.status == 200 {
            armed = true;
            break;
        }
        assert_eq!(a.json["code"], "not_ready", "{}", a.text);
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(armed, "the arena vehicle never became ready to arm");
    tokio::time::sleep(Duration::from_millis(100)).await;
    let packets = drive_packets(&drive);
    assert!(
        packets.len() >= 20,
        "armed ticks send packets: {}",
        packets.len()
    );
    assert!(packets.iter().all(|p| p.flags == flags::ARMED));
    let kill = request(&station, "POST", "/api/flight/kill", Some(TOKEN), None).await;
    assert_eq!(kill.status, 200, "{}", kill.text);
    tokio::time::sleep(Duration::from_millis(100)).await;
    let after = drive_packets(&drive);
    let burst: Vec<&DrivePacket> = after
        .iter()
        .filter(|p| p.flags & flags::ZERO_BURST != 0)
        .collect();
    assert_eq!(burst.len(), protocol::drive::ZERO_BURST, "{after:?}");
    assert!(
        burst
            .iter()
            .all(|p| p.flags & flags::KILLED != 0 && p.amplitude_v.iter().all(|a| a.to_bits() == 0))
    );
    // Within one tick: the burst leaves in the very tick the kill took effect (as its event
    // gives it), right after the previous tick's armed packet, and nothing armed after it.
    let killed_at = station
        .hub
        .recent_events()
        .iter()
        .find_map(|e| match e.kind {
            protocol::EventKind::StateChanged {
                to: controller::flight::FlightState::Killed,
                ..
            } => Some(e.tick),
            _ => None,
        })
        .expect("the kill's event");
    assert!(
        burst.iter().all(|p| p.tick == killed_at),
        "kill at tick {killed_at}, burst at ticks {:?}",
        burst.iter().map(|p| p.tick).collect::<Vec<_>>()
    );
    let first_zero = after
        .iter()
        .position(|p| p.flags & flags::ZERO_BURST != 0)
        .expect("the burst");
    let armed_before: Vec<u64> = after[..first_zero].iter().map(|p| p.tick).collect();
    if let Some(&last_armed) = armed_before.last() {
        assert_eq!(
            last_armed + 1,
            killed_at,
            "one tick apart: {armed_before:?}"
        );
    }
    assert!(
        after[first_zero..]
            .iter()
            .all(|p| p.flags & flags::ZERO_BURST != 0),
        "nothing but the burst after it: {after:?}"
    );
    station.stop().await;
    publisher.abort();
}
