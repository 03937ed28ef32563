//! A whole flight over real WebSockets against an in-process station paced at 4× real time:
//! connect, authenticate, arm, take off, hover, change gains, fly the circle, switch to the
//! benchmark and back, land — while a JSON client watches at 10 Hz and another client never
//! reads. Then the flight is checked: inside the geofence, bounded error, every change visible
//! in events (with who made it) and in telemetry.

use std::time::Duration;

use controller::flight::FlightState;
use protocol::{EventKind, ServerMessage, TelemetrySample};
use serde_json::json;
use tests::{TOKEN, WsClient, start, test_config};

const WAIT: Duration = Duration::from_secs(30);

fn rms_xy_m(samples: &[TelemetrySample]) -> f64 {
    let sum: f64 = samples
        .iter()
        .map(|s| {
            let ex = f64::from(s.position_m[0] - s.reference_m[0]);
            let ey = f64::from(s.position_m[1] - s.reference_m[1]);
            ex * ex + ey * ey
        })
        .sum();
    (sum / samples.len() as f64).sqrt()
}

async fn fly_until(c: &mut WsClient, t_s: f64) {
    assert!(
        c.until(WAIT, |s| s.time_s >= t_s).await,
        "telemetry stopped before t = {t_s}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[expect(clippy::too_many_lines, reason = "one flight, told in order")]
async fn a_websocket_operator_flies_the_whole_mission() {
    let station = start(&test_config(4.0)).await;
    let mut op = WsClient::connect(&station, "?rate_hz=2000&history=false").await;
    let mut viewer = WsClient::connect(&station, "?rate_hz=10&format=json").await;
    let _deaf = WsClient::connect(&station, "?rate_hz=2000&history=false").await; // never reads again
    let Some(ServerMessage::Hello {
        protocol_version,
        schema,
        operator,
        client,
        vehicle,
        status,
        ..
    }) = &op.hello
    else {
        unreachable!()
    };
    assert_eq!(*protocol_version, protocol::PROTOCOL_VERSION);
    // The dashboard learns the vehicle and the failsafe box from the station, not from its own
    // copy: the 95-mg Bee++, and a box whose floor is 5 cm below the ground.
    assert!((vehicle.mass_kg - 95e-6).abs() < 1e-9, "{vehicle:?}");
    assert!(
        (status.geofence.min_m[2] + 0.05).abs() < 1e-12,
        "{:?}",
        status.geofence
    );
    assert_eq!(schema.len(), controller::params::REGISTRY.len());
    assert!(!operator && client.starts_with("ws#"));

    // Writes need the token; reads do not.
    let (ok, e) = op.call(json!({"type": "command", "command": "arm"})).await;
    assert!(!ok && e["code"] == "unauthorized", "{e}");
    let (ok, e) = op
        .call(json!({"type": "auth", "token": "not-the-token"}))
        .await;
    assert!(!ok && e["code"] == "unauthorized", "{e}");
    let (ok, status) = op.call(json!({"type": "get_status"})).await;
    assert!(ok && status["state"] == "disarmed", "{status}");
    let (ok, _) = op.call(json!({"type": "auth", "token": TOKEN})).await;
    assert!(ok);

    // Arm once the estimator is warm, take off, hover.
    let mut armed = false;
    for _ in 0..200 {
        let (ok, r) = op.call(json!({"type": "command", "command": "arm"})).await;
        if ok {
            armed = true;
            break;
        }
        assert_eq!(r["code"], "not_ready", "{r}");
        op.pump_for(Duration::from_millis(20)).await;
    }
    assert!(armed, "the vehicle never became ready");
    let (ok, r) = op
        .call(json!({"type": "command", "command": "takeoff"}))
        .await;
    assert!(ok && r["state"] == "taking_off", "{r}");
    assert!(
        op.until(WAIT, |s| s.state == FlightState::Flying).await,
        "never reached flying"
    );
    let t_flying = op.samples.last().unwrap().time_s;
    fly_until(&mut op, t_flying + 3.0).await;
    let hover: Vec<_> = op
        .samples
        .iter()
        .filter(|s| s.time_s > t_flying + 1.0)
        .copied()
        .collect();

    // Change position gains mid-flight.
    let (ok, r) = op
        .call(json!({"type": "set_params", "params": {"position.kp_xy": 2.0e-2}}))
        .await;
    assert!(ok, "{r}");
    assert_eq!(r["changes"][0]["key"], "position.kp_xy");
    let t_gains = op.samples.last().unwrap().time_s;
    fly_until(&mut op, t_gains + 1.0).await;

    // The circle, blended in from the hover.
    let circle = json!({"kind": "circle", "center_m": [0.0, 0.0, 0.1], "radius_m": 0.1,
        "rate_rad_s": 1.0, "phase_rad": 0.0, "yaw_rad": 0.0});
    let (ok, r) = op
        .call(json!({"type": "set_trajectory", "trajectory": circle}))
        .await;
    assert!(ok, "{r}");
    let t_circle = op.samples.last().unwrap().time_s;
    fly_until(&mut op, t_circle + 6.0).await;
    let on_circle: Vec<_> = op
        .samples
        .iter()
        .filter(|s| s.time_s > t_circle + 3.0)
        .copied()
        .collect();
    let radius = |s: &TelemetrySample| f64::from(s.reference_m[0].hypot(s.reference_m[1]));
    assert!(
        on_circle.iter().all(|s| (radius(s) - 0.1).abs() < 0.01),
        "the reference runs on the circle"
    );

    // The benchmark controller for a while, then back to the MRAC.
    let (ok, r) = op
        .call(json!({"type": "set_mode", "mode": {"controller": "benchmark", "estimator": "ekf"}}))
        .await;
    assert!(ok, "{r}");
    let t_bench = op.samples.last().unwrap().time_s;
    fly_until(&mut op, t_bench + 2.0).await;
    let (ok, _) = op
        .call(json!({"type": "set_mode", "mode": {"controller": "mrac", "estimator": "ekf"}}))
        .await;
    assert!(ok);
    let t_back = op.samples.last().unwrap().time_s;
    fly_until(&mut op, t_back + 2.0).await;

    // Land.
    let (ok, r) = op.call(json!({"type": "command", "command": "land"})).await;
    assert!(ok && r["state"] == "landing", "{r}");
    assert!(
        op.until(WAIT, |s| s.state == FlightState::Landed).await,
        "never landed"
    );
    op.pump_for(Duration::from_millis(300)).await;
    viewer.pump_for(Duration::from_millis(300)).await;

    // The flight stayed inside the geofence, with bounded error, and never failed safe.
    let samples = &op.samples;
    assert!(samples.iter().all(|s| s.failsafe.is_none()));
    for s in samples {
        let [x, y, z] = s.position_m;
        assert!(
            x.abs() < 0.5 && y.abs() < 0.5 && z < 0.6,
            "left the geofence at t = {}",
            s.time_s
        );
    }
    let hover_rms = rms_xy_m(&hover);
    let circle_rms = rms_xy_m(&on_circle);
    assert!(hover_rms < 0.01, "hover RMS {hover_rms} m");
    assert!(circle_rms < 0.02, "circle RMS {circle_rms} m");
    // Full-rate telemetry: every tick, in order, stamped at the source; nothing skipped.
    assert!(
        samples.windows(2).all(|w| w[1].tick == w[0].tick + 1),
        "a 2 kHz client sees every tick"
    );
    assert!(
        samples
            .iter()
            .all(|s| (s.time_s - s.tick as f64 * 5e-4).abs() < 1e-9)
    );
    assert!(
        samples
            .windows(2)
            .all(|w| w[1].unix_time_ns >= w[0].unix_time_ns)
    );
    assert_eq!(op.skipped, 0);
    // The mode switch shows in telemetry at the tick its event names.
    let mode_events: Vec<_> = op
        .events
        .iter()
        .filter(|e| matches!(e.kind, EventKind::ModeChanged { .. }))
        .collect();
    assert_eq!(mode_events.len(), 2);
    let switch = samples
        .iter()
        .position(|s| s.tick == mode_events[0].tick)
        .unwrap();
    assert_eq!(samples[switch - 1].mode.key(), "mrac+ekf");
    assert_eq!(samples[switch].mode.key(), "benchmark+ekf");

    // Events: who changed what, old and new values, and the loop's own phase changes.
    let who = match &op.hello {
        Some(ServerMessage::Hello { client, .. }) => client.clone(),
        _ => unreachable!(),
    };
    let params = op
        .events
        .iter()
        .find_map(|e| match &e.kind {
            EventKind::ParamsChanged { changes } => Some((e, changes)),
            _ => None,
        })
        .expect("a params event");
    assert_eq!(params.0.who, who);
    assert_eq!(params.1[0].key, "position.kp_xy");
    assert_eq!(
        params.1[0].new,
        controller::params::ParamValue::Number(2.0e-2)
    );
    assert!(op.events.iter().any(|e| e.who == "loop"
        && e.kind
            == EventKind::StateChanged {
                from: FlightState::TakingOff,
                to: FlightState::Flying
            }));
    assert!(op.events.iter().any(
        |e| matches!(&e.kind, EventKind::TrajectoryChanged { new, .. } if new.kind() == "circle")
    ));
    assert!(
        op.events.windows(2).all(|w| w[1].seq == w[0].seq + 1),
        "events arrive without gaps"
    );
    // The JSON viewer saw the same events and telemetry at about 10 Hz of flight time.
    let seqs = |c: &WsClient| c.events.iter().map(|e| e.seq).collect::<Vec<_>>();
    let n = op.events.len().min(viewer.events.len());
    assert!(n >= 8, "{n} events");
    assert_eq!(seqs(&viewer)[..n], seqs(&op)[..n]);
    let span = viewer.samples.last().unwrap().time_s - viewer.samples[0].time_s;
    let rate = (viewer.samples.len() - 1) as f64 / span;
    assert!((rate - 10.0).abs() < 0.5, "viewer rate {rate} Hz");
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_joins_mid_flight_gets_the_last_minute_first_then_the_live_stream() {
    // 20× real time: a minute of flight in three seconds.
    let station = start(&test_config(20.0)).await;
    let mut op = WsClient::connect(&station, "?rate_hz=10").await;
    let (ok, _) = op.call(json!({"type": "auth", "token": TOKEN})).await;
    assert!(ok);
    loop {
        let (ok, r) = op.call(json!({"type": "command", "command": "arm"})).await;
        if ok {
            break;
        }
        assert_eq!(r["code"], "not_ready", "{r}");
        op.pump_for(Duration::from_millis(20)).await;
    }
    let (ok, r) = op
        .call(json!({"type": "command", "command": "takeoff"}))
        .await;
    assert!(ok, "{r}");
    assert!(
        op.until(WAIT, |s| s.time_s > 70.0).await,
        "a minute of flight"
    );
    let now_s = station.hub.status().time_s;

    let mut late = WsClient::connect(&station, "?rate_hz=2000").await;
    late.pump_for(Duration::from_millis(300)).await;
    let first = late.samples.first().expect("samples at once");
    assert!(
        now_s - first.time_s >= 59.9,
        "the history reaches back {} s",
        now_s - first.time_s
    );
    assert!(
        late.samples.windows(2).all(|w| w[1].tick > w[0].tick),
        "each tick once, in order"
    );
    // The history at the plots' resolution (every 20th tick), then every tick.
    let history = late
        .samples
        .windows(2)
        .position(|w| w[1].tick == w[0].tick + 1)
        .expect("the live stream follows");
    assert!(
        (5990..=6000).contains(&history),
        "{history} history samples"
    );
    assert!(late.samples[..history].iter().all(|s| s.tick % 20 == 0));
    let tail = &late.samples[late.samples.len() - 100..];
    assert!(tail.windows(2).all(|w| w[1].tick == w[0].tick + 1), "live");
    assert_eq!(late.skipped, 0, "what came before joining is not skipped");
    // Every message within Python websockets' default limit, in either format.
    let mut late_json = WsClient::connect(&station, "?rate_hz=2000&format=json").await;
    late_json.pump_for(Duration::from_millis(300)).await;
    assert!(
        late_json.samples.len() >= 5990,
        "{}",
        late_json.samples.len()
    );
    for (format, client) in [("binary", &late), ("json", &late_json)] {
        assert!(
            client.largest_message_bytes <= server::api::ws::MAX_SERVER_MESSAGE_BYTES,
            "{format}: {} bytes",
            client.largest_message_bytes
        );
    }

    // A client that asks for none starts with the live stream.
    let mut live = WsClient::connect(&station, "?rate_hz=2000&history=false").await;
    live.pump_for(Duration::from_millis(100)).await;
    let first = live.samples.first().expect("samples");
    assert!(station.hub.status().time_s - first.time_s < 5.0);
    station.stop().await;
}
