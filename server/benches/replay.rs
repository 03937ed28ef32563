//! The replay targets of issue 14 on a one-hour recording: a file of 60 minutes at 2 kHz
//! (7.2 million records of a simulated circle flight, its viewer channels, an event every
//! 10 s) is written to the system's temporary folder, then `beeline replay FILE` is started as
//! its own process and driven over the WebSocket as the dashboard drives it:
//!
//! * open → first frame: from the connection's request to its first telemetry frame (the
//!   file is opened when the connection is), five times;
//! * seek: from a `replay_seek` to the sample of the tick it landed on (after the 60 s of
//!   history before it), at 30 flight times spread over the hour;
//! * the station's memory: its resident set (VmRSS) after all that, and its peak (VmHWM).
//!
//! Targets: open ≤ 2 s, seek ≤ 200 ms, RSS ≤ 200 MB.
//!
//! Then the offline tools on the same hour, each as its own process, with its time and its
//! peak resident set: `beeline export --csv` (every tick, and at 10 rows a second) and
//! `beeline recordings recover` of the file cut to its first half (both read the file a
//! buffer at a time).
//!
//! `cargo bench -p server --bench replay`

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use controller::flight::{FlightConfig, FlightState, Mode};
use controller::trajectory::Trajectory;
use protocol::{Event, EventKind, TelemetrySample};
use recorder::{FlightInfo, Recording, SyncFile};
use serde_json::json;
use sim::scenario::Scenario;
use sim::simulation::Simulation;
use tests::WsClient;

/// Ticks in the file: one hour at 2 kHz.
const TICKS: u64 = 7_200_000;
/// Ticks of real flight, repeated to fill the hour (two minutes).
const FLOWN: u64 = 240_000;
/// Seeks timed.
const SEEKS: usize = 30;

fn flight() -> Vec<TelemetrySample> {
    let mut sim = Simulation::new(
        FlightConfig::paper(),
        Mode::PAPER,
        Trajectory::paper_circle(),
        &Scenario::paper(),
        1,
    )
    .expect("the paper scenario");
    sim.arm_and_take_off().expect("takes off");
    (0..FLOWN)
        .map(|_| {
            let s = sim.step();
            TelemetrySample::from_flight(&s.flight, 0, Some(&s.truth))
        })
        .collect()
}

/// Writes the hour as the station would: chunks closed and the file synced every second.
fn write_hour(path: &Path) {
    let flown = flight();
    let started = Instant::now();
    let mut info = FlightInfo::default();
    info.fields.insert("vehicle".to_owned(), "sim".to_owned());
    let mut r = Recording::start(SyncFile::create(path).expect("creates"), &info).expect("starts");
    let mut seq = 0;
    for tick in 0..TICKS {
        let mut s = flown[(tick % FLOWN) as usize];
        s.tick = tick;
        #[expect(clippy::cast_precision_loss, reason = "ticks below 2^53")]
        let time_s = tick as f64 * 5e-4;
        s.time_s = time_s;
        s.unix_time_ns = 1_800_000_000_000_000_000 + tick * 500_000;
        if tick.is_multiple_of(20_000) {
            seq += 1;
            r.event(&Event {
                seq,
                tick,
                time_s,
                unix_ms: s.unix_time_ns / 1_000_000,
                who: "loop".to_owned(),
                kind: EventKind::StateChanged {
                    from: FlightState::Flying,
                    to: FlightState::Flying,
                },
            })
            .expect("writes");
        }
        r.sample(&s).expect("writes");
        if (tick + 1).is_multiple_of(2000) {
            r.keep_safe(true).expect("syncs");
        }
    }
    r.finish(&BTreeMap::new()).expect("finishes");
    let bytes = std::fs::metadata(path).expect("a file").len();
    #[expect(clippy::cast_precision_loss, reason = "a size for display")]
    let gb = bytes as f64 / 1e9;
    println!(
        "wrote one hour ({TICKS} ticks, {seq} events): {gb:.2} GB in {:.0} s",
        started.elapsed().as_secs_f64()
    );
}

/// `VmRSS` and `VmHWM` of process `pid`, MB.
fn memory_mb(pid: u32) -> (f64, f64) {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    let kb = |key: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    (kb("VmRSS:") / 1e3, kb("VmHWM:") / 1e3)
}

fn stats(name: &str, mut ms: Vec<f64>) {
    ms.sort_by(f64::total_cmp);
    println!(
        "{name}: median {:.0} ms, p95 {:.0} ms, max {:.0} ms ({} runs)",
        ms[ms.len() / 2],
        ms[(ms.len() * 95 / 100).min(ms.len() - 1)],
        ms[ms.len() - 1],
        ms.len()
    );
}

