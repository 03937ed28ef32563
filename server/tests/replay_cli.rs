//! `beeline replay FILE`: a station that flies nothing — every WebSocket connection replays
//! the file, REST commands (kill too) are refused as `replaying`, the status says so; a file
//! that cannot be replayed stops it before it listens, saying how to recover it.

mod common;

use std::net::SocketAddr;
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{ChildStation, TOKEN, free_port, http, wait_until_answering};

/// `beeline fly --mcap` for `seconds` into `out` (its `flight.mcap`).
fn fly(out: &std::path::Path, seconds: &str) {
    let flown = Command::new(env!("CARGO_BIN_EXE_beeline"))
        .args([
            "fly",
            "--duration",
            seconds,
            "--trim",
            "none",
            "--mcap",
            "--out",
        ])
        .arg(out)
        .output()
        .expect("runs");
    assert!(
        flown.status.success(),
        "{}",
        String::from_utf8_lossy(&flown.stderr)
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn beeline_replay_plays_the_file_to_every_connection_and_flies_nothing() {
    let dir = tests::scratch_dir("replay-cli");
    fly(dir.path(), "2");
    let file = dir.join("flight.mcap");

    let addr: SocketAddr = format!("127.0.0.1:{}", free_port())
        .parse()
        .expect("an address");
    let child = Command::new(env!("CARGO_BIN_EXE_beeline"))
        .arg("replay")
        .arg(&file)
        .args(["--addr", &addr.to_string(), "--token", TOKEN])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("starts");
    let _station = ChildStation(child);
    wait_until_answering(addr);

    // Any connection replays the file; so does one that names it.
    for query in ["?rate_hz=100", "?rate_hz=100&replay=flight.mcap"] {
        let mut viewer = tests::WsClient::connect_to(addr, query).await;
        viewer.pump_for(Duration::from_millis(500)).await;
        let info = viewer.replay.as_ref().expect("replay_opened");
        assert_eq!(info.name, "flight.mcap");
        assert_eq!(info.start_tick, 0, "a headless flight starts at tick 0");
        assert!(!viewer.samples.is_empty(), "{query}: the records play");
        assert_eq!(viewer.samples[0].tick, 0);
    }
    assert_eq!(
        tests::ws_refusal(addr, "?replay=other.mcap").await,
        Some(404),
        "only its own file"
    );

    // It flies nothing: commands and kill are refused by name, the status says why.
    for path in ["/api/flight/arm", "/api/flight/kill"] {
        let (status, body) = http(addr, "POST", path, None).expect("an answer");
        assert_eq!(status, 409, "{path}: {body}");
        assert!(
            body.contains("replaying") && body.contains("flight.mcap"),
            "{body}"
        );
    }
    let (status, body) = http(addr, "GET", "/api/status", None).expect("an answer");
    assert_eq!(status, 200);
    let s: serde_json::Value = serde_json::from_str(&body).expect("JSON");
    assert_eq!(s["vehicle"], "replay", "{s}");
    assert_eq!(s["flight_loop"], "stopped", "{s}");
}

#[test]
fn a_file_that_cannot_be_replayed_stops_beeline_replay_with_the_way_to_recover_it() {
    let dir = tests::scratch_dir("replay-cli-cut");
    fly(dir.path(), "1");
    let bytes = std::fs::read(dir.join("flight.mcap")).expect("the recording");
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("writes");
    let out = Command::new(env!("CARGO_BIN_EXE_beeline"))
        .arg("replay")
        .arg(&cut)
        .args(["--addr", &format!("127.0.0.1:{}", free_port())])
        .output()
        .expect("runs");
    assert!(!out.status.success(), "refused");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("cut.mcap cannot be replayed") && stderr.contains("recordings recover"),
        "{stderr}"
    );
}
