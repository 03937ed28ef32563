//! The operator's view tells the truth (issue 18), driven through egui_kittest: the failsafe
//! banner in plain words, stale motion capture, the pre-arm checklist, the state chip and the
//! station's timer and RMS, the viewer badge, a late joiner's events, the event log's folding
//! and the trajectory editor in step with what is in force.

use egui_kittest::kittest::{NodeT as _, Queryable as _};
use protocol::{Event, EventKind, FailsafeReason, FlightState, ServerMessage, StateCommand};

use super::banner::banner;
use super::tests::{bench, commands, frame, harness};
use crate::testing::{sample, status};

fn event(seq: u64, who: &str, kind: EventKind) -> Event {
    Event {
        seq,
        tick: seq * 10,
        time_s: seq as f64,
        unix_ms: 1_797_591_492_000 + seq * 1000,
        who: who.to_owned(),
        kind,
    }
}

/// A page that has seen one sample in `state`, with `failsafe`, the newest frame `age_s` old
/// and the wings driven or not.
fn seen(
    operator: bool,
    state: FlightState,
    failsafe: Option<FailsafeReason>,
    age_s: f32,
    powered: bool,
) -> super::tests::Bench {
    let mut b = bench(operator);
    let mut s = sample(40, 2.0, state, 0.0, 0.0);
    s.failsafe = failsafe;
    s.mocap_age_s = Some(age_s);
    s.voltages_v = if powered { [180.0; 4] } else { [0.0; 4] };
    b.state.apply_frame(&frame(&[s]));
    b.state.status = Some(status(state, 2.0, [0.0; 3], 1));
    b
}

#[test]
fn a_motion_capture_failsafe_says_what_happened_what_the_vehicle_does_and_what_to_do() {
    let b = seen(
        true,
        FlightState::Failsafe,
        Some(FailsafeReason::MocapStale),
        1.2,
        true,
    );
    let mut b = b;
    b.state.trajectory = Some(controller::trajectory::Trajectory::paper_circle());
    let said = banner(&b.state).expect("a banner");
    assert_eq!(said.title, "FAILSAFE: motion capture lost 1.2 s ago");
    assert!(said.now.starts_with("Descending blind"), "{}", said.now);
    assert!(
        said.next.contains("Reset (R) when it has landed"),
        "{}",
        said.next
    );
    assert!(said.critical);
    let mut h = harness(b);
    h.run();
    h.get_by_label("FAILSAFE: motion capture lost 1.2 s ago");
    h.get_by_label("  FAILSAFE  ");
    h.get_by_label_contains("Now: Descending blind");
    // The trajectory in force is not what the vehicle does now.
    h.get_by_label("(not being flown now)");
}

#[test]
fn a_position_controlled_failsafe_gives_its_descent_rate_and_an_ended_one_says_reset() {
    let b = seen(
        true,
        FlightState::Failsafe,
        Some(FailsafeReason::Geofence),
        0.002,
        true,
    );
    let said = banner(&b.state).expect("a banner");
    assert_eq!(said.title, "FAILSAFE: the vehicle left the geofence");
    assert_eq!(said.now, "Descending at 5.0 cm/s under position control.");
    let b = seen(
        true,
        FlightState::Failsafe,
        Some(FailsafeReason::Geofence),
        0.002,
        false,
    );
    let said = banner(&b.state).expect("a banner");
    assert!(said.now.contains("descent is over"), "{}", said.now);
    assert!(
        said.next.starts_with("Reset (R) to disarm"),
        "{}",
        said.next
    );
}

#[test]
fn stale_motion_capture_on_the_ground_is_an_amber_banner_and_a_healthy_flight_has_none() {
    let b = seen(true, FlightState::Disarmed, None, 3.5, false);
    let said = banner(&b.state).expect("a banner");
    assert_eq!(said.title, "MOTION CAPTURE LOST 3.5 s ago");
    assert!(!said.critical);
    let b = seen(true, FlightState::Flying, None, 0.002, true);
    assert_eq!(banner(&b.state), None);
}

