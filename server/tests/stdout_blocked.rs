//! The `beeline` binary with its standard output into a pipe that nobody reads: once the pipe
//! is full, every log line would block the thread that writes it. The station must go on
//! answering, kill and status included (issue 11: after about 250 events the API used to stop
//! answering for as long as the pipe stayed full).

mod common;

use std::net::SocketAddr;
use std::process::{Command, Stdio};

use common::{ChildStation, free_port, http, wait_until_answering};

const TOKEN: &str = common::TOKEN;

#[test]
fn kill_and_status_answer_while_standard_output_is_not_read() {
    let dir = std::env::temp_dir().join(format!("beeline-stdout-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch folder");
    let config = dir.join("station.toml");
    std::fs::write(
        &config,
        "[server]\ntrack_runs = false\n[loop]\nrealtime_priority = false\npin_core = false\n[vehicle]\ntrim = \"none\"\n\
         [recording]\nenabled = false\n",
    )
    .expect("writes the configuration");
    let addr: SocketAddr = format!("127.0.0.1:{}", free_port())
        .parse()
        .expect("an address");
    let child = Command::new(env!("CARGO_BIN_EXE_beeline"))
        .args(["serve", "--addr", &addr.to_string(), "--token", TOKEN])
        .arg("--config")
        .arg(&config)
        .env("RUST_LOG", "info")
        .stdin(Stdio::null())
        // A pipe nobody reads: it fills after about 64 KiB.
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("starts beeline");
    let _station = ChildStation(child);
    wait_until_answering(addr);
    // Every applied change is an event and a log line of a few hundred bytes: 1500 of them are
    // several times what the pipe holds.
    for i in 0..1500 {
        let value = if i % 2 == 0 { 3.0 } else { 3.5 };
        let body = format!("{{\"flight.takeoff_duration_s\": {value}}}");
        let answer = http(addr, "PATCH", "/api/params", Some(&body));
        assert!(
            answer.as_ref().is_some_and(|(code, _)| *code == 200),
            "change {i} was not answered in time: {answer:?}"
        );
    }
    let status = http(addr, "GET", "/api/status", None).expect("status answers");
    assert_eq!(status.0, 200);
    let kill = http(addr, "POST", "/api/flight/kill", None).expect("kill answers");
    assert_eq!(kill.0, 200, "{kill:?}");
    assert!(kill.1.contains("\"killed\""), "{kill:?}");
    let status = http(addr, "GET", "/api/status", None).expect("status answers");
    assert!(status.1.contains("\"state\":\"killed\""), "{status:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
