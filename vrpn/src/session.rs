//! One client connection's protocol state, sans-io: feed it what the TCP stream (and, in VRPN's
//! default mode, the UDP socket) delivered, and take the tracker's reports out, matched by name.
//!
//! The first 24 bytes of the stream are the server's cookie; then come framed messages. The
//! server's descriptions fill the connection's name table; a Pos_Quat report counts when its
//! sender is the tracker asked for. Reports whose type or sender has not been described yet
//! are skipped, as VRPN skips them. Anything malformed is an error: the caller drops the
//! connection and reconnects with a fresh session (the ids are per connection).

use crate::cookie::{self, COOKIE_LEN, CookieError, PeerCookie};
use crate::message::{self, FrameError, Framer, Message, Timestamp};
use crate::names::{NamesError, RemoteNames};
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
    cookie: Option<PeerCookie>,
    /// The cookie's bytes while they arrive.
    partial_cookie: Vec<u8>,
    framer: Framer,
    names: RemoteNames,
}

impl Session {
    /// A fresh connection to the tracker named `tracker` (`Bee` of `Bee@host`).
    #[must_use]
    pub fn new(tracker: &str) -> Self {
        Self {
            tracker: tracker.to_owned(),
            cookie: None,
            partial_cookie: Vec::with_capacity(COOKIE_LEN),
            framer: Framer::new(),
            names: RemoteNames::default(),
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
    pub fn push_stream(&mut self, mut bytes: &[u8]) {
        if self.cookie.is_none() && self.partial_cookie.len() < COOKIE_LEN {
            let take = bytes.len().min(COOKIE_LEN - self.partial_cookie.len());
            self.partial_cookie.extend_from_slice(&bytes[..take]);
            bytes = &bytes[take..];
        }
        self.framer.push(bytes);
    }

    /// The next event from the stream, `None` when it needs more bytes.
    ///
    /// # Errors
    /// Anything malformed: the connection must be dropped.
    pub fn next_event(&mut self) -> Result<Option<SessionEvent>, SessionError> {
        if self.cookie.is_none() {
            let Ok(received) = <[u8; COOKIE_LEN]>::try_from(self.partial_cookie.as_slice()) else {
                return Ok(None);
            };
            let peer = cookie::check(&received)?;
            self.cookie = Some(peer);
            return Ok(Some(SessionEvent::Connected(peer)));
        }
        while let Some(message) = self.framer.next_message()? {
            if let Some(event) = handle(&self.tracker, &mut self.names, &message)? {
                return Ok(Some(event));
            }
        }
        Ok(None)
    }

    /// The reports in one UDP datagram from the server (after the cookie, with the names the
    /// stream has described so far).
    ///
    /// # Errors
    /// A malformed datagram or report: the connection must be dropped.
    pub fn datagram(&mut self, datagram: &[u8]) -> Result<Vec<SessionEvent>, SessionError> {
        let mut events = Vec::new();
        for message in message::split_datagram(datagram)? {
            if let Some(event) = handle(&self.tracker, &mut self.names, &message)? {
                events.push(event);
            }
        }
        Ok(events)
    }
}

fn handle(
    tracker: &str,
    names: &mut RemoteNames,
    message: &Message<'_>,
) -> Result<Option<SessionEvent>, SessionError> {
    let header = message.header;
    match header.type_id {
        system::SENDER_DESCRIPTION => {
            names.describe_sender(header.sender, system::description_name(message.body)?)?;
        }
        system::TYPE_DESCRIPTION => {
            names.describe_type(header.sender, system::description_name(message.body)?)?;
        }
        system::UDP_DESCRIPTION => {
            let udp = system::udp_description(header.sender, message.body)?;
            return Ok(Some(SessionEvent::ServerUdp(udp)));
        }
        id if id < 0 => {}
        id => {
            let is_report = names.type_name(id) == Some(tracker::POS_QUAT)
                && names.sender(header.sender) == Some(tracker);
            if is_report {
                return Ok(Some(SessionEvent::Report {
                    time: header.time,
                    pose: PosQuat::decode(message.body)?,
                }));
            }
        }
    }
    Ok(None)
}
