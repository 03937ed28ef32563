//! `beeline-load`: the ground station's load test (issue 4's performance figures).
//!
//! Against a running `beeline serve`, it connects 16 WebSocket clients at 100 Hz and one at
//! 2 kHz (binary telemetry), polls `GET /api/status` at 50 requests/s, and flies: auth, arm,
//! take off, hover, then the circle, for `--seconds` of flight. It measures the telemetry
//! latency from the tick (the sample's source stamp) to receipt, and collects the loop's own
//! per-second timing windows from the status. With `--foxglove N`, N Foxglove WebSocket clients
//! (`/foxglove`) subscribe to every channel at `--foxglove-rate-hz` beside that load, and their
//! latency (the record's Message Data stamp, the tick's wall clock, to receipt) is measured too.
//! Before the load it probes the machine's own scheduling noise (a thread that only reads the
//! clock). With `--station-pid`, it samples the station's resident memory, open descriptors and
//! threads through the flight and reports their growth after a warm-up (a soak: `--seconds
//! 3600 --sample-every-s 60`). Prints one JSON report.
//!
//! `cargo run --release -p tests --bin beeline-load -- --addr 127.0.0.1:8080 --token T --seconds 60`

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use futures_util::{SinkExt, StreamExt};
use protocol::api::LoopTiming;
use protocol::telemetry::decode_frame;
use serde_json::json;
use tokio::sync::Mutex;
use tokio_tungstenite::tungstenite::Message;

/// The load test's settings.
#[derive(Debug, clap::Parser)]
#[command(
    name = "beeline-load",
    about = "Load test of a running `beeline serve`."
)]
struct Args {
    /// The station's address.
    #[arg(long, default_value = "127.0.0.1:8080")]
    addr: String,
    /// The operator token the station printed.
    #[arg(long)]
    token: String,
    /// Seconds of flight under load.
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// WebSocket clients at 100 Hz (one more takes 2 kHz).
    #[arg(long = "clients", default_value_t = 16)]
    slow_clients: usize,
    /// Foxglove WebSocket clients (`/foxglove`), each subscribed to every channel.
    #[arg(long, default_value_t = 0)]
    foxglove: usize,
    /// The rate of the Foxglove clients' sample channels, Hz.
    #[arg(long, default_value_t = 500.0)]
    foxglove_rate_hz: f64,
    /// Seconds of the scheduling-noise probe before the load.
    #[arg(long, default_value_t = 5.0)]
    probe_seconds: f64,
    /// The station's process id (same machine): its resident memory, open descriptors and
    /// threads are sampled every `--sample-every-s` through the flight (a soak).
    #[arg(long)]
    station_pid: Option<u32>,
    /// Seconds between the station's samples.
    #[arg(long, default_value_t = 60.0)]
    sample_every_s: f64,
    /// The samples before this many seconds of flight are the warm-up (not compared).
    #[arg(long, default_value_t = 60.0)]
    warm_up_s: f64,
}

/// The probe that ran beside the loaded loop, and the loop's lateness against it: the median
/// over one-second windows of each one's p99 (the loop's from its timing, the probe's from its
/// wake-ups), and their ratio — what the loop adds beyond what the machine imposes.
fn machine_beside(
    probe: &server::doctor::ProbeResult,
    timings: &[LoopTiming],
) -> serde_json::Value {
    let mut loop_p99: Vec<f64> = timings.iter().map(|t| t.lateness_p99_us).collect();
    let mut probe_p99 = probe.window_p99_us.clone();
    let loop_median = controller::metrics::quantile(&mut loop_p99, 0.5);
    let probe_median = controller::metrics::quantile(&mut probe_p99, 0.5);
    json!({
        "wakeups": probe.wakeups,
        "p50_us": probe.p50_us,
        "p99_us": probe.p99_us,
        "p999_us": probe.p999_us,
        "max_us": probe.max_us,
        "missed": probe.missed,
        "loop_lateness_p99_us_median_window": loop_median,
        "probe_lateness_p99_us_median_window": probe_median,
        "loop_over_probe": loop_median.zip(probe_median).map(|(l, p)| l / p.max(1.0)),
    })
}

/// One sample of the station's process: resident memory, open descriptors, threads.
#[derive(Debug, Clone, Copy)]
struct ProcessSample {
    at_s: f64,
    rss_mb: f64,
    fds: usize,
    threads: usize,
}

