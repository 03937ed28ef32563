//! The flight loop with the recorder on and off, side by side in one run (issue 14): a station
//! in-process, paced at real time, flying the simulated Bee++'s hover for 20 s each way; every
//! second the loop's own timing (the step's median and maximum, the wake-up lateness p99,
//! overruns) is read from the status. With the recorder on, every tick goes to a file in the
//! system's temporary folder.
//!
//! `cargo bench -p server --bench recorder_on_off`

use std::time::Duration;

use protocol::api::LoopTiming;
use tests::{TOKEN, request, start, test_config};

const SECONDS: usize = 20;

async fn fly(recording: bool) -> (Vec<LoopTiming>, u64, u64) {
    let dir = std::env::temp_dir().join(format!("beeline-bench-rec-{}", std::process::id()));
    let mut config = test_config(1.0);
    config.recording.enabled = recording;
    config.recording.dir = dir.clone();
    let station = start(&config).await;
    loop {
        let r = request(&station, "POST", "/api/flight/arm", Some(TOKEN), None).await;
        if r.status == 200 {
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let r = request(&station, "POST", "/api/flight/takeoff", Some(TOKEN), None).await;
    assert_eq!(r.status, 200, "{}", r.text);
    let mut timings = Vec::new();
    for _ in 0..SECONDS {
        tokio::time::sleep(Duration::from_secs(1)).await;
        timings.push(station.hub.status().timing);
    }
    let status = station.hub.status();
    let dropped = status.recording.dropped_samples;
    let bytes = status.recording.bytes;
    station.stop().await;
    let _ = std::fs::remove_dir_all(&dir);
    (timings, dropped, bytes)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn row(name: &str, t: &[LoopTiming]) {
    let worst = |f: fn(&LoopTiming) -> f64| t.iter().map(f).fold(0.0, f64::max);
    println!(
        "{name:>13}: step median {:.1} µs (median of 1-s windows), step max {:.0} µs, lateness p99 \
         {:.1} µs (median window) / {:.0} µs (worst), overruns {}",
        median(t.iter().map(|x| x.step_median_us).collect()),
        worst(|x| x.step_max_us),
        median(t.iter().map(|x| x.lateness_p99_us).collect()),
        worst(|x| x.lateness_p99_us),
        t.iter().map(|x| u64::from(x.overruns)).sum::<u64>()
    );
}

fn main() {
    if std::env::args().any(|a| a == "--test") {
        return;
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("a runtime");
    let (off, _, _) = rt.block_on(fly(false));
    let (on, dropped, bytes) = rt.block_on(fly(true));
    println!("{SECONDS} s of hover each, paced at real time:");
    row("recorder off", &off);
    row("recorder on", &on);
    #[expect(clippy::cast_precision_loss, reason = "megabytes")]
    let mb = bytes as f64 / 1e6;
    println!("recorder on: {mb:.1} MB written, {dropped} ticks dropped");
}
