//! The panels driven through egui_kittest (AccessKit): what an operator clicks and types becomes
//! the requests the panels hand to the app, and what the state says is what the panels show.

use std::collections::BTreeMap;

use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT as _, Queryable as _};
use protocol::{ClientRequest, FlightState, ParamSchemaEntry, ParamValue, StateCommand};

use super::{Actions, panels};
use crate::state::DashState;
use crate::testing::sample;

/// The panels' world in a test: the state, the token field and everything asked for so far.
pub(super) struct Bench {
    pub(super) state: DashState,
    token: String,
    pub(super) asked: Vec<ClientRequest>,
    authenticate: bool,
}

pub(super) fn bench(operator: bool) -> Bench {
    let state = DashState {
        schema: ParamSchemaEntry::all(),
        params: controller::params::ParamSet::defaults()
            .iter()
            .map(|(k, v)| (k.to_owned(), v))
            .collect(),
        operator,
        ..DashState::default()
    };
    Bench {
        state,
        token: String::new(),
        asked: Vec::new(),
        authenticate: false,
    }
}

fn keep(b: &mut Bench, a: Actions) {
    b.asked.extend(a.requests);
    b.authenticate |= a.authenticate;
}

/// The top bar, the operator panel and the event log, as the app lays them out.
pub(super) fn harness(b: Bench) -> Harness<'static, Bench> {
    Harness::builder()
        .with_size(egui::vec2(1280.0, 1600.0))
        .build_ui_state(
            |ui, b: &mut Bench| {
                let mut a = Actions::default();
                panels::top_bar(ui, &b.state, &mut a);
                panels::operator_panel(ui, &mut b.state, &mut b.token, &mut a);
                panels::event_panel(ui, &b.state);
                keep(b, a);
            },
            b,
        )
}

/// One binary telemetry frame of `samples`.
pub(super) fn frame(samples: &[protocol::TelemetrySample]) -> Vec<u8> {
    let mut bytes = Vec::new();
    protocol::telemetry::encode_frame(samples, 0, &mut bytes).expect("a short frame");
    bytes
}

pub(super) fn commands(b: &Bench) -> Vec<StateCommand> {
    b.asked
        .iter()
        .filter_map(|r| match r {
            ClientRequest::Command { command } => Some(*command),
            _ => None,
        })
        .collect()
}

#[test]
fn a_read_only_viewer_says_so_and_its_flight_controls_send_nothing() {
    let mut h = harness(bench(false));
    h.run();
    h.get_by_label(crate::state::VIEWER_SENTENCE);
    h.get_by_label(" VIEWER ");
    let takeoff = h.get_by_label("Land (L)");
    assert!(takeoff.accesskit_node().is_disabled());
    takeoff.click();
    h.run();
    assert!(h.state().asked.is_empty(), "{:?}", h.state().asked);
}

#[test]
fn kill_is_live_for_an_operator_and_greyed_for_a_viewer_whom_the_station_would_refuse() {
    let mut h = harness(bench(false));
    h.run();
    let kill = h.get_by_label_contains("KILL (K)");
    assert!(kill.accesskit_node().is_disabled());
    kill.click();
    h.run();
    assert!(commands(h.state()).is_empty());
    let mut h = harness(bench(true));
    h.run();
    h.get_by_label(" OPERATOR ");
    let kill = h.get_by_label_contains("KILL (K)");
    assert!(!kill.accesskit_node().is_disabled());
    kill.click();
    h.run();
    assert_eq!(commands(h.state()), [StateCommand::Kill]);
}

#[test]
fn a_stalled_or_ended_flight_loop_is_shown_in_the_top_bar_until_it_ticks_again() {
    let event = |seq, kind| protocol::ServerMessage::Event {
        event: protocol::Event {
            seq,
            tick: 0,
            time_s: 0.0,
            unix_ms: 0,
            who: "loop".to_owned(),
            kind,
        },
    };
    let mut b = bench(true);
    b.state.apply(event(
        1,
        protocol::EventKind::LoopStalled { silent_s: 0.08 },
    ));
    let mut h = harness(b);
    h.run();
    let top_bar = |health| panels::loop_warning(health).unwrap_or_default();
    h.get_by_label(top_bar(protocol::api::LoopHealth::Stalled));
    // The event log says it too, in its own words.
    h.get_by_label("FLIGHT LOOP STALLED: no tick for 80 ms");
    h.state_mut().state.apply(event(
        2,
        protocol::EventKind::LoopResumed { silent_s: 0.09 },
    ));
    h.run();
    assert!(
        h.query_by_label(top_bar(protocol::api::LoopHealth::Stalled))
            .is_none()
    );
    h.state_mut()
        .state
        .apply(event(3, protocol::EventKind::LoopEnded { panicked: true }));
    h.run();
    h.get_by_label(top_bar(protocol::api::LoopHealth::Panicked));
}

