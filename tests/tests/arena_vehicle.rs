//! The arena vehicle behind the seam, over a real UDP socket: the newest pose per tick, one
//! armed drive packet per tick while armed, a burst of zero-output packets on a kill and on
//! shutdown, and silence while disarmed.
#![expect(
    clippy::float_cmp,
    reason = "amplitudes and times cross the wire bit for bit: exact comparison is the point"
)]

use std::net::UdpSocket;
use std::sync::Arc;
use std::time::{Duration, Instant};

use controller::flight::{FlightState, Vehicle};
use controller::math::{Quat, Vec3};
use crossbeam_queue::ArrayQueue;
use protocol::drive::{ZERO_BURST, flags};
use server::arena::vehicle::ArenaVehicle;
use server::arena::vrpn_client::ReceivedPose;
use tests::drive_packets;

fn drive_side() -> UdpSocket {
    let socket = UdpSocket::bind("127.0.0.1:0").expect("bind");
    socket
        .set_read_timeout(Some(Duration::from_millis(200)))
        .expect("timeout");
    socket
}

fn vehicle(drive: &UdpSocket) -> (ArenaVehicle, Arc<ArrayQueue<ReceivedPose>>) {
    let poses = Arc::new(ArrayQueue::new(16));
    let address = drive.local_addr().expect("address");
    let vehicle = ArenaVehicle::new(poses.clone(), address, 250.0).expect("a socket");
    (vehicle, poses)
}

#[test]
fn each_tick_takes_the_newest_pose_that_arrived() {
    let drive = drive_side();
    let (mut v, poses) = vehicle(&drive);
    assert_eq!(v.newest_frame(0.0), None);
    for x in [0.01, 0.02, 0.03] {
        let _ = poses.push(ReceivedPose {
            received: Instant::now(),
            sender_time_s: 0.0,
            transit_s: 0.0,
            position_m: Vec3::new(x, 0.0, 0.1),
            attitude: Quat::identity(),
        });
    }
    let frame = v.newest_frame(2.5).expect("a frame");
    assert_eq!(frame.position_m, Vec3::new(0.03, 0.0, 0.1));
    assert_eq!((frame.sequence, frame.arrival_time_s), (1, 2.5));
    assert!(frame.capture_time_s <= 2.5 && frame.capture_time_s > 2.4);
    assert_eq!(v.newest_frame(2.5005), None, "nothing new");
}

#[test]
fn armed_ticks_send_their_amplitudes_a_kill_sends_zeros_then_silence() {
    let drive = drive_side();
    let (mut v, _poses) = vehicle(&drive);
    // Disarmed: nothing on the wire.
    v.flight_state(0, FlightState::Disarmed);
    v.actuate(&[0.0; 4], 0.0005);
    assert!(drive_packets(&drive).is_empty());
    // Flying: one armed packet per tick with the mixer's amplitudes.
    for tick in 1..=3 {
        v.flight_state(tick, FlightState::Flying);
        v.actuate(&[150.0, 151.0, 152.0, 153.0], 0.0005);
    }
    let flying = drive_packets(&drive);
    assert_eq!(flying.len(), 3);
    for (k, p) in flying.iter().enumerate() {
        assert_eq!(p.flags, flags::ARMED);
        assert_eq!(p.tick, k as u64 + 1);
        assert_eq!(p.state, FlightState::Flying);
        assert_eq!(p.amplitude_v, [150.0, 151.0, 152.0, 153.0]);
    }
    // Killed at tick 4: a burst of zero packets flagged killed, on that very tick.
    v.flight_state(4, FlightState::Killed);
    v.actuate(&[0.0; 4], 0.0005);
    let burst = drive_packets(&drive);
    assert_eq!(burst.len(), ZERO_BURST);
    for p in &burst {
        assert_eq!(p.flags, flags::KILLED | flags::ZERO_BURST);
        assert_eq!((p.tick, p.amplitude_v), (4, [0.0; 4]));
    }
    let sequences: Vec<u32> = flying.iter().chain(&burst).map(|p| p.sequence).collect();
    assert!(
        sequences.windows(2).all(|w| w[1] == w[0] + 1),
        "{sequences:?}"
    );
    // Still killed: silence (the drive side's timeout holds the outputs at zero).
    v.flight_state(5, FlightState::Killed);
    v.actuate(&[0.0; 4], 0.0005);
    assert!(drive_packets(&drive).is_empty());
}

#[test]
fn dropping_the_vehicle_sends_a_zero_burst() {
    let drive = drive_side();
    let (mut v, _poses) = vehicle(&drive);
    v.flight_state(1, FlightState::Flying);
    v.actuate(&[100.0; 4], 0.0005);
    drop(v);
    let got = drive_packets(&drive);
    assert_eq!(got.len(), 1 + ZERO_BURST);
    assert!(
        got[1..]
            .iter()
            .all(|p| p.flags == flags::ZERO_BURST && p.amplitude_v == [0.0; 4])
    );
}
