//! Safety over the wire: bad input changes nothing and the flight goes on; a slow client skips
//! telemetry (and is told) without slowing anyone; the stale-mocap failsafe fires when the
//! simulated mocap stops; kill latches.

use std::time::Duration;

use controller::flight::{FailsafeReason, FlightState};
use protocol::EventKind;
use serde_json::json;
use tests::{WsClient, request, start, test_config};
use tokio::io::AsyncWriteExt;

const WAIT: Duration = Duration::from_secs(30);

/// A key given twice is refused by name (serde alone would keep the last, valid one).
async fn a_key_given_twice_is_refused_by_name(op: &mut WsClient) {
    let (ok, e) = op
        .call_text(
            777,
            r#"{"id": 777, "type": "set_params", "params": {"mrac.gamma": "bogus", "mrac.gamma": 0.0005}}"#,
        )
        .await;
    assert!(!ok && e["code"] == "bad_request", "{e}");
    assert!(
        e["message"]
            .as_str()
            .is_some_and(|m| m.contains("\"mrac.gamma\" is given more than once")),
        "{e}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_is_answered_and_changes_nothing() {
    let station = start(&test_config(4.0)).await;
    let mut op = WsClient::connect(&station, "?rate_hz=200").await;
    op.take_off().await;
    let params_before = request(&station, "GET", "/api/params", None, None)
        .await
        .json;
    let trajectory_before = request(&station, "GET", "/api/trajectory", None, None)
        .await
        .json;
    let tick_before = op.samples.last().unwrap().tick;

    let cases = [
        (json!("not an object"), "bad_request"),
        (json!({"type": "command", "command": "fly"}), "bad_request"),
        (json!({"type": "launch"}), "bad_request"),
        (json!({"type": "get_status", "extra": 1}), "bad_request"),
        (
            json!({"type": "set_params", "params": {"position.kp_xy": 1e9}}),
            "invalid",
        ),
        (
            json!({"type": "set_params", "params": {"position.kp_xy": "fast"}}),
            "invalid",
        ),
        (
            json!({"type": "set_params", "params": {"position.kd_z": 5e-5}}),
            "invalid",
        ),
        (
            json!({"type": "set_params", "params": {"flight.takeoff_duration_s": 3.0, "no.such": 1}}),
            "invalid",
        ),
        (
            json!({"type": "set_trajectory", "trajectory": {"kind": "hover", "position_m": [0.0, 0.0, 3.0], "yaw_rad": 0.0}}),
            "invalid",
        ),
        (
            json!({"type": "set_trajectory", "trajectory": {"kind": "circle", "center_m": [0.0, 0.0, 0.1]}}),
            "bad_request",
        ),
        (json!({"type": "subscribe", "rate_hz": 5000}), "invalid"),
        (
            json!({"type": "command", "command": "takeoff"}),
            "invalid_transition",
        ),
    ];
    for (request_json, code) in cases {
        let (ok, e) = if request_json.is_object() {
            op.call(request_json.clone()).await
        } else {
            op.call(json!({"type": "get_status", "junk": request_json}))
                .await
        };
        assert!(!ok, "{request_json} was accepted");
        assert_eq!(e["code"], code, "{request_json} → {e}");
    }
    a_key_given_twice_is_refused_by_name(&mut op).await;
    // Text that is not JSON at all, and binary frames: answered, the connection stays.
    op.send_text("{{{ garbage").await;
    op.send_binary(vec![0xde, 0xad, 0xbe, 0xef]).await;
    let (ok, status) = op.call(json!({"type": "get_status"})).await;
    assert!(ok && status["state"] == "flying", "{status}");

    // An oversized message, and a truncated frame on a raw socket: those connections end.
    let mut big = WsClient::connect(&station, "").await;
    big.send_text(&format!(
        "{{\"type\": \"auth\", \"token\": \"{}\"}}",
        "x".repeat(200_000)
    ))
    .await;
    assert!(!big.until(Duration::from_secs(5), |_| false).await);
    let mut raw = tokio::net::TcpStream::connect(station.addr).await.unwrap();
    let handshake = format!(
        "GET /api/ws HTTP/1.1\r\nHost: {}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n",
        station.addr
    );
    raw.write_all(handshake.as_bytes()).await.unwrap();
    raw.write_all(&[0x81, 0xfe, 0x10]).await.unwrap(); // a text frame cut inside its length
    raw.shutdown().await.unwrap();

    // The flight went on, untouched.
    op.pump_for(Duration::from_millis(500)).await;
    let last = *op.samples.last().unwrap();
    assert_eq!(last.state, FlightState::Flying);
    assert!(last.tick > tick_before + 1000, "the loop kept running");
    assert_eq!(
        request(&station, "GET", "/api/params", None, None)
            .await
            .json,
        params_before
    );
    assert_eq!(
        request(&station, "GET", "/api/trajectory", None, None)
            .await
            .json,
        trajectory_before
    );
    assert!(!op.events.iter().any(|e| matches!(
        e.kind,
        EventKind::ParamsChanged { .. } | EventKind::TrajectoryChanged { .. }
    )));
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_stops_reading_skips_telemetry_and_slows_nobody() {
    let station = start(&test_config(4.0)).await;
    let mut watcher = WsClient::connect(&station, "?rate_hz=2000&history=false").await;
    let mut slow = WsClient::connect(&station, "?rate_hz=2000&history=false").await;
    watcher.pump_for(Duration::from_millis(300)).await;
    // `slow` reads nothing for 5 s (80 MB of full-rate telemetry would have been due)...
    let t_sleep = tokio::time::Instant::now();
    while t_sleep.elapsed() < Duration::from_secs(5) {
        watcher.pump_for(Duration::from_millis(100)).await;
    }
    // ...then catches up: told how many samples it missed, and still gets every event.
    let (ok, _) = slow.call(json!({"type": "get_status"})).await;
    assert!(ok);
    slow.pump_for(Duration::from_millis(500)).await;
    assert!(slow.skipped > 1000, "skipped {}", slow.skipped);
    let ticks = |c: &WsClient| c.samples.last().unwrap().tick - c.samples[0].tick + 1;
    let received = slow.samples.len() as u64;
    assert!(
        received + slow.skipped <= ticks(&slow) + 2
            && received + slow.skipped + 2000 >= ticks(&slow),
        "received {received} + skipped {} ≈ {} ticks",
        slow.skipped,
        ticks(&slow)
    );
    // The other client saw every tick meanwhile.
    assert!(
        watcher
            .samples
            .windows(2)
            .all(|w| w[1].tick == w[0].tick + 1)
    );
    assert_eq!(watcher.skipped, 0);
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn state_changes_and_failsafes_reach_a_client_whose_telemetry_is_skipped() {
    let station = start(&test_config(4.0)).await;
    let mut op = WsClient::connect(&station, "?rate_hz=200").await;
    // JSON at the full rate: about 12 MB/s at 4× real time, more than the socket buffers hold.
    let mut slow = WsClient::connect(&station, "?rate_hz=2000&format=json").await;
    // `slow` reads nothing while the vehicle takes off, flies and loses its motion capture.
    op.take_off().await;
    let (ok, _) = op
        .call(json!({"type": "set_mocap_blocked", "blocked": true}))
        .await;
    assert!(ok);
    assert!(op.until(WAIT, |s| s.state == FlightState::Failsafe).await);
    op.pump_for(Duration::from_secs(2)).await;
    let (ok, _) = slow.call(json!({"type": "get_status"})).await;
    assert!(ok);
    slow.pump_for(Duration::from_millis(500)).await;
    assert!(slow.skipped > 0, "its telemetry was skipped");
    let by_loop = |from, to| {
        slow.events
            .iter()
            .any(|e| e.who == "loop" && e.kind == EventKind::StateChanged { from, to })
    };
    assert!(by_loop(FlightState::TakingOff, FlightState::Flying));
    assert!(by_loop(FlightState::Flying, FlightState::Failsafe));
    assert!(slow.events.iter().any(|e| e.kind
        == EventKind::Failsafe {
            reason: FailsafeReason::MocapStale,
            state: FlightState::Failsafe
        }));
    // Every event, numbered without a gap, and the same ones the operator's client got (it
    // reads on, so that it has the events emitted while `slow` caught up: the blind descent's
    // end, the estimator's reports).
    assert!(slow.events.windows(2).all(|w| w[1].seq == w[0].seq + 1));
    op.pump_for(Duration::from_millis(500)).await;
    let seqs = |c: &WsClient| c.events.iter().map(|e| e.seq).collect::<Vec<_>>();
    let op_seqs = seqs(&op);
    assert!(seqs(&slow).iter().all(|s| op_seqs.contains(s)));
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_failsafe_fires_when_the_simulated_mocap_stops() {
    let station = start(&test_config(4.0)).await;
    let mut op = WsClient::connect(&station, "?rate_hz=2000").await;
    op.take_off().await;
    let t = op.samples.last().unwrap().time_s;
    assert!(op.until(WAIT, |s| s.time_s > t + 1.0).await);
    let (ok, _) = op
        .call(json!({"type": "set_mocap_blocked", "blocked": true}))
        .await;
    assert!(ok);
    assert!(
        op.until(WAIT, |s| s.state == FlightState::Failsafe).await,
        "no failsafe"
    );
    let blocked = op
        .events
        .iter()
        .find(|e| e.kind == EventKind::MocapBlocked { blocked: true })
        .unwrap()
        .time_s;
    let fired = *op
        .samples
        .iter()
        .find(|s| s.state == FlightState::Failsafe)
        .unwrap();
    assert_eq!(fired.failsafe, Some(FailsafeReason::MocapStale));
    let latency = fired.time_s - blocked;
    assert!(
        (0.04..0.07).contains(&latency),
        "fired {latency} s after the mocap stopped (limit 50 ms)"
    );
    op.pump_for(Duration::from_millis(100)).await;
    assert!(op.events.iter().any(|e| e.who == "loop"
        && e.kind
            == EventKind::Failsafe {
                reason: FailsafeReason::MocapStale,
                state: FlightState::Failsafe
            }));
    // It descends blind and lands; with the mocap back, a reset on the ground disarms.
    assert!(op.until(WAIT, |s| s.time_s > fired.time_s + 3.5).await);
    let (ok, _) = op
        .call(json!({"type": "set_mocap_blocked", "blocked": false}))
        .await;
    assert!(ok);
    let t = op.samples.last().unwrap().time_s;
    assert!(op.until(WAIT, |s| s.time_s > t + 0.2).await);
    let z = op.samples.last().unwrap().position_m[2];
    assert!(z < 0.01, "on the ground after the descent, z = {z}");
    let (ok, r) = op
        .call(json!({"type": "command", "command": "reset"}))
        .await;
    assert!(ok && r["state"] == "disarmed", "{r}");
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn kill_takes_effect_at_once_in_flight_and_latches() {
    let station = start(&test_config(4.0)).await;
    let mut op = WsClient::connect(&station, "?rate_hz=2000").await;
    op.take_off().await;
    let before = op.samples.last().unwrap().tick;
    let (ok, r) = op.call(json!({"type": "command", "command": "kill"})).await;
    assert!(ok && r["state"] == "killed", "{r}");
    assert!(op.until(WAIT, |s| s.state == FlightState::Killed).await);
    let killed = *op
        .samples
        .iter()
        .find(|s| s.state == FlightState::Killed)
        .unwrap();
    assert!(
        killed.voltages_v.iter().all(|v| *v == 0.0),
        "actuators off at once"
    );
    let kill_event = op
        .events
        .iter()
        .find(|e| {
            matches!(
                e.kind,
                EventKind::StateChanged {
                    to: FlightState::Killed,
                    ..
                }
            )
        })
        .unwrap();
    assert_eq!(
        kill_event.tick, killed.tick,
        "effective at the tick it was applied"
    );
    assert!(killed.tick > before);
    for command in ["arm", "takeoff", "land"] {
        let (ok, e) = op
            .call(json!({"type": "command", "command": command}))
            .await;
        assert!(!ok && e["state"] == "killed", "{command}: {e}");
    }
    op.pump_for(Duration::from_millis(300)).await;
    assert!(
        op.samples
            .iter()
            .skip_while(|s| s.tick < killed.tick)
            .all(|s| s.state == FlightState::Killed)
    );
    station.stop().await;
}
