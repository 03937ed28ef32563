//! Replay over a real WebSocket: a flight recorded by the station plays back on
//! `/api/ws?replay=NAME` with the live protocol — the records as recorded, the events on the
//! timeline; a seek lands on the tick of the time asked for, after the history before it; 2×
//! delivers flight time twice as fast as wall time; flight commands are refused, and bad
//! controls are refused by name.

#![expect(clippy::float_cmp, reason = "records come back bit for bit")]

use std::time::{Duration, Instant};

use controller::flight::FlightState;
use protocol::recordings::RecorderState;
use protocol::{EventKind, ServerMessage, TelemetrySample};
use serde_json::json;
use tests::{TOKEN, WsClient, scratch_dir, start, test_config};

const WAIT: Duration = Duration::from_secs(30);

/// Flies (arm, take off, `flying_s` of flight, land, disarm) on `station` and returns the
/// recording's name once it is finished.
async fn fly_and_record(station: &server::serve::Station, flying_s: f64) -> String {
    let mut op = WsClient::connect(station, "?rate_hz=10").await;
    op.take_off().await;
    let t = op.samples.last().expect("samples").time_s;
    assert!(op.until(WAIT, |s| s.time_s > t + flying_s).await);
    for (command, state) in [
        ("land", FlightState::Landed),
        ("disarm", FlightState::Disarmed),
    ] {
        let (ok, r) = op.command(command).await;
        assert!(ok, "{r}");
        assert!(op.until(WAIT, |s| s.state == state).await, "{state:?}");
    }
    for _ in 0..500 {
        if station.hub.status().recording.state == RecorderState::Idle {
            break;
        }
        op.pump_for(Duration::from_millis(20)).await;
    }
    let status = station.hub.status().recording;
    assert_eq!(status.state, RecorderState::Idle, "{status:?}");
    status.file.expect("the recording's name")
}

