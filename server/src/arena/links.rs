//! The arena links' health, as the status document and the events show it: the VRPN client's
//! [`LinkHealth`], the drive packets sent ([`DriveCounters`], counted by the vehicle on the
//! loop's thread without locking), and the drive side's acknowledgements, read off the loop by
//! [`read_acks`] from the vehicle's own socket.

use std::sync::atomic::{AtomicBool, AtomicU16, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use protocol::drive::{DriveAck, faults};
use protocol::links::{
    DriveAckStatus, DriveFault, DriveLinkStatus, LatencySummary, Links, MocapLinkStatus,
    MocapRejections,
};
use tokio::sync::watch;

use super::vrpn_client::LinkHealth;
use crate::lock::lock;

/// Accepted frames per second, measured over windows of a second.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RateMeter {
    window_start: Option<Instant>,
    count: u64,
    hz: f64,
}

impl RateMeter {
    /// Counts one event at `now`.
    pub fn count(&mut self, now: Instant) {
        let start = *self.window_start.get_or_insert(now);
        self.count += 1;
        let elapsed = now.duration_since(start).as_secs_f64();
        if elapsed >= 1.0 {
            #[expect(clippy::cast_precision_loss, reason = "counts per second")]
            let hz = (self.count - 1) as f64 / elapsed;
            self.hz = hz;
            self.window_start = Some(now);
            self.count = 1;
        }
    }

    /// The rate over the last full window, events/s (0 before the first window closed).
    #[must_use]
    pub fn hz(&self) -> f64 {
        self.hz
    }
}

/// Drive packets handed to the socket, those it would not take, and how long after its pose
/// each armed packet left.
#[derive(Debug, Default)]
pub struct DriveCounters {
    /// Packets sent.
    pub sent: AtomicU64,
    /// Packets the socket would not take.
    pub send_failures: AtomicU64,
    /// The socket refused the newest packet.
    pub last_send_failed: AtomicBool,
    /// The fault bits of the drive side's newest acknowledgement (0 before the first).
    pub faults: AtomicU16,
    /// Pose receipt → drive packet sent.
    pub pose_to_drive: LatencyHistogram,
}

impl DriveCounters {
    /// The link is up as far as the station can tell without waiting: the socket took the
    /// newest packet and the drive side's newest acknowledgement reports no fault. (The drive
    /// protocol sends nothing while disarmed, so before arming an absent drive side is not
    /// yet visible; after arming it shows as send failures, which refuse the take-off.)
    #[must_use]
    pub fn link_up(&self) -> bool {
        !self.last_send_failed.load(Ordering::Relaxed) && self.faults.load(Ordering::Relaxed) == 0
    }
}

/// Width of a [`LatencyHistogram`] bin, ns.
const BIN_NS: u64 = 10_000;
/// Bins of a [`LatencyHistogram`] (10 µs to 20 ms); the last one holds everything slower.
const BINS: usize = 2000;

/// Latencies in 10-µs bins up to 20 ms, written with relaxed atomics (no lock, no
/// allocation), read for the status.
#[derive(Debug)]
pub struct LatencyHistogram {
    bins: Box<[AtomicU64]>,
    max_ns: AtomicU64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self {
            bins: (0..BINS).map(|_| AtomicU64::new(0)).collect(),
            max_ns: AtomicU64::new(0),
        }
    }
}

impl LatencyHistogram {
    /// Counts one latency.
    pub fn record(&self, latency: Duration) {
        let ns = u64::try_from(latency.as_nanos()).unwrap_or(u64::MAX);
        let bin = usize::try_from(ns / BIN_NS).map_or(BINS - 1, |b| b.min(BINS - 1));
        self.bins[bin].fetch_add(1, Ordering::Relaxed);
        self.max_ns.fetch_max(ns, Ordering::Relaxed);
    }

