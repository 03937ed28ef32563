//! The `beeline` binary killed with SIGKILL in mid-flight and started again: it comes back
//! disarmed, and says in an event that the last run ended uncleanly; after a clean stop
//! (SIGTERM) the next start says nothing of the kind.

mod common;

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use common::{arm_and_take_off, free_port, http, start_station_at};
use protocol::{EventKind, ServerMessage};

/// The warnings in the hello of a WebSocket connection to `addr`.
fn hello_warnings(addr: SocketAddr) -> Vec<String> {
    let runtime = tokio::runtime::Runtime::new().expect("a runtime");
    runtime.block_on(async {
        let client = tests::WsClient::connect_to(addr, "?rate_hz=0").await;
        let Some(ServerMessage::Hello { recent_events, .. }) = client.hello else {
            panic!("no hello");
        };
        recent_events
            .into_iter()
            .filter_map(|e| match e.kind {
                EventKind::Warning { message } => Some(message),
                _ => None,
            })
            .collect()
    })
}

fn status(addr: SocketAddr) -> serde_json::Value {
    let (_, body) = http(addr, "GET", "/api/status", None).expect("status");
    serde_json::from_str(&body).expect("JSON")
}

#[test]
fn a_station_killed_in_flight_restarts_disarmed_and_says_its_last_run_ended_uncleanly() {
    let dir = std::env::temp_dir().join(format!("beeline-restart-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    let state = dir.join("state");
    let config = dir.join("station.toml");
    std::fs::write(
        &config,
        format!(
            "[server]\nstate_dir = \"{}\"\n[loop]\nrealtime_priority = false\npin_core = false\n\
             preflight_s = 0\n[vehicle]\ntrim = \"none\"\n[recording]\nenabled = false\n",
            state.display()
        ),
    )
    .expect("writes the configuration");
    let addr: SocketAddr = format!("127.0.0.1:{}", free_port())
        .parse()
        .expect("an address");
    let marker = state.join(format!("station-{}.json", addr.port()));

    // A first run, in flight when it is killed.
    let mut first = start_station_at(addr, &[], &config);
    assert!(marker.is_file(), "the run is noted");
    assert!(
        hello_warnings(addr)
            .iter()
            .all(|w| !w.contains("uncleanly")),
        "a first start reports nothing"
    );
    arm_and_take_off(addr);
    std::thread::sleep(Duration::from_millis(500));
    assert_ne!(status(addr)["state"], "disarmed");
    first.0.kill().expect("SIGKILL");
    let _ = first.0.wait();
    assert!(marker.is_file(), "a killed station leaves its note");

    // The second run: disarmed, and told.
    let mut second = start_station_at(addr, &[], &config);
    let s = status(addr);
    assert_eq!(s["state"], "disarmed", "{s}");
    let warnings = hello_warnings(addr);
    assert!(
        warnings.iter().any(|w| w.contains("ended uncleanly")),
        "{warnings:?}"
    );
    // A clean stop removes the note; the third run reports nothing.
    let term = std::process::Command::new("kill")
        .args(["-TERM", &second.0.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(term.success());
    let started = Instant::now();
    while second.0.try_wait().expect("waits").is_none() {
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "no exit after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(!marker.exists(), "a clean stop removes the note");
    let _third = start_station_at(addr, &[], &config);
    assert!(
        hello_warnings(addr)
            .iter()
            .all(|w| !w.contains("uncleanly")),
        "after a clean stop"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
