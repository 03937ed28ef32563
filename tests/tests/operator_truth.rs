//! What the station tells every client about the flight, so that every dashboard shows the
//! same truth (issue 18): the pre-arm checks and the refusal that names them, the flight timer
//! that stops at the landing, the station's own RMS, and the recent events a late joiner gets
//! in its hello.

use std::time::Duration;

use controller::flight::FlightState;
use protocol::{EventKind, ServerMessage};
use serde_json::json;
use tests::{TOKEN, WsClient, json as body, request, start, test_config};

const WAIT: Duration = Duration::from_secs(30);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn arming_is_refused_naming_every_failing_pre_arm_check_and_accepted_once_they_pass() {
    let station = start(&test_config(1.0)).await;
    let blocked = request(
        &station,
        "PUT",
        "/api/sim/mocap",
        Some(TOKEN),
        body(&json!({"blocked": true})),
    )
    .await;
    assert_eq!(blocked.status, 200, "{}", blocked.text);
    tokio::time::sleep(Duration::from_millis(300)).await;
    let status = request(&station, "GET", "/api/status", None, None).await;
    let pre_arm = status.json["pre_arm"].as_array().expect("a list");
    assert!(
        pre_arm.contains(&json!("mocap_fresh")),
        "{}",
        status.json["pre_arm"]
    );
    let arm = request(&station, "POST", "/api/flight/arm", Some(TOKEN), None).await;
    assert_eq!(arm.status, 409, "{}", arm.text);
    assert_eq!(arm.json["code"], "not_ready");
    assert!(
        arm.json["message"]
            .as_str()
            .is_some_and(|m| m.contains("no fresh motion-capture frame")),
        "{}",
        arm.text
    );
    let keys: Vec<&str> = arm.json["details"]
        .as_array()
        .expect("details")
        .iter()
        .filter_map(|d| d["key"].as_str())
        .collect();
    assert!(keys.contains(&"pre_arm.mocap_fresh"), "{keys:?}");
    let state = request(&station, "GET", "/api/status", None, None).await;
    assert_eq!(state.json["state"], "disarmed", "nothing changed");
    request(
        &station,
        "PUT",
        "/api/sim/mocap",
        Some(TOKEN),
        body(&json!({"blocked": false})),
    )
    .await;
    let mut ready = false;
    for _ in 0..100 {
        let s = request(&station, "GET", "/api/status", None, None).await;
        if s.json["pre_arm"].as_array().is_some_and(Vec::is_empty) {
            ready = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert!(ready, "the checks pass once motion capture is back");
    let arm = request(&station, "POST", "/api/flight/arm", Some(TOKEN), None).await;
    assert_eq!(arm.status, 200, "{}", arm.text);
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_late_joiner_gets_the_recent_events_and_the_same_timer_and_rms_as_the_operator() {
    let station = start(&test_config(4.0)).await;
    let mut op = WsClient::connect(&station, "?rate_hz=200&history=false").await;
    op.take_off().await;
    let flying_since = op.samples.last().expect("samples").time_s;
    assert!(
        op.until(WAIT, |s| s.time_s > flying_since + 4.0).await,
        "flies on"
    );
    let (ok, r) = op.command("land").await;
    assert!(ok, "{r}");
    assert!(
        op.until(WAIT, |s| s.state == FlightState::Landed).await,
        "lands"
    );
    let first = request(&station, "GET", "/api/status", None, None)
        .await
        .json;
    op.pump_for(Duration::from_millis(600)).await;
    let later = request(&station, "GET", "/api/status", None, None)
        .await
        .json;
    assert_eq!(
        first["flight_time_s"], later["flight_time_s"],
        "the timer stopped at the landing"
    );
    let flight_s = later["flight_time_s"].as_f64().expect("a number");
    assert!((5.0..30.0).contains(&flight_s), "{flight_s}");
    let rms = later["flight_rms_m"].as_array().expect("three numbers");
    assert!(
        rms.iter()
            .all(|x| x.as_f64().is_some_and(|x| x > 0.0 && x < 0.02)),
        "{rms:?}"
    );
    let late = WsClient::connect(&station, "?rate_hz=10").await;
    let Some(ServerMessage::Hello {
        status,
        recent_events,
        ..
    }) = &late.hello
    else {
        unreachable!()
    };
    assert_eq!(
        json!(status.flight_rms_m),
        later["flight_rms_m"],
        "the same figure for every viewer"
    );
    assert_eq!(json!(status.flight_time_s), later["flight_time_s"]);
    let op_name = match &op.hello {
        Some(ServerMessage::Hello { client, .. }) => client.clone(),
        _ => unreachable!(),
    };
    let took_off = recent_events.iter().find(|e| {
        matches!(
            e.kind,
            EventKind::StateChanged {
                to: FlightState::TakingOff,
                ..
            }
        )
    });
    assert_eq!(
        took_off.map(|e| e.who.as_str()),
        Some(op_name.as_str()),
        "{recent_events:?}"
    );
    assert!(
        recent_events.windows(2).all(|w| w[0].seq < w[1].seq),
        "oldest first"
    );
    station.stop().await;
}
