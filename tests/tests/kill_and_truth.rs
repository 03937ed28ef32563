//! Kill never waits, and the station never disagrees with what the loop flies (issue 11).
//!
//! Most of these drive the loop by hand: the hub and its pump run as in the station, but the
//! test decides when the loop ticks, so a stalled loop, a command that waits past its expiry
//! or a requester that goes away mid-command happen exactly when the test says.

use std::sync::Arc;
use std::time::Duration;

use controller::flight::{FlightState, Mode, PositionController, RateEstimator, StateCommand};
use protocol::api::{ErrorCode, LoopHealth};
use protocol::{Event, EventKind};
use server::config::{Overrides, Resolved};
use server::flight_loop::{self, LoopCore, Pacing};
use server::hub::{COMMAND_TTL, Hub, run_pump};
use server::serve::assemble;
use tests::{TOKEN, WsClient, request, start, test_config};
use tokio::sync::broadcast;

/// A hub and its pump over a loop the test ticks itself.
struct Bench {
    hub: Arc<Hub>,
    core: LoopCore,
    events: broadcast::Receiver<Arc<Event>>,
    pump: tokio::task::JoinHandle<()>,
}

/// The test station's configuration (untrimmed: the trim's calibration hover is not needed
/// here), with its loop and hub assembled but not started.
fn assembled() -> (Resolved, LoopCore, Arc<Hub>) {
    let mut config = test_config(1.0);
    config.vehicle.trim = server::flight_setup::TrimArg::None;
    let resolved = config.resolve(&Overrides::default()).expect("resolves");
    let server::serve::Assembled { core, hub, .. } = assemble(&resolved).expect("assembles");
    (resolved, core, hub)
}

impl Bench {
    fn new() -> Self {
        let (_, core, hub) = assembled();
        let events = hub.subscribe_events();
        let pump = tokio::spawn(run_pump(Arc::clone(&hub)));
        Self {
            hub,
            core,
            events,
            pump,
        }
    }

    fn tick(&mut self, n: usize) {
        for _ in 0..n {
            let clock = self.core.channels().clock();
            self.core.tick(clock);
        }
    }

    /// Ticks `n` times, then gives the pump time to drain.
    async fn tick_and_settle(&mut self, n: usize) {
        self.tick(n);
        tokio::time::sleep(Duration::from_millis(20)).await;
    }

    /// Warms the estimator up on the ground so that the vehicle can be armed.
    async fn warm_up(&mut self) {
        self.tick_and_settle(400).await;
    }

