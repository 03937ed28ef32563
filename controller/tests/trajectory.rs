//! Trajectories (SPEC §6.2): the paper's circle, analytic derivatives, exact end points, the
//! player's C² blend, validation against the geofence and limits, and the JSON form.

use controller::math::Vec3;
use controller::trajectory::{
    BlendDuration, Setpoint, Trajectory, TrajectoryError, TrajectoryLimits, TrajectoryPlayer,
    Waypoint,
};
use controller::validate::{Bound, FieldError};
use proptest::prelude::*;

fn v(x: f64, y: f64, z: f64) -> Vec3 {
    Vec3::new(x, y, z)
}

fn wp(time_s: f64, position_m: Vec3, yaw_rad: f64) -> Waypoint {
    Waypoint {
        time_s,
        position_m,
        yaw_rad,
    }
}

fn circle(
    center_m: Vec3,
    radius_m: f64,
    rate_rad_s: f64,
    phase_rad: f64,
    yaw_rad: f64,
) -> Trajectory {
    Trajectory::Circle {
        center_m,
        radius_m,
        rate_rad_s,
        phase_rad,
        yaw_rad,
    }
}

fn eight(
    center_m: Vec3,
    amplitude_x_m: f64,
    amplitude_y_m: f64,
    rate_rad_s: f64,
    yaw_rad: f64,
) -> Trajectory {
    Trajectory::FigureEight {
        center_m,
        amplitude_x_m,
        amplitude_y_m,
        rate_rad_s,
        yaw_rad,
    }
}

fn waypoints() -> Trajectory {
    Trajectory::Waypoints {
        points: vec![
            wp(0.5, v(0.0, 0.0, 0.1), 0.0),
            wp(2.5, v(0.1, -0.05, 0.15), 0.4),
            wp(3.0, v(0.1, -0.05, 0.15), 0.4),
            wp(5.0, v(-0.1, 0.05, 0.12), -0.3),
        ],
    }
}

/// A transfer whose ends move: position, velocity, acceleration and yaw rate all non-zero.
fn moving_transfer() -> Trajectory {
    Trajectory::Transfer {
        from: Setpoint {
            position_m: v(0.02, -0.01, 0.08),
            velocity_m_s: v(0.03, 0.01, -0.02),
            acceleration_m_s2: v(-0.05, 0.02, 0.01),
            yaw_rad: 0.2,
            yaw_rate_rad_s: -0.1,
        },
        to: Trajectory::paper_circle().sample(0.0),
        duration_s: 2.5,
    }
}

fn every_kind() -> Vec<Trajectory> {
    vec![
        Trajectory::paper_hover(),
        Trajectory::paper_circle(),
        circle(v(0.05, -0.02, 0.12), 0.07, -1.7, 0.8, 0.3),
        eight(v(0.0, 0.0, 0.1), 0.1, 0.05, 0.9, -0.2),
        waypoints(),
        moving_transfer(),
        Trajectory::vertical_takeoff(v(0.01, 0.02, 0.0), 0.1, 2.0, 0.25),
        Trajectory::landing_to_ground(v(0.01, 0.02, 0.1), 3.0, 0.25),
    ]
}

fn assert_close(a: &Vec3, b: &Vec3, tol: f64, what: &str) {
    assert!((a - b).norm() <= tol, "{what}: {a:?} vs {b:?} (tol {tol})");
}

#[test]
fn paper_circle_has_radius_0_10_m_speed_r_omega_and_centripetal_acceleration_r_omega2() {
    let paper = Trajectory::paper_circle();
    let center = v(0.0, 0.0, 0.10);
    assert_eq!(paper.sample(0.0).position_m, v(0.10, 0.0, 0.10));
    for i in 0..=700 {
        let t = f64::from(i) * 0.01;
        let s = paper.sample(t);
        let r = s.position_m - center;
        let errors = [
            r.norm() - 0.10,                                              // radius 0.10 m
            r.z,                                                          // at the centre's height
            s.velocity_m_s.norm() - 0.10 * 1.0,                           // speed = r ω
            s.velocity_m_s.dot(&r),                                       // tangent
            s.acceleration_m_s2.norm() - 0.10,                            // |a| = r ω²
            (s.acceleration_m_s2 + r).norm(), // a = −ω² (r − c): towards the centre
            (s.position_m - v(0.1 * t.cos(), 0.1 * t.sin(), 0.1)).norm(), // the paper's r_d
        ];
        assert!(
            errors.iter().all(|e| e.abs() < 1e-12),
            "t = {t}: {errors:?}"
        );
    }
    assert_eq!(paper.duration_s(), None);
}

