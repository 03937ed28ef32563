//! What the tests that run the `beeline` binary as a process share: a guard that kills it,
//! a free port, and one HTTP/1.1 request at a time over a plain TCP socket.

// Each test file compiles this module on its own and uses a part of it.
#![allow(dead_code, reason = "each test file uses some of these helpers")]

use std::net::{SocketAddr, TcpListener};
use std::process::Child;

/// The operator token the test stations are started with.
pub const TOKEN: &str = "station-process-token";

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
    tests::http1::http(addr, TOKEN, method, path, body)
}

/// Waits until the station at `addr` answers `GET /api/status`.
///
/// # Panics
/// When it has not answered within a minute.
pub fn wait_until_answering(addr: SocketAddr) {
    tests::http1::wait_until_answering(addr, TOKEN);
}

/// Starts `beeline serve` with `config` on a free port, its output discarded, and waits until
/// it answers.
///
/// # Panics
/// When it cannot start or never answers.
#[must_use]
pub fn start_station(config: &std::path::Path) -> (ChildStation, SocketAddr) {
    start_station_under(&[], config)
}

/// As [`start_station`], run by the command `wrapper` (e.g. `prlimit --fsize=N --`), which
/// ends by running its arguments.
///
/// # Panics
/// When it cannot start or never answers.
#[must_use]
pub fn start_station_under(
    wrapper: &[&str],
    config: &std::path::Path,
) -> (ChildStation, SocketAddr) {
    let addr: SocketAddr = format!("127.0.0.1:{}", free_port())
        .parse()
        .expect("an address");
    (start_station_at(addr, wrapper, config), addr)
}

/// As [`start_station_under`], on `addr`.
///
/// # Panics
/// When it cannot start or never answers.
#[must_use]
pub fn start_station_at(
    addr: SocketAddr,
    wrapper: &[&str],
    config: &std::path::Path,
) -> ChildStation {
    let beeline = env!("CARGO_BIN_EXE_beeline");
    let mut command = match wrapper.split_first() {
        None => std::process::Command::new(beeline),
        Some((program, args)) => {
            let mut c = std::process::Command::new(program);
            c.args(args).arg(beeline);
            c
        }
    };
    let child = command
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
    station
}

/// Arms as soon as the station is ready (refused as `not_ready` until then), then takes off.
///
/// # Panics
/// When it is not ready within 30 s, or a command fails otherwise.
pub fn arm_and_take_off(addr: SocketAddr) {
    tests::http1::arm_and_take_off(addr, TOKEN);
}

/// A scratch folder `beeline-NAME-PID` (emptied) with a station configuration that records
/// every flight of the untrimmed vehicle into its `recordings/` (no real-time priority, no
/// pinning, no run marker): the folder, the configuration file and the recordings' folder.
///
/// # Panics
/// When the folder or the file cannot be written.
#[must_use]
pub fn recording_station_config(
    name: &str,
) -> (std::path::PathBuf, std::path::PathBuf, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(format!("beeline-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let recordings = dir.join("recordings");
    std::fs::create_dir_all(&dir).expect("scratch folder");
    let config = dir.join("station.toml");
    std::fs::write(
        &config,
        format!(
            "[server]\ntrack_runs = false\n[loop]\nrealtime_priority = false\npin_core = false\n\
             [vehicle]\ntrim = \"none\"\n[recording]\ndir = \"{}\"\n",
            recordings.display()
        ),
    )
    .expect("writes the configuration");
    (dir, config, recordings)
}