    /// Count, median, 99th percentile and maximum; `None` before the first.
    #[must_use]
    pub fn summary(&self) -> Option<LatencySummary> {
        let counts: Vec<u64> = self
            .bins
            .iter()
            .map(|b| b.load(Ordering::Relaxed))
            .collect();
        let samples: u64 = counts.iter().sum();
        if samples == 0 {
            return None;
        }
        let upper_edge_us = |q: f64| {
            #[expect(
                clippy::cast_possible_truncation,
                clippy::cast_sign_loss,
                reason = "a rank"
            )]
            let rank = ((q * samples as f64).ceil() as u64).max(1);
            let mut seen = 0;
            let bin = counts
                .iter()
                .position(|&c| {
                    seen += c;
                    seen >= rank
                })
                .unwrap_or(BINS - 1);
            (bin as f64 + 1.0) * BIN_NS as f64 * 1e-3
        };
        Some(LatencySummary {
            samples,
            p50_us: upper_edge_us(0.5),
            p99_us: upper_edge_us(0.99),
            max_us: self.max_ns.load(Ordering::Relaxed) as f64 * 1e-3,
        })
    }
}

/// The drive side's acknowledgements.
#[derive(Debug, Clone, Copy, Default)]
pub struct AckHealth {
    /// Valid acknowledgements.
    pub acks: u64,
    /// Datagrams that were not.
    pub bad: u64,
    /// The newest, and when it arrived.
    pub newest: Option<(Instant, DriveAck)>,
}

/// Everything the station shows about a real vehicle's links.
#[derive(Debug, Clone)]
pub struct ArenaLinks {
    /// The tracker's address, as configured.
    pub mocap_address: String,
    /// The VRPN client's health.
    pub mocap: Arc<Mutex<LinkHealth>>,
    /// The drive link's address.
    pub drive_address: String,
    /// The vehicle's send counts.
    pub drive: Arc<DriveCounters>,
    /// The acknowledgements.
    pub acks: Arc<Mutex<AckHealth>>,
}

/// Whether each link is up, for the events.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkStates {
    /// The VRPN connection is up.
    pub mocap_connected: bool,
    /// The drive side's newest fault bits.
    pub drive_faults: u16,
}

/// After this long without a frame the measured rate is stale: the link shows 0 Hz.
const RATE_STALE: Duration = Duration::from_secs(1);

impl ArenaLinks {
    /// The links as the status document shows them.
    #[must_use]
    pub fn status(&self) -> Links {
        let now = Instant::now();
        let m = *lock(&self.mocap);
        let acks = *lock(&self.acks);
        let newest_age = m.newest.map(|t| now.duration_since(t));
        let g = m.gate;
        Links {
            mocap: MocapLinkStatus {
                address: self.mocap_address.clone(),
                connected: m.connected,
                frame_rate_hz: match newest_age {
                    Some(age) if age < RATE_STALE => m.rate.hz(),
                    _ => 0.0,
                },
                newest_age_s: newest_age.map(|a| a.as_secs_f64()),
                latency_s: m.latency_s,
                accepted: g.accepted,
                rejected: MocapRejections::from(&g),
                reconnects: m.reconnects,
                queue_drops: m.queue_drops,
                foreign_datagrams: m.foreign_datagrams,
            },
            drive: DriveLinkStatus {
                address: self.drive_address.clone(),
                packets_sent: self.drive.sent.load(Ordering::Relaxed),
                send_failures: self.drive.send_failures.load(Ordering::Relaxed),
                acks: acks.acks,
                bad_acks: acks.bad,
                ack: acks.newest.map(|(at, ack)| DriveAckStatus {
                    age_s: now.duration_since(at).as_secs_f64(),
                    sequence: ack.sequence,
                    supply_v: ack.supply_v,
                    timeouts: ack.timeouts,
                    faults: DriveFault::from_bits(ack.faults),
                }),
                pose_to_drive: self.drive.pose_to_drive.summary(),
            },
        }
    }

