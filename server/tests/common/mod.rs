//! What the tests that run the `beeline` binary as a process share: a guard that kills it,
//! a free port, and one HTTP/1.1 request at a time over a plain TCP socket.

// Each test file compiles this module on its own and uses a part of it.
#![allow(dead_code, reason = "each test file uses some of these helpers")]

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
        "{method} {path} HTTP/1.1\r\nhost: {addr}\r\nconnection: close\r\nauthorization: Bearer {TOKEN}\r\ncontent-type: application/json\r\ncontent-length: {}\r\n\r\n{body}",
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

/// Starts `beeline serve` with `config` on a free port, its output discarded, and waits until
/// it answers.
///
/// # Panics
/// When it cannot start or never answers.
#[must_use]
pub fn start_station(config: &std::path::Path) -> (ChildStation, SocketAddr) {
    let addr: SocketAddr = format!("127.0.0.1:{}", free_port())
        .parse()
        .expect("an address");
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_beeline"))
        .args(["serve", "--addr", &addr.to_string(), "--token", TOKEN])
        .arg("--config")
        .arg(config)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("starts beeline");
    let station = ChildStation(child);
    wait_until_answering(addr);
    (station, addr)
}

/// Arms as soon as the station is ready (refused as `not_ready` until then), then takes off.
///
/// # Panics
/// When it is not ready within 30 s, or a command fails otherwise.
pub fn arm_and_take_off(addr: SocketAddr) {
    let started = Instant::now();
    loop {
        match http(addr, "POST", "/api/flight/arm", None) {
            Some((200, _)) => break,
            Some((409, body)) if body.contains("not_ready") => {}
            other => panic!("arm: {other:?}"),
        }
        assert!(started.elapsed() < Duration::from_secs(30), "never ready");
        std::thread::sleep(Duration::from_millis(50));
    }
    let takeoff = http(addr, "POST", "/api/flight/takeoff", None);
    assert!(matches!(takeoff, Some((200, _))), "{takeoff:?}");
}
