//! One HTTP/1.1 request at a time over a plain TCP socket, for the tests that run a station
//! as its own process (`beeline serve`).

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

/// Longer than any answer of a healthy station on a loaded two-core machine.
pub const ANSWER_WAIT: Duration = Duration::from_secs(5);

/// One request with `token` as the operator's bearer token on its own connection; the status
/// code and body, or `None` when no answer came within [`ANSWER_WAIT`].
#[must_use]
pub fn http(
    addr: SocketAddr,
    token: &str,
    method: &str,
    path: &str,
    body: Option<&str>,
) -> Option<(u16, String)> {
    let mut tcp = TcpStream::connect_timeout(&addr, ANSWER_WAIT).ok()?;
    tcp.set_read_timeout(Some(ANSWER_WAIT)).ok()?;
    tcp.set_write_timeout(Some(ANSWER_WAIT)).ok()?;
    let body = body.unwrap_or("");
    let request = format!(
        "{method} {path} HTTP/1.1\r\nhost: {addr}\r\nconnection: close\r\nauthorization: Bearer {token}\r\ncontent-type: application/json\r\ncontent-length: {}\r\n\r\n{body}",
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

/// `GET /api/status` of the station at `addr`, as JSON.
///
/// # Panics
/// When it does not answer 200 with JSON.
#[must_use]
pub fn status(addr: SocketAddr, token: &str) -> serde_json::Value {
    let (code, body) = http(addr, token, "GET", "/api/status", None).expect("the station answers");
    assert_eq!(code, 200, "{body}");
    serde_json::from_str(&body).expect("JSON")
}

/// Waits until the station at `addr` answers `GET /api/status`.
///
/// # Panics
/// When it has not answered within a minute.
pub fn wait_until_answering(addr: SocketAddr, token: &str) {
    let started = Instant::now();
    while http(addr, token, "GET", "/api/status", None).is_none() {
        assert!(
            started.elapsed() < Duration::from_mins(1),
            "the station never answered"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Arms as soon as the station is ready (refused as `not_ready` until then), then takes off.
///
/// # Panics
/// When it is not ready within 30 s, or a command fails otherwise.
pub fn arm_and_take_off(addr: SocketAddr, token: &str) {
    let started = Instant::now();
    loop {
        match http(addr, token, "POST", "/api/flight/arm", None) {
            Some((200, _)) => break,
            Some((409, body)) if body.contains("not_ready") => {}
            other => panic!("arm: {other:?}"),
        }
        assert!(started.elapsed() < Duration::from_secs(30), "never ready");
        std::thread::sleep(Duration::from_millis(50));
    }
    let takeoff = http(addr, token, "POST", "/api/flight/takeoff", None);
    assert!(matches!(takeoff, Some((200, _))), "{takeoff:?}");
}
