//! The `beeline` binary killed with SIGKILL in mid-flight while it records: the file left on
//! disk reads up to within a second of the kill, and `beeline recordings recover` writes a
//! complete, indexed copy of it.

mod common;

use std::process::Command;
use std::time::Duration;

use common::{arm_and_take_off, http, start_station};

#[test]
fn a_recording_cut_by_sigkill_reads_up_to_its_last_second_and_recovers_complete() {
    let dir = std::env::temp_dir().join(format!("beeline-rec-kill-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let recordings = dir.join("recordings");
    std::fs::create_dir_all(&dir).expect("scratch folder");
    let config = dir.join("station.toml");
    std::fs::write(
        &config,
        format!(
            "[loop]\nrealtime_priority = false\npin_core = false\n[vehicle]\ntrim = \"none\"\n\
             [recording]\ndir = \"{}\"\n",
            recordings.display()
        ),
    )
    .expect("writes the configuration");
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
