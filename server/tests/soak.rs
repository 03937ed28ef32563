//! The soak's short version (issue 17 §7): `beeline serve` flies for two minutes under the
//! load mix of `beeline-load` (16 WebSocket clients at 100 Hz, one at 2 kHz, 50 REST requests
//! a second, the operator's flight: hover then circle), its process sampled every 10 s; after a
//! 30-s warm-up its resident memory grows by less than 5 MB and its descriptors and threads
//! not at all. The hour's version is the same command with `--seconds 3600 --sample-every-s
//! 60` (README, *Soak*).
//!
//! `beeline-load` is the workspace's binary beside `beeline` in the target folder (`cargo
//! xtask test` builds both).

mod common;

use std::process::{Command, Stdio};

use common::{TOKEN, start_station};

/// Flight under load, s.
const SECONDS: &str = "120";

#[test]
fn two_minutes_under_load_grow_the_stations_memory_by_under_5_mb_and_its_descriptors_and_threads_not_at_all()
 {
    let load =
        std::path::PathBuf::from(env!("CARGO_BIN_EXE_beeline")).with_file_name("beeline-load");
    assert!(
        load.is_file(),
        "{} is missing: run the workspace's tests (cargo xtask test), which build it",
        load.display()
    );
    let dir = std::env::temp_dir().join(format!("beeline-soak-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch folder");
    let config = dir.join("station.toml");
    std::fs::write(
        &config,
        format!(
            "[server]\nstate_dir = \"{}\"\n[loop]\nrealtime_priority = false\npin_core = false\n\
             [vehicle]\ntrim = \"none\"\n[recording]\ndir = \"{}\"\n",
            dir.join("state").display(),
            dir.join("recordings").display()
        ),
    )
    .expect("writes the configuration");
    let (station, addr) = start_station(&config);
    let out = Command::new(&load)
        .args([
            "--addr",
            &addr.to_string(),
            "--token",
            TOKEN,
            "--seconds",
            SECONDS,
        ])
        .args([
            "--probe-seconds",
            "0.5",
            "--sample-every-s",
            "10",
            "--warm-up-s",
            "30",
        ])
        .args(["--station-pid", &station.0.id().to_string()])
        .stdin(Stdio::null())
        .stderr(Stdio::inherit())
        .output()
        .expect("runs beeline-load");
    assert!(out.status.success(), "beeline-load failed");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("a JSON report");
    let after = &report["station_process"]["after_warm_up"];
    eprintln!("soak: {after}; loop {}", report["loop"]);
    assert!(after["samples"].as_u64().expect("samples") >= 8, "{report}");
    let rss_growth_mb = after["rss_growth_mb"].as_f64().expect("a number");
    assert!(
        rss_growth_mb < 5.0,
        "RSS grew by {rss_growth_mb} MB: {report}"
    );
    assert!(
        after["fds_growth"].as_i64().expect("a number") <= 0,
        "descriptors grew: {report}"
    );
    assert!(
        after["threads_growth"].as_i64().expect("a number") <= 0,
        "threads grew: {report}"
    );
    drop(station);
    let _ = std::fs::remove_dir_all(&dir);
}
