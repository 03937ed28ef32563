//! The station's VRPN client: connects to the motion-capture server (`Bee@host:3883` in VRPN's
//! default mode, `Bee@tcp://host:3883` TCP only), reads the tracker's reports, maps them into
//! 𝒩 ([`FrameConvention`]), passes them through the plausibility gate ([`MocapGate`]) and
//! hands each accepted pose to the flight loop through a bounded lock-free queue, stamped with
//! its receive time and the sender's time. A server that goes away, refuses, or sends garbage
//! ends the connection, never the station: the client reconnects with a growing back-off and a
//! fresh session (VRPN's ids are per connection) and a fresh gate.

use std::net::{Ipv4Addr, SocketAddr};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use controller::math::{Quat, Vec3};
use controller::mocap::convention::FrameConvention;
use controller::mocap::gate::{GateCounts, GateLimits, MocapGate, ReportedPose};
use crossbeam_queue::ArrayQueue;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::watch;
use vrpn::message::Timestamp;
use vrpn::{Address, Session, SessionEvent, Transport};

use crate::lock::lock;
use crate::recording::RecorderLink;
use crate::wall_clock::unix_ns;

/// How often a client in VRPN's default mode repeats its connection request (VRPN: 2 s).
const LOB_REPEAT: Duration = Duration::from_secs(2);

/// One accepted pose, for the flight loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReceivedPose {
    /// When the station received it.
    pub received: Instant,
    /// The sender's time stamp, s (its clock).
    pub sender_time_s: f64,
    /// Receipt minus the sender's time stamp, s, on the two wall clocks: the capture-to-receipt
    /// delay when they are synchronised (the arena's are: one machine), nonsense otherwise.
    pub transit_s: f64,
    /// Position in 𝒩, m.
    pub position_m: Vec3,
    /// Attitude `q_NB`.
    pub attitude: Quat,
}

/// The link's health, for status, telemetry and the dashboard.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinkHealth {
    /// A connection is up and its cookie was accepted.
    pub connected: bool,
    /// Connections lost or refused since start (each followed by a reconnect).
    pub reconnects: u64,
    /// The gate's counts (accepted and refused by reason), over all connections.
    pub gate: GateCounts,
    /// Receive time minus the sender's time of the newest report, s (meaningful when the two
    /// clocks are synchronised).
    pub latency_s: Option<f64>,
    /// When the newest accepted pose arrived.
    pub newest: Option<Instant>,
    /// Accepted poses dropped because the loop had not taken the queue's oldest yet.
    pub queue_drops: u64,
    /// Datagrams from another host than the server's, dropped unread.
    pub foreign_datagrams: u64,
    /// Reports of the tracker's other sensors, ignored.
    pub other_sensor_reports: u64,
    /// Accepted poses per second.
    pub rate: super::links::RateMeter,
}

/// What the client needs.
#[derive(Debug, Clone)]
pub struct VrpnClientConfig {
    /// The tracker and its server.
    pub address: Address,
    /// The tracker's sensor that is the vehicle: reports of its other sensors are ignored.
    pub sensor: i32,
    /// The mocap system's frame convention.
    pub convention: FrameConvention,
    /// The plausibility gate's limits.
    pub gate: GateLimits,
    /// First wait before reconnecting; doubles up to `backoff_max`.
    pub backoff_min: Duration,
    /// Longest wait before reconnecting.
    pub backoff_max: Duration,
}