/// The station process `pid` now, `at_s` into the flight; `None` when it is gone.
fn sample_process(pid: u32, at_s: f64) -> Option<ProcessSample> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let kb = |key: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
    };
    let count = |dir: &str| std::fs::read_dir(format!("/proc/{pid}/{dir}")).map(Iterator::count);
    Some(ProcessSample {
        at_s,
        rss_mb: kb("VmRSS:")? / 1e3,
        fds: count("fd").ok()?,
        threads: count("task").ok()?,
    })
}

/// Samples process `pid` every `every` until `stop`.
async fn soak(pid: u32, every: Duration, stop: Arc<AtomicBool>) -> Vec<ProcessSample> {
    let started = Instant::now();
    let mut samples = Vec::new();
    let mut tick = tokio::time::interval(every);
    while !stop.load(Ordering::Relaxed) {
        tick.tick().await;
        // Only while the load runs: once it stops, its connections close.
        if let Some(s) = sample_process(pid, started.elapsed().as_secs_f64())
            .filter(|_| !stop.load(Ordering::Relaxed))
        {
            samples.push(s);
        }
    }
    samples
}

/// What the soak's samples say after the warm-up: the growth of each figure from the first
/// sample after it to the last.
fn soak_report(samples: &[ProcessSample], warm_up_s: f64) -> serde_json::Value {
    let listed: Vec<serde_json::Value> = samples
        .iter()
        .map(|s| json!({"at_s": s.at_s, "rss_mb": s.rss_mb, "fds": s.fds, "threads": s.threads}))
        .collect();
    let after: Vec<&ProcessSample> = samples.iter().filter(|s| s.at_s >= warm_up_s).collect();
    let (Some(first), Some(last)) = (after.first(), after.last()) else {
        return json!({"samples": listed, "after_warm_up": null});
    };
    let peak_rss = after.iter().map(|s| s.rss_mb).fold(0.0, f64::max);
    json!({
        "samples": listed,
        "warm_up_s": warm_up_s,
        "after_warm_up": {
            "samples": after.len(),
            "rss_growth_mb": last.rss_mb - first.rss_mb,
            "rss_peak_mb": peak_rss,
            "fds_growth": i64::try_from(last.fds).unwrap_or(0) - i64::try_from(first.fds).unwrap_or(0),
            "threads_growth": i64::try_from(last.threads).unwrap_or(0) - i64::try_from(first.threads).unwrap_or(0),
        },
    })
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// Nearest-rank percentiles of `v` (reordered in place), in the unit of `v`.
fn percentiles(v: &mut [f64]) -> serde_json::Value {
    let n = v.len();
    let mut at = |q: f64| controller::metrics::quantile(v, q);
    match (at(0.5), at(0.99), at(1.0)) {
        (Some(p50), Some(p99), Some(max)) => json!({"n": n, "p50": p50, "p99": p99, "max": max}),
        _ => json!(null),
    }
}

/// The machine's own scheduling noise: a thread that only reads the clock in a loop for `d`,
/// and the gaps it sees between consecutive readings (time it was not running). Whatever the
/// flight loop does, its wake-ups cannot be more punctual than this.
fn probe_scheduling_gaps(d: Duration) -> serde_json::Value {
    let start = Instant::now();
    let mut last = start;
    let thresholds_us = [50_u64, 200, 1000, 5000, 20000];
    let mut over = [0_u64; 5];
    let mut max = Duration::ZERO;
    while last - start < d {
        let now = Instant::now();
        let gap = now - last;
        max = max.max(gap);
        for (n, t) in over.iter_mut().zip(thresholds_us) {
            if gap > Duration::from_micros(t) {
                *n += 1;
            }
        }
        last = now;
    }
    json!({"seconds": d.as_secs_f64(), "gaps_over_50us": over[0], "gaps_over_200us": over[1],
        "gaps_over_1ms": over[2], "gaps_over_5ms": over[3], "gaps_over_20ms": over[4],
        "max_gap_us": max.as_secs_f64() * 1e6})
}

type Ws =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

async fn connect(addr: &str, rate_hz: u32) -> Ws {
    // No late-joiner history: its samples are old by design, not late.
    let url = format!("ws://{addr}/api/ws?rate_hz={rate_hz}&format=binary&history=false");
    tokio_tungstenite::connect_async_with_config(url, None, true)
        .await
        .expect("WebSocket connects")
        .0
}

/// Receives telemetry until `stop`, recording tick-to-receipt latency in ms and the skip count.
async fn watch(mut ws: Ws, stop: Arc<AtomicBool>) -> (Vec<f64>, u64, u64) {
    let mut latencies = Vec::new();
    let (mut skipped, mut samples) = (0, 0);
    while !stop.load(Ordering::Relaxed) {
        let Ok(Some(Ok(m))) = tokio::time::timeout(Duration::from_millis(200), ws.next()).await
        else {
            continue;
        };
        if let Message::Binary(b) = m {
            let received = now_ns();
            if let Ok(frame) = decode_frame(&b) {
                skipped += frame.skipped;
                for s in frame.samples {
                    samples += 1;
                    latencies.push(received.saturating_sub(s.unix_time_ns) as f64 * 1e-6);
                }
            }
        }
    }
    (latencies, samples, skipped)
}

/// A Foxglove client: connects with `foxglove.websocket.v1`, subscribes to every advertised
/// channel (the sample channels at `rate_hz`), and receives until `stop`. Returns the record's
/// tick-to-receipt latencies in ms, the messages received and the skip warnings.
async fn foxglove(addr: String, rate_hz: f64, stop: Arc<AtomicBool>) -> (Vec<f64>, u64, u64) {
    use tokio_tungstenite::tungstenite::client::IntoClientRequest as _;
    let mut request = format!("ws://{addr}/foxglove")
        .into_client_request()
        .expect("a request");
    request.headers_mut().insert(
        "sec-websocket-protocol",
        "foxglove.websocket.v1".parse().expect("a header"),
    );
    let (mut ws, _) = tokio_tungstenite::connect_async(request)
        .await
        .expect("Foxglove connects");
    let mut record_channel = None;
    // serverInfo, then advertise.
    while record_channel.is_none() {
        let Some(Ok(Message::Text(t))) = ws.next().await else {
            panic!("the Foxglove endpoint closed before advertising");
        };
        let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap_or_default();
        if v["op"] != "advertise" {
            continue;
        }
        let mut subscriptions = Vec::new();
        for (i, ch) in v["channels"].as_array().into_iter().flatten().enumerate() {
            let mut entry = json!({"id": i, "channelId": ch["id"]});
            if ch["topic"] != "/beeline/events" {
                entry["rateHz"] = rate_hz.into();
            }
            if ch["topic"] == "/beeline/record" {
                record_channel = Some(u32::try_from(i).unwrap_or(0));
            }
            subscriptions.push(entry);
        }
        let op = json!({"op": "subscribe", "subscriptions": subscriptions});
        ws.send(Message::Text(op.to_string().into()))
            .await
            .expect("subscribes");
    }
    let record = record_channel.unwrap_or(0);
    let (mut latencies, mut messages, mut skip_warnings) = (Vec::new(), 0, 0);
    while !stop.load(Ordering::Relaxed) {
        let Ok(Some(Ok(m))) = tokio::time::timeout(Duration::from_millis(200), ws.next()).await
        else {
            continue;
        };
        match m {
            Message::Binary(b) if b.len() >= 13 && b[0] == 0x01 => {
                messages += 1;
                let subscription = u32::from_le_bytes([b[1], b[2], b[3], b[4]]);
                if subscription == record {
                    let mut stamp = [0_u8; 8];
                    stamp.copy_from_slice(&b[5..13]);
                    let stamp = u64::from_le_bytes(stamp);
                    latencies.push(now_ns().saturating_sub(stamp) as f64 * 1e-6);
                }
            }
            Message::Text(t) if t.as_str().contains("too slowly") => skip_warnings += 1,
            _ => {}
        }
    }
    (latencies, messages, skip_warnings)
}

async fn call(ws: &mut Ws, request: serde_json::Value) -> serde_json::Value {
    ws.send(Message::Text(request.to_string().into()))
        .await
        .expect("send");
    loop {
        match ws.next().await {
            Some(Ok(Message::Text(t))) => {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap_or_default();
                if v["type"] == "reply" && v["id"] == request["id"] {
                    return v;
                }
            }
            Some(Ok(_)) => {}
            _ => panic!("operator connection closed"),
        }
    }
}

/// Reads `ws` for `d`, dropping what arrives (the station's pings are answered as it reads: a
/// connection nobody reads for `server.ws_idle_timeout_s` is closed as dead).
async fn keep_reading(ws: &mut Ws, d: Duration) {
    let until = tokio::time::Instant::now() + d;
    while let Ok(Some(m)) = tokio::time::timeout_at(until, ws.next()).await {
        assert!(m.is_ok(), "operator connection closed");
    }
}

/// An HTTP/1.1 keep-alive connection to the station (hyper's client).
type Http = hyper::client::conn::http1::SendRequest<http_body_util::Empty<hyper::body::Bytes>>;

/// Opens the connection; its driver runs as a task.
async fn http_connect(addr: &str) -> Option<Http> {
    let stream = tokio::net::TcpStream::connect(addr).await.ok()?;
    let (sender, connection) =
        hyper::client::conn::http1::handshake(hyper_util::rt::TokioIo::new(stream))
            .await
            .ok()?;
    tokio::spawn(connection);
    Some(sender)
}

/// One GET on the connection; returns the body.
async fn get(http: &mut Http, addr: &str, path: &str) -> Option<String> {
    use http_body_util::BodyExt as _;
    let request = hyper::Request::get(path)
        .header(hyper::header::HOST, addr)
        .body(http_body_util::Empty::new())
        .ok()?;
    let response = http.send_request(request).await.ok()?;
    let body = response.into_body().collect().await.ok()?.to_bytes();
    String::from_utf8(body.to_vec()).ok()
}

#[tokio::main(flavor = "multi_thread", worker_threads = 2)]
#[expect(clippy::too_many_lines, reason = "one load scenario, told in order")]
async fn main() {
    let args = <Args as clap::Parser>::parse();
    let probe = probe_scheduling_gaps(Duration::from_secs_f64(args.probe_seconds));
    let stop = Arc::new(AtomicBool::new(false));
    let mut watchers = Vec::new();
    for _ in 0..args.slow_clients {
        watchers.push(tokio::spawn(watch(
            connect(&args.addr, 100).await,
            Arc::clone(&stop),
        )));
    }
    let fast = tokio::spawn(watch(connect(&args.addr, 2000).await, Arc::clone(&stop)));
    let foxgloves: Vec<_> = (0..args.foxglove)
        .map(|_| {
            tokio::spawn(foxglove(
                args.addr.clone(),
                args.foxglove_rate_hz,
                Arc::clone(&stop),
            ))
        })
        .collect();

    let soaking = args.station_pid.map(|pid| {
        tokio::spawn(soak(
            pid,
            Duration::from_secs_f64(args.sample_every_s),
            Arc::clone(&stop),
        ))
    });
    // REST polling at 50 requests/s; it also collects the loop's timing windows.
    let timings: Arc<Mutex<Vec<LoopTiming>>> = Arc::default();
    let poller = {
        let (stop, timings, addr) = (Arc::clone(&stop), Arc::clone(&timings), args.addr.clone());
        tokio::spawn(async move {
            let mut http = http_connect(&addr).await.expect("HTTP connects");
            let mut tick = tokio::time::interval(Duration::from_millis(20));
            let mut latencies = Vec::new();
            let mut last_ticks = (0, 0.0);
            while !stop.load(Ordering::Relaxed) {
                tick.tick().await;
                let t0 = Instant::now();
                let Some(body) = get(&mut http, &addr, "/api/status").await else {
                    break;
                };
                latencies.push(t0.elapsed().as_secs_f64() * 1e3);
                let status: serde_json::Value = serde_json::from_str(&body).unwrap_or_default();
                if let Ok(t) = serde_json::from_value::<LoopTiming>(status["timing"].clone()) {
                    let key = (t.overruns_total, t.step_max_us);
                    if t.ticks > 0 && key != last_ticks {
                        last_ticks = key;
                        timings.lock().await.push(t);
                    }
                }
            }
            latencies
        })
    };

    // The operator flies: hover, then the circle.
    let mut op = connect(&args.addr, 0).await;
    let _hello = op.next().await;
    let mut id = 0;
    let mut next = |v: serde_json::Value| {
        id += 1;
        let mut v = v;
        v["id"] = id.into();
        v
    };
    let r = call(&mut op, next(json!({"type": "auth", "token": args.token}))).await;
    assert_eq!(r["ok"], true, "auth refused: {r}");
    loop {
        let r = call(&mut op, next(json!({"type": "command", "command": "arm"}))).await;
        if r["ok"] == true {
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let r = call(
        &mut op,
        next(json!({"type": "command", "command": "takeoff"})),
    )
    .await;
    assert_eq!(r["ok"], true, "takeoff refused: {r}");
    let started = Instant::now();
    let flight = Duration::from_secs_f64(args.seconds);
    // The machine beside the loaded loop: `beeline doctor`'s probe on the core the loop is not
    // pinned to (the loop takes the last), for as long as the flight.
    let beside = {
        let seconds = args.seconds;
        tokio::task::spawn_blocking(move || {
            server::doctor::probe(
                seconds,
                server::flight_loop::Placement {
                    realtime_priority: false,
                    core: Some(0),
                },
                Duration::from_micros(150),
            )
        })
    };
    keep_reading(&mut op, flight / 3).await;
    let circle = json!({"kind": "circle", "center_m": [0.0, 0.0, 0.1], "radius_m": 0.1, "rate_rad_s": 1.0, "phase_rad": 0.0, "yaw_rad": 0.0});
    let r = call(
        &mut op,
        next(json!({"type": "set_trajectory", "trajectory": circle})),
    )
    .await;
    assert_eq!(r["ok"], true, "{r}");
    keep_reading(&mut op, flight.saturating_sub(started.elapsed())).await;
    let status = call(&mut op, next(json!({"type": "get_status"}))).await;
    let _ = call(&mut op, next(json!({"type": "command", "command": "land"}))).await;
    stop.store(true, Ordering::Relaxed);

    let mut slow_latency = Vec::new();
    let (mut slow_samples, mut slow_skipped) = (0, 0);
    for w in watchers {
        let (l, n, s) = w.await.expect("watcher");
        slow_latency.extend(l);
        slow_samples += n;
        slow_skipped += s;
    }
    let (mut fast_latency, fast_samples, fast_skipped) = fast.await.expect("watcher");
    let mut rest = poller.await.expect("poller");
    let mut foxglove_latency = Vec::new();
    let (mut foxglove_messages, mut foxglove_skip_warnings) = (0, 0);
    for f in foxgloves {
        let (l, n, w) = f.await.expect("Foxglove client");
        foxglove_latency.extend(l);
        foxglove_messages += n;
        foxglove_skip_warnings += w;
    }
    let beside = beside.await.expect("the probe");
    let soaked = match soaking {
        Some(task) => soak_report(&task.await.expect("sampler"), args.warm_up_s),
        None => json!(null),
    };
    let timings = timings.lock().await.clone();
    // The windows that started after take-off.
    let worst = |f: fn(&LoopTiming) -> f64| timings.iter().map(f).fold(0.0, f64::max);
    let median = |f: fn(&LoopTiming) -> f64| {
        let mut v: Vec<f64> = timings.iter().map(f).collect();
        controller::metrics::quantile(&mut v, 0.5)
    };
    let report = json!({
        "flight_s": args.seconds,
        "state_at_end": status["result"]["state"],
        "clients": {"100_hz": args.slow_clients, "2000_hz": 1, "foxglove": args.foxglove,
            "foxglove_rate_hz": args.foxglove_rate_hz},
        "loop": {
            "windows": timings.len(),
            "overruns": timings.last().map_or(0, |t| t.overruns_total),
            "telemetry_drops": timings.last().map_or(0, |t| t.telemetry_drops_total),
            "lateness_p99_us_worst_window": worst(|t| t.lateness_p99_us),
            "lateness_p50_us_worst_window": worst(|t| t.lateness_p50_us),
            "lateness_max_us": worst(|t| t.lateness_max_us),
            "step_median_us_worst_window": worst(|t| t.step_median_us),
            "step_median_us_median_window": median(|t| t.step_median_us),
            "lateness_p99_us_median_window": median(|t| t.lateness_p99_us),
            "step_max_us": worst(|t| t.step_max_us),
        },
        "telemetry_latency_ms": {
            "2000_hz": percentiles(&mut fast_latency),
            "100_hz": percentiles(&mut slow_latency),
            "foxglove_record": percentiles(&mut foxglove_latency),
        },
        "foxglove_messages": foxglove_messages,
        "foxglove_skip_warnings": foxglove_skip_warnings,
        "telemetry_samples": {"2000_hz": fast_samples, "100_hz": slow_samples},
        "telemetry_skipped": {"2000_hz": fast_skipped, "100_hz": slow_skipped},
        "rest_status_latency_ms": percentiles(&mut rest),
        "machine_probe_before_load": probe,
        "machine_probe_during_load": machine_beside(&beside, &timings),
        "station_process": soaked,
    });
    println!(
        "{}",
        serde_json::to_string_pretty(&report).unwrap_or_default()
    );
}