/// The state of the reply to a replay control.
fn state_of(result: &serde_json::Value) -> protocol::replay::ReplayState {
    serde_json::from_value(result.clone()).expect("a replay state")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[expect(
    clippy::too_many_lines,
    reason = "one recording, replayed control by control, told in order"
)]
async fn a_recorded_flight_replays_with_seek_and_speed_and_refuses_flight_commands() {
    let dir = scratch_dir("replay-flight");
    let mut config = test_config(8.0);
    config.recording.enabled = true;
    config.recording.dir = dir.to_path_buf();
    let station = start(&config).await;
    let name = fly_and_record(&station, 8.0).await;
    let bytes = std::fs::read(dir.join(&name)).expect("the recording");
    let file: Vec<TelemetrySample> = recorder::read(&bytes).expect("reads").samples;

    // Every tick, in binary frames (bit for bit).
    let mut viewer = WsClient::connect(&station, &format!("?replay={name}&rate_hz=2000")).await;
    let Some(ServerMessage::Hello {
        operator, status, ..
    }) = &viewer.hello
    else {
        panic!("a hello");
    };
    assert!(!operator);
    assert!(
        status.vehicle.starts_with("replay of sim"),
        "{}",
        status.vehicle
    );
    viewer.pump_for(Duration::from_millis(300)).await;
    let info = viewer
        .replay
        .clone()
        .expect("replay_opened after the hello");
    assert_eq!(info.name, name);
    assert_eq!(
        (info.start_tick, info.end_tick),
        (file[0].tick, file[file.len() - 1].tick)
    );
    assert!(
        info.events.iter().any(|e| matches!(
            e.kind,
            EventKind::StateChanged {
                to: FlightState::TakingOff,
                ..
            }
        )),
        "the take-off is on the timeline: {:?}",
        info.events
    );
    assert!(
        viewer.replay_states.first().is_some_and(|(s, _)| s.playing),
        "it plays at once: {:?}",
        viewer.replay_states
    );
    // It plays the file from its start, tick after tick, as recorded.
    let played = viewer.samples.len();
    assert!(played > 100, "{played} records in 0.3 s");
    let ticks = |v: &[TelemetrySample]| v.iter().map(|s| s.tick).collect::<Vec<_>>();
    assert_eq!(
        ticks(&viewer.samples),
        ticks(&file[..played]),
        "the file's ticks from its start"
    );
    if let Some((a, b)) = viewer.samples.iter().zip(&file).find(|(a, b)| a != b) {
        panic!("the records as recorded:\n{a:?}\n{b:?}");
    }
    assert!(
        viewer.events.iter().any(|e| matches!(
            e.kind,
            EventKind::StateChanged {
                to: FlightState::Armed,
                ..
            }
        )),
        "the events come as the playback passes them"
    );

    // Flight commands are refused on a replay, with the operator's token too; the live
    // station is untouched.
    let (ok, _) = viewer.call(json!({"type": "auth", "token": TOKEN})).await;
    assert!(ok);
    for request in [
        json!({"type": "command", "command": "arm"}),
        json!({"type": "command", "command": "kill"}),
        json!({"type": "set_params", "params": {"position.kp_xy": 0.0003}}),
        json!({"type": "set_mode", "mode": {"controller": "benchmark", "estimator": "lpf"}}),
    ] {
        let (ok, e) = viewer.call(request.clone()).await;
        assert!(!ok, "{request}");
        assert_eq!(e["code"], "replaying", "{request}: {e}");
        assert!(
            e["message"].as_str().is_some_and(|m| m.contains(&name)),
            "{e}"
        );
    }
    assert_eq!(station.hub.status().state, FlightState::Disarmed);

    // Bad controls are refused by name and change nothing.
    for (request, word) in [
        (json!({"type": "replay_speed", "speed": 20.0}), "speed"),
        (json!({"type": "replay_speed", "speed": 0.0}), "speed"),
        (json!({"type": "replay_step", "ticks": 0}), "ticks"),
        (json!({"type": "replay_seek", "time_s": -5.0}), "time_s"),
        (json!({"type": "replay_seek", "time_s": 1.0e6}), "time_s"),
    ] {
        let (ok, e) = viewer.call(request.clone()).await;
        assert!(!ok, "{request}");
        assert_eq!(e["code"], "invalid", "{request}: {e}");
        assert!(
            e["message"].as_str().is_some_and(|m| m.contains(word)),
            "{e}"
        );
    }

    // A seek lands on the first tick at or after the time asked for, after the history
    // before it (every 20th tick), whether it plays or not.
    let (ok, r) = viewer.call(json!({"type": "replay_pause"})).await;
    assert!(ok && !state_of(&r).playing, "{r}");
    let target = &file[file.len() * 2 / 3];
    let asked_s = target.time_s - 0.000_1;
    let (ok, r) = viewer
        .call(json!({"type": "replay_seek", "time_s": asked_s}))
        .await;
    assert!(ok, "{r}");
    let seeked = state_of(&r);
    assert_eq!(seeked.tick, target.tick, "{r}");
    assert_eq!(seeked.position_s, target.time_s);
    assert!(
        viewer.until(WAIT, |s| s.tick == target.tick).await,
        "the sample of that tick arrives"
    );
    let (state, at) = *viewer
        .replay_states
        .iter()
        .rev()
        .find(|(s, _)| s.seeks == seeked.seeks)
        .expect("a replay_state for the seek");
    assert!(!state.playing);
    let after = &viewer.samples[at..];
    let (landed, history) = after.split_last().expect("samples after the seek");
    assert_eq!(landed, target, "the record of that tick, as recorded");
    assert!(
        !history.is_empty(),
        "the plots start afresh with the history"
    );
    assert!(
        history
            .iter()
            .all(|s| s.tick.is_multiple_of(20) && s.time_s < asked_s)
    );
    assert!(history.windows(2).all(|w| w[1].tick == w[0].tick + 20));
    // At the dashboard's default rate too, the seek's own sample arrives (whatever the rate's
    // decimation would have picked), and so does a step's.
    let mut slow = WsClient::connect(&station, &format!("?replay={name}")).await;
    let (ok, r) = slow.call(json!({"type": "replay_pause"})).await;
    assert!(ok, "{r}");
    let (ok, r) = slow
        .call(json!({"type": "replay_seek", "time_s": asked_s}))
        .await;
    assert!(ok, "{r}");
    assert!(
        slow.until(WAIT, |s| s.tick == target.tick).await,
        "the landed sample at 50 Hz"
    );
    let (ok, r) = slow.call(json!({"type": "replay_step", "ticks": 3})).await;
    assert!(ok, "{r}");
    assert!(
        slow.until(WAIT, |s| s.tick == target.tick + 3).await,
        "a step's sample at 50 Hz"
    );
    // Steps: on 20 ticks, back 20 ticks.
    let (ok, r) = viewer
        .call(json!({"type": "replay_step", "ticks": 20}))
        .await;
    assert!(ok, "{r}");
    assert_eq!(state_of(&r).tick, target.tick + 20);
    let (ok, r) = viewer
        .call(json!({"type": "replay_step", "ticks": -20}))
        .await;
    assert!(ok, "{r}");
    assert_eq!(state_of(&r).tick, target.tick);

    // 2×: flight time comes twice as fast as wall time.
    let (ok, r) = viewer
        .call(json!({"type": "replay_seek", "time_s": info.start_time_s}))
        .await;
    assert!(ok, "{r}");
    let (ok, r) = viewer
        .call(json!({"type": "replay_speed", "speed": 2.0}))
        .await;
    assert!(ok && state_of(&r).speed == 2.0, "{r}");
    let (ok, r) = viewer.call(json!({"type": "replay_play"})).await;
    assert!(ok && state_of(&r).playing, "{r}");
    let start_s = viewer.samples.last().expect("samples").time_s;
    let wall = Instant::now();
    viewer.pump_for(Duration::from_secs(2)).await;
    let flight_s = viewer.samples.last().expect("samples").time_s - start_s;
    let ratio = flight_s / wall.elapsed().as_secs_f64();
    assert!(
        (1.6..=2.4).contains(&ratio),
        "{flight_s:.3} s of flight in {:.3} s: {ratio:.2}×",
        wall.elapsed().as_secs_f64()
    );

    // Replay controls on a live connection, and a recording that is not there.
    let mut live = WsClient::connect(&station, "?rate_hz=0").await;
    let (ok, e) = live.call(json!({"type": "replay_play"})).await;
    assert!(!ok && e["code"] == "bad_request", "{e}");
    assert_eq!(
        tests::ws_refusal(station.addr, "?replay=nope.mcap").await,
        Some(404),
        "a replay of a missing file is refused"
    );
    station.stop().await;
}