/// Runs the client until `stop` turns true: connect, read, reconnect. Every report, accepted
/// or refused, also goes to `recorder` when there is one.
pub async fn run(
    config: VrpnClientConfig,
    out: Arc<ArrayQueue<ReceivedPose>>,
    health: Arc<Mutex<LinkHealth>>,
    recorder: Option<Arc<RecorderLink>>,
    mut stop: watch::Receiver<bool>,
) {
    // One gate for every connection: its counts are the link's; a reconnect forgets only the
    // last frame.
    let mut gate = MocapGate::new(config.gate);
    let mut backoff = config.backoff_min;
    loop {
        gate.restart();
        let mut link = Link {
            config: &config,
            gate: &mut gate,
            out: &out,
            health: &health,
            recorder: recorder.as_deref(),
            delivered: false,
        };
        let result = tokio::select! {
            r = link.serve() => r,
            _ = stop.wait_for(|s| *s) => return,
        };
        let delivered = link.delivered;
        {
            let mut h = lock(&health);
            h.connected = false;
            h.reconnects += 1;
        }
        // A connection that delivered frames was healthy, however it ended (a server that
        // crashes resets it): the back-off starts afresh. One that delivered nothing doubles it.
        backoff = if delivered {
            config.backoff_min
        } else {
            (backoff * 2).min(config.backoff_max)
        };
        if let Err(e) = result {
            tracing::warn!(
                "motion capture {}: {e}; reconnecting in {backoff:?}",
                config.address
            );
        }
        tokio::select! {
            () = tokio::time::sleep(backoff) => {}
            _ = stop.wait_for(|s| *s) => return,
        }
    }
}

fn now_stamp() -> Timestamp {
    Timestamp::from_unix_ns(unix_ns())
}

/// Silence after which the kernel probes a VRPN connection, and between probes.
const KEEPALIVE_IDLE: Duration = Duration::from_secs(1);
/// Unanswered probes after which the connection is dead.
const KEEPALIVE_PROBES: u32 = 3;

/// Turns TCP keep-alive on: a server that loses power or its network never closes the
/// connection, and a quiet tracker (no body in view) sends nothing, so only probes tell a
/// dead server from a quiet one. The client then reconnects about four seconds after the
/// server went away, instead of waiting on a dead connection for ever (VRPN itself pings only
/// until the first pong).
///
/// # Errors
/// When the socket refuses the options.
fn keep_alive(tcp: &TcpStream) -> std::io::Result<()> {
    let probes = socket2::TcpKeepalive::new()
        .with_time(KEEPALIVE_IDLE)
        .with_interval(KEEPALIVE_IDLE)
        .with_retries(KEEPALIVE_PROBES);
    socket2::SockRef::from(tcp).set_tcp_keepalive(&probes)
}

/// One connection's work.
struct Link<'a> {
    config: &'a VrpnClientConfig,
    gate: &'a mut MocapGate,
    out: &'a ArrayQueue<ReceivedPose>,
    health: &'a Mutex<LinkHealth>,
    recorder: Option<&'a RecorderLink>,
    /// The connection delivered an accepted frame.
    delivered: bool,
}

