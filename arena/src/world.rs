//! The arena's paced loop. Each tick `k` of the loop's period at plant time `t_k = k·T_s`:
//! the drive packets that arrived are checked and applied, the drive side's outputs (zero
//! after a timeout) drive the plant over the tick, a mocap frame whose modelled arrival has
//! come is published with its capture time, and the VRPN server answers its clients. Ticks
//! are paced against the monotonic clock; a loop that falls more than 50 ms behind (a stalled
//! machine) starts its schedule afresh, counted, rather than running the plant fast to catch up.

use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use controller::flight::CONTROL_PERIOD_S;
use controller::vehicle::{RigidBodyState, WING_COUNT};
use sim::plant::Plant;
use vrpn::PosQuat;
use vrpn::message::Timestamp;

use crate::drive_input::{DriveCounts, DriveInput};
use crate::vrpn_server::{ServerCounts, VrpnServer};

/// Acknowledgements go back every this many ticks (10 ms), and at once on a timeout.
const ACK_EVERY_TICKS: u64 = 20;
/// Behind the schedule by more than this, the loop starts it afresh.
const RESYNC_AFTER: Duration = Duration::from_millis(50);

/// What the arena has done, updated every tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArenaStats {
    /// Plant clock, s.
    pub time_s: f64,
    /// Ticks run.
    pub ticks: u64,
    /// Ticks that ended more than a period after their deadline.
    pub late_ticks: u64,
    /// Times the loop fell more than 50 ms behind and started its schedule afresh.
    pub resyncs: u64,
    /// Mocap frames published.
    pub frames_published: u64,
    /// Mocap frames withheld while the poses were paused.
    pub frames_withheld: u64,
    /// The VRPN server's counts.
    pub vrpn: ServerCounts,
    /// The drive side's counts.
    pub drive: DriveCounts,
    /// The outputs are live (an armed packet applied, not timed out).
    pub drive_live: bool,
    /// Silence when the last drive timeout fired, s.
    pub last_timeout_silence_s: Option<f64>,
    /// The wing amplitudes applied over the last tick, V.
    pub outputs_v: [f64; WING_COUNT],
    /// The plant's true state.
    pub truth: RigidBodyState,
    /// At least one leg on the ground.
    pub on_ground: bool,
}

impl Default for ArenaStats {
    fn default() -> Self {
        Self {
            time_s: 0.0,
            ticks: 0,
            late_ticks: 0,
            resyncs: 0,
            frames_published: 0,
            frames_withheld: 0,
            vrpn: ServerCounts::default(),
            drive: DriveCounts::default(),
            drive_live: false,
            last_timeout_silence_s: None,
            outputs_v: [0.0; WING_COUNT],
            truth: RigidBodyState::default(),
            on_ground: true,
        }
    }
}

/// What the loop shares with its owner.
#[derive(Debug)]
pub struct Shared {
    /// Set to stop.
    pub stop: Arc<AtomicBool>,
    /// Set while no poses are published.
    pub mocap_paused: Arc<AtomicBool>,
    /// The stats.
    pub stats: Arc<Mutex<ArenaStats>>,
}

/// The plant and its wires.
#[derive(Debug)]
pub struct World {
    plant: Plant,
    server: VrpnServer,
    drive: UdpSocket,
    input: DriveInput,
    stats: ArenaStats,
}

/// Logs the first of a kind of event, then every power of two, so that a flood cannot fill
/// the log.
fn worth_logging(count: u64) -> bool {
    count.is_power_of_two()
}

impl World {
    /// A world of `plant`, publishing on `server`, driven through `drive` as `input` allows.
    #[must_use]
    pub fn new(plant: Plant, server: VrpnServer, drive: UdpSocket, input: DriveInput) -> Self {
        Self {
            plant,
            server,
            drive,
            input,
            stats: ArenaStats::default(),
        }
    }