#[test]
fn every_kind_has_velocity_and_acceleration_equal_to_central_differences_of_position() {
    let h = 1e-4;
    for traj in every_kind() {
        let end = traj.duration_s().unwrap_or(8.0);
        for i in 1..400 {
            let t = end * f64::from(i) / 400.0;
            if (t - end).abs() < 2.0 * h {
                continue; // a moving transfer stops at its end by design
            }
            // Waypoint knots are C² but not C³ (the jerk steps), so a second difference across
            // one has an O(h) error: check away from them.
            if let Trajectory::Waypoints { points } = &traj
                && points.iter().any(|w| (w.time_s - t).abs() < 2.0 * h)
            {
                continue;
            }
            let (m, c, p) = (traj.sample(t - h), traj.sample(t), traj.sample(t + h));
            let fd_v = (p.position_m - m.position_m) / (2.0 * h);
            let fd_a = (p.position_m - 2.0 * c.position_m + m.position_m) / (h * h);
            let fd_a_from_v = (p.velocity_m_s - m.velocity_m_s) / (2.0 * h);
            let what = format!("{} at t = {t}", traj.kind());
            assert_close(&c.velocity_m_s, &fd_v, 1e-8, &format!("velocity, {what}"));
            assert_close(&c.acceleration_m_s2, &fd_a, 1e-6, &format!("accel, {what}"));
            assert_close(&c.acceleration_m_s2, &fd_a_from_v, 1e-8, &what);
            let fd_yaw_rate = (p.yaw_rad - m.yaw_rad) / (2.0 * h);
            assert!((c.yaw_rate_rad_s - fd_yaw_rate).abs() < 1e-8, "{what}");
        }
    }
}

#[test]
fn transfer_takeoff_and_landing_start_and_end_exactly_at_their_end_points_at_rest() {
    let from = Setpoint::at_rest(v(0.0, 0.0, 0.1), 0.1);
    let to = Setpoint::at_rest(v(0.1, 0.0, 0.1), -0.2);
    let transfer = Trajectory::Transfer {
        from,
        to,
        duration_s: 2.5,
    };
    assert_eq!(transfer.sample(0.0), from);
    assert_eq!(transfer.sample(2.5), to);
    assert_eq!(transfer.sample(4.0), to, "held at rest after the end");
    assert_eq!(transfer.duration_s(), Some(2.5));

    let takeoff = Trajectory::vertical_takeoff(v(0.01, 0.02, 0.0), 0.1, 2.0, 0.25);
    let rest = |x, y, z| Setpoint::at_rest(v(x, y, z), 0.25);
    assert_eq!(takeoff.sample(0.0), rest(0.01, 0.02, 0.0));
    assert_eq!(takeoff.sample(2.0), rest(0.01, 0.02, 0.1));
    let mid = takeoff.sample(1.0);
    assert_eq!((mid.position_m.x, mid.position_m.y), (0.01, 0.02));
    assert!(
        (mid.velocity_m_s.z - 1.875 * 0.1 / 2.0).abs() < 1e-12,
        "peak climb rate"
    );

    let landing = Trajectory::landing_to_ground(v(0.01, 0.02, 0.1), 3.0, 0.25);
    assert_eq!(landing.sample(0.0), rest(0.01, 0.02, 0.1));
    let end = rest(0.01, 0.02, -0.005);
    assert_eq!(landing.sample(3.0), end, "ends 5 mm below the ground");
    assert_eq!(landing.sample(30.0), end);
    // Just inside the ends the velocity and acceleration vanish continuously (C²).
    for s in [
        takeoff.sample(1e-6),
        takeoff.sample(2.0 - 1e-6),
        landing.sample(3.0 - 1e-6),
    ] {
        assert!(s.velocity_m_s.norm() < 1e-9 && s.acceleration_m_s2.norm() < 1e-4);
    }
}