impl Link<'_> {
    /// Connects and reads until the connection ends (`delivered` says whether it delivered
    /// frames).
    async fn serve(&mut self) -> Result<(), String> {
        let a = &self.config.address;
        let mut session = Session::new(&a.tracker);
        let (mut tcp, udp) = match a.transport {
            Transport::Tcp => {
                let tcp = TcpStream::connect((a.host.as_str(), a.port))
                    .await
                    .map_err(|e| format!("connecting: {e}"))?;
                (tcp, None)
            }
            Transport::Udp => {
                let (tcp, udp) = lob(a).await?;
                (tcp, Some(udp))
            }
        };
        let _ = tcp.set_nodelay(true);
        if let Err(e) = keep_alive(&tcp) {
            tracing::warn!("VRPN connection without keep-alive: {e}");
        }
        let mut hello = session.greeting(now_stamp());
        if let Some(udp) = &udp {
            let local = udp.local_addr().map_err(|e| e.to_string())?;
            let host = match tcp.local_addr().map_err(|e| e.to_string())? {
                SocketAddr::V4(v4) => *v4.ip(),
                SocketAddr::V6(_) => Ipv4Addr::LOCALHOST,
            };
            hello.extend_from_slice(&Session::udp_description(now_stamp(), host, local.port()));
        }
        tcp.write_all(&hello)
            .await
            .map_err(|e| format!("writing: {e}"))?;
        // Poses by UDP are taken from the server's host only: anyone on the network can send a
        // datagram to the port, and a forged pose would fly the vehicle.
        let server_ip = tcp
            .peer_addr()
            .map_err(|e| format!("the server's address: {e}"))?
            .ip();
        let mut stream_buf = vec![0u8; 16 * 1024];
        let mut datagram = vec![0u8; 2048];
        loop {
            let events = tokio::select! {
                n = tcp.read(&mut stream_buf) => {
                    let n = n.map_err(|e| format!("reading: {e}"))?;
                    if n == 0 {
                        return Ok(());
                    }
                    session.push_stream(&stream_buf[..n]);
                    let mut events = Vec::new();
                    while let Some(e) = session.next_event().map_err(|e| e.to_string())? {
                        events.push(e);
                    }
                    events
                }
                n = recv(udp.as_ref(), &mut datagram) => {
                    let (n, from) = n.map_err(|e| format!("reading UDP: {e}"))?;
                    if !same_host(from.ip(), server_ip) {
                        lock(self.health).foreign_datagrams += 1;
                        continue;
                    }
                    session.datagram(&datagram[..n]).map_err(|e| e.to_string())?
                }
            };
            for event in events {
                match event {
                    SessionEvent::Connected(_) => lock(self.health).connected = true,
                    SessionEvent::ServerUdp(_) => {}
                    SessionEvent::Report { pose, .. } if pose.sensor != self.config.sensor => {
                        self.other_sensor(pose.sensor);
                    }
                    SessionEvent::Report { time, pose } => {
                        self.delivered |= self.take(time, &pose);
                    }
                }
            }
        }
    }

    /// A report of another sensor of the tracker than the vehicle's: counted, and said once.
    fn other_sensor(&mut self, sensor: i32) {
        let mut health = lock(self.health);
        if health.other_sensor_reports == 0 {
            tracing::info!(
                "tracker {} also reports sensor {sensor}: only sensor {} is the vehicle \
                 (arena.mocap_sensor); the others are ignored",
                self.config.address.tracker,
                self.config.sensor
            );
        }
        health.other_sensor_reports += 1;
    }

    /// Maps, gates and queues one report; true when it was accepted.
    fn take(&mut self, time: Timestamp, pose: &vrpn::PosQuat) -> bool {
        let received = Instant::now();
        let [px, py, pz] = pose.position;
        let [qx, qy, qz, qw] = pose.quaternion_xyzw;
        let raw = nalgebra::Quaternion::new(qw, qx, qy, qz);
        // The convention works on unit quaternions; the gate judges the norm as reported.
        let (position_m, mapped) = self
            .config
            .convention
            .apply(&Vec3::new(px, py, pz), &Quat::new_unchecked(raw));
        let reported = ReportedPose {
            capture_time_s: time.as_seconds(),
            position_m,
            attitude_wxyz: [mapped.w, mapped.i, mapped.j, mapped.k],
        };
        let accepted = self.gate.check(&reported);
        let transit_s = now_stamp().as_seconds() - time.as_seconds();
        if let Some(recorder) = self.recorder {
            recorder.offer_mocap(recorder::MocapReport {
                received_unix_ns: unix_ns(),
                sender_unix_ns: time.as_unix_ns(),
                tracker: self.config.address.tracker.clone(),
                reported_position: pose.position,
                reported_quaternion_xyzw: pose.quaternion_xyzw,
                position_m: [position_m.x, position_m.y, position_m.z],
                attitude_wxyz: reported.attitude_wxyz,
                verdict: match &accepted {
                    Ok(_) => "accepted".to_owned(),
                    Err(r) => verdict(*r).to_owned(),
                },
            });
        }
        let mut h = lock(self.health);
        h.gate = self.gate.counts();
        h.latency_s = Some(transit_s);
        let Ok(attitude) = accepted else {
            return false;
        };
        h.newest = Some(received);
        h.rate.count(received);
        let dropped = self
            .out
            .force_push(ReceivedPose {
                received,
                sender_time_s: time.as_seconds(),
                transit_s,
                position_m,
                attitude,
            })
            .is_some();
        if dropped {
            h.queue_drops += 1;
        }
        true
    }
}

