//! A recorder whose writes start failing in mid-flight — the `beeline` process run under a file
//! size limit (`prlimit --fsize`), so that the recording's writes fail with EFBIG as on a full
//! disk — stops its file with the error in its status, while the flight loop never waits for
//! it: the loop keeps ticking and reports itself running throughout, the vehicle flies on and
//! lands on command, and what reached the disk reads back without a gap.

mod common;

use std::time::{Duration, Instant};

use common::{arm_and_take_off, http, start_station_under};
use serde_json::Value;

/// The file size limit, bytes: the recording's start and a few seconds of flight (about
/// 0.5 MB a second at 2 kHz).
const LIMIT_BYTES: u64 = 2_000_000;

fn status(addr: std::net::SocketAddr) -> Value {
    let (code, body) = http(addr, "GET", "/api/status", None).expect("the station answers");
    assert_eq!(code, 200, "{body}");
    serde_json::from_str(&body).expect("JSON")
}

#[test]
fn a_recording_whose_writes_fail_mid_flight_stops_and_the_flight_goes_on_without_waiting() {
    let (dir, config, recordings) = common::recording_station_config("rec-efbig");
    let fsize = format!("--fsize={LIMIT_BYTES}");
    let (station, addr) = start_station_under(&["prlimit", &fsize, "--"], &config);
    arm_and_take_off(addr);

    // Watched every 50 ms until the recorder fails: the loop runs all along.
    let started = Instant::now();
    let mut recorded = false;
    let failed = loop {
        let s = status(addr);
        assert_eq!(s["flight_loop"], "running", "{s}");
        match s["recording"]["state"].as_str() {
            Some("recording") => recorded = true,
            Some("failed") => break s,
            _ => {}
        }
        assert!(
            started.elapsed() < Duration::from_mins(1),
            "the recorder never failed: {}",
            s["recording"]
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(recorded, "the file was being written before it failed");
    let error = failed["recording"]["error"].as_str().expect("the error");
    assert!(error.contains("File too large"), "{error}");
    assert!(
        matches!(failed["state"].as_str(), Some("taking_off" | "flying")),
        "{failed}"
    );
    let name = failed["recording"]["file"]
        .as_str()
        .expect("the file's name");
    eprintln!(
        "failed at tick {}: {error}; timing {}",
        failed["tick"], failed["timing"]
    );

    // The flight goes on: the loop ticks on and reports itself running, and the vehicle
    // lands on command.
    let tick_failed = failed["tick"].as_u64().expect("a tick");
    let mut after = failed.clone();
    for _ in 0..20 {
        std::thread::sleep(Duration::from_millis(50));
        after = status(addr);
        assert_eq!(after["flight_loop"], "running", "{after}");
        assert!(
            matches!(after["state"].as_str(), Some("taking_off" | "flying")),
            "{after}"
        );
    }
    assert!(
        after["tick"].as_u64().expect("a tick") > tick_failed,
        "{after}"
    );
    assert_eq!(
        after["recording"]["state"], "failed",
        "no new file in the same flight"
    );
    eprintln!("a second later: timing {}", after["timing"]);
    let land = http(addr, "POST", "/api/flight/land", None);
    assert!(matches!(land, Some((200, _))), "{land:?}");
    let landed = Instant::now();
    while status(addr)["state"] != "landed" {
        assert!(landed.elapsed() < Duration::from_secs(30), "never landed");
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(station);

    // What reached the disk reads back, gap-free, up to where the writes failed.
    let bytes = std::fs::read(recordings.join(name)).expect("the file");
    assert!(bytes.len() as u64 <= LIMIT_BYTES);
    let contents = recorder::read(&bytes).expect("reads");
    assert!(contents.cut, "never finished");
    assert!(
        contents.samples.len() > 2000,
        "{} ticks",
        contents.samples.len()
    );
    assert!(
        contents
            .samples
            .windows(2)
            .all(|w| w[1].tick == w[0].tick + 1),
        "no gap"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
