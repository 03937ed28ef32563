//! The two binaries end to end, as a lab runs them: `beeline-arena` in one process and
//! `beeline serve` with an arena configuration (`[vehicle] kind = "arena"`) in another, over
//! loopback sockets only. The station becomes ready on the arena's VRPN poses, takes off,
//! hovers and flies a circle; killed with SIGKILL, it leaves the arena to zero its drive
//! outputs on the first tick past the 20-ms timeout (as the arena's log says), and the vehicle
//! falls to the floor.
//!
//! The station binary is the workspace's `beeline`, beside `beeline-arena` in the target
//! folder (`cargo test --workspace`, and `cargo xtask test`, build both).

use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use tests::http1::{arm_and_take_off, http, status, wait_until_answering};

const TOKEN: &str = "arena-binaries-token";
const WAIT: Duration = Duration::from_secs(30);

/// Kills a process when the test ends, whatever happens.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free port")
        .port()
}

/// The `beeline` binary built beside this package's `beeline-arena`.
fn beeline() -> PathBuf {
    let path = PathBuf::from(env!("CARGO_BIN_EXE_beeline-arena")).with_file_name("beeline");
    assert!(
        path.is_file(),
        "{} is missing: run the workspace's tests (cargo xtask test), which build it",
        path.display()
    );
    path
}

/// Starts `beeline-arena` on `mocap_port` (VRPN) and `drive_port` (UDP); its log lines are
/// collected as they come.
fn start_arena(mocap_port: u16, drive_port: u16) -> (Killed, Arc<Mutex<Vec<String>>>) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_beeline-arena"))
        .args([
            "--mocap",
            &format!("Bee@127.0.0.1:{mocap_port}"),
            "--drive",
            &format!("udp://127.0.0.1:{drive_port}"),
            "--scenario",
            "nominal",
            "--seed",
            "1",
            "--status-every-s",
            "0.25",
        ])
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("starts beeline-arena");
    let stderr = child.stderr.take().expect("its log");
    let lines = Arc::new(Mutex::new(Vec::new()));
    let sink = Arc::clone(&lines);
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            sink.lock().expect("not poisoned").push(line);
        }
    });
    (Killed(child), lines)
}

/// Starts `beeline serve` flying the arena at `mocap_port` and `drive_port`.
fn start_station(dir: &std::path::Path, mocap_port: u16, drive_port: u16) -> (Killed, SocketAddr) {
    let config = dir.join("station.toml");
    std::fs::write(
        &config,
        format!(
            "[server]\ntrack_runs = false\n[loop]\nrealtime_priority = true\npin_core = false\n\
             [vehicle]\nkind = \"arena\"\nscenario = \"nominal\"\nseed = 1\n\
             [arena]\nmocap = \"Bee@127.0.0.1:{mocap_port}\"\ndrive = \"udp://127.0.0.1:{drive_port}\"\n\
             [recording]\nenabled = false\n"
        ),
    )
    .expect("writes the configuration");
    let addr: SocketAddr = format!("127.0.0.1:{}", free_port())
        .parse()
        .expect("an address");
    let child = Command::new(beeline())
        .args(["serve", "--addr", &addr.to_string(), "--token", TOKEN])
        .arg("--config")
        .arg(&config)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("starts beeline serve");
    let station = Killed(child);
    wait_until_answering(addr, TOKEN);
    (station, addr)
}

