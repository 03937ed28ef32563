//! The `beeline` binary killed with SIGKILL in mid-flight while it records: the file left on
//! disk reads up to within a second of the kill, and `beeline recordings recover` writes a
//! complete, indexed copy of it.

mod common;

use std::process::Command;
use std::time::Duration;

use common::{arm_and_take_off, http, start_station};

#[test]
fn a_recording_cut_by_sigkill_reads_up_to_its_last_second_and_recovers_complete() {
    let (dir, config, recordings) = common::recording_station_config("rec-kill");
    let (mut station, addr) = start_station(&config);
    arm_and_take_off(addr);
    std::thread::sleep(Duration::from_secs(3));
    let (_, status) = http(addr, "GET", "/api/status", None).expect("status");
    let status: serde_json::Value = serde_json::from_str(&status).expect("JSON");
    assert_eq!(status["recording"]["state"], "recording", "{status}");
    let tick_before = status["tick"].as_u64().expect("a tick");
    station.0.kill().expect("SIGKILL");
    let _ = station.0.wait();

    let name = status["recording"]["file"].as_str().expect("a file name");
    let path = recordings.join(name);
    let bytes = std::fs::read(&path).expect("the file is on disk");
    let cut = recorder::read(&bytes).expect("a cut file reads");
    assert!(cut.cut, "no summary: the station never finished it");
    let last = cut.samples.last().expect("records").tick;
    assert!(
        last + 2000 >= tick_before,
        "the file reaches tick {last}, the station was at {tick_before} (2000 ticks = 1 s)"
    );
    assert!(
        cut.samples.windows(2).all(|w| w[1].tick == w[0].tick + 1),
        "no gap up to the cut"
    );
    // Listed as cut, with its start and its length up to its last whole second.
    let listed = server::recording::files::list(&recordings, None).expect("lists");
    let entry = listed.iter().find(|e| e.name == name).expect("listed");
    assert_eq!(entry.state, protocol::recordings::RecordingFileState::Cut);
    let summary = entry
        .summary
        .as_ref()
        .expect("the summary of its last second");
    let first = &cut.samples[0];
    assert_eq!(summary.started_unix_ms, first.unix_time_ns / 1_000_000);
    let recorded_s = cut.samples.last().expect("records").time_s - first.time_s;
    assert!(
        summary.duration_s >= 1.0 && summary.duration_s <= recorded_s + 1e-9,
        "{summary:?}: the file holds {recorded_s} s"
    );
    assert!(
        recorded_s - summary.duration_s <= 1.5,
        "about a second behind the file at most: {summary:?}, {recorded_s} s"
    );

    let recovered = path.with_extension("recovered.mcap");
    let out = Command::new(env!("CARGO_BIN_EXE_beeline"))
        .args(["recordings", "recover"])
        .arg(&path)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let fixed = std::fs::read(&recovered).expect("the copy");
    assert!(
        mcap::Summary::read(&fixed).expect("reads").is_some(),
        "complete and indexed"
    );
    let again = recorder::read(&fixed).expect("reads");
    assert!(!again.cut);
    assert_eq!(again.samples, cut.samples);
    let meta = recorder::read::metadata(&fixed);
    assert_eq!(meta["beeline.flight"]["vehicle"], "sim");
    let _ = std::fs::remove_dir_all(&dir);
}