/// The gate's reason, as the recording names it.
fn verdict(r: controller::mocap::gate::Rejection) -> &'static str {
    use controller::mocap::gate::Rejection;
    match r {
        Rejection::NonFinite => "non_finite",
        Rejection::QuaternionNorm => "quaternion_norm",
        Rejection::Duplicate => "duplicate",
        Rejection::OutOfOrder => "out_of_order",
        Rejection::PositionJump => "position_jump",
        Rejection::AttitudeJump => "attitude_jump",
    }
}

/// Waits for a datagram and its sender, or for ever without a UDP socket.
async fn recv(udp: Option<&UdpSocket>, buf: &mut [u8]) -> std::io::Result<(usize, SocketAddr)> {
    match udp {
        Some(socket) => socket.recv_from(buf).await,
        None => std::future::pending().await,
    }
}

/// Whether two addresses name the same host (an IPv4 address and its IPv6-mapped form too).
fn same_host(a: std::net::IpAddr, b: std::net::IpAddr) -> bool {
    a.to_canonical() == b.to_canonical()
}

/// VRPN's default mode: listen on a TCP port, ask the server over UDP to connect to it (again
/// every 2 s), and take the connection; the UDP socket for the reports is bound on the way.
async fn lob(a: &Address) -> Result<(TcpStream, UdpSocket), String> {
    let request = UdpSocket::bind((Ipv4Addr::UNSPECIFIED, 0))
        .await
        .map_err(|e| format!("binding UDP: {e}"))?;
    request
        .connect((a.host.as_str(), a.port))
        .await
        .map_err(|e| format!("resolving {}: {e}", a.host))?;
    let SocketAddr::V4(local) = request.local_addr().map_err(|e| e.to_string())? else {
        return Err("VRPN needs IPv4".to_owned());
    };
    let listener = TcpListener::bind((*local.ip(), 0))
        .await
        .map_err(|e| format!("listening: {e}"))?;
    let port = listener.local_addr().map_err(|e| e.to_string())?.port();
    let datagram = vrpn::lob::encode(*local.ip(), port);
    let reports = UdpSocket::bind((*local.ip(), 0))
        .await
        .map_err(|e| format!("binding UDP: {e}"))?;
    loop {
        request
            .send(&datagram)
            .await
            .map_err(|e| format!("asking for a connection: {e}"))?;
        if let Ok(accepted) = tokio::time::timeout(LOB_REPEAT, listener.accept()).await {
            let (tcp, _) = accepted.map_err(|e| format!("accepting: {e}"))?;
            return Ok((tcp, reports));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{KEEPALIVE_IDLE, KEEPALIVE_PROBES, TcpListener, TcpStream, keep_alive};

    #[tokio::test]
    async fn a_vrpn_connection_is_probed_after_a_second_of_silence_and_dead_after_three_misses() {
        let listener = TcpListener::bind("127.0.0.1:0").await.expect("binds");
        let tcp = TcpStream::connect(listener.local_addr().expect("an address"))
            .await
            .expect("connects");
        let s = socket2::SockRef::from(&tcp);
        assert!(!s.keepalive().expect("reads"), "off until asked");
        keep_alive(&tcp).expect("sets");
        assert!(s.keepalive().expect("reads"));
        assert_eq!(s.tcp_keepalive_time().expect("reads"), KEEPALIVE_IDLE);
        assert_eq!(s.tcp_keepalive_interval().expect("reads"), KEEPALIVE_IDLE);
        assert_eq!(s.tcp_keepalive_retries().expect("reads"), KEEPALIVE_PROBES);
    }
}