#[test]
fn transfer_matches_moving_end_points_in_position_velocity_and_acceleration() {
    let Trajectory::Transfer { from, to, .. } = moving_transfer() else {
        unreachable!()
    };
    let transfer = moving_transfer();
    let (s0, s1) = (transfer.sample(1e-12), transfer.sample(2.5 - 1e-12));
    for (got, want) in [(s0, from), (s1, to)] {
        assert_close(&got.position_m, &want.position_m, 1e-12, "position");
        assert_close(&got.velocity_m_s, &want.velocity_m_s, 1e-9, "velocity");
        assert_close(&got.acceleration_m_s2, &want.acceleration_m_s2, 1e-9, "a");
        assert!((got.yaw_rate_rad_s - want.yaw_rate_rad_s).abs() < 1e-9);
    }
    // The circle start reached by the transfer is the paper's: [0.1, 0, 0.1] m moving along +n2.
    assert_eq!((to.velocity_m_s.y, to.acceleration_m_s2.x), (0.1, -0.1));
}

const EPS_S: f64 = 1e-9;

/// Largest difference of position, velocity, acceleration, yaw and yaw rate between two setpoints.
fn difference(a: &Setpoint, b: &Setpoint) -> f64 {
    [
        (a.position_m - b.position_m).norm(),
        (a.velocity_m_s - b.velocity_m_s).norm(),
        (a.acceleration_m_s2 - b.acceleration_m_s2).norm(),
        (a.yaw_rad - b.yaw_rad).abs(),
        (a.yaw_rate_rad_s - b.yaw_rate_rad_s).abs(),
    ]
    .into_iter()
    .fold(0.0, f64::max)
}

/// Largest jump of the player's output between t − ε and t + ε (no switch in between).
fn jump(player: &TrajectoryPlayer, t: f64) -> f64 {
    difference(&player.sample(t - EPS_S), &player.sample(t + EPS_S))
}

/// Switches at `t` and returns the jump between the old output at t − ε and the new at t + ε.
fn switch_jump(player: &mut TrajectoryPlayer, t: f64, next: Trajectory, blend_s: f64) -> f64 {
    let before = player.sample(t - EPS_S);
    let _ = player.switch_to(t, next, BlendDuration::new(blend_s).expect("valid blend"));
    difference(&before, &player.sample(t + EPS_S))
}

#[test]
fn player_blend_keeps_position_velocity_and_acceleration_continuous_across_a_switch() {
    let mut player = TrajectoryPlayer::new(Trajectory::paper_hover(), 0.0);
    // Hover → circle at 3 s: the circle starts 10 cm away and moving at 0.1 m/s.
    let before = player.sample(3.0 - EPS_S);
    let old = player.switch_to(
        3.0,
        Trajectory::paper_circle(),
        BlendDuration::new(2.0).expect("ok"),
    );
    assert_eq!(
        old,
        Trajectory::paper_hover(),
        "the replaced trajectory is handed back"
    );
    let at_switch = difference(&before, &player.sample(3.0 + EPS_S));
    assert!(at_switch < 1e-7, "jump at the switch: {at_switch}");
    assert!(jump(&player, 5.0) < 1e-7, "jump at the blend end");
    assert!(player.is_blending(4.0) && !player.is_blending(5.0));
    // After the blend the output is exactly the new trajectory.
    for t in [5.0, 5.5, 7.0] {
        assert_eq!(player.sample(t), Trajectory::paper_circle().sample(t - 3.0));
    }
    // Circle → figure-eight mid-lap (non-zero velocity and acceleration on both sides).
    let eight = eight(v(0.0, 0.0, 0.12), 0.1, 0.05, 1.0, 0.0);
    assert!(switch_jump(&mut player, 7.3, eight, 2.0) < 1e-7);
    // A second switch in the middle of that blend is continuous too, and so is its end.
    assert!(switch_jump(&mut player, 8.1, Trajectory::paper_hover(), 1.5) < 1e-7);
    assert!(jump(&player, 9.6) < 1e-7);
    assert_eq!(player.sample(9.7), Trajectory::paper_hover().sample(0.0));
}