#[test]
fn operator_buttons_send_their_flight_commands_in_the_order_clicked() {
    let mut b = bench(true);
    // A level vehicle with fresh motion capture: every pre-arm check passes.
    b.state
        .apply_frame(&frame(&[sample(1, 0.0, FlightState::Disarmed, 0.0, 0.0)]));
    let mut h = harness(b);
    h.run();
    h.get_by_label("operator: controls enabled");
    for label in ["Arm (hold A)", "Take off (hold T)", "Land (L)"] {
        h.get_by_label(label).click();
        h.run();
    }
    assert_eq!(
        commands(h.state()),
        [StateCommand::Arm, StateCommand::Takeoff, StateCommand::Land]
    );
}

#[test]
fn the_token_typed_in_is_presented_when_use_is_clicked() {
    let mut h = harness(bench(false));
    h.run();
    let field = h.get_by_label("token");
    field.focus();
    field.type_text("s3cret");
    h.run();
    h.get_by_label("use").click();
    h.run();
    assert_eq!(h.state().token, "s3cret");
    assert!(h.state().authenticate);
}

#[test]
fn an_edited_gain_is_pending_in_its_group_and_apply_sends_it_as_one_batch() {
    let mut h = harness(bench(true));
    h.run();
    let field = h.get_by_label("kp_xy");
    field.focus();
    field.type_text("5");
    h.run();
    let typed = h.state().state.param_form.edits["position.kp_xy"].clone();
    assert!(typed.ends_with('5'), "{typed}");
    h.get_by_label("position (1 pending)");
    h.get_by_label("Apply (1)").click();
    h.run();
    let batch = h.state().asked.iter().find_map(|r| match r {
        ClientRequest::SetParams { params } => Some(params.clone()),
        _ => None,
    });
    let expected: f64 = typed.parse().unwrap();
    assert_eq!(
        batch,
        Some(BTreeMap::from([(
            "position.kp_xy".to_owned(),
            ParamValue::Number(expected)
        )]))
    );
}

#[test]
fn the_station_s_refusal_is_shown_next_to_the_field() {
    let mut b = bench(true);
    b.state
        .param_form
        .edits
        .insert("position.kp_xy".to_owned(), "2".to_owned());
    b.state.param_form.errors.insert(
        "position.kp_xy".to_owned(),
        "closed loop not Hurwitz".to_owned(),
    );
    let mut h = harness(b);
    h.run();
    let field = h.get_by_label("kp_xy").rect();
    let error = h.get_by_label("closed loop not Hurwitz").rect();
    assert!(
        error.top() >= field.bottom() - 1.0 && error.top() - field.bottom() < 30.0,
        "the reason sits right under its field: {field:?} {error:?}"
    );
}

#[test]
fn ground_only_parameters_are_locked_while_flying_and_in_flight_ones_are_not() {
    let mut b = bench(true);
    b.state
        .samples
        .push(sample(1, 0.5, FlightState::Flying, 0.0, 0.0));
    let ground_only = b
        .state
        .schema
        .iter()
        .find(|e| !e.in_flight && e.key.starts_with("position."))
        .map(|e| e.key.split_once('.').map(|(_, n)| n.to_owned()).unwrap());
    let mut h = harness(b);
    h.run();
    assert!(!h.get_by_label("kp_xy").accesskit_node().is_disabled());
    if let Some(name) = ground_only {
        assert!(
            h.get_by_label(&name).accesskit_node().is_disabled(),
            "{name}"
        );
    }
    h.get_by_label("  FLYING  ");
}

#[test]
fn a_circle_typed_in_centimetres_is_sent_in_metres() {
    let mut b = bench(true);
    b.state.trajectory_form.kind = crate::forms::TrajectoryKind::Circle;
    b.state.trajectory_form.radius_cm = 12.0;
    let mut h = harness(b);
    h.run();
    h.get_by_label("Apply trajectory").click();
    h.run();
    let sent = h.state().asked.iter().find_map(|r| match r {
        ClientRequest::SetTrajectory { trajectory } => Some(trajectory.clone()),
        _ => None,
    });
    let json = serde_json::to_value(sent.expect("a trajectory was sent")).unwrap();
    assert_eq!(json["kind"], "circle", "{json}");
    assert!(
        (json["radius_m"].as_f64().unwrap() - 0.12).abs() < 1e-12,
        "{json}"
    );
}

