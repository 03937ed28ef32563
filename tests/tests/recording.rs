//! The flight recorder in a station: a flight recorded from arming to disarming, read back
//! tick for tick against the telemetry the loop produced, listed with its summary, downloaded
//! and deleted over REST; a recorder that cannot write stops with an event while the flight
//! goes on.

use std::time::Duration;

use controller::flight::FlightState;
use protocol::EventKind;
use protocol::recordings::RecorderState;
use serde_json::json;
use tests::{TOKEN, WsClient, request, scratch_dir, start, test_config};

const WAIT: Duration = Duration::from_secs(30);

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[expect(
    clippy::too_many_lines,
    reason = "one flight, then its file, told in order"
)]
async fn a_flight_is_recorded_tick_for_tick_from_arming_to_disarming_and_served_over_rest() {
    let dir = scratch_dir("recording-flight");
    let mut config = test_config(4.0);
    config.recording.enabled = true;
    config.recording.dir = dir.to_path_buf();
    let station = start(&config).await;
    let mut op = WsClient::connect(&station, "?rate_hz=2000").await;
    op.take_off().await;
    let t = op.samples.last().expect("samples").time_s;
    assert!(op.until(WAIT, |s| s.time_s > t + 1.0).await);
    assert_eq!(
        station.hub.status().recording.state,
        RecorderState::Recording
    );
    let (ok, r) = op.command("land").await;
    assert!(ok, "{r}");
    assert!(op.until(WAIT, |s| s.state == FlightState::Landed).await);
    let (ok, r) = op.command("disarm").await;
    assert!(ok, "{r}");
    assert!(op.until(WAIT, |s| s.state == FlightState::Disarmed).await);
    for _ in 0..300 {
        if station.hub.status().recording.state == RecorderState::Idle {
            break;
        }
        op.pump_for(Duration::from_millis(20)).await;
    }
    let status = station.hub.status().recording;
    assert_eq!(status.state, RecorderState::Idle, "{status:?}");
    assert_eq!(status.dropped_samples, 0);
    let name = status.file.expect("the file's name");

    // The file against the telemetry: every tick from the first armed one to the first
    // disarmed one, once, in order, with the same values.
    let bytes = std::fs::read(dir.join(&name)).expect("the recording");
    let contents = recorder::read(&bytes).expect("reads");
    assert!(!contents.cut);
    let file = &contents.samples;
    assert_eq!(file.first().map(|s| s.state), Some(FlightState::Armed));
    assert_eq!(file.last().map(|s| s.state), Some(FlightState::Disarmed));
    assert!(
        file.windows(2).all(|w| w[1].tick == w[0].tick + 1),
        "no gap, no duplicate"
    );
    let (first, last) = (file[0].tick, file[file.len() - 1].tick);
    let live: Vec<_> = op
        .samples
        .iter()
        .filter(|s| (first..=last).contains(&s.tick))
        .copied()
        .collect();
    assert_eq!(op.skipped, 0, "the operator's client saw every tick");
    assert_eq!(&live, file, "the file holds what the loop produced");
    let events: Vec<protocol::Event> = contents
        .events
        .iter()
        .map(|e| serde_json::from_str(e).expect("an event's JSON"))
        .collect();
    let changes: Vec<(FlightState, String)> = events
        .iter()
        .filter_map(|e| match &e.kind {
            EventKind::StateChanged { to, .. } => Some((*to, e.who.clone())),
            _ => None,
        })
        .collect();
    for state in [
        FlightState::Armed,
        FlightState::TakingOff,
        FlightState::Landing,
        FlightState::Disarmed,
    ] {
        assert!(
            changes.iter().any(|(s, _)| *s == state),
            "{state:?} in {changes:?}"
        );
    }
    assert!(
        changes.iter().any(|(_, who)| who.starts_with("ws#")),
        "commands carry who made them: {changes:?}"
    );
    let meta = recorder::read::metadata(&bytes);
    assert_eq!(meta["beeline.flight"]["vehicle"], "sim");
    assert_eq!(meta["beeline.flight"]["git_commit"].len(), 40);
    assert!(meta["beeline.params"].contains_key("position.kp_xy"));
    assert_eq!(
        meta["beeline.summary"]["ticks"],
        file.len().to_string(),
        "{:?}",
        meta["beeline.summary"]
    );
    // The configuration in force, every section with its defaults, the token left out.
    let replay = recorder::ReplayFile::open(&dir.join(&name)).expect("opens");
    let configuration: serde_json::Value = serde_json::from_slice(
        replay
            .attachment("configuration.json")
            .expect("the configuration is attached"),
    )
    .expect("JSON");
    let file_keys = &configuration["configuration"];
    assert_eq!(file_keys["recording"]["dir"], json!(dir.to_path_buf()));
    assert_eq!(file_keys["loop"]["speed"], 4.0);
    assert_eq!(file_keys["server"]["max_ws_clients"], 64);
    assert!(file_keys["server"]["token"].is_null());
    assert!(!configuration.to_string().contains(TOKEN));
    assert!(configuration["scenario"].is_object() && configuration["vehicle"].is_object());

    // REST: listed complete with its summary, downloaded as written, deleted with the token.
    let list = request(&station, "GET", "/api/recordings", None, None).await;
    assert_eq!(list.status, 200, "{}", list.text);
    let entry = &list.json[0];
    assert_eq!(entry["name"], name.as_str());
    assert_eq!(entry["state"], "complete");
    assert_eq!(entry["summary"]["ticks"], file.len());
    assert!(entry["summary"]["flying_s"].as_f64().expect("a number") > 1.0);
    assert!(entry["summary"]["rms_m"][2].as_f64().expect("a number") < 0.01);
    // The same list over the WebSocket (the dashboard's), for anyone.
    let mut viewer = WsClient::connect(&station, "?rate_hz=0").await;
    let (ok, listed) = viewer.call(json!({"type": "list_recordings"})).await;
    assert!(ok, "{listed}");
    assert_eq!(listed, list.json);
    let got = request(
        &station,
        "GET",
        &format!("/api/recordings/{name}"),
        None,
        None,
    )
    .await;
    assert_eq!(got.status, 200);
    assert_eq!(got.content_type, "application/octet-stream");
    assert_eq!(got.text.len(), String::from_utf8_lossy(&bytes).len());
    let path = format!("/api/recordings/{name}");
    let refused = request(&station, "DELETE", &path, None, None).await;
    assert_eq!(refused.status, 401);
    for bad in [
        "/api/recordings/..%2Fbeeline.toml",
        "/api/recordings/nope.mcap",
    ] {
        let r = request(&station, "GET", bad, None, None).await;
        assert_eq!(r.status, 404, "{bad}: {}", r.text);
    }
    let deleted = request(&station, "DELETE", &path, Some(TOKEN), None).await;
    assert_eq!(deleted.status, 200, "{}", deleted.text);
    assert!(!dir.join(&name).exists());
    // The deletion is an event, with who made it.
    viewer.pump_for(Duration::from_millis(200)).await;
    let deletion = viewer.events.iter().find_map(|e| match &e.kind {
        EventKind::RecordingDeleted { file } => Some((file.clone(), e.who.clone())),
        _ => None,
    });
    let (file, who) = deletion.expect("an event says the file was deleted");
    assert_eq!(file, name);
    assert!(who.starts_with("rest"), "{who}");
    let list = request(&station, "GET", "/api/recordings", None, None).await;
    assert_eq!(list.json, json!([]));
    station.stop().await;
    let _ = std::fs::remove_dir_all(&dir);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recorder_that_cannot_write_stops_with_an_event_and_the_flight_goes_on() {
    let dir = scratch_dir("recording-broken");
    // A file where the folder should be: nothing can be created in it.
    let blocked = dir.join("not-a-folder");
    std::fs::write(&blocked, b"").expect("a file");
    let mut config = test_config(4.0);
    config.recording.enabled = true;
    config.recording.dir = blocked;
    let station = start(&config).await;
    let mut op = WsClient::connect(&station, "?rate_hz=200").await;
    op.take_off().await;
    let t = op.samples.last().expect("samples").time_s;
    assert!(
        op.until(WAIT, |s| s.time_s > t + 1.0).await,
        "the flight goes on"
    );
    assert_eq!(
        op.samples.last().map(|s| s.state),
        Some(FlightState::Flying)
    );
    let status = station.hub.status().recording;
    assert_eq!(status.state, RecorderState::Failed, "{status:?}");
    assert!(status.error.is_some(), "{status:?}");
    let failed = op.events.iter().find_map(|e| match &e.kind {
        EventKind::RecordingChanged {
            recording: false,
            detail,
            ..
        } => Some(detail.clone()),
        _ => None,
    });
    let detail = failed.expect("an event says so");
    assert!(
        detail.starts_with("FAILED") && detail.contains("unrecorded"),
        "{detail}"
    );
    station.stop().await;
    let _ = std::fs::remove_dir_all(&dir);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_always_a_recorder_that_failed_records_again_once_it_can() {
    let dir = scratch_dir("recording-always-retry");
    let target = dir.join("later-a-folder");
    std::fs::write(&target, b"").expect("a file where the folder should be");
    let mut config = test_config(4.0);
    config.recording.enabled = true;
    config.recording.always = true;
    config.recording.dir.clone_from(&target);
    let station = start(&config).await;
    let state = |station: &server::serve::Station| station.hub.status().recording.state;
    let mut failed = false;
    for _ in 0..100 {
        if state(&station) == RecorderState::Failed {
            failed = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert!(
        failed,
        "the recorder did not fail: {:?}",
        station.hub.status().recording
    );
    // The disk is writable again: the recorder tries again on its own (after 5 s on the
    // ground), instead of staying failed until a restart.
    std::fs::remove_file(&target).expect("remove the file");
    std::fs::create_dir(&target).expect("a folder");
    let mut recording = false;
    for _ in 0..300 {
        if state(&station) == RecorderState::Recording {
            recording = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert!(recording, "{:?}", station.hub.status().recording);
    station.stop().await;
    let files = std::fs::read_dir(&target).expect("the folder").count();
    assert!(files >= 1, "no file was written");
    let _ = std::fs::remove_dir_all(&dir);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_long_flight_rotates_into_files_that_continue_tick_for_tick() {
    let dir = scratch_dir("recording-rotate");
    let mut config = test_config(4.0);
    config.recording.enabled = true;
    config.recording.dir = dir.to_path_buf();
    config.recording.rotate_mib = 1;
    let station = start(&config).await;
    let mut op = WsClient::connect(&station, "?rate_hz=10").await;
    op.take_off().await;
    // About 0.5 MB per second of flight: a 1-MiB file holds two seconds or so.
    let t = op.samples.last().expect("samples").time_s;
    assert!(op.until(WAIT, |s| s.time_s > t + 5.0).await);
    let (ok, _) = op.command("kill").await;
    assert!(ok);
    let (ok, _) = op.command("reset").await;
    assert!(ok);
    for _ in 0..300 {
        if station.hub.status().recording.state == RecorderState::Idle {
            break;
        }
        op.pump_for(Duration::from_millis(20)).await;
    }
    station.stop().await;
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .expect("the folder")
        .filter_map(|e| {
            let name = e.ok()?.file_name().to_string_lossy().into_owned();
            std::path::Path::new(&name)
                .extension()
                .is_some_and(|x| x == "mcap")
                .then_some(name)
        })
        .collect();
    // Named by start time; parts of one second get a suffix.
    names.sort_by_key(|n| {
        let bytes = std::fs::read(dir.join(n)).expect("reads");
        recorder::read(&bytes).expect("decodes").samples[0].tick
    });
    assert!(names.len() >= 2, "rotated: {names:?}");
    let mut next = None;
    for name in &names {
        let bytes = std::fs::read(dir.join(name)).expect("reads");
        assert!(bytes.len() < 2 << 20, "{name}: {} bytes", bytes.len());
        let c = recorder::read(&bytes).expect("decodes");
        assert!(!c.cut, "{name} is complete");
        if let Some(tick) = next {
            assert_eq!(
                c.samples[0].tick, tick,
                "{name} continues the previous file"
            );
        }
        next = c.samples.last().map(|s| s.tick + 1);
    }
    let _ = std::fs::remove_dir_all(&dir);
}
