//! What a real motion-capture stream passes before the flight step sees it: the frame
//! convention (axes, unit, body offset) and the plausibility gate (non-finite, quaternion norm,
//! duplicates, out of order, position and attitude jumps), each refusal counted.

use controller::math::quat::from_euler_zyx;
use controller::math::{Quat, Vec3};
use controller::mocap::convention::{ConventionError, FrameConvention, SignedAxis};
use controller::mocap::gate::{GateLimits, MocapGate, Rejection, ReportedPose};

const DT_S: f64 = 0.002;

fn pose(t_s: f64, position_m: Vec3, q: &Quat) -> ReportedPose {
    ReportedPose {
        capture_time_s: t_s,
        position_m,
        attitude_wxyz: [q.w, q.i, q.j, q.k],
    }
}

/// A 500-Hz hover at 10 cm with a slow yaw, 1 s of it.
fn hover(gate: &mut MocapGate) -> f64 {
    let mut t = 0.0;
    for k in 0..500 {
        t = f64::from(k) * DT_S;
        let wobble = 1e-4 * (t * 40.0).sin();
        let q = from_euler_zyx(0.01 * wobble, 0.0, 0.2 * t);
        gate.check(&pose(t, Vec3::new(wobble, 0.0, 0.1), &q))
            .expect("a hover is plausible");
    }
    t
}

#[test]
fn a_hovering_stream_passes_whole() {
    let mut gate = MocapGate::new(GateLimits::default());
    hover(&mut gate);
    assert_eq!(gate.counts().accepted, 500);
    assert_eq!(gate.counts().rejected(), 0);
}

#[test]
fn nan_a_flip_and_a_5_cm_jump_are_refused_and_counted_and_the_stream_goes_on() {
    let mut gate = MocapGate::new(GateLimits::default());
    let t = hover(&mut gate);
    let level = Quat::identity();
    let here = Vec3::new(0.0, 0.0, 0.1);
    let nan = pose(t + DT_S, Vec3::new(f64::NAN, 0.0, 0.1), &level);
    assert_eq!(gate.check(&nan), Err(Rejection::NonFinite));
    let flipped = from_euler_zyx(std::f64::consts::PI, 0.0, 0.0);
    assert_eq!(
        gate.check(&pose(t + 2.0 * DT_S, here, &flipped)),
        Err(Rejection::AttitudeJump)
    );
    let jumped = here + Vec3::new(0.05, 0.0, 0.0);
    assert_eq!(
        gate.check(&pose(t + 3.0 * DT_S, jumped, &level)),
        Err(Rejection::PositionJump)
    );
    let mut unnormalised = pose(t + 4.0 * DT_S, here, &level);
    unnormalised.attitude_wxyz = [1.1, 0.0, 0.0, 0.0];
    assert_eq!(gate.check(&unnormalised), Err(Rejection::QuaternionNorm));
    // The stream goes on from the last accepted frame.
    gate.check(&pose(
        t + 5.0 * DT_S,
        here,
        &from_euler_zyx(0.0, 0.0, 0.2 * t),
    ))
    .expect("the true pose again");
    let c = gate.counts();
    assert_eq!(
        (
            c.non_finite,
            c.attitude_jump,
            c.position_jump,
            c.quaternion_norm,
            c.accepted
        ),
        (1, 1, 1, 1, 501)
    );
    assert_eq!(c.rejected(), 4);
}

#[test]
fn the_other_hemisphere_is_the_same_attitude_not_a_jump() {
    let mut gate = MocapGate::new(GateLimits::default());
    let q = from_euler_zyx(0.1, -0.2, 0.3);
    gate.check(&pose(0.0, Vec3::zeros(), &q))
        .expect("first frame");
    let mut negated = pose(DT_S, Vec3::zeros(), &q);
    negated.attitude_wxyz = negated.attitude_wxyz.map(|x| -x);
    gate.check(&negated).expect("−q is the same rotation as q");
}

#[test]
fn repeated_and_earlier_frames_are_refused() {
    let mut gate = MocapGate::new(GateLimits::default());
    let q = Quat::identity();
    gate.check(&pose(1.0, Vec3::zeros(), &q))
        .expect("first frame");
    assert_eq!(
        gate.check(&pose(1.0, Vec3::zeros(), &q)),
        Err(Rejection::Duplicate)
    );
    assert_eq!(
        gate.check(&pose(0.998, Vec3::zeros(), &q)),
        Err(Rejection::OutOfOrder)
    );
    let c = gate.counts();
    assert_eq!((c.duplicate, c.out_of_order), (1, 1));
}

