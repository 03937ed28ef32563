//! One connection of a server publishing one tracker (`beeline-arena` stands in for Vicon
//! Tracker with it): the greeting, the reports, and the answers to what the client sends —
//! its descriptions, its UDP port, its pings (`vrpn_BaseClass::handle_ping`: a client pings once
//! a second until a pong comes, and warns without one).

use crate::cookie;
use crate::message::{self, Timestamp};
use crate::session::SessionError;
use crate::stream::{Incoming, Stream};
use crate::system::{self, UdpDescription};
use crate::tracker::{self, PosQuat};

/// The type name of a client's ping.
pub const PING: &str = "vrpn_Base ping_message";
/// The type name of a server's answer.
pub const PONG: &str = "vrpn_Base pong_message";

/// This server's ids.
const SENDER: i32 = 0;
const POS_QUAT_TYPE: i32 = 0;
const PONG_TYPE: i32 = 1;

/// What a client sent that the server acts on.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ClientEvent {
    /// Its cookie was accepted.
    Connected,
    /// It takes UDP there: reports may go to it by UDP.
    Udp(UdpDescription),
    /// It pinged; a pong was queued.
    Pinged,
}

/// A server connection publishing one tracker.
#[derive(Debug)]
pub struct Publisher {
    tracker: String,
    stream: Stream,
    sequence: u32,
}

impl Publisher {
    /// A connection publishing the tracker `tracker` (its reports' sender name).
    #[must_use]
    pub fn new(tracker: &str) -> Self {
        Self {
            tracker: tracker.to_owned(),
            stream: Stream::default(),
            sequence: 0,
        }
    }

    fn next_sequence(&mut self) -> u32 {
        self.sequence = self.sequence.wrapping_add(1);
        self.sequence
    }

    /// What the server writes first: its cookie, then the descriptions of its sender and of
    /// the report and pong types.
    #[must_use]
    pub fn greeting(&mut self, time: Timestamp) -> Vec<u8> {
        let mut out = cookie::encode().to_vec();
        let descriptions = [
            (SENDER, system::SENDER_DESCRIPTION, self.tracker.clone()),
            (
                POS_QUAT_TYPE,
                system::TYPE_DESCRIPTION,
                tracker::POS_QUAT.to_owned(),
            ),
            (PONG_TYPE, system::TYPE_DESCRIPTION, PONG.to_owned()),
        ];
        for (id, kind, name) in descriptions {
            let sequence = self.next_sequence();
            message::write(
                &mut out,
                time,
                id,
                kind,
                sequence,
                &system::description_body(&name),
            );
        }
        out
    }

    /// Appends one report (88 bytes) to `out`: for the TCP stream, or for a UDP datagram.
    pub fn report(&mut self, time: Timestamp, pose: &PosQuat, out: &mut Vec<u8>) {
        let sequence = self.next_sequence();
        message::write(out, time, SENDER, POS_QUAT_TYPE, sequence, &pose.encode());
    }

    /// Takes bytes the client sent.
    pub fn push_stream(&mut self, bytes: &[u8]) {
        self.stream.push(bytes);
    }

    /// The next thing the client sent that matters, `None` when more bytes are needed; a ping
    /// queues its pong on `out`.
    ///
    /// # Errors
    /// Anything malformed: the connection must be dropped.
    pub fn next_event(
        &mut self,
        time: Timestamp,
        out: &mut Vec<u8>,
    ) -> Result<Option<ClientEvent>, SessionError> {
        loop {
            let pinged = match self.stream.next()? {
                None => return Ok(None),
                Some(Incoming::Cookie(_)) => return Ok(Some(ClientEvent::Connected)),
                Some(Incoming::Udp(udp)) => return Ok(Some(ClientEvent::Udp(udp))),
                Some(Incoming::Message { type_name, .. }) => type_name == Some(PING),
            };
            if pinged {
                let sequence = self.next_sequence();
                message::write(out, time, SENDER, PONG_TYPE, sequence, &[]);
                return Ok(Some(ClientEvent::Pinged));
            }
        }
    }
}