    /// Runs until `shared.stop` is set.
    pub fn run(mut self, shared: &Shared) {
        let period = Duration::from_secs_f64(CONTROL_PERIOD_S);
        // VRPN time stamps: the wall clock at plant time 0, moved on by the time a resync lost.
        let mut epoch_ns = server::wall_clock::unix_ns();
        let mut anchor = Instant::now();
        let mut anchor_tick = 0_u64;
        let mut tick = 0_u64;
        while !shared.stop.load(Ordering::Relaxed) {
            #[expect(clippy::cast_precision_loss, reason = "ticks stay far below 2^52")]
            let now_s = tick as f64 * CONTROL_PERIOD_S;
            let timed_out = self.drive_tick(now_s);
            self.mocap_tick(epoch_ns, shared.mocap_paused.load(Ordering::Relaxed));
            self.server
                .poll(Timestamp::from_unix_ns(server::wall_clock::unix_ns()));
            if timed_out || tick.is_multiple_of(ACK_EVERY_TICKS) {
                self.acknowledge();
            }
            tick += 1;
            self.publish_stats(tick, &shared.stats);
            let deadline = anchor + period * u32::try_from(tick - anchor_tick).unwrap_or(u32::MAX);
            let now = Instant::now();
            if let Some(wait) = deadline.checked_duration_since(now) {
                std::thread::sleep(wait);
            } else {
                let behind = now - deadline;
                if behind > RESYNC_AFTER {
                    self.stats.resyncs += 1;
                    epoch_ns += u64::try_from(behind.as_nanos()).unwrap_or(0);
                    anchor = now;
                    anchor_tick = tick;
                    tracing::warn!(
                        "the arena fell {:.0} ms behind real time; its schedule starts afresh",
                        behind.as_secs_f64() * 1e3
                    );
                } else if behind > period {
                    self.stats.late_ticks += 1;
                }
            }
        }
    }

    /// Takes the drive packets that arrived, steps the plant with the outputs; true when the
    /// drive timeout fired.
    fn drive_tick(&mut self, now_s: f64) -> bool {
        let mut buf = [0u8; 256];
        while let Ok((n, from)) = self.drive.recv_from(&mut buf) {
            if let Err(why) = self.input.take(&buf[..n], from, now_s) {
                let c = self.input.counts();
                if worth_logging(c.malformed + c.stale + c.above_hardware) {
                    tracing::warn!("drive packet from {from} refused: {why}");
                }
            }
        }
        let (outputs_v, timeout) = self.input.outputs(now_s);
        if let Some(t) = timeout {
            tracing::warn!(
                "drive timeout at t = {now_s:.4} s: no valid packet for {:.1} ms; outputs zeroed \
                 (were {:.0?} V; timeouts so far: {})",
                t.silence_s * 1e3,
                t.outputs_v,
                self.input.counts().timeouts
            );
        }
        self.plant.step(&outputs_v, CONTROL_PERIOD_S);
        self.stats.outputs_v = outputs_v;
        timeout.is_some()
    }

    /// Publishes the mocap frame that has arrived, if any.
    fn mocap_tick(&mut self, epoch_ns: u64, paused: bool) {
        let Some(frame) = self.plant.poll_mocap() else {
            return;
        };
        if paused {
            self.stats.frames_withheld += 1;
            return;
        }
        let capture_ns = (frame.capture_time_s.max(0.0) * 1e9).round();
        #[expect(
            clippy::cast_possible_truncation,
            reason = "non-negative, far below 2^64"
        )]
        #[expect(clippy::cast_sign_loss, reason = "non-negative")]
        let stamp = Timestamp::from_unix_ns(epoch_ns + capture_ns as u64);
        let p = frame.position_m;
        let q = frame.attitude;
        let pose = PosQuat {
            sensor: 0,
            position: [p.x, p.y, p.z],
            quaternion_xyzw: [q.i, q.j, q.k, q.w],
        };
        self.server.publish(stamp, &pose);
        self.stats.frames_published += 1;
    }

    fn acknowledge(&self) {
        if let Some((to, ack)) = self.input.ack() {
            // Lost acknowledgements are only missing health data.
            let _ = self.drive.send_to(&ack.encode(), to);
        }
    }

    fn publish_stats(&mut self, tick: u64, shared: &Mutex<ArenaStats>) {
        let s = &mut self.stats;
        s.ticks = tick;
        s.time_s = self.plant.time_s();
        s.vrpn = self.server.counts();
        s.drive = self.input.counts();
        s.drive_live = self.input.live();
        s.last_timeout_silence_s = self.input.last_timeout_silence_s();
        s.truth = *self.plant.state();
        s.on_ground = self.plant.is_on_ground();
        *shared.lock().unwrap_or_else(PoisonError::into_inner) = *s;
    }
}