async fn measure(addr: SocketAddr, pid: u32) {
    let mut opens = Vec::new();
    for _ in 0..5 {
        let started = Instant::now();
        let mut c = WsClient::connect_to(addr, "?rate_hz=500").await;
        assert!(
            c.until(Duration::from_secs(30), |_| true).await,
            "a first frame"
        );
        opens.push(started.elapsed().as_secs_f64() * 1e3);
    }
    stats("open → first frame", opens);
    let mut c = WsClient::connect_to(addr, "?rate_hz=500").await;
    let (ok, r) = c.call(json!({"type": "replay_pause"})).await;
    assert!(ok, "{r}");
    let mut seeks = Vec::new();
    // Spread over the hour, in an order that jumps back and forth (a fixed permutation).
    for i in 0..SEEKS {
        #[expect(clippy::cast_precision_loss, reason = "small counts")]
        let t = ((i * 17) % SEEKS) as f64 / SEEKS as f64 * 3590.0 + 7.3;
        let started = Instant::now();
        let (ok, r) = c.call(json!({"type": "replay_seek", "time_s": t})).await;
        assert!(ok, "{r}");
        let tick = r["tick"].as_u64().expect("a tick");
        assert!(
            c.until(Duration::from_secs(30), |s| s.tick == tick).await,
            "the sample of the tick it landed on"
        );
        seeks.push(started.elapsed().as_secs_f64() * 1e3);
    }
    stats("seek → its sample (with 60 s of history)", seeks);
    let (rss, hwm) = memory_mb(pid);
    println!("station memory: VmRSS {rss:.0} MB now, VmHWM {hwm:.0} MB at most");
}

/// Runs `beeline ARGS…` to its end: seconds taken and its peak resident set (VmHWM, read
/// every 20 ms while it runs), MB.
fn run_measured(args: &[std::ffi::OsString]) -> (f64, f64) {
    let started = Instant::now();
    let mut child = Command::new(env!("CARGO_BIN_EXE_beeline"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("starts beeline");
    let mut peak_mb: f64 = 0.0;
    let status = loop {
        if let Some(status) = child.try_wait().expect("waits") {
            break status;
        }
        let (_, hwm) = memory_mb(child.id());
        if hwm.is_finite() {
            peak_mb = peak_mb.max(hwm);
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert!(status.success(), "beeline {args:?} failed");
    (started.elapsed().as_secs_f64(), peak_mb)
}

/// The offline tools on the hour at `path`.
fn offline_tools(path: &Path, dir: &Path) {
    let csv = dir.join("hour.csv");
    for rate in [None, Some("10")] {
        let mut args: Vec<std::ffi::OsString> = vec![
            "export".into(),
            path.into(),
            "--csv".into(),
            csv.clone().into(),
        ];
        if let Some(r) = rate {
            args.extend(["--rate".into(), r.into()]);
        }
        let (s, mb) = run_measured(&args);
        let csv_mb = std::fs::metadata(&csv).map_or(0, |m| m.len()) as f64 / 1e6;
        println!(
            "export of the hour ({} rows/s, {csv_mb:.0} MB of CSV): {s:.1} s, VmHWM {mb:.0} MB",
            rate.unwrap_or("2000")
        );
        let _ = std::fs::remove_file(&csv);
    }
    let cut = dir.join("cut.mcap");
    let bytes = std::fs::metadata(path).expect("the hour").len();
    {
        use std::io::{Read, Write};
        let mut from = std::fs::File::open(path).expect("opens").take(bytes / 2);
        let mut to = std::fs::File::create(&cut).expect("creates");
        let mut buf = vec![0u8; 1 << 20];
        loop {
            let n = from.read(&mut buf).expect("reads");
            if n == 0 {
                break;
            }
            to.write_all(&buf[..n]).expect("writes");
        }
    }
    let out = dir.join("cut.recovered.mcap");
    let (s, mb) = run_measured(&[
        "recordings".into(),
        "recover".into(),
        cut.clone().into(),
        "--out".into(),
        out.into(),
    ]);
    println!(
        "recover of the first half ({:.2} GB): {s:.1} s, VmHWM {mb:.0} MB",
        bytes as f64 / 2e9
    );
}

fn main() {
    if std::env::args().any(|a| a == "--test") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("beeline-bench-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a folder");
    let path = dir.join("hour.mcap");
    write_hour(&path);
    let addr: SocketAddr = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").expect("binds");
        l.local_addr().expect("an address")
    };
    let mut child = Command::new(env!("CARGO_BIN_EXE_beeline"))
        .arg("replay")
        .arg(&path)
        .args(["--addr", &addr.to_string()])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("starts beeline replay");
    let runtime = tokio::runtime::Runtime::new().expect("a runtime");
    runtime.block_on(async {
        let started = Instant::now();
        while tokio::net::TcpStream::connect(addr).await.is_err() {
            assert!(started.elapsed() < Duration::from_mins(1), "never listened");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        println!(
            "beeline replay listening {:.0} ms after it started (the file checked once)",
            started.elapsed().as_secs_f64() * 1e3
        );
        measure(addr, child.id()).await;
    });
    let _ = child.kill();
    let _ = child.wait();
    offline_tools(&path, &dir);
    let _ = std::fs::remove_dir_all(&dir);
}
