//! Framed messages (`vrpn_Endpoint::marshall_message`, `vrpn_Endpoint_IP::getOneTCPMessage`):
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0 | i32 | length: 24 + the body's length *without* its padding |
//! | 4 | i32 | time, seconds |
//! | 8 | i32 | time, microseconds |
//! | 12 | i32 | sender id (the sending side's own id; see [`crate::system`]) |
//! | 16 | i32 | type id (the sending side's own id; negative: a system message) |
//! | 20 | u32 | sequence number (receivers ignore it) |
//! | 24 | … | body, zero-padded to a multiple of 8 |
//!
//! Everything is big-endian. A TCP stream is messages back to back; a UDP datagram holds one or
//! more whole messages.

use std::ops::Range;

use crate::padded;

/// Length of a message header, bytes.
pub const HEADER_LEN: usize = 24;
/// The longest body accepted, bytes: VRPN's TCP receive buffer (64 008 bytes) less the header.
pub const MAX_BODY_LEN: usize = 64_008 - HEADER_LEN;

/// A message's time stamp (the sender's clock, `gettimeofday`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Timestamp {
    /// Seconds (since the Unix epoch on the usual servers).
    pub seconds: i32,
    /// Microseconds, 0–999 999.
    pub microseconds: i32,
}

impl Timestamp {
    /// The time `ns` nanoseconds after the Unix epoch (seconds saturate at VRPN's i32).
    #[must_use]
    pub fn from_unix_ns(ns: u64) -> Self {
        Self {
            seconds: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
            microseconds: i32::try_from(ns % 1_000_000_000 / 1000).unwrap_or(0),
        }
    }

    /// Nanoseconds after the Unix epoch (0 for a time before it), the inverse of
    /// [`Timestamp::from_unix_ns`] to the microsecond.
    #[must_use]
    pub fn as_unix_ns(self) -> u64 {
        let s = u64::try_from(self.seconds).unwrap_or(0);
        let us = u64::try_from(self.microseconds).unwrap_or(0);
        s * 1_000_000_000 + us * 1000
    }

    /// Seconds as a float.
    #[must_use]
    pub fn as_seconds(self) -> f64 {
        f64::from(self.seconds) + f64::from(self.microseconds) * 1e-6
    }
}

/// A message's header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// The body's length without padding, bytes.
    pub body_len: usize,
    /// When the sender stamped it.
    pub time: Timestamp,
    /// Sender id, in the sender's numbering (for system messages, what the type says).
    pub sender: i32,
    /// Type id, in the sender's numbering; negative for system messages.
    pub type_id: i32,
    /// Sequence number (ignored by receivers).
    pub sequence: u32,
}

/// A message as received: its header and its body (without padding).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Message<'a> {
    /// The header.
    pub header: Header,
    /// The body, `header.body_len` bytes.
    pub body: &'a [u8],
}

/// Why bytes are not a message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The length field is below the header's own length.
    #[error("message length {0} is shorter than the 24-byte header")]
    LengthBelowHeader(i32),
    /// The body would exceed [`MAX_BODY_LEN`].
    #[error("message body of {0} bytes exceeds the {MAX_BODY_LEN}-byte limit")]
    TooLong(usize),
    /// A datagram ended inside a message.
    #[error("datagram ends inside a message: {needed} bytes needed, {left} left")]
    Truncated {
        /// Bytes the message needs.
        needed: usize,
        /// Bytes left in the datagram.
        left: usize,
    },
}

fn be_i32(bytes: &[u8], at: usize) -> i32 {
    let mut b = [0u8; 4];
    b.copy_from_slice(&bytes[at..at + 4]);
    i32::from_be_bytes(b)
}

/// Reads the header at the start of `bytes` (at least [`HEADER_LEN`] long).
///
/// # Errors
/// A length below the header's or above the limit.
///
/// # Panics
/// When `bytes` is shorter than a header (the callers check).
pub fn read_header(bytes: &[u8]) -> Result<Header, FrameError> {
    assert!(bytes.len() >= HEADER_LEN, "a header is 24 bytes");
    let length = be_i32(bytes, 0);
    let body_len = usize::try_from(length)
        .ok()
        .and_then(|l| l.checked_sub(HEADER_LEN))
        .ok_or(FrameError::LengthBelowHeader(length))?;
    if body_len > MAX_BODY_LEN {
        return Err(FrameError::TooLong(body_len));
    }
    Ok(Header {
        body_len,
        time: Timestamp {
            seconds: be_i32(bytes, 4),
            microseconds: be_i32(bytes, 8),
        },
        sender: be_i32(bytes, 12),
        type_id: be_i32(bytes, 16),
        sequence: be_i32(bytes, 20).cast_unsigned(),
    })
}