fn links(
    connected: bool,
    age_s: f64,
    faults: Vec<protocol::links::DriveFault>,
) -> protocol::links::Links {
    use protocol::links::{DriveAckStatus, DriveLinkStatus, Links, MocapLinkStatus};
    Links {
        mocap: MocapLinkStatus {
            address: "Bee@10.0.0.5:3883".to_owned(),
            connected,
            frame_rate_hz: 499.6,
            newest_age_s: Some(age_s),
            latency_s: Some(0.0031),
            accepted: 1000,
            rejected: protocol::links::MocapRejections {
                attitude_jump: 2,
                ..Default::default()
            },
            reconnects: 1,
            queue_drops: 0,
            foreign_datagrams: 0,
        },
        drive: DriveLinkStatus {
            address: "udp://10.0.0.6:9000".to_owned(),
            packets_sent: 4000,
            send_failures: 0,
            acks: 200,
            bad_acks: 0,
            ack: Some(DriveAckStatus {
                age_s: 0.004,
                sequence: 3999,
                supply_v: 250.0,
                timeouts: 0,
                faults,
            }),
            pose_to_drive: Some(protocol::links::LatencySummary {
                samples: 100,
                p50_us: 60.0,
                p99_us: 240.0,
                max_us: 900.0,
            }),
        },
    }
}

#[test]
fn the_link_lines_give_rate_age_latency_and_rejections_and_turn_red_when_a_link_fails() {
    use crate::view::status_bar::{GREEN, RED};
    let [(mocap, mocap_colour), (drive, drive_colour)] =
        panels::link_lines(&links(true, 0.001, vec![]), None, true);
    assert_eq!(
        mocap,
        "mocap 500 Hz · age 1.0 ms · latency 3.1 ms · rejected 2 · reconnects 1"
    );
    assert!(mocap_colour == GREEN && drive_colour == GREEN, "{drive}");
    assert_eq!(
        drive,
        "drive sent 4000 · failed 0 · pose-to-drive p50 60 µs p99 240 µs · ack 4.0 ms ago, ok, supply 250 V"
    );
    let [(_, colour), _] = panels::link_lines(&links(true, 0.2, vec![]), None, true);
    assert_eq!(colour, RED, "a frame 200 ms old is not healthy");
    let [(mocap, colour), _] = panels::link_lines(&links(true, 0.001, vec![]), Some(0.3), true);
    assert!(
        colour == RED && mocap.contains("age 300.0 ms"),
        "the telemetry's newer age wins: {mocap}"
    );
    let [(mocap, colour), (drive, drive_colour)] = panels::link_lines(
        &links(false, 3.0, vec![protocol::links::DriveFault::TimedOut]),
        None,
        true,
    );
    assert!(
        colour == RED && mocap.starts_with("MOTION CAPTURE LOST"),
        "{mocap}"
    );
    assert!(
        drive_colour == RED && drive.contains("FAULT TIMED OUT"),
        "{drive}"
    );
}

#[test]
fn the_drive_line_is_amber_until_the_drive_side_acknowledges_and_when_its_acks_are_late_in_flight()
{
    use crate::view::status_bar::{AMBER, GREEN};
    let mut l = links(true, 0.001, vec![]);
    l.drive.ack = None;
    let [_, (drive, colour)] = panels::link_lines(&l, None, false);
    assert_eq!(colour, AMBER, "never acknowledged is not verified: {drive}");
    assert!(
        drive.contains("no acknowledgement from the drive side yet"),
        "{drive}"
    );
    let mut l = links(true, 0.001, vec![]);
    if let Some(a) = l.drive.ack.as_mut() {
        a.age_s = 0.35;
    }
    let [_, (drive, colour)] = panels::link_lines(&l, None, true);
    assert!(
        colour == AMBER && drive.contains("350.0 ms ago (LATE)"),
        "{drive}"
    );
    // Disarmed, the station sends nothing, so an old acknowledgement is no warning.
    let [_, (drive, colour)] = panels::link_lines(&l, None, false);
    assert_eq!(colour, GREEN, "{drive}");
}