#[test]
fn player_switch_without_blend_jumps_and_with_blend_does_not() {
    let mut player = TrajectoryPlayer::new(Trajectory::paper_hover(), 0.0);
    assert!(switch_jump(&mut player, 1.0, Trajectory::paper_circle(), 0.0) > 0.09);
    assert!(switch_jump(&mut player, 2.0, Trajectory::paper_hover(), 0.5) < 1e-7);
    assert!(BlendDuration::new(-0.1).is_err() && BlendDuration::new(f64::NAN).is_err());
}

#[test]
fn player_yaw_stays_continuous_and_turns_the_short_way_across_plus_minus_pi() {
    let hover = |yaw_rad| Trajectory::Hover {
        position_m: v(0.0, 0.0, 0.1),
        yaw_rad,
    };
    let mut player = TrajectoryPlayer::new(hover(3.1), 0.0);
    assert!(switch_jump(&mut player, 1.0, hover(-3.1), 1.0) < 1e-9);
    let end = player.sample(2.0).yaw_rad;
    assert!(
        (end - (-3.1 + std::f64::consts::TAU)).abs() < 1e-12,
        "end yaw {end}"
    );
    for i in 0..=100 {
        let yaw = player.sample(1.0 + f64::from(i) / 100.0).yaw_rad;
        assert!(
            (3.1 - 1e-12..=end + 1e-12).contains(&yaw),
            "short way: {yaw}"
        );
    }
}

#[test]
fn player_end_time_covers_a_finite_trajectory_and_its_blend() {
    let takeoff = Trajectory::vertical_takeoff(Vec3::zeros(), 0.1, 2.0, 0.0);
    let mut player = TrajectoryPlayer::new(takeoff, 1.0);
    assert_eq!(player.end_time_s(), Some(3.0));
    assert!(!player.is_finished(2.9) && player.is_finished(3.0));
    let _ = player.switch_to(3.0, Trajectory::paper_circle(), BlendDuration::ZERO);
    assert_eq!(player.end_time_s(), None);
}

#[test]
fn validation_rejects_a_circle_leaving_the_geofence_and_names_the_field() {
    let limits = TrajectoryLimits::default();
    let wide = circle(v(0.0, 0.0, 0.1), 0.6, 0.1, 0.0, 0.0);
    let err = wide.validate(&limits).expect_err("leaves the 0.5 m fence");
    assert_eq!(
        err,
        TrajectoryError::OutsideGeofence {
            field: "circle.radius_m".into(),
            axis: "n1",
            value_m: -0.6,
            min_m: -0.5,
            max_m: 0.5,
        }
    );
    assert!(err.to_string().contains("circle.radius_m") && err.to_string().contains("0.6"));
    let high = circle(v(0.0, 0.0, 0.7), 0.1, 1.0, 0.0, 0.0);
    assert_eq!(
        high.validate(&limits).expect_err("too high").field(),
        "circle.center_m"
    );
}

#[test]
fn validation_accepts_the_paper_protocol_and_rejects_speed_and_acceleration_above_limits() {
    let limits = TrajectoryLimits::default();
    for t in every_kind() {
        t.validate(&limits)
            .expect("every sample trajectory is valid");
    }
    let at_rate = |rate_rad_s| circle(v(0.0, 0.0, 0.1), 0.1, rate_rad_s, 0.0, 0.0);
    match at_rate(-6.0).validate(&limits) {
        Err(TrajectoryError::SpeedAboveLimit {
            field, value_m_s, ..
        }) => assert!(field == "circle.rate_rad_s" && (value_m_s - 0.6).abs() < 1e-12),
        other => panic!("expected a speed error, got {other:?}"),
    }
    // 0.1 m at 4.5 rad/s: 0.45 m/s is fine but 2.025 m/s² is above 2 m/s².
    assert!(matches!(
        at_rate(4.5).validate(&limits),
        Err(TrajectoryError::AccelerationAboveLimit { .. })
    ));
    let fast_takeoff = Trajectory::vertical_takeoff(Vec3::zeros(), 0.1, 0.3, 0.0);
    let err = fast_takeoff.validate(&limits).expect_err("0.625 m/s peak");
    assert_eq!(err.field(), "takeoff.duration_s");
}

