//! The cookie: 24 bytes each side writes as soon as the TCP connection is up (neither waits for
//! the other), `vrpn: ver. 07.35`, two spaces, the log mode the sender asks of its peer as one
//! ASCII digit (`0`–`3`, a bitmask: 1 incoming, 2 outgoing), then NULs (`vrpn_Connection.C`,
//! `write_vrpn_cookie`, `check_vrpn_cookie`). A peer whose major version differs is refused; a
//! different minor version is accepted, as VRPN does.

/// Length of a cookie on the wire, bytes.
pub const COOKIE_LEN: usize = 24;
/// The magic this implementation sends (VRPN 07.35).
pub const MAGIC: &[u8; 16] = b"vrpn: ver. 07.35";
/// What every acceptable cookie starts with: the magic up to the major version's dot.
const MAJOR_PREFIX: &[u8] = b"vrpn: ver. 07.";
/// Offset of the log-mode digit.
const LOG_MODE_AT: usize = 18;

/// Our cookie, asking the peer to log nothing.
#[must_use]
pub fn encode() -> [u8; COOKIE_LEN] {
    let mut cookie = [0u8; COOKIE_LEN];
    cookie[..MAGIC.len()].copy_from_slice(MAGIC);
    cookie[16] = b' ';
    cookie[17] = b' ';
    cookie[LOG_MODE_AT] = b'0';
    cookie
}

/// What a peer's cookie said.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PeerCookie {
    /// The peer's minor version (`35` for 07.35), when it is two digits as usual.
    pub minor: Option<u8>,
    /// The logging the peer asks of us (bitmask: 1 incoming, 2 outgoing); we log nothing here.
    pub log_mode: u8,
}

/// Why a peer's cookie was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CookieError {
    /// It does not start with `vrpn: ver. 07.`: not VRPN, or another major version.
    #[error("not a VRPN 07.xx cookie: starts with {found:?}")]
    NotVrpn07 {
        /// The first bytes received, as text (lossy).
        found: String,
    },
    /// The log-mode byte is not an ASCII digit 0–3.
    #[error("the cookie's log mode is byte {0:#04x}, not an ASCII digit 0-3")]
    BadLogMode(u8),
}

/// Checks a peer's cookie.
///
/// # Errors
/// Another major version or not VRPN at all; a log mode that is not `0`–`3`.
pub fn check(cookie: &[u8; COOKIE_LEN]) -> Result<PeerCookie, CookieError> {
    if !cookie.starts_with(MAJOR_PREFIX) {
        return Err(CookieError::NotVrpn07 {
            found: String::from_utf8_lossy(&cookie[..MAGIC.len()]).into_owned(),
        });
    }
    let log = cookie[LOG_MODE_AT];
    if !(b'0'..=b'3').contains(&log) {
        return Err(CookieError::BadLogMode(log));
    }
    let minor = match cookie[MAJOR_PREFIX.len()..MAGIC.len()] {
        [a, b] if a.is_ascii_digit() && b.is_ascii_digit() => Some((a - b'0') * 10 + (b - b'0')),
        _ => None,
    };
    Ok(PeerCookie {
        minor,
        log_mode: log - b'0',
    })
}
