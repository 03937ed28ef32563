//! The real vehicle behind the seam: poses from the VRPN client's queue, the drive packets out
//! over UDP. Each tick takes the newest pose that arrived (older ones are superseded) and, while
//! the vehicle is armed, sends one drive packet; leaving the armed states (kill, disarm,
//! landing's end) and dropping the vehicle (shutdown) send a burst of zero-output packets. The
//! send is non-blocking on a connected socket, allocates nothing and never waits: a packet the
//! kernel will not take is counted and dropped, and the drive side's timeout covers the gap.

use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Instant;

use controller::flight::{FlightState, Vehicle};
use controller::mocap::MocapFrame;
use controller::vehicle::WING_COUNT;
use crossbeam_queue::ArrayQueue;
use protocol::drive::{DrivePacket, ZERO_BURST, flags};

use super::links::DriveCounters;
use super::vrpn_client::ReceivedPose;

/// The arena's vehicle.
#[derive(Debug)]
pub struct ArenaVehicle {
    poses: Arc<ArrayQueue<ReceivedPose>>,
    drive: UdpSocket,
    v_max: f32,
    frames: u64,
    sequence: u32,
    tick: u64,
    state: FlightState,
    /// Whether the previous tick sent armed packets.
    was_armed: bool,
    /// Packets sent, those the socket would not take, pose-to-drive latency.
    counters: Arc<DriveCounters>,
    /// When the pose taken this tick was received (for the pose-to-drive latency).
    pose_received: Option<Instant>,
    /// Take the capture time from the sender's time stamp when it is plausible.
    capture_from_sender: bool,
}

/// A sender time stamp this far before receipt (or more) is not believed: the clocks differ.
const MAX_TRANSIT_S: f64 = 0.05;

/// True in the states in which the drive packets say *armed*.
fn armed(state: FlightState) -> bool {
    state == FlightState::Armed || state.is_powered()
}

impl ArenaVehicle {
    /// A vehicle whose poses come from `poses` and whose drive packets go to `drive`, with the
    /// amplitude limit `v_max_v` (the vehicle's `voltage_max_v`).
    ///
    /// # Errors
    /// When the UDP socket cannot be opened or connected.
    pub fn new(
        poses: Arc<ArrayQueue<ReceivedPose>>,
        drive: SocketAddr,
        v_max_v: f64,
    ) -> std::io::Result<Self> {
        let local: SocketAddr = if drive.is_ipv4() {
            ([0, 0, 0, 0], 0).into()
        } else {
            ([0u16; 8], 0).into()
        };
        let socket = UdpSocket::bind(local)?;
        socket.connect(drive)?;
        socket.set_nonblocking(true)?;
        Ok(Self {
            poses,
            drive: socket,
            #[expect(clippy::cast_possible_truncation, reason = "hundreds of volts")]
            v_max: v_max_v as f32,
            frames: 0,
            sequence: 0,
            tick: 0,
            state: FlightState::Disarmed,
            was_armed: false,
            counters: Arc::new(DriveCounters::default()),
            pose_received: None,
            capture_from_sender: false,
        })
    }

    /// Takes each frame's capture time from the sender's time stamp (receipt − transit) when
    /// the transit is between 0 and 50 ms — the two clocks agree —, else from the receipt, so
    /// that the MEKF's latency replay sees the tracker's own delay.
    #[must_use]
    pub fn with_capture_from_sender(mut self, on: bool) -> Self {
        self.capture_from_sender = on;
        self
    }

    /// The counts of packets sent and of those the socket would not take, shared.
    #[must_use]
    pub fn counters(&self) -> Arc<DriveCounters> {
        Arc::clone(&self.counters)
    }

    /// The drive socket again, for reading the drive side's acknowledgements off the loop
    /// (non-blocking, like the vehicle's: it is the same socket).
    ///
    /// # Errors
    /// When the socket cannot be duplicated.
    pub fn ack_socket(&self) -> std::io::Result<UdpSocket> {
        self.drive.try_clone()
    }

    fn send(&mut self, packet_flags: u16, amplitude_v: [f32; WING_COUNT]) {
        self.sequence = self.sequence.wrapping_add(1);
        let packet = DrivePacket {
            flags: packet_flags,
            sequence: self.sequence,
            tick: self.tick,
            sent_unix_ns: crate::wall_clock::unix_ns(),
            state: self.state,
            amplitude_v,
            v_max: self.v_max,
        };
        let sent = self.drive.send(&packet.encode()).is_ok();
        if sent {
            self.counters.sent.fetch_add(1, Ordering::Relaxed);
        } else {
            self.counters.send_failures.fetch_add(1, Ordering::Relaxed);
        }
        self.counters
            .last_send_failed
            .store(!sent, Ordering::Relaxed);
    }

    fn zero_burst(&mut self) {
        let killed = if self.state == FlightState::Killed {
            flags::KILLED
        } else {
            0
        };
        for _ in 0..ZERO_BURST {
            self.send(flags::ZERO_BURST | killed, [0.0; WING_COUNT]);
        }
    }
}

impl Vehicle for ArenaVehicle {
    fn newest_frame(&mut self, time_s: f64) -> Option<MocapFrame> {
        let mut newest = None;
        while let Some(pose) = self.poses.pop() {
            newest = Some(pose);
        }
        let pose = newest?;
        self.frames += 1;
        self.pose_received = Some(pose.received);
        // The pose was captured before it was received: by the transit the time stamps say,
        // when they can be believed; else the receipt is what the station knows.
        let age_s = pose.received.elapsed().as_secs_f64();
        let transit_s =
            if self.capture_from_sender && (0.0..=MAX_TRANSIT_S).contains(&pose.transit_s) {
                pose.transit_s
            } else {
                0.0
            };
        Some(MocapFrame {
            sequence: self.frames,
            capture_time_s: time_s - age_s - transit_s,
            arrival_time_s: time_s,
            position_m: pose.position_m,
            attitude: pose.attitude,
        })
    }

    fn drive_link_up(&self) -> bool {
        self.counters.link_up()
    }

    fn flight_state(&mut self, tick: u64, state: FlightState) {
        self.tick = tick;
        self.state = state;
    }

    fn actuate(&mut self, voltages_v: &[f64; WING_COUNT], _dt_s: f64) {
        let armed_now = armed(self.state);
        let received = self.pose_received.take();
        if armed_now {
            #[expect(clippy::cast_possible_truncation, reason = "volts, as on the wire")]
            let amplitude_v = voltages_v.map(|v| v as f32);
            // The mixer keeps the amplitudes in [0, V_max]; the drive side checks them again.
            self.send(flags::ARMED, amplitude_v);
            if let Some(received) = received {
                self.counters.pose_to_drive.record(received.elapsed());
            }
        } else if self.was_armed {
            self.zero_burst();
        }
        self.was_armed = armed_now;
    }
}

impl Drop for ArenaVehicle {
    /// The station stops: outputs off, whatever the state.
    fn drop(&mut self) {
        if self.state != FlightState::Killed {
            self.state = FlightState::Disarmed;
        }
        self.zero_burst();
    }
}
