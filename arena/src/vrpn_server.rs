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
    connected_back: mpsc::Receiver<TcpStream>,
    connect_back: mpsc::Sender<TcpStream>,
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
        while let Ok(tcp) = self.connected_back.try_recv() {
            if let Ok(peer) = tcp.peer_addr() {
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
    fn connect_back_to(&self, addr: SocketAddr) {
        if self.clients.iter().any(|c| c.peer == addr) {
            return; // a repeated request while connected
        }
        let done = self.connect_back.clone();
        let spawned = std::thread::Builder::new()
            .name("vrpn-connect-back".to_owned())
            .spawn(
                move || match TcpStream::connect_timeout(&addr, CONNECT_TIMEOUT) {
                    Ok(tcp) => {
                        let _ = done.send(tcp);
                    }
                    Err(e) => tracing::info!("VRPN: cannot connect back to {addr}: {e}"),
                },
            );
        if let Err(e) = spawned {
            tracing::warn!("VRPN: cannot start a connect-back: {e}");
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
