//! One client connection's protocol state, sans-io: feed it what the TCP stream (and, in VRPN's
//! default mode, the UDP socket) delivered, and take the tracker's reports out, matched by name.
//!
//! The first 24 bytes of the stream are the server's cookie; then come framed messages. The
//! server's descriptions fill the connection's name table; a Pos_Quat report counts when its
//! sender is the tracker asked for. Reports whose type or sender has not been described yet
//! are skipped, as VRPN skips them. Anything malformed is an error: the caller drops the
//! connection and reconnects with a fresh session (the ids are per connection).

use crate::cookie::{self, CookieError, PeerCookie};
use crate::message::{self, FrameError, Header, Timestamp};
use crate::names::NamesError;
use crate::stream::{Incoming, Stream};
use crate::system::{self, DescriptionError, UdpDescription};
use crate::tracker::{self, PosQuat, TrackerError};

/// The client's own ids: it describes its one sender (the tracker's name) and the one type it
/// reads, as VRPN clients do.
const OWN_SENDER: i32 = 0;
const OWN_POS_QUAT: i32 = 0;

/// What a connection delivered.
#[derive(Debug, Clone, PartialEq)]
pub enum SessionEvent {
    /// The server's cookie was accepted.
    Connected(PeerCookie),
    /// The server takes UDP there (VRPN's default mode).
    ServerUdp(UdpDescription),
    /// A report of the tracker asked for.
    Report {
        /// The server's time stamp.
        time: Timestamp,
        /// The pose.
        pose: PosQuat,
    },
}

/// Why a connection must be dropped.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SessionError {
    /// The server's cookie.
    #[error("cookie: {0}")]
    Cookie(#[from] CookieError),
    /// The framing.
    #[error("framing: {0}")]
    Frame(#[from] FrameError),
    /// A system message's body.
    #[error("system message: {0}")]
    Description(#[from] DescriptionError),
    /// The name table.
    #[error("names: {0}")]
    Names(#[from] NamesError),
    /// A report of the tracker asked for.
    #[error("report: {0}")]
    Tracker(#[from] TrackerError),
}

/// A client connection's state.
#[derive(Debug)]
pub struct Session {
    tracker: String,
    stream: Stream,
}

impl Session {
    /// A fresh connection to the tracker named `tracker` (`Bee` of `Bee@host`).
    #[must_use]
    pub fn new(tracker: &str) -> Self {
        Self {
            tracker: tracker.to_owned(),
            stream: Stream::default(),
        }
    }

    /// What the client writes first: its cookie, then the descriptions of its sender and of
    /// the report type (`time` stamps them).
    #[must_use]
    pub fn greeting(&self, time: Timestamp) -> Vec<u8> {
        let mut out = cookie::encode().to_vec();
        message::write(
            &mut out,
            time,
            OWN_SENDER,
            system::SENDER_DESCRIPTION,
            0,
            &system::description_body(&self.tracker),
        );
        message::write(
            &mut out,
            time,
            OWN_POS_QUAT,
            system::TYPE_DESCRIPTION,
            1,
            &system::description_body(tracker::POS_QUAT),
        );
        out
    }

    /// The UDP description announcing that this client takes UDP on `host:port`.
    #[must_use]
    pub fn udp_description(time: Timestamp, host: std::net::Ipv4Addr, port: u16) -> Vec<u8> {
        let mut body = host.to_string().into_bytes();
        body.push(0);
        let mut out = Vec::new();
        message::write(
            &mut out,
            time,
            i32::from(port),
            system::UDP_DESCRIPTION,
            2,
            &body,
        );
        out
    }

    /// Takes bytes from the TCP stream.
    pub fn push_stream(&mut self, bytes: &[u8]) {
        self.stream.push(bytes);
    }

    /// How many of the server's ids are named so far (senders and types).
    #[must_use]
    pub fn connected_names(&self) -> usize {
        self.stream.names.len()
    }

    /// True once the server's cookie was accepted.
    #[must_use]
    pub fn connected(&self) -> bool {
        self.stream.connected()
    }

    /// The next event from the stream, `None` when it needs more bytes.
    ///
    /// # Errors
    /// Anything malformed: the connection must be dropped.
    pub fn next_event(&mut self) -> Result<Option<SessionEvent>, SessionError> {
        loop {
            let event = match self.stream.next()? {
                None => return Ok(None),
                Some(Incoming::Cookie(peer)) => SessionEvent::Connected(peer),
                Some(Incoming::Udp(udp)) => SessionEvent::ServerUdp(udp),
                Some(Incoming::Message {
                    header,
                    sender,
                    type_name,
                    body,
                }) => {
                    let Some(report) = report(&self.tracker, header, sender, type_name, body)?
                    else {
                        continue;
                    };
                    report
                }
            };
            return Ok(Some(event));
        }
    }

    /// The reports in one UDP datagram from the server (after the cookie, with the names the
    /// stream has described so far).
    ///
    /// # Errors
    /// A malformed datagram or report: the connection must be dropped.
    pub fn datagram(&mut self, datagram: &[u8]) -> Result<Vec<SessionEvent>, SessionError> {
        let names = &self.stream.names;
        let mut events = Vec::new();
        for m in message::split_datagram(datagram)? {
            let (sender, type_name) = (
                names.sender(m.header.sender),
                names.type_name(m.header.type_id),
            );
            if let Some(event) = report(&self.tracker, m.header, sender, type_name, m.body)? {
                events.push(event);
            }
        }
        Ok(events)
    }
}

/// The report in a message, when it is a Pos_Quat of `tracker`.
fn report(
    tracker: &str,
    header: Header,
    sender: Option<&str>,
    type_name: Option<&str>,
    body: &[u8],
) -> Result<Option<SessionEvent>, SessionError> {
    if header.type_id < 0 || type_name != Some(tracker::POS_QUAT) || sender != Some(tracker) {
        return Ok(None);
    }
    Ok(Some(SessionEvent::Report {
        time: header.time,
        pose: PosQuat::decode(body)?,
    }))
}
