//! The "lob" datagram of VRPN's default mode (`vrpn_udp_request_lob_packet`,
//! `vrpn_Connection_IP::server_check_for_incoming_connections`): the client listens on a TCP
//! port and sends the server, at its UDP port, the text `"<dotted IPv4> <TCP port>"` and a NUL;
//! the server connects to that address. VRPN takes only ports from 1024 up.

use std::net::Ipv4Addr;

/// The longest lob datagram a server reads, bytes (VRPN reads 199).
pub const MAX_LOB_LEN: usize = 199;
/// The lowest port a server connects back to.
pub const MIN_PORT: u16 = 1024;

/// Why a datagram is not a connection request.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LobError {
    /// Not `"<IPv4> <port>"` ended by a NUL, or too long.
    #[error("not a VRPN connection request (\"<IPv4> <port>\\0\")")]
    Malformed,
    /// The port is below 1024.
    #[error("connection request names port {0}, below {MIN_PORT}")]
    LowPort(u16),
}

/// The datagram asking a server to connect to `host:port`.
#[must_use]
pub fn encode(host: Ipv4Addr, port: u16) -> Vec<u8> {
    let mut datagram = format!("{host} {port}").into_bytes();
    datagram.push(0);
    datagram
}

/// Reads a connection request.
///
/// # Errors
/// Anything but `"<IPv4> <port>\0"` with a port from 1024 up.
pub fn decode(datagram: &[u8]) -> Result<(Ipv4Addr, u16), LobError> {
    if datagram.len() > MAX_LOB_LEN {
        return Err(LobError::Malformed);
    }
    let Some((0, text)) = datagram.split_last() else {
        return Err(LobError::Malformed);
    };
    let text = std::str::from_utf8(text).map_err(|_| LobError::Malformed)?;
    let (host, port) = text.split_once(' ').ok_or(LobError::Malformed)?;
    let host: Ipv4Addr = host.parse().map_err(|_| LobError::Malformed)?;
    let port: u16 = port.parse().map_err(|_| LobError::Malformed)?;
    if port < MIN_PORT {
        return Err(LobError::LowPort(port));
    }
    Ok((host, port))
}