#[test]
fn the_recording_line_says_what_is_recorded_and_turns_red_on_a_failure_or_drops() {
    use protocol::recordings::{RecorderState, RecordingStatus};
    let mut r = RecordingStatus {
        state: RecorderState::Recording,
        file: Some("2026-12-17T22-14-05Z.mcap".to_owned()),
        bytes: 12_345_678,
        dropped_samples: 0,
        error: None,
    };
    assert_eq!(
        panels::recording_line(&r),
        Some(("REC 2026-12-17T22-14-05Z.mcap 12.3 MB".to_owned(), true))
    );
    r.dropped_samples = 40;
    assert_eq!(panels::recording_line(&r).map(|l| l.1), Some(false));
    r.state = RecorderState::Failed;
    r.error = Some("storage: No space left on device".to_owned());
    let (text, ok) = panels::recording_line(&r).expect("a line");
    assert!(
        !ok && text.starts_with("RECORDING FAILED") && text.contains("No space"),
        "{text}"
    );
    r.state = RecorderState::Off;
    assert_eq!(panels::recording_line(&r), None);
}

#[test]
fn the_recordings_are_listed_with_their_summary_and_a_download_link_and_refresh_asks_again() {
    use protocol::recordings::{FlightSummary, RecordingEntry, RecordingFileState};
    let mut b = bench(false);
    b.state.recordings = vec![
        RecordingEntry {
            name: "2026-12-17T22-14-05Z.mcap".to_owned(),
            size_bytes: 31_500_000,
            state: RecordingFileState::Complete,
            summary: Some(FlightSummary {
                started_unix_ms: 0,
                duration_s: 61.25,
                ticks: 122_500,
                events: 9,
                dropped_samples: 0,
                flying_s: 55.0,
                rms_m: [0.0035, 0.0037, 0.0001],
                failsafes: vec![],
            }),
        },
        RecordingEntry {
            name: "2026-12-17T21-00-00Z.mcap".to_owned(),
            size_bytes: 4_000_000,
            state: RecordingFileState::Cut,
            summary: None,
        },
    ];
    let mut h = harness(b);
    h.run();
    h.get_by_label("2026-12-17T22-14-05Z.mcap");
    h.get_by_label("61.2 s · RMS 0.35/0.37/0.01 cm · 31.5 MB");
    h.get_by_label("cut short (4.0 MB): recover it");
    // A read-only viewer may download and refresh.
    assert_eq!(h.get_all_by_label("download").count(), 2);
    h.get_by_label("Refresh").click();
    h.run();
    assert_eq!(h.state().asked, vec![ClientRequest::ListRecordings {}]);
}

fn replay_info() -> protocol::replay::ReplayInfo {
    let event = |seq, tick: u64, to| protocol::Event {
        seq,
        tick,
        time_s: tick as f64 * 5e-4,
        unix_ms: 0,
        who: "loop".to_owned(),
        kind: protocol::EventKind::StateChanged {
            from: FlightState::Armed,
            to,
        },
    };
    protocol::replay::ReplayInfo {
        name: "2026-12-17T22-14-05Z.mcap".to_owned(),
        start_time_s: 0.0,
        end_time_s: 20.0,
        start_tick: 0,
        end_tick: 40_000,
        events: vec![
            event(1, 2000, FlightState::TakingOff),
            event(2, 30_000, FlightState::Killed),
        ],
        flight: BTreeMap::from([("vehicle".to_owned(), "sim".to_owned())]),
    }
}

fn replaying(playing: bool) -> Bench {
    let mut b = bench(false);
    b.state.apply(protocol::ServerMessage::ReplayOpened {
        replay: Box::new(replay_info()),
    });
    b.state.apply(protocol::ServerMessage::ReplayState {
        replay: protocol::replay::ReplayState {
            position_s: 5.0,
            tick: 10_000,
            playing,
            speed: 1.0,
            seeks: 0,
            ended: false,
        },
    });
    b
}

/// The app's layout with the replay bar (at the bottom, before the central panel).
fn replay_harness(b: Bench) -> Harness<'static, Bench> {
    Harness::builder()
        .with_size(egui::vec2(1280.0, 900.0))
        .build_ui_state(
            |ui, b: &mut Bench| {
                let mut a = Actions::default();
                panels::top_bar(ui, &b.state, &mut a);
                panels::operator_panel(ui, &mut b.state, &mut b.token, &mut a);
                super::replay_bar::replay_bar(ui, &b.state, &mut a);
                keep(b, a);
            },
            b,
        )
}