    /// Waits until the loop's command queue holds `n` commands.
    async fn until_queued(&self, n: usize) {
        for _ in 0..1000 {
            if self.core.channels().commands.len() == n {
                return;
            }
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
        panic!("the command never reached the loop's queue");
    }

    fn received(&mut self) -> Vec<EventKind> {
        let mut out = Vec::new();
        while let Ok(e) = self.events.try_recv() {
            out.push(e.kind.clone());
        }
        out
    }
}

impl Drop for Bench {
    fn drop(&mut self) {
        self.pump.abort();
    }
}

const OTHER_MODE: Mode = Mode {
    controller: PositionController::Benchmark,
    estimator: RateEstimator::Lpf,
};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_reset_queued_before_a_kill_is_refused_and_the_kill_stands() {
    let mut b = Bench::new();
    b.warm_up().await;
    // Killed, then a Reset and a second kill reach the same tick: the Reset was sent first.
    let ticket = b.hub.request_kill("test");
    b.tick_and_settle(1).await;
    assert!(b.core.channels().kill_confirmed(ticket));
    assert_eq!(b.core.flight().flight().state(), FlightState::Killed);
    let hub = Arc::clone(&b.hub);
    let reset = tokio::spawn(async move { hub.flight_command(StateCommand::Reset, "test").await });
    b.until_queued(1).await;
    let second = b.hub.request_kill("test");
    b.tick_and_settle(1).await;
    let e = reset
        .await
        .expect("joins")
        .expect_err("the Reset is refused");
    assert_eq!(e.code, ErrorCode::InvalidTransition);
    assert!(e.message.contains("kill arrived after"), "{}", e.message);
    assert!(b.core.channels().kill_confirmed(second));
    assert_eq!(b.core.flight().flight().state(), FlightState::Killed);
    // Arm queued before a kill of a disarmed vehicle: refused too.
    let hub = Arc::clone(&b.hub);
    let reset = tokio::spawn(async move { hub.flight_command(StateCommand::Reset, "test").await });
    b.until_queued(1).await;
    b.tick_and_settle(1).await;
    assert_eq!(
        reset
            .await
            .expect("joins")
            .expect("reset after the kill")
            .state,
        FlightState::Disarmed
    );
    let hub = Arc::clone(&b.hub);
    let arm = tokio::spawn(async move { hub.flight_command(StateCommand::Arm, "test").await });
    b.until_queued(1).await;
    let _ = b.hub.request_kill("test");
    b.tick_and_settle(1).await;
    let e = arm.await.expect("joins").expect_err("the Arm is refused");
    assert!(e.message.contains("kill arrived after"), "{}", e.message);
    assert_eq!(b.core.flight().flight().state(), FlightState::Killed);
    // A command sent after the kill is applied.
    let hub = Arc::clone(&b.hub);
    let reset = tokio::spawn(async move { hub.flight_command(StateCommand::Reset, "test").await });
    b.until_queued(1).await;
    b.tick_and_settle(1).await;
    assert!(reset.await.expect("joins").is_ok());
    assert_eq!(b.core.flight().flight().state(), FlightState::Disarmed);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_change_whose_requester_went_away_is_mirrored_and_audited() {
    let mut b = Bench::new();
    b.warm_up().await;
    let _ = b.received();
    let hub = Arc::clone(&b.hub);
    let write = tokio::spawn(async move { hub.set_mode(OTHER_MODE, "ws#9 gone").await });
    b.until_queued(1).await;
    // The client hangs up: its future is dropped before the loop has even seen the command.
    write.abort();
    assert!(write.await.is_err_and(|e| e.is_cancelled()));
    b.tick_and_settle(2).await;
    assert_eq!(
        b.core.flight().flight().mode(),
        OTHER_MODE,
        "the loop applied it"
    );
    assert_eq!(b.hub.mode(), OTHER_MODE, "and the station says so");
    assert_eq!(b.hub.status().mode, OTHER_MODE);
    let audited = b
        .received()
        .into_iter()
        .any(|k| matches!(k, EventKind::ModeChanged { new, .. } if new == OTHER_MODE));
    assert!(audited, "the change is in the event log");
    // The connection's end gives its control up (as a closing WebSocket does); the next
    // write, another client's, starts from what the loop flies, so it does not revert the
    // change.
    b.hub.release_control("ws#9 gone");
    let hub = Arc::clone(&b.hub);
    let patch = tokio::spawn(async move {
        let changes = [(
            "flight.takeoff_duration_s".to_owned(),
            controller::params::ParamValue::Number(3.0),
        )];
        hub.patch_params(changes.into_iter().collect(), "test")
            .await
    });
    b.until_queued(1).await;
    b.tick_and_settle(1).await;
    assert!(patch.await.expect("joins").is_ok());
    assert_eq!(b.core.flight().flight().mode(), OTHER_MODE);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_command_the_loop_did_not_take_before_its_expiry_is_reported_failed_and_never_applied() {
    let mut b = Bench::new();
    b.warm_up().await;
    let before = b.core.flight().flight().mode();
    let _ = b.received();
    let hub = Arc::clone(&b.hub);
    let write = tokio::spawn(async move { hub.set_mode(OTHER_MODE, "test").await });
    b.until_queued(1).await;
    // The loop is held up past the command's expiry.
    tokio::time::sleep(COMMAND_TTL + Duration::from_millis(300)).await;
    let e = write.await.expect("joins").expect_err("reported as failed");
    assert_eq!(e.code, ErrorCode::Unavailable);
    assert!(e.message.contains("will not be applied"), "{}", e.message);
    // When the loop runs again it refuses the command.
    b.tick_and_settle(5).await;
    assert_eq!(b.core.flight().flight().mode(), before, "not applied");
    assert_eq!(b.hub.mode(), before);
    let changed = b
        .received()
        .into_iter()
        .any(|k| matches!(k, EventKind::ModeChanged { .. }));
    assert!(!changed, "no change reported");
    // And the station takes the next write as usual.
    let hub = Arc::clone(&b.hub);
    let write = tokio::spawn(async move { hub.set_mode(OTHER_MODE, "test").await });
    b.until_queued(1).await;
    b.tick_and_settle(1).await;
    assert_eq!(write.await.expect("joins").expect("applied"), OTHER_MODE);
    assert_eq!(b.core.flight().flight().mode(), OTHER_MODE);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_loop_that_stops_ticking_raises_a_stall_warning_and_another_when_it_resumes() {
    let mut b = Bench::new();
    for _ in 0..20 {
        b.tick_and_settle(10).await;
    }
    // Just ticked: running, however slowly this machine gave the test its time before.
    b.tick(1);
    assert_eq!(b.hub.status().flight_loop, LoopHealth::Running);
    let _ = b.received();
    tokio::time::sleep(Duration::from_millis(200)).await;
    let status = b.hub.status();
    assert_eq!(status.flight_loop, LoopHealth::Stalled);
    assert!(status.sample_age_s.is_some_and(|a| a > 0.15), "{status:?}");
    let stalled = b.received();
    assert!(
        stalled
            .iter()
            .any(|k| matches!(k, EventKind::LoopStalled { silent_s } if *silent_s > 0.05)),
        "{stalled:?}"
    );
    // It ticks again (every millisecond, as a loop would) until the pump has said so.
    let mut resumed = Vec::new();
    for _ in 0..2000 {
        b.tick(2);
        tokio::time::sleep(Duration::from_millis(1)).await;
        resumed.extend(b.received());
        if resumed
            .iter()
            .any(|k| matches!(k, EventKind::LoopResumed { .. }))
        {
            break;
        }
    }
    b.tick(1);
    assert_eq!(b.hub.status().flight_loop, LoopHealth::Running);
    assert!(
        resumed
            .iter()
            .any(|k| matches!(k, EventKind::LoopResumed { silent_s } if *silent_s > 0.15)),
        "{resumed:?}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_loop_thread_that_ended_is_reported_and_the_station_refuses_to_arm() {
    let (resolved, core, hub) = assembled();
    let mut events = hub.subscribe_events();
    let pump = tokio::spawn(run_pump(Arc::clone(&hub)));
    let pacing = Pacing {
        paced: true,
        ..resolved.pacing
    };
    let handle = flight_loop::spawn(core, pacing, resolved.placement).expect("spawns");
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(hub.status().flight_loop, LoopHealth::Running);
    tokio::task::spawn_blocking(move || handle.stop())
        .await
        .expect("joins");
    tokio::time::sleep(Duration::from_millis(50)).await;
    assert_eq!(hub.status().flight_loop, LoopHealth::Stopped);
    let e = hub
        .flight_command(StateCommand::Arm, "test")
        .await
        .expect_err("refused");
    assert_eq!(e.code, ErrorCode::Unavailable);
    assert!(e.message.contains("has ended"), "{}", e.message);
    let mut ended = false;
    while let Ok(e) = events.try_recv() {
        ended |= matches!(e.kind, EventKind::LoopEnded { panicked: false });
    }
    assert!(ended, "the end is in the event log");
    pump.abort();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_websocket_kill_takes_effect_while_that_connections_telemetry_is_backed_up() {
    let station = start(&test_config(1.0)).await;
    let mut op = WsClient::connect(&station, "?rate_hz=2000&format=json").await;
    let (ok, _) = op
        .call(serde_json::json!({"type": "auth", "token": TOKEN}))
        .await;
    assert!(ok);
    // The client stops reading; 2 kHz of JSON fills the socket buffers on both sides.
    tokio::time::sleep(Duration::from_secs(6)).await;
    let state = |a: &tests::Answer| a.json["state"].as_str().unwrap_or_default().to_owned();
    assert_eq!(
        state(&request(&station, "GET", "/api/status", None, None).await),
        "disarmed"
    );
    op.send_text(r#"{"id": 99, "type": "command", "command": "kill"}"#)
        .await;
    // Still without reading a byte: the loop has the kill.
    let mut killed = false;
    for _ in 0..500 {
        if state(&request(&station, "GET", "/api/status", None, None).await) == "killed" {
            killed = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    assert!(killed, "the kill waited behind the connection's telemetry");
    let (ok, reply) = op.call(serde_json::json!({"type": "get_status"})).await;
    assert!(ok && reply["state"] == "killed", "{reply}");
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn writes_from_clients_that_hang_up_leave_the_station_agreeing_with_the_loop() {
    use tokio::io::AsyncWriteExt;
    let station = start(&test_config(1.0)).await;
    let mut viewer = WsClient::connect(&station, "?rate_hz=500").await;
    let modes = [
        r#"{"controller":"benchmark","estimator":"lpf"}"#,
        r#"{"controller":"mrac","estimator":"ekf"}"#,
    ];
    for i in 0..60 {
        let body = modes[i % 2];
        let mut tcp = tokio::net::TcpStream::connect(station.addr)
            .await
            .expect("connects");
        let head = format!(
            "PUT /api/mode HTTP/1.1\r\nhost: {}\r\nauthorization: Bearer {TOKEN}\r\ncontent-type: application/json\r\ncontent-length: {}\r\n\r\n{body}",
            station.addr,
            body.len()
        );
        tcp.write_all(head.as_bytes()).await.expect("writes");
        // Half-close at once and go away without reading the answer.
        tcp.shutdown().await.expect("half-closes");
        tokio::time::sleep(Duration::from_micros(300)).await;
        drop(tcp);
        // The loop and the station agree once the request is through (it may still be on its
        // way on a loaded machine); a station that missed the change never would.
        let mut agree = None;
        for _ in 0..100 {
            viewer.pump_for(Duration::from_millis(20)).await;
            let flown = viewer.samples.last().expect("telemetry").mode;
            let said = request(&station, "GET", "/api/mode", None, None).await.json;
            let said: Mode = serde_json::from_value(said).expect("a mode");
            agree = Some((said, flown, station.hub.status().mode));
            if said == flown && station.hub.status().mode == flown {
                break;
            }
        }
        let (said, flown, status) = agree.expect("compared");
        assert_eq!(
            said, flown,
            "attempt {i}: the station says {said:?}, the loop flies {flown:?}"
        );
        assert_eq!(status, flown);
    }
    // Every mode the loop took is in the event log.
    let mut last = Mode::PAPER;
    for e in &viewer.events {
        if let EventKind::ModeChanged { old, new } = e.kind {
            assert_eq!(old, last, "event {} starts from the mode before", e.seq);
            last = new;
        }
    }
    assert_eq!(last, viewer.samples.last().expect("telemetry").mode);
    station.stop().await;
}