/// Waits until `done` holds for the station's status.
fn until(addr: SocketAddr, what: &str, done: impl Fn(&serde_json::Value) -> bool) {
    let started = Instant::now();
    loop {
        let s = status(addr, TOKEN);
        if done(&s) {
            return;
        }
        assert!(started.elapsed() < WAIT, "{what}: {s}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn xyz(v: &serde_json::Value) -> [f64; 3] {
    [0, 1, 2].map(|i| v[i].as_f64().expect("a number"))
}

/// The position the arena's newest status line gives, cm.
fn logged_position_cm(lines: &[String]) -> Option<[f64; 3]> {
    let line = lines.iter().rev().find(|l| l.contains("position ("))?;
    let inside = line.split("position (").nth(1)?.split(')').next()?;
    let v: Vec<f64> = inside
        .split(',')
        .filter_map(|x| x.trim().parse().ok())
        .collect();
    (v.len() == 3).then(|| [v[0], v[1], v[2]])
}

#[test]
fn the_station_flies_the_arena_binary_over_sockets_and_its_sigkill_leaves_the_drive_timed_out() {
    let dir = std::env::temp_dir().join(format!("beeline-binaries-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    let (mocap_port, drive_port) = (free_port(), free_port());
    let (mut arena, log) = start_arena(mocap_port, drive_port);
    let (mut station, addr) = start_station(&dir, mocap_port, drive_port);
    let s = status(addr, TOKEN);
    assert_eq!(s["vehicle"], "arena", "{s}");

    // Take-off on the arena's poses, then a hover on the hover trajectory.
    arm_and_take_off(addr, TOKEN);
    until(addr, "flying", |s| s["state"] == "flying");
    std::thread::sleep(Duration::from_secs(8));
    let s = status(addr, TOKEN);
    let links = &s["links"];
    assert_eq!(links["mocap"]["connected"], true, "{links}");
    assert!(
        links["drive"]["acks"].as_u64().expect("a count") > 0,
        "{links}"
    );
    let rms_m = xyz(&s["flight_rms_m"]);
    eprintln!("hover: the station's RMS {rms_m:?} m; links {links}");
    assert!(
        rms_m.iter().all(|e| *e < 0.005),
        "a stable hover within 5 mm per axis (measured, from the take-off's end): {rms_m:?}"
    );

    // A circle of 5 cm, blended in from the hover.
    let circle = r#"{"kind": "circle", "center_m": [0.0, 0.0, 0.1], "radius_m": 0.05,
        "rate_rad_s": 1.0, "phase_rad": 0.0, "yaw_rad": 0.0}"#;
    let put = http(addr, TOKEN, "PUT", "/api/trajectory", Some(circle));
    assert!(matches!(put, Some((200, _))), "{put:?}");
    std::thread::sleep(Duration::from_secs(8));
    let s = status(addr, TOKEN);
    assert_eq!(s["state"], "flying", "{s}");
    let p = xyz(&s["position_m"]);
    let radius_m = p[0].hypot(p[1]);
    assert!((radius_m - 0.05).abs() < 0.01, "on the circle: {p:?}");

    // SIGKILL: no zero burst, no goodbye; the packets just stop.
    station.0.kill().expect("SIGKILL");
    let _ = station.0.wait();
    let started = Instant::now();
    let timeout_line = loop {
        let found = log
            .lock()
            .expect("not poisoned")
            .iter()
            .find(|l| l.contains("drive timeout at t ="))
            .cloned();
        if let Some(line) = found {
            break line;
        }
        assert!(started.elapsed() < WAIT, "the arena never timed out");
        std::thread::sleep(Duration::from_millis(20));
    };
    let silence_ms: f64 = timeout_line
        .split("no valid packet for ")
        .nth(1)
        .and_then(|rest| rest.split(" ms").next())
        .and_then(|ms| ms.trim().parse().ok())
        .unwrap_or_else(|| panic!("no silence in {timeout_line:?}"));
    let timeout_ms = protocol::drive::DRIVE_TIMEOUT_S * 1e3;
    let tick_ms = controller::flight::CONTROL_PERIOD_S * 1e3;
    // The log prints the silence to 0.1 ms: a silence just past the timeout reads as the
    // timeout itself ("20.0 ms"), so the printed value is at least the timeout, and at most one
    // tick more.
    assert!(
        silence_ms >= timeout_ms && silence_ms <= timeout_ms + tick_ms + 0.05,
        "outputs zeroed after {silence_ms} ms of silence: {timeout_line}"
    );
    // Without thrust the vehicle falls to the floor.
    let started = Instant::now();
    loop {
        let z_cm = logged_position_cm(&log.lock().expect("not poisoned")).map(|p| p[2]);
        if z_cm.is_some_and(|z| z < 1.0) {
            break;
        }
        assert!(
            started.elapsed() < WAIT,
            "the vehicle never came down: {z_cm:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let term = Command::new("kill")
        .args(["-TERM", &arena.0.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(term.success());
    let status = arena.0.wait().expect("waits");
    assert!(status.success(), "{status:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