#[test]
fn after_a_dropout_the_allowance_has_grown_with_the_time() {
    let mut gate = MocapGate::new(GateLimits::default());
    let q = Quat::identity();
    gate.check(&pose(0.0, Vec3::zeros(), &q))
        .expect("first frame");
    // 10 cm in 2 ms is 50 m/s: refused. The same 10 cm after a 1-s dropout is 0.1 m/s.
    let moved = Vec3::new(0.1, 0.0, 0.0);
    assert_eq!(
        gate.check(&pose(DT_S, moved, &q)),
        Err(Rejection::PositionJump)
    );
    gate.check(&pose(1.0, moved, &q))
        .expect("plausible after a second");
    // A new connection forgets the last frame.
    gate.restart();
    gate.check(&pose(0.5, Vec3::new(1.0, 1.0, 1.0), &q))
        .expect("taken as it is");
}

#[test]
fn gate_limits_must_be_positive() {
    assert!(GateLimits::default().validate().is_ok());
    let bad = GateLimits {
        max_speed_m_s: 0.0,
        ..GateLimits::default()
    };
    let error = bad.validate().expect_err("zero speed");
    assert!(error.to_string().contains("max_speed_m_s"), "{error}");
}

fn axes(text: [&str; 3]) -> [SignedAxis; 3] {
    text.map(|a| a.parse().expect("an axis"))
}

#[test]
fn a_y_up_millimetre_system_maps_into_n_with_z_up_in_metres() {
    let y_up = FrameConvention {
        axes: axes(["x", "-z", "y"]),
        metres_per_unit: 1e-3,
        body_offset: Quat::identity(),
    };
    y_up.validate().expect("a rotation");
    // 100 mm up along the mocap's y is 0.1 m along n3; its z (towards the viewer) is −n2.
    let (p, _) = y_up.apply(&Vec3::new(20.0, 100.0, 30.0), &Quat::identity());
    assert!((p - Vec3::new(0.02, -0.03, 0.1)).norm() < 1e-12, "{p}");
    // A turn about the mocap's up axis is a yaw in 𝒩.
    let about_mocap_up = Quat::from_axis_angle(&Vec3::y_axis(), 0.5);
    let (_, q) = y_up.apply(&Vec3::zeros(), &about_mocap_up);
    let yaw = Quat::from_axis_angle(&Vec3::z_axis(), 0.5);
    assert!(q.angle_to(&yaw) < 1e-12, "{q:?}");
}

#[test]
fn the_body_offset_is_applied_on_the_body_side() {
    let offset = from_euler_zyx(0.02, -0.01, 0.0);
    let convention = FrameConvention {
        body_offset: offset,
        ..FrameConvention::default()
    };
    let tracked = from_euler_zyx(0.0, 0.0, 1.0);
    let (_, q) = convention.apply(&Vec3::zeros(), &tracked);
    assert!(q.angle_to(&(tracked * offset)) < 1e-12);
    let (p, q) = FrameConvention::default().apply(&Vec3::new(1.0, 2.0, 3.0), &tracked);
    assert_eq!(p, Vec3::new(1.0, 2.0, 3.0));
    assert!(q.angle_to(&tracked) < 1e-15);
}

#[test]
fn mirrored_or_repeated_axes_are_refused() {
    let mirror = FrameConvention {
        axes: axes(["x", "z", "y"]),
        ..FrameConvention::default()
    };
    assert_eq!(mirror.validate(), Err(ConventionError::Mirror));
    let repeated = FrameConvention {
        axes: axes(["x", "x", "z"]),
        ..FrameConvention::default()
    };
    assert_eq!(
        repeated.validate(),
        Err(ConventionError::AxesNotAPermutation)
    );
    assert!("w".parse::<SignedAxis>().is_err());
    assert!("--x".parse::<SignedAxis>().is_err());
    let zero_unit = FrameConvention {
        metres_per_unit: 0.0,
        ..FrameConvention::default()
    };
    assert!(matches!(
        zero_unit.validate(),
        Err(ConventionError::Unit(_))
    ));
}