#[test]
fn a_kill_is_a_banner_that_says_the_actuators_are_off_until_reset() {
    let b = seen(true, FlightState::Killed, None, 0.002, false);
    let said = banner(&b.state).expect("a banner");
    assert_eq!(said.title, "KILLED: the actuators were cut");
    assert!(said.next.starts_with("Reset (R)"));
}

#[test]
fn an_inverted_vehicle_fails_the_level_check_and_cannot_be_armed_from_the_page() {
    let mut b = bench(true);
    let mut s = sample(40, 2.0, FlightState::Disarmed, 0.0, 0.0);
    // Roll 179°: upside down on the floor.
    let q = controller::math::quat::from_euler_zyx(179_f64.to_radians(), 0.0, 0.0);
    #[expect(clippy::cast_possible_truncation, reason = "wire precision")]
    let wxyz = [q.w, q.i, q.j, q.k].map(|x| x as f32);
    s.mocap_attitude_wxyz = Some(wxyz);
    s.attitude_wxyz = wxyz;
    s.attitude_rpy_rad = [179_f32.to_radians(), 0.0, 0.0];
    s.pre_arm = controller::flight::PreArmCheck::Level.bit();
    b.state.apply_frame(&frame(&[s]));
    assert_eq!(
        banner(&b.state).map(|b| b.title),
        Some("VEHICLE INVERTED".to_owned())
    );
    let mut h = harness(b);
    h.run();
    h.get_by_label("Pre-arm checks: not ready");
    h.get_by_label("vehicle level (roll 179°, pitch 0°)");
    h.get_by_label("motion capture fresh");
    let arm = h.get_by_label("Arm (hold A)");
    assert!(arm.accesskit_node().is_disabled());
    arm.click();
    h.get_by_label("Disarm (D)").click();
    h.run();
    assert_eq!(
        commands(h.state()),
        [StateCommand::Disarm],
        "arming was not offered"
    );
}

#[test]
fn the_state_chip_timer_and_rms_are_the_stations_so_a_late_viewer_shows_the_same_numbers() {
    let mut b = bench(false);
    let hello = ServerMessage::Hello {
        protocol_version: protocol::PROTOCOL_VERSION,
        server: "beeline".to_owned(),
        client: "ws#7 127.0.0.1:4000".to_owned(),
        schema: b.state.schema.clone(),
        params: b.state.params.clone(),
        status: Box::new(protocol::api::Status {
            operators: 1,
            control: Some(protocol::api::ControlHolder {
                who: "ws#1 127.0.0.1:3000".to_owned(),
                since_unix_ms: 1_797_591_490_000,
            }),
            ..status(FlightState::Landed, 12.25, [0.0035, 0.0037, 0.0001], 3)
        }),
        trajectory: controller::trajectory::Trajectory::paper_circle(),
        vehicle: controller::vehicle::VehicleParams::bee_plus_plus(),
        telemetry: protocol::ws::TelemetrySubscription {
            rate_hz: 500.0,
            format: protocol::ws::TelemetryFormat::Binary,
        },
        operator: false,
        recent_events: vec![
            event(
                1,
                "ws#1 127.0.0.1:3000",
                EventKind::StateChanged {
                    from: FlightState::Armed,
                    to: FlightState::TakingOff,
                },
            ),
            event(
                2,
                "loop",
                EventKind::Failsafe {
                    reason: FailsafeReason::Tilt,
                    state: FlightState::Failsafe,
                },
            ),
        ],
    };
    b.state.apply(hello);
    let mut h = harness(b);
    h.run();
    h.get_by_label("  LANDED  ");
    h.get_by_label("flight 12.2 s");
    h.get_by_label("RMS 0.35 / 0.37 / 0.01 cm");
    h.get_by_label(" VIEWER ");
    h.get_by_label("also connected: 1 operator, 1 viewer");
    h.get_by_label("control: ws#1 127.0.0.1:3000");
    assert!(
        h.query_by_label("Take control").is_none(),
        "a viewer cannot take control"
    );
    // What happened before it came, in sentences with the wall-clock time.
    h.get_by_label("taking off, was armed, by ws#1 127.0.0.1:3000");
    h.get_by_label("FAILSAFE: tilted past the limit; descending");
    h.get_by_label("10:58:14 · t=2.00s");
    // The editor shows what is in force (set by another client).
    assert_eq!(
        h.state().state.trajectory_form.kind,
        crate::forms::TrajectoryKind::Circle
    );
}

