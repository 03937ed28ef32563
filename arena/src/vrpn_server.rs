//! The arena's VRPN server, standing in for Vicon Tracker: one tracker published to every
//! connected client, in both of VRPN's modes on one port — a client that connects over TCP gets
//! the reports on its TCP stream; a client in the default mode asks at the UDP port ("lob"), the
//! server connects back to it, and once the client names its UDP port the reports go there by
//! UDP. Pings are answered. Everything is non-blocking and polled from the arena's loop; only
//! the connect-back, which may take a while to a far host, runs on its own short-lived thread.
//! A client that sends garbage, hangs up or reads too slowly is dropped.

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::sync::mpsc;
use std::time::Duration;

use vrpn::message::Timestamp;
use vrpn::publisher::ClientEvent;
use vrpn::{PosQuat, Publisher};

/// Unsent bytes a TCP client may fall behind by before it is dropped (about 5 s of reports).
const MAX_BACKLOG: usize = 256 * 1024;
/// How long a connect-back may take.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(2);
/// Clients served at once, connected or being connected back to: a flood of requests from
/// spoofed addresses starts no more threads than this.
const MAX_CLIENTS: usize = 16;

/// One client.
#[derive(Debug)]
struct Client {
    peer: SocketAddr,
    tcp: TcpStream,
    publisher: Publisher,
    /// Bytes for the TCP stream not yet written.
    backlog: Vec<u8>,
    /// Its cookie arrived: reports may flow.
    greeted: bool,
    /// Where its reports go by UDP (VRPN's default mode).
    udp: Option<SocketAddr>,
}

/// What the server counted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ServerCounts {
    /// Clients connected now.
    pub clients: usize,
    /// Connections accepted or made back since start.
    pub connections: u64,
    /// Clients dropped (garbage, hang-up, too slow).
    pub dropped: u64,
    /// Reports sent (to all clients).
    pub reports: u64,
}

/// The server.
#[derive(Debug)]
pub struct VrpnServer {
    tracker: String,
    listener: TcpListener,
    udp: UdpSocket,
    clients: Vec<Client>,
    connected_back: mpsc::Receiver<(SocketAddr, Option<TcpStream>)>,
    connect_back: mpsc::Sender<(SocketAddr, Option<TcpStream>)>,
    /// The clients being connected back to (one attempt each, however often they ask).
    pending: std::collections::HashSet<SocketAddr>,
    counts: ServerCounts,
    scratch: Vec<u8>,
}

impl VrpnServer {
    /// A server publishing `tracker` on `addr` (TCP and UDP, the same port).
    ///
    /// # Errors
    /// When either socket cannot be bound.
    pub fn bind(tracker: &str, addr: SocketAddr) -> std::io::Result<Self> {
        let listener = TcpListener::bind(addr)?;
        let udp = UdpSocket::bind(listener.local_addr()?)?;
        listener.set_nonblocking(true)?;
        udp.set_nonblocking(true)?;
        let (connect_back, connected_back) = mpsc::channel();
        Ok(Self {
            tracker: tracker.to_owned(),
            listener,
            udp,
            clients: Vec::new(),
            connected_back,
            connect_back,
            pending: std::collections::HashSet::new(),
            counts: ServerCounts::default(),
            scratch: Vec::with_capacity(4096),
        })
    }

    /// The bound address.
    ///
    /// # Errors
    /// As [`TcpListener::local_addr`].
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// The counts.
    #[must_use]
    pub fn counts(&self) -> ServerCounts {
        ServerCounts {
            clients: self.clients.len(),
            ..self.counts
        }
    }

    /// Accepts, connects back, reads what clients sent and answers it, writes backlogs.
    pub fn poll(&mut self, now: Timestamp) {
        while let Ok((tcp, peer)) = self.listener.accept() {
            self.admit(tcp, peer, now);
        }
        let mut datagram = [0u8; vrpn::lob::MAX_LOB_LEN + 1];
        while let Ok((n, from)) = self.udp.recv_from(&mut datagram) {
            match vrpn::lob::decode(&datagram[..n]) {
                Ok((host, port)) => self.connect_back_to(SocketAddr::from((host, port))),
                Err(e) => tracing::debug!("VRPN: a datagram from {from} is not a request: {e}"),
            }
        }
        while let Ok((addr, tcp)) = self.connected_back.try_recv() {
            self.pending.remove(&addr);
            if let Some(tcp) = tcp
                && let Ok(peer) = tcp.peer_addr()
            {
                self.admit(tcp, peer, now);
            }
        }
        let mut k = 0;
        while k < self.clients.len() {
            match self.service(k, now) {
                Ok(()) => k += 1,
                Err(why) => {
                    let gone = self.clients.swap_remove(k);
                    self.counts.dropped += 1;
                    tracing::info!("VRPN client {} dropped: {why}", gone.peer);
                }
            }
        }
    }

    fn admit(&mut self, tcp: TcpStream, peer: SocketAddr, now: Timestamp) {
        if self.clients.len() >= MAX_CLIENTS {
            tracing::warn!("VRPN: {MAX_CLIENTS} clients already; {peer} is refused");
            return;
        }
        if tcp.set_nonblocking(true).is_err() {
            return;
        }
        let _ = tcp.set_nodelay(true);
        let mut publisher = Publisher::new(&self.tracker);
        let backlog = publisher.greeting(now);
        self.counts.connections += 1;
        tracing::info!("VRPN client {peer} connected");
        self.clients.push(Client {
            peer,
            tcp,
            publisher,
            backlog,
            greeted: false,
            udp: None,
        });
    }

