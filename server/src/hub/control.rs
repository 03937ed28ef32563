//! The control lease: one client at a time flies the vehicle. The first client with the token
//! to change something takes control; while it holds it, every other client's change is
//! refused (409 `not_in_control`, naming the holder) until that client takes control over
//! explicitly, which the holder sees as an event like everyone else. Kill is never refused.
//!
//! A client is its WebSocket connection (`ws#3`), or, over REST, its host (`rest 127.0.0.1`):
//! REST requests are separate connections, so one host's scripts share a lease. A WebSocket
//! holder keeps control until it releases it or disconnects; a REST holder until it releases
//! it or makes no change for [`REST_LEASE`].

use std::time::{Duration, Instant};

use protocol::EventKind;
use protocol::api::{ControlHolder, ErrorBody, ErrorCode};

use super::{Hub, lock, unix_ms};

/// A REST holder that changes nothing for this long loses control to the next client that
/// changes something.
pub const REST_LEASE: Duration = Duration::from_secs(30);

/// Who holds control.
#[derive(Debug, Clone)]
pub(super) struct Lease {
    /// The client: `ws#3` or `rest 127.0.0.1`.
    key: String,
    /// Its `who`, as events name it.
    who: String,
    /// Since when, Unix ms.
    since_unix_ms: u64,
    /// Its newest change (a REST lease runs out after [`REST_LEASE`] without one).
    last_change: Instant,
}

impl Lease {
    fn holder(&self) -> ControlHolder {
        ControlHolder {
            who: self.who.clone(),
            since_unix_ms: self.since_unix_ms,
        }
    }

    fn expired(&self, now: Instant) -> bool {
        self.key.starts_with("rest") && now.duration_since(self.last_change) > REST_LEASE
    }
}

/// The lease key of `who`: a WebSocket's connection name, or `rest` and the host.
#[must_use]
pub fn client_key(who: &str) -> String {
    let mut parts = who.split_whitespace();
    match (parts.next(), parts.next()) {
        (Some("rest"), Some(addr)) => {
            let host = addr
                .parse::<std::net::SocketAddr>()
                .map_or_else(|_| addr.to_owned(), |a| a.ip().to_string());
            format!("rest {host}")
        }
        (Some(channel), _) => channel.to_owned(),
        (None, _) => String::new(),
    }
}

impl Hub {
    /// Lets `who` change something: takes control for it when nobody holds it (or a REST
    /// holder's lease ran out), renews its own.
    ///
    /// # Errors
    /// 409 `not_in_control` naming the holder when another client holds control.
    pub(super) fn in_control(&self, who: &str) -> Result<(), ErrorBody> {
        self.grant(who, false).map(drop).map_err(|holder| {
            ErrorBody::new(
                ErrorCode::NotInControl,
                format!(
                    "{} has control; take control first (WebSocket take_control, POST /api/control)",
                    holder.who
                ),
            )
        })
    }

    /// `who` takes control, from whoever holds it (who sees it as an event).
    pub fn take_control(&self, who: &str) -> ControlHolder {
        self.grant(who, true).unwrap_or_else(|holder| holder)
    }

    /// Gives `who` the lease: renews its own, or takes it — from nobody, from a holder whose
    /// lease ran out, or (`over`) from a live holder — and announces the change. `Err` is the
    /// live holder that keeps it.
    fn grant(&self, who: &str, over: bool) -> Result<ControlHolder, ControlHolder> {
        let key = client_key(who);
        let now = Instant::now();
        let (holder, from) = {
            let mut lease = lock(&self.control);
            match lease.as_mut() {
                Some(l) if l.key == key => {
                    l.last_change = now;
                    who.clone_into(&mut l.who);
                    return Ok(l.holder());
                }
                Some(l) if !over && !l.expired(now) => return Err(l.holder()),
                _ => {}
            }
            let from = lease.take().map(|l| l.who);
            let l = lease.insert(Lease {
                key,
                who: who.to_owned(),
                since_unix_ms: unix_ms(),
                last_change: now,
            });
            (l.holder(), from)
        };
        self.emit_now(
            who,
            EventKind::ControlChanged {
                from,
                to: Some(who.to_owned()),
            },
        );
        Ok(holder)
    }

    /// `who` gives control up, if it holds it; true when it did.
    pub fn release_control(&self, who: &str) -> bool {
        let key = client_key(who);
        let released = {
            let mut lease = lock(&self.control);
            if lease.as_ref().is_some_and(|l| l.key == key) {
                lease.take()
            } else {
                None
            }
        };
        if let Some(l) = &released {
            self.emit_now(
                who,
                EventKind::ControlChanged {
                    from: Some(l.who.clone()),
                    to: None,
                },
            );
        }
        released.is_some()
    }

    /// Who holds control now (`None`: nobody, or a REST lease ran out).
    #[must_use]
    pub fn control_holder(&self) -> Option<ControlHolder> {
        lock(&self.control)
            .as_ref()
            .filter(|l| !l.expired(Instant::now()))
            .map(Lease::holder)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_websocket_is_its_connection_and_rest_is_its_host() {
        assert_eq!(client_key("ws#3 127.0.0.1:5000"), "ws#3");
        assert_eq!(client_key("ws#3"), "ws#3");
        assert_eq!(client_key("rest 127.0.0.1:40000"), "rest 127.0.0.1");
        assert_eq!(client_key("rest [::1]:40000"), "rest ::1");
        assert_eq!(client_key("rest"), "rest");
    }
}
