//! # The VRPN wire protocol, sans-io
//!
//! Vicon Tracker, OptiTrack Motive and Qualisys Track Manager publish rigid bodies over VRPN
//! (the Virtual Reality Peripheral Network, <https://github.com/vrpn/vrpn>). This crate is the
//! protocol's byte layer, written from the VRPN sources (`vrpn_Connection.C`, `vrpn_Tracker.C`,
//! version 07.35), with no sockets and no clock: the caller reads and writes, this crate turns
//! bytes into messages and messages into bytes, and refuses anything malformed with an error
//! that says what was wrong. `PROTOCOL.md` beside this file has the layout byte by byte.
//!
//! * [`cookie`]: the 24-byte greeting each side sends first (`vrpn: ver. 07.35  0`); only the
//!   major version must match.
//! * [`message`]: the 24-byte header (length, time, sender id, type id, sequence) and the body
//!   padded to 8 bytes; [`message::Framer`] cuts a TCP byte stream (or a UDP datagram) into
//!   messages.
//! * [`system`]: the system messages that name senders and types (ids are per side, so they
//!   are mapped by name: [`names::RemoteNames`]) and announce a UDP port.
//! * [`tracker`]: `vrpn_Tracker Pos_Quat`, a sensor's position (m) and orientation quaternion
//!   (x, y, z, w on the wire).
//! * [`address`]: `Bee@192.168.1.10:3883`, `Bee@tcp://host:3883`, as VRPN users write them.
//! * [`lob`]: the UDP datagram with which a client in VRPN's default mode asks the server to
//!   connect back to it over TCP.
//! * [`session`]: what a client keeps per connection — the cookie check, the peer's names — and
//!   the tracker reports it yields by name; [`publisher`], the same for a server publishing one
//!   tracker (it answers pings, as VRPN servers do).

pub mod address;
pub mod cookie;
pub mod lob;
pub mod message;
pub mod names;
pub mod publisher;
pub mod session;
mod stream;
pub mod system;
pub mod tracker;

pub use address::{Address, Transport};
pub use message::{Framer, Header, Message, Timestamp};
pub use publisher::Publisher;
pub use session::{Session, SessionError, SessionEvent};
pub use tracker::PosQuat;

/// The TCP (and UDP) port VRPN servers listen on unless told otherwise.
pub const DEFAULT_PORT: u16 = 3883;

/// Alignment of headers and bodies, bytes (`vrpn_ALIGN`).
pub const ALIGN: usize = 8;

/// `len` rounded up to a multiple of [`ALIGN`].
#[must_use]
pub const fn padded(len: usize) -> usize {
    len.div_ceil(ALIGN) * ALIGN
}
