//! What the tests that run the `beeline` binary as a process share: a guard that kills it,
//! a free port, and one HTTP/1.1 request at a time over a plain TCP socket.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::process::Child;
use std::time::{Duration, Instant};

/// The operator token the test stations are started with.
pub const TOKEN: &str = "station-process-token";
/// Longer than any answer of a healthy station on a loaded two-core machine.
pub const ANSWER_WAIT: Duration = Duration::from_secs(5);

/// Kills the station process when the test ends, whatever happens.
pub struct ChildStation(pub Child);

impl Drop for ChildStation {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A port nobody listens on now.
///
/// # Panics
/// When no port can be bound.
#[must_use]
pub fn free_port() -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").expect("binds");
    l.local_addr().expect("has an address").port()
}

/// One HTTP/1.1 request with the operator token on its own connection; the status code and
/// body, or `None` when no answer came within [`ANSWER_WAIT`].
#[must_use]
pub fn http(
    addr: SocketAddr,
    method: &str,
    path: &str,
    body: Option<&str>,
) -> Option<(u16, String)> {
    let mut tcp = TcpStream::connect_timeout(&addr, ANSWER_WAIT).ok()?;
    tcp.set_read_timeout(Some(ANSWER_WAIT)).ok()?;
    tcp.set_write_timeout(Some(ANSWER_WAIT)).ok()?;
    let body = body.unwrap_or("");
    let request = format!(
        "{method} {path} HTTP/1.1\r\nhost: beeline\r\nconnection: close\r\nauthorization: Bearer {TOKEN}\r\ncontent-type: application/json\r\ncontent-length: {}\r\n\r\n{body}",
        body.len()
    );
    tcp.write_all(request.as_bytes()).ok()?;
    let mut answer = String::new();
    tcp.read_to_string(&mut answer).ok()?;
    let status = answer.split(' ').nth(1)?.parse().ok()?;
    let body = answer
        .split("\r\n\r\n")
        .nth(1)
        .unwrap_or_default()
        .to_owned();
    Some((status, body))
}

/// Waits until the station at `addr` answers `GET /api/status`.
///
/// # Panics
/// When it has not answered within a minute.
pub fn wait_until_answering(addr: SocketAddr) {
    let started = Instant::now();
    while http(addr, "GET", "/api/status", None).is_none() {
        assert!(
            started.elapsed() < Duration::from_mins(1),
            "the station never answered"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}