    /// Whether each link is up now.
    #[must_use]
    pub fn states(&self) -> LinkStates {
        LinkStates {
            mocap_connected: lock(&self.mocap).connected,
            drive_faults: lock(&self.acks).newest.map_or(0, |(_, a)| a.faults),
        }
    }
}

/// One sentence for a change of the drive side's faults.
#[must_use]
pub fn drive_fault_sentence(faults_now: u16, timeouts: u32) -> String {
    if faults_now == 0 {
        return "the drive side reports no fault".to_owned();
    }
    let mut parts = Vec::new();
    if faults_now & faults::TIMED_OUT != 0 {
        parts.push(format!(
            "its outputs are zeroed for want of packets ({timeouts} timeouts since power-up)"
        ));
    }
    if faults_now & faults::AMPLIFIER != 0 {
        parts.push("an amplifier fault".to_owned());
    }
    if faults_now & faults::UNDERVOLTAGE != 0 {
        parts.push("its supply is low".to_owned());
    }
    format!("the drive side reports {}", parts.join(", "))
}

/// Reads the drive side's acknowledgements from `socket` (the vehicle's own, connected to
/// the drive address) until `stop`. Errors (the drive side's port closed, say) are counted as
/// nothing and read past.
pub async fn read_acks(
    socket: tokio::net::UdpSocket,
    acks: Arc<Mutex<AckHealth>>,
    drive: Arc<DriveCounters>,
    mut stop: watch::Receiver<bool>,
) {
    let mut buf = [0u8; 128];
    loop {
        let received = tokio::select! {
            r = socket.recv(&mut buf) => r,
            _ = stop.wait_for(|s| *s) => return,
        };
        match received {
            Ok(n) => {
                let mut a = lock(&acks);
                match DriveAck::decode(&buf[..n]) {
                    Ok(ack) => {
                        drive.faults.store(ack.faults, Ordering::Relaxed);
                        a.acks += 1;
                        a.newest = Some((Instant::now(), ack));
                    }
                    Err(_) => a.bad += 1,
                }
            }
            // ICMP "port unreachable" while nobody listens: wait a little, read on.
            Err(_) => tokio::time::sleep(Duration::from_millis(50)).await,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rate_meter_counts_events_per_second_over_whole_windows() {
        let t0 = Instant::now();
        let mut m = RateMeter::default();
        for k in 0..=500 {
            m.count(t0 + Duration::from_millis(2 * k));
        }
        assert!((m.hz() - 500.0).abs() < 1e-9, "{}", m.hz());
        // Half the rate in the next second.
        for k in 1..=250 {
            m.count(t0 + Duration::from_secs(1) + Duration::from_millis(4 * k));
        }
        assert!((m.hz() - 250.0).abs() < 1e-9, "{}", m.hz());
    }

    #[test]
    fn the_histogram_gives_the_bins_upper_edges_for_median_and_p99_and_the_true_maximum() {
        let h = LatencyHistogram::default();
        assert_eq!(h.summary(), None);
        // 98 at 25 µs, one at 105 µs, one at 1 s (beyond the last bin).
        for _ in 0..98 {
            h.record(Duration::from_micros(25));
        }
        h.record(Duration::from_micros(105));
        h.record(Duration::from_secs(1));
        let s = h.summary().expect("samples");
        assert_eq!(s.samples, 100);
        assert!((s.p50_us - 30.0).abs() < 1e-9, "{s:?}");
        assert!((s.p99_us - 110.0).abs() < 1e-9, "{s:?}");
        assert!((s.max_us - 1e6).abs() < 1e-6, "{s:?}");
    }

    #[test]
    fn a_fault_sentence_names_every_fault() {
        let s = drive_fault_sentence(faults::TIMED_OUT | faults::UNDERVOLTAGE, 3);
        assert!(s.contains("zeroed") && s.contains("3 timeouts") && s.contains("supply"));
        assert_eq!(
            drive_fault_sentence(0, 3),
            "the drive side reports no fault"
        );
    }
}
