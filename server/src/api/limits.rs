//! What the station allows a client, and all clients together (`[server]` of the
//! configuration), so that no client can hurt the loop or the others: request bodies, the
//! number of WebSocket connections (live, replay and Foxglove together), each WebSocket's
//! message rate and its failed `auth` messages, wrong tokens over REST per address
//! ([`super::auth_guard`]), and the size of an error's list of details.

/// The limits in force; see the module documentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConnectionLimits {
    /// Largest request body, bytes.
    pub body_limit_bytes: usize,
    /// WebSocket connections open at once; one more is refused with 503 at the upgrade.
    pub max_ws_clients: usize,
    /// Messages a WebSocket client may send in one second; one more closes it (1008).
    pub max_ws_messages_per_s: u32,
    /// Wrong `auth` messages on one WebSocket before it is closed (1008).
    pub max_failed_auth: u32,
    /// Wrong tokens in a row from one address over REST before it is answered 429 for a
    /// back-off (1 s, doubling, at most 60 s).
    pub rest_auth_backoff_after: u32,
    /// How long a client may take to send a request's head before its connection is closed
    /// (and how long an idle keep-alive connection stays open).
    pub header_read_timeout: std::time::Duration,
    /// How long a request may take from its head to its answer (its body read and handled)
    /// before it is answered 408.
    pub request_timeout: std::time::Duration,
    /// How long a WebSocket may stay silent — no message, no answer to the pings sent every
    /// third of it — before it is closed (1001) as dead.
    pub ws_idle_timeout: std::time::Duration,
}

impl Default for ConnectionLimits {
    fn default() -> Self {
        Self {
            body_limit_bytes: 64 * 1024,
            max_ws_clients: 64,
            max_ws_messages_per_s: 100,
            max_failed_auth: 3,
            rest_auth_backoff_after: 10,
            header_read_timeout: std::time::Duration::from_secs(10),
            request_timeout: std::time::Duration::from_secs(30),
            ws_idle_timeout: std::time::Duration::from_secs(30),
        }
    }
}

/// An error lists at most this many details, then says how many there were.
pub const MAX_ERROR_DETAILS: usize = 20;

/// A one-second window of a connection's messages.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MessageRate {
    window_start: tokio::time::Instant,
    count: u32,
}

impl MessageRate {
    pub(crate) fn new() -> Self {
        Self {
            window_start: tokio::time::Instant::now(),
            count: 0,
        }
    }

    /// Counts one message now; false when it is one more than `limit` in the current second.
    pub(crate) fn admit(&mut self, limit: u32) -> bool {
        let now = tokio::time::Instant::now();
        if now.duration_since(self.window_start) >= std::time::Duration::from_secs(1) {
            self.window_start = now;
            self.count = 0;
        }
        self.count += 1;
        self.count <= limit
    }
}
