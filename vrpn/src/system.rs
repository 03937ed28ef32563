//! System messages: negative type ids, the same on every side (`vrpn_Connection.h`).
//!
//! * A sender or type description names one of the sending side's ids: the header's sender
//!   field carries the id described, the body a u32 length of the name *including* its NUL, the
//!   name and the NUL (`vrpn_Endpoint::pack_sender_description`, `pack_type_description`). Each
//!   side describes all its senders and types right after the cookies, and each new one when it
//!   registers it.
//! * A UDP description announces the port on which a side takes UDP: the header's sender field
//!   carries the port, the body the side's IPv4 address as text and a NUL.

use std::borrow::Cow;

/// Type id of a sender description.
pub const SENDER_DESCRIPTION: i32 = -1;
/// Type id of a type description.
pub const TYPE_DESCRIPTION: i32 = -2;
/// Type id of a UDP description.
pub const UDP_DESCRIPTION: i32 = -3;
/// Type id of a log description (a request to log; ignored here).
pub const LOG_DESCRIPTION: i32 = -4;
/// The longest name VRPN accepts in a description, bytes without the NUL
/// (`vrpn_Endpoint::handle_type_message`: a 100-byte buffer for the whole body).
pub const MAX_NAME_LEN: usize = 95;

/// Why a system message's body is malformed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DescriptionError {
    /// The body is shorter than its length field says.
    #[error("description body of {body} bytes is too short for its {needed}-byte name")]
    Short {
        /// Bytes in the body.
        body: usize,
        /// Bytes the length field asks for.
        needed: usize,
    },
    /// The body is longer than VRPN's name buffer.
    #[error("description body of {body} bytes is longer than VRPN reads ({MAX_DESCRIPTION_BODY})")]
    TooLong {
        /// Bytes in the body.
        body: usize,
    },
    /// A UDP description's host is not text ended by a NUL.
    #[error("UDP description's host is not text ended by a NUL")]
    BadName,
    /// A UDP description's port is not 1–65535.
    #[error("UDP description announces port {0}")]
    BadPort(i32),
}

/// The body of a sender or type description naming `name`.
///
/// # Panics
/// When `name` is empty, longer than [`MAX_NAME_LEN`] bytes or holds a NUL (names are the
/// caller's constants).
#[must_use]
pub fn description_body(name: &str) -> Vec<u8> {
    assert!(
        !name.is_empty() && name.len() <= MAX_NAME_LEN && !name.contains('\0'),
        "VRPN names are 1-{MAX_NAME_LEN} bytes without NUL"
    );
    let with_nul = u32::try_from(name.len() + 1).expect("bounded above");
    let mut body = with_nul.to_be_bytes().to_vec();
    body.extend_from_slice(name.as_bytes());
    body.push(0);
    body
}

/// The longest description body VRPN reads, bytes: its `cName` buffer, length field included
/// (`vrpn_Endpoint::handle_type_message` refuses a longer one and drops the connection).
pub const MAX_DESCRIPTION_BODY: usize = 100;

/// The name in a sender or type description's body, read as VRPN reads it: the bytes after the
/// length field, up to the length it gives or the first NUL, whichever comes first. A name that
/// is empty, leaves its NUL out of the length, or is not UTF-8 (a Windows server's code page)
/// describes a sender or type all the same, as it does for VRPN; bytes that are not UTF-8 read
/// as U+FFFD, so such a name never equals a configured one.
///
/// # Errors
/// A body shorter than its length field says, or longer than [`MAX_DESCRIPTION_BODY`].
pub fn description_name(body: &[u8]) -> Result<Cow<'_, str>, DescriptionError> {
    let Some(length) = body.get(..4) else {
        return Err(DescriptionError::Short {
            body: body.len(),
            needed: 4,
        });
    };
    if body.len() > MAX_DESCRIPTION_BODY {
        return Err(DescriptionError::TooLong { body: body.len() });
    }
    let declared = u32::from_be_bytes([length[0], length[1], length[2], length[3]]) as usize;
    let needed = 4usize.saturating_add(declared);
    let Some(name) = body.get(4..needed) else {
        return Err(DescriptionError::Short {
            body: body.len(),
            needed,
        });
    };
    let end = name.iter().position(|b| *b == 0).unwrap_or(name.len());
    Ok(String::from_utf8_lossy(&name[..end]))
}

/// A peer's UDP description: where it takes UDP.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UdpDescription {
    /// The port (the header's sender field).
    pub port: u16,
    /// The address, as the peer wrote it (dotted IPv4).
    pub host: String,
}

/// Reads a UDP description (`sender` is the header's sender field).
///
/// # Errors
/// A port outside 1–65535, or a host that is not text ended by a NUL.
pub fn udp_description(sender: i32, body: &[u8]) -> Result<UdpDescription, DescriptionError> {
    let port = u16::try_from(sender)
        .ok()
        .filter(|p| *p != 0)
        .ok_or(DescriptionError::BadPort(sender))?;
    let end = body
        .iter()
        .position(|b| *b == 0)
        .ok_or(DescriptionError::BadName)?;
    let host = std::str::from_utf8(&body[..end]).map_err(|_| DescriptionError::BadName)?;
    Ok(UdpDescription {
        port,
        host: host.to_owned(),
    })
}
