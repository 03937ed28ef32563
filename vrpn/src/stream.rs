//! The byte stream from the peer, as both ends of a connection read it: its cookie first, then
//! framed messages. System messages that name the peer's ids are taken here (into
//! [`RemoteNames`]); what the caller gets is the cookie, the peer's UDP port, and the peer's
//! other messages with their ids already named.

use crate::cookie::{self, COOKIE_LEN, PeerCookie};
use crate::message::{Framer, Header};
use crate::names::RemoteNames;
use crate::session::SessionError;
use crate::system::{self, UdpDescription};

/// What the peer sent, beyond the descriptions of its ids.
#[derive(Debug)]
pub(crate) enum Incoming<'a> {
    /// Its cookie, accepted.
    Cookie(PeerCookie),
    /// It takes UDP there.
    Udp(UdpDescription),
    /// One of its messages, with the names of its sender and type when described.
    Message {
        header: Header,
        sender: Option<&'a str>,
        type_name: Option<&'a str>,
        body: &'a [u8],
    },
}

/// The peer's stream and the names it has given its ids.
#[derive(Debug, Default)]
pub(crate) struct Stream {
    cookie: Option<PeerCookie>,
    partial_cookie: Vec<u8>,
    framer: Framer,
    pub(crate) names: RemoteNames,
}

impl Stream {
    /// Takes bytes from the connection.
    pub(crate) fn push(&mut self, mut bytes: &[u8]) {
        if self.cookie.is_none() && self.partial_cookie.len() < COOKIE_LEN {
            let take = bytes.len().min(COOKIE_LEN - self.partial_cookie.len());
            self.partial_cookie.extend_from_slice(&bytes[..take]);
            bytes = &bytes[take..];
        }
        self.framer.push(bytes);
    }

    /// True once the peer's cookie was accepted.
    pub(crate) fn connected(&self) -> bool {
        self.cookie.is_some()
    }

    /// The next thing the peer sent, `None` when more bytes are needed.
    pub(crate) fn next(&mut self) -> Result<Option<Incoming<'_>>, SessionError> {
        if self.cookie.is_none() {
            let Ok(received) = <[u8; COOKIE_LEN]>::try_from(self.partial_cookie.as_slice()) else {
                return Ok(None);
            };
            let peer = cookie::check(&received)?;
            self.cookie = Some(peer);
            return Ok(Some(Incoming::Cookie(peer)));
        }
        loop {
            let Some((header, body)) = self.framer.next_framed()? else {
                return Ok(None);
            };
            match header.type_id {
                system::SENDER_DESCRIPTION => {
                    let name = system::description_name(self.framer.body(&body))?;
                    self.names.describe_sender(header.sender, &name)?;
                }
                system::TYPE_DESCRIPTION => {
                    let name = system::description_name(self.framer.body(&body))?;
                    self.names.describe_type(header.sender, &name)?;
                }
                system::UDP_DESCRIPTION => {
                    let udp = system::udp_description(header.sender, self.framer.body(&body))?;
                    return Ok(Some(Incoming::Udp(udp)));
                }
                id if id < 0 => {}
                id => {
                    return Ok(Some(Incoming::Message {
                        header,
                        sender: self.names.sender(header.sender),
                        type_name: self.names.type_name(id),
                        body: self.framer.body(&body),
                    }));
                }
            }
        }
    }
}