#[test]
fn repeated_warnings_are_one_log_line_with_a_count() {
    let mut b = bench(true);
    for seq in 1..=3 {
        b.state.apply(ServerMessage::Event {
            event: event(
                seq,
                "loop",
                EventKind::Warning {
                    message: format!("the flight loop overran {} ticks in the last 10 s", seq * 4),
                },
            ),
        });
    }
    assert_eq!(b.state.event_lines.len(), 1);
    let mut h = harness(b);
    h.run();
    h.get_by_label("×3");
    h.get_by_label("the flight loop overran 12 ticks in the last 10 s");
}

#[test]
fn the_trajectory_editor_follows_a_change_made_elsewhere_but_never_overwrites_an_edit() {
    use controller::trajectory::Trajectory;
    let mut b = bench(true);
    let changed = |seq, new: Trajectory| ServerMessage::Event {
        event: event(
            seq,
            "rest 127.0.0.1:9",
            EventKind::TrajectoryChanged {
                old: Trajectory::paper_hover(),
                new,
            },
        ),
    };
    b.state.apply(changed(1, Trajectory::paper_circle()));
    assert_eq!(
        b.state.trajectory_form.kind,
        crate::forms::TrajectoryKind::Circle
    );
    let mut h = harness(b);
    h.run();
    h.get_by_label("hover").click();
    h.run();
    h.get_by_label("edited: not applied yet");
    h.state_mut()
        .state
        .apply(changed(2, Trajectory::paper_circle()));
    h.run();
    assert_eq!(
        h.state().state.trajectory_form.kind,
        crate::forms::TrajectoryKind::Hover,
        "the operator's edit stays"
    );
    h.get_by_label("Show what is in force").click();
    h.run();
    assert_eq!(
        h.state().state.trajectory_form.kind,
        crate::forms::TrajectoryKind::Circle
    );
    assert!(h.query_by_label("edited: not applied yet").is_none());
}

#[test]
fn an_operator_page_without_control_says_who_has_it_offers_to_take_it_and_hears_of_a_take_over() {
    let mut b = seen(true, FlightState::Flying, None, 0.002, true);
    b.state.client = "ws#2 127.0.0.1:4001".to_owned();
    if let Some(st) = &mut b.state.status {
        st.control = Some(protocol::api::ControlHolder {
            who: "ws#9 10.0.0.5:5000".to_owned(),
            since_unix_ms: 0,
        });
    }
    let mut h = harness(b);
    h.run();
    h.get_by_label("control: ws#9 10.0.0.5:5000");
    assert!(h.get_by_label("Land (L)").accesskit_node().is_disabled());
    h.get_by_label("Take control").click();
    h.run();
    assert!(
        h.state()
            .asked
            .contains(&protocol::ClientRequest::TakeControl {}),
        "{:?}",
        h.state().asked
    );
    // This page takes it, then another page takes it over: the page says so.
    let me = h.state().state.client.clone();
    h.state_mut().state.apply(ServerMessage::Event {
        event: event(
            5,
            &me,
            EventKind::ControlChanged {
                from: Some("ws#9 10.0.0.5:5000".to_owned()),
                to: Some(me.clone()),
            },
        ),
    });
    h.run();
    h.get_by_label("control: this page");
    assert!(!h.get_by_label("Land (L)").accesskit_node().is_disabled());
    h.state_mut().state.apply(ServerMessage::Event {
        event: event(
            6,
            "ws#9 10.0.0.5:5000",
            EventKind::ControlChanged {
                from: Some(me.clone()),
                to: Some("ws#9 10.0.0.5:5000".to_owned()),
            },
        ),
    });
    h.run();
    let notice = h.state().state.notice.clone().unwrap_or_default();
    assert!(
        notice.starts_with("ws#9 10.0.0.5:5000 took control at 10:58:18"),
        "{notice}"
    );
    h.get_by_label("control taken over by ws#9 10.0.0.5:5000 from this page");
}