    /// VRPN's default mode: connect to the client that asked, off this thread.
    fn connect_back_to(&mut self, addr: SocketAddr) {
        if self.pending.contains(&addr) || self.clients.iter().any(|c| c.peer == addr) {
            return; // a repeated request while connecting or connected
        }
        if self.pending.len() + self.clients.len() >= MAX_CLIENTS {
            tracing::warn!("VRPN: {MAX_CLIENTS} clients already; the request of {addr} is ignored");
            return;
        }
        let done = self.connect_back.clone();
        let spawned = std::thread::Builder::new()
            .name("vrpn-connect-back".to_owned())
            .spawn(move || {
                let tcp = TcpStream::connect_timeout(&addr, CONNECT_TIMEOUT)
                    .inspect_err(|e| tracing::info!("VRPN: cannot connect back to {addr}: {e}"))
                    .ok();
                let _ = done.send((addr, tcp));
            });
        match spawned {
            Ok(_) => {
                self.pending.insert(addr);
            }
            Err(e) => tracing::warn!("VRPN: cannot start a connect-back: {e}"),
        }
    }

    /// Reads and answers one client, and writes its backlog.
    fn service(&mut self, k: usize, now: Timestamp) -> Result<(), String> {
        let client = &mut self.clients[k];
        let mut buf = [0u8; 4096];
        loop {
            match client.tcp.read(&mut buf) {
                Ok(0) => return Err("hung up".to_owned()),
                Ok(n) => client.publisher.push_stream(&buf[..n]),
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e.to_string()),
            }
        }
        while let Some(event) = client
            .publisher
            .next_event(now, &mut client.backlog)
            .map_err(|e| e.to_string())?
        {
            match event {
                ClientEvent::Connected => client.greeted = true,
                ClientEvent::Udp(udp) => {
                    let addr = format!("{}:{}", udp.host, udp.port);
                    client.udp = Some(
                        addr.parse()
                            .map_err(|_| format!("its UDP address {addr} is not IPv4:port"))?,
                    );
                }
                ClientEvent::Pinged => {}
            }
        }
        flush(client)
    }

    /// Sends one report of `pose` stamped `time` to every greeted client.
    pub fn publish(&mut self, time: Timestamp, pose: &PosQuat) {
        for client in self.clients.iter_mut().filter(|c| c.greeted) {
            if let Some(addr) = client.udp {
                self.scratch.clear();
                client.publisher.report(time, pose, &mut self.scratch);
                // A datagram the kernel will not take is lost, as UDP may lose it anyway.
                let _ = self.udp.send_to(&self.scratch, addr);
            } else {
                client.publisher.report(time, pose, &mut client.backlog);
            }
            self.counts.reports += 1;
        }
    }
}

/// Writes as much of the backlog as the socket takes; too much left is an error.
fn flush(client: &mut Client) -> Result<(), String> {
    while !client.backlog.is_empty() {
        match client.tcp.write(&client.backlog) {
            Ok(0) => return Err("the socket is closed".to_owned()),
            Ok(n) => {
                client.backlog.drain(..n);
            }
            Err(e) if e.kind() == ErrorKind::WouldBlock => break,
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(e.to_string()),
        }
    }
    if client.backlog.len() > MAX_BACKLOG {
        return Err(format!(
            "{} bytes behind: it does not read",
            client.backlog.len()
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::net::{Ipv4Addr, SocketAddr, TcpListener, UdpSocket};
    use std::time::{Duration, Instant};

    use super::{MAX_CLIENTS, VrpnServer};
    use vrpn::message::Timestamp;

    #[test]
    fn requests_to_be_connected_back_start_at_most_the_client_limit_and_one_each() {
        let mut server =
            VrpnServer::bind("Bee", SocketAddr::from((Ipv4Addr::LOCALHOST, 0))).expect("binds");
        let to = server.local_addr().expect("an address");
        let asker = UdpSocket::bind((Ipv4Addr::LOCALHOST, 0)).expect("binds");
        let listeners: Vec<TcpListener> = (0..MAX_CLIENTS + 8)
            .map(|_| TcpListener::bind((Ipv4Addr::LOCALHOST, 0)).expect("binds"))
            .collect();
        for listener in &listeners {
            let port = listener.local_addr().expect("an address").port();
            // Each asks three times, as a client does while it waits.
            for _ in 0..3 {
                let lob = vrpn::lob::encode(Ipv4Addr::LOCALHOST, port);
                asker.send_to(&lob, to).expect("sends");
            }
        }
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline && server.counts().connections < MAX_CLIENTS as u64 {
            server.poll(Timestamp::default());
            std::thread::sleep(Duration::from_millis(10));
        }
        for _ in 0..20 {
            server.poll(Timestamp::default());
            std::thread::sleep(Duration::from_millis(10));
        }
        let counts = server.counts();
        assert_eq!(counts.clients, MAX_CLIENTS, "{counts:?}");
        assert_eq!(
            counts.connections, MAX_CLIENTS as u64,
            "one connection each"
        );
    }
}