/// Appends one message (header, body, padding) to `out`.
///
/// # Panics
/// When `body` is longer than [`MAX_BODY_LEN`] (a bug in the caller: every body this crate
/// builds is small).
pub fn write(
    out: &mut Vec<u8>,
    time: Timestamp,
    sender: i32,
    type_id: i32,
    sequence: u32,
    body: &[u8],
) {
    assert!(
        body.len() <= MAX_BODY_LEN,
        "VRPN bodies are at most {MAX_BODY_LEN} bytes"
    );
    let length = i32::try_from(HEADER_LEN + body.len()).expect("bounded above");
    for field in [length, time.seconds, time.microseconds, sender, type_id] {
        out.extend_from_slice(&field.to_be_bytes());
    }
    out.extend_from_slice(&sequence.to_be_bytes());
    out.extend_from_slice(body);
    out.resize(out.len() + padded(body.len()) - body.len(), 0);
}

/// Cuts a byte stream into messages: push what the socket gave, then take messages until it
/// says it needs more. Its buffer holds at most one message beyond what was taken.
#[derive(Debug, Default)]
pub struct Framer {
    buffer: Vec<u8>,
    /// Bytes at the front of `buffer` already handed out.
    consumed: usize,
}

impl Framer {
    /// An empty framer.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends bytes read from the stream.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.consumed > 0 {
            self.buffer.drain(..self.consumed);
            self.consumed = 0;
        }
        self.buffer.extend_from_slice(bytes);
    }

    /// The next whole message, `None` when more bytes are needed.
    ///
    /// # Errors
    /// A malformed header: the stream cannot be resynchronised, so the connection must end.
    pub fn next_message(&mut self) -> Result<Option<Message<'_>>, FrameError> {
        Ok(self.next_framed()?.map(|(header, body)| Message {
            header,
            body: self.body(&body),
        }))
    }

    /// The next whole message's header and where its body lies (for [`Framer::body`]), `None`
    /// when more bytes are needed.
    ///
    /// # Errors
    /// As [`Framer::next_message`].
    pub fn next_framed(&mut self) -> Result<Option<(Header, Range<usize>)>, FrameError> {
        let rest = &self.buffer[self.consumed..];
        if rest.len() < HEADER_LEN {
            return Ok(None);
        }
        let header = read_header(rest)?;
        let wire = HEADER_LEN + padded(header.body_len);
        if rest.len() < wire {
            return Ok(None);
        }
        let start = self.consumed + HEADER_LEN;
        self.consumed += wire;
        Ok(Some((header, start..start + header.body_len)))
    }

    /// The bytes of a body [`Framer::next_framed`] located (valid until the next push).
    #[must_use]
    pub fn body(&self, range: &Range<usize>) -> &[u8] {
        &self.buffer[range.clone()]
    }
}

/// The messages of one UDP datagram, in order.
///
/// # Errors
/// A malformed header, or a datagram that ends inside a message.
pub fn split_datagram(mut datagram: &[u8]) -> Result<Vec<Message<'_>>, FrameError> {
    let mut messages = Vec::new();
    while !datagram.is_empty() {
        if datagram.len() < HEADER_LEN {
            return Err(FrameError::Truncated {
                needed: HEADER_LEN,
                left: datagram.len(),
            });
        }
        let header = read_header(datagram)?;
        let wire = HEADER_LEN + padded(header.body_len);
        if datagram.len() < wire {
            return Err(FrameError::Truncated {
                needed: wire,
                left: datagram.len(),
            });
        }
        messages.push(Message {
            header,
            body: &datagram[HEADER_LEN..HEADER_LEN + header.body_len],
        });
        datagram = &datagram[wire..];
    }
    Ok(messages)
}