#[test]
fn validation_rejects_bad_waypoints_non_finite_numbers_and_bad_limits() {
    let limits = TrajectoryLimits::default();
    let empty = Trajectory::Waypoints { points: vec![] };
    assert_eq!(
        empty.validate(&limits).expect_err("empty").field(),
        "waypoints.points"
    );
    let Trajectory::Waypoints { mut points } = waypoints() else {
        unreachable!()
    };
    points[2].time_s = 2.5;
    let err = Trajectory::Waypoints { points }
        .validate(&limits)
        .expect_err("repeated time");
    assert_eq!(
        err,
        TrajectoryError::Field(FieldError::OutOfRange {
            field: "waypoints.points[2].time_s".into(),
            value: 2.5,
            bound: Bound::Above(2.5)
        })
    );
    let nan = circle(v(0.0, f64::NAN, 0.1), 0.1, 1.0, 0.0, 0.0);
    assert_eq!(
        nan.validate(&limits).expect_err("NaN").field(),
        "circle.center_m[1]"
    );
    let upward_landing = Trajectory::Landing {
        from_m: v(0.0, 0.0, 0.1),
        to_ground_m: 0.2,
        duration_s: 2.0,
        yaw_rad: 0.0,
    };
    assert_eq!(
        upward_landing.validate(&limits).expect_err("up").field(),
        "landing.to_ground_m"
    );
    let bad_limits = TrajectoryLimits {
        max_speed_m_s: 0.0,
        ..TrajectoryLimits::default()
    };
    let err = Trajectory::paper_hover()
        .validate(&bad_limits)
        .expect_err("zero speed limit");
    assert_eq!(err.field(), "limits.max_speed_m_s");
}

#[test]
fn waypoint_interpolation_passes_through_each_waypoint_at_its_time_and_holds_the_ends() {
    let traj = waypoints();
    let Trajectory::Waypoints { points } = &traj else {
        unreachable!()
    };
    for w in points {
        let at_rest = Setpoint::at_rest(w.position_m, w.yaw_rad);
        assert_eq!(traj.sample(w.time_s), at_rest, "at {}", w.time_s);
    }
    assert_eq!(traj.sample(0.2), traj.sample(0.5), "holds the first point");
    assert_eq!(traj.sample(60.0), traj.sample(5.0), "holds the last point");
    assert_eq!(traj.sample(2.7), traj.sample(2.5), "a dwell really hovers");
    assert_eq!(traj.duration_s(), Some(5.0));
}

#[test]
fn waypoint_segment_peak_speed_is_analytic_and_enforced() {
    let limits = TrajectoryLimits::default();
    // Waypoint segment: 0.2 m in 0.75 s peaks at 1.875 · 0.2 / 0.75 = 0.5 m/s exactly.
    let segment = |duration_s: f64| Trajectory::Waypoints {
        points: vec![
            wp(0.0, v(0.0, 0.0, 0.1), 0.0),
            wp(duration_s, v(0.2, 0.0, 0.1), 0.0),
        ],
    };
    let speed = |i| {
        segment(0.75)
            .sample(0.75 * f64::from(i) / 1e4)
            .velocity_m_s
            .norm()
    };
    let peak = (0..=10_000).map(speed).fold(0.0, f64::max);
    assert!((peak - 0.5).abs() < 1e-9);
    assert!(segment(0.76).validate(&limits).is_ok() && segment(0.74).validate(&limits).is_err());
}

