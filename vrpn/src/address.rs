//! Tracker addresses as VRPN users write them: `Bee@192.168.1.10:3883`, `Bee@mocap-pc`,
//! `Bee@tcp://192.168.1.10:3883`, `Bee@x-vrpn://192.168.1.10`. The tracker's name is what
//! comes before the first `@`, the location what follows the last; a `tcp://` (or `tcp:`)
//! location is TCP only, any other (bare, `x-vrpn://`, `x-vrpn:`) VRPN's default mode, in
//! which the server connects back and sends the reports over UDP
//! (`vrpn_get_connection_by_name`, `vrpn_copy_service_name`, `vrpn_get_port_number`).

use std::fmt;

use crate::DEFAULT_PORT;
use crate::system::MAX_NAME_LEN;

/// How the reports travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// Everything over the one TCP connection the client opens (`tcp://`).
    Tcp,
    /// VRPN's default: the client asks over UDP, the server connects back over TCP and sends
    /// the reports over UDP to the port the client announces.
    Udp,
}

/// A parsed tracker address.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Address {
    /// The tracker's (rigid body's) name: the sender of its reports.
    pub tracker: String,
    /// The server's host name or address.
    pub host: String,
    /// The server's port.
    pub port: u16,
    /// TCP only, or VRPN's default mode.
    pub transport: Transport,
}

/// Why an address was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AddressError {
    /// No `@`: the tracker's name is missing.
    #[error("{0:?} names no tracker: write it as TRACKER@HOST[:PORT], e.g. Bee@192.168.1.10:3883")]
    NoTracker(String),
    /// A transport written before the tracker's name (`tcp://Bee@host`): in VRPN it goes
    /// after the `@`.
    #[error(
        "{0:?} puts the transport before the tracker: write it after the @, e.g. Bee@tcp://192.168.1.10:3883"
    )]
    TransportFirst(String),
    /// The tracker's name is empty, too long or not printable.
    #[error("tracker name {0:?} is not 1-{MAX_NAME_LEN} printable characters")]
    BadTracker(String),
    /// The host is empty or holds characters no host name has.
    #[error("host {0:?} is not a host name or an IPv4 address")]
    BadHost(String),
    /// The port is not a number in 1–65535.
    #[error("port {0:?} is not a number in 1-65535")]
    BadPort(String),
}

impl std::str::FromStr for Address {
    type Err = AddressError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let (Some((tracker, _)), Some((_, location))) =
            (text.split_once('@'), text.rsplit_once('@'))
        else {
            return Err(AddressError::NoTracker(text.to_owned()));
        };
        if ["tcp:", "x-vrpn:"]
            .iter()
            .any(|scheme| tracker.starts_with(scheme))
        {
            return Err(AddressError::TransportFirst(text.to_owned()));
        }
        if tracker.is_empty()
            || tracker.len() > MAX_NAME_LEN
            || tracker.chars().any(char::is_control)
        {
            return Err(AddressError::BadTracker(tracker.to_owned()));
        }
        let (transport, rest) = if let Some(r) = location
            .strip_prefix("tcp://")
            .or_else(|| location.strip_prefix("tcp:"))
        {
            (Transport::Tcp, r)
        } else {
            let r = location
                .strip_prefix("x-vrpn://")
                .or_else(|| location.strip_prefix("x-vrpn:"))
                .unwrap_or(location);
            (Transport::Udp, r)
        };
        let (host, port) = match rest.split_once(':') {
            Some((host, port)) => {
                let parsed = port
                    .parse::<u16>()
                    .ok()
                    .filter(|p| *p != 0)
                    .ok_or_else(|| AddressError::BadPort(port.to_owned()))?;
                (host, parsed)
            }
            None => (rest, DEFAULT_PORT),
        };
        let host_char = |c: char| c.is_ascii_alphanumeric() || c == '.' || c == '-';
        if host.is_empty() || !host.chars().all(host_char) {
            return Err(AddressError::BadHost(host.to_owned()));
        }
        Ok(Self {
            tracker: tracker.to_owned(),
            host: host.to_owned(),
            port,
            transport,
        })
    }
}

impl fmt::Display for Address {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let scheme = match self.transport {
            Transport::Tcp => "tcp://",
            Transport::Udp => "",
        };
        write!(f, "{}@{scheme}{}:{}", self.tracker, self.host, self.port)
    }
}