#[test]
fn a_replay_shows_what_it_plays_instead_of_kill_and_flight_controls() {
    let mut h = replay_harness(replaying(true));
    h.run();
    assert!(
        h.query_by_label("  KILL (K)  ").is_none(),
        "no KILL in a replay"
    );
    assert!(
        h.query_by_label("Take off (hold T)").is_none(),
        "no flight controls"
    );
    h.get_by_label("  REPLAY 2026-12-17T22-14-05Z.mcap  ");
    h.get_by_label("flight controls are off in a replay");
    h.get_by_label("t = 5.00 s of 0.00–20.00 s");
    // The station's own loop is not the recorded flight's: its warnings are not shown.
    let stalled = panels::loop_warning(protocol::api::LoopHealth::Stalled).unwrap_or_default();
    let mut b = replaying(true);
    b.state.loop_health = protocol::api::LoopHealth::Stalled;
    let mut h = replay_harness(b);
    h.run();
    assert!(h.query_by_label(stalled).is_none(), "not in a replay");
    let mut b = bench(false);
    b.state.loop_health = protocol::api::LoopHealth::Stalled;
    let mut h = replay_harness(b);
    h.run();
    h.get_by_label(stalled);
}

#[test]
fn the_replay_bar_sends_play_pause_steps_and_speed() {
    let mut h = replay_harness(replaying(false));
    h.run();
    h.get_by_label("Play (space)").click();
    h.run();
    h.get_by_label("10 ms >>").click();
    h.run();
    h.get_by_label("<< 10 ms").click();
    h.run();
    assert_eq!(
        h.state().asked,
        vec![
            ClientRequest::ReplayPlay {},
            ClientRequest::ReplayStep { ticks: 20 },
            ClientRequest::ReplayStep { ticks: -20 },
        ]
    );
    let mut h = replay_harness(replaying(true));
    h.run();
    h.get_by_label("Pause (space)").click();
    h.run();
    assert_eq!(h.state().asked, vec![ClientRequest::ReplayPause {}]);
}

#[test]
fn the_timeline_maps_flight_time_to_its_width_and_back() {
    use super::replay_bar::{time_at, x_of};
    let info = replay_info();
    let span = (100.0, 500.0);
    assert!((x_of(&info, span, 0.0) - 100.0).abs() < 1e-3);
    assert!((x_of(&info, span, 20.0) - 500.0).abs() < 1e-3);
    assert!((x_of(&info, span, 5.0) - 200.0).abs() < 1e-3);
    assert!((time_at(&info, span, 300.0) - 10.0).abs() < 1e-6);
    // Beyond either end: the recording's own ends.
    assert!(time_at(&info, span, 0.0).abs() < 1e-9);
    assert!((time_at(&info, span, 900.0) - 20.0).abs() < 1e-9);
}

#[test]
fn a_seek_starts_the_page_afresh_and_a_new_state_alone_does_not() {
    let mut b = replaying(true);
    let st = &mut b.state;
    st.apply(protocol::ServerMessage::Telemetry {
        skipped: 0,
        samples: vec![sample(10_000, 5.0, FlightState::Flying, 0.01, 0.0)],
    });
    st.apply(protocol::ServerMessage::Event {
        event: replay_info().events[0].clone(),
    });
    let mut state = st.replay.as_ref().and_then(|r| r.state).expect("a state");
    state.speed = 2.0;
    st.apply(protocol::ServerMessage::ReplayState { replay: state });
    assert_eq!((st.samples.len(), st.events.len(), st.restarts), (1, 1, 0));
    state.seeks = 1;
    st.apply(protocol::ServerMessage::ReplayState { replay: state });
    assert_eq!((st.samples.len(), st.events.len(), st.restarts), (0, 0, 1));
    assert_eq!(st.replay.as_ref().and_then(|r| r.state), Some(state));
}

#[test]
fn a_complete_recording_has_a_replay_link_and_a_cut_one_does_not() {
    use protocol::recordings::{RecordingEntry, RecordingFileState};
    let mut b = bench(false);
    b.state.recordings = vec![
        RecordingEntry {
            name: "a.mcap".to_owned(),
            size_bytes: 1_000_000,
            state: RecordingFileState::Complete,
            summary: None,
        },
        RecordingEntry {
            name: "b.mcap".to_owned(),
            size_bytes: 1_000_000,
            state: RecordingFileState::Cut,
            summary: None,
        },
    ];
    let mut h = harness(b);
    h.run();
    assert_eq!(h.get_all_by_label("replay").count(), 1);
    assert_eq!(panels::replay_url("a.mcap"), "/?replay=a.mcap");
}