#[test]
fn every_kind_round_trips_through_json_with_a_snake_case_kind_tag() {
    for traj in every_kind() {
        let json = serde_json::to_string(&traj).expect("serialise");
        let tag = format!("\"kind\":\"{}\"", traj.kind());
        assert!(json.contains(&tag), "{json}");
        let back: Trajectory = serde_json::from_str(&json).expect("deserialise");
        assert_eq!(back, traj);
    }
    let eight: Trajectory = serde_json::from_str(
        r#"{"kind":"figure_eight","center_m":[0,0,0.1],"amplitude_x_m":0.1,
            "amplitude_y_m":0.05,"rate_rad_s":1,"yaw_rad":0}"#,
    )
    .expect("hand-written JSON");
    assert_eq!(eight.kind(), "figure_eight");
    let unknown = r#"{"kind":"hover","position_m":[0,0,0.1],"yaw_rad":0,"speed":1}"#;
    assert!(
        serde_json::from_str::<Trajectory>(unknown).is_err(),
        "unknown fields rejected"
    );
    let no_yaw = r#"{"kind":"takeoff","from_m":[0,0,0],"to_m":[0,0,0.1],"duration_s":2}"#;
    let takeoff: Trajectory = serde_json::from_str(no_yaw).expect("yaw defaults to 0");
    assert_eq!(
        takeoff,
        Trajectory::vertical_takeoff(Vec3::zeros(), 0.1, 2.0, 0.0)
    );
    assert!(serde_json::from_str::<BlendDuration>("-1.0").is_err());
    let player = TrajectoryPlayer::new(waypoints(), 2.0);
    let back: TrajectoryPlayer =
        serde_json::from_str(&serde_json::to_string(&player).expect("ser")).expect("de");
    assert_eq!(back, player);
}

proptest! {
    #[test]
    fn random_switches_never_step_the_commanded_acceleration(
        t1 in 0.1f64..5.0, dt in 0.0f64..3.0, b1 in 0.5f64..3.0, b2 in 0.5f64..3.0,
        phase in -3.0f64..3.0,
    ) {
        let mut player = TrajectoryPlayer::new(Trajectory::paper_circle(), 0.0);
        let eight = eight(v(0.02, 0.0, 0.1), 0.08, 0.04, 1.2, phase);
        let first = switch_jump(&mut player, t1, eight, b1);
        prop_assert!(first < 1e-6, "jump {} at the first switch", first);
        if b1 < dt {
            prop_assert!(jump(&player, t1 + b1) < 1e-6, "jump at the first blend's end");
        }
        let second = switch_jump(&mut player, t1 + dt, moving_transfer(), b2);
        prop_assert!(second < 1e-6, "jump {} at the second switch", second);
        prop_assert!(jump(&player, t1 + dt + b2) < 1e-6, "jump at the second blend's end");
    }

    #[test]
    fn random_transfers_hit_both_end_states(
        p in prop::array::uniform3(-0.2f64..0.2), q in prop::array::uniform3(-0.2f64..0.2),
        vel in prop::array::uniform3(-0.3f64..0.3), acc in prop::array::uniform3(-1.0f64..1.0),
        duration_s in 0.2f64..5.0,
    ) {
        let from = Setpoint {
            position_m: Vec3::from(p), velocity_m_s: Vec3::from(vel),
            acceleration_m_s2: Vec3::from(acc), yaw_rad: 0.0, yaw_rate_rad_s: 0.0,
        };
        let to = Setpoint::at_rest(Vec3::from(q), 1.0);
        let t = Trajectory::Transfer { from, to, duration_s };
        let near_end = t.sample(duration_s * (1.0 - 1e-9));
        prop_assert!((near_end.position_m - to.position_m).norm() < 1e-9);
        prop_assert!(near_end.velocity_m_s.norm() < 1e-6);
        let near_start = t.sample(duration_s * 1e-9);
        prop_assert!((near_start.acceleration_m_s2 - from.acceleration_m_s2).norm() < 1e-5);
    }
}

#[test]
fn a_drawn_path_closes_one_period_of_a_circle_and_spans_a_finite_trajectory() {
    let circle = Trajectory::paper_circle();
    let Trajectory::Circle {
        center_m, radius_m, ..
    } = &circle
    else {
        panic!("the paper's circle is a circle");
    };
    let path = circle.path_points_m(40);
    assert_eq!(path.len(), 41);
    for p in &path {
        assert!(
            ((p - center_m).xy().norm() - radius_m).abs() < 1e-12,
            "{p:?}"
        );
    }
    assert!((path[0] - path[40]).norm() < 1e-12, "one whole period");
    assert!(
        (path[0] - path[20]).norm() > 1.9 * radius_m,
        "half-way across"
    );
    let takeoff = Trajectory::vertical_takeoff(Vec3::zeros(), 0.1, 2.0, 0.0);
    let path = takeoff.path_points_m(10);
    assert!(path[0].z.abs() < 1e-12 && (path[10].z - 0.1).abs() < 1e-12);
}
