//! The pre-arm checks: a vehicle may be armed (and take off) only when motion capture is
//! fresh, the attitude estimator runs and agrees with the measurement, the vehicle stands level,
//! and the caller's own checks (drive link, loop timing) pass; a refusal names every check that
//! fails.

use controller::flight::{
    CommandError, FlightConfig, FlightController, FlightState, Mode, PreArm, PreArmCheck,
    StateCommand, TickInput,
};
use controller::math::Vec3;
use controller::math::quat::from_euler_zyx;
use controller::mocap::MocapFrame;
use controller::trajectory::Trajectory;

/// Ticks between 500-Hz frames at the 2-kHz loop.
const FRAME_EVERY: u64 = 4;

/// Ticks in 0.2 s at 2 kHz: the estimator's warm-up is over.
const WARM: u64 = 400;

/// A controller that has seen `ticks` ticks of 500-Hz frames of a vehicle standing still at the
/// origin with the given roll and pitch.
fn standing(roll_rad: f64, pitch_rad: f64, ticks: u64) -> (FlightController, u64) {
    let config = FlightConfig::paper();
    let dt = config.dt_s;
    let mut flight = FlightController::new(config, Mode::PAPER, Trajectory::paper_hover());
    let q = from_euler_zyx(roll_rad, pitch_rad, 0.3);
    for tick in 0..ticks {
        let time_s = tick as f64 * dt;
        let mocap = (tick % FRAME_EVERY == 0).then_some(MocapFrame {
            sequence: tick / FRAME_EVERY,
            capture_time_s: time_s,
            arrival_time_s: time_s,
            position_m: Vec3::zeros(),
            attitude: q,
        });
        flight.step(&TickInput {
            tick,
            time_s,
            mocap,
        });
    }
    (flight, ticks)
}

fn time_of(flight: &FlightController, tick: u64) -> f64 {
    tick as f64 * flight.config().dt_s
}

fn refusal(flight: &mut FlightController, tick: u64, command: StateCommand) -> PreArm {
    let t = time_of(flight, tick);
    match flight.command(command, t) {
        Err(CommandError::NotReady(failing)) => failing,
        other => panic!("{command:?} should be refused as not ready, got {other:?}"),
    }
}

#[test]
fn a_level_vehicle_with_a_warmed_up_estimator_passes_every_check_and_arms() {
    let (mut flight, tick) = standing(0.02, -0.03, WARM);
    let t = time_of(&flight, tick);
    assert_eq!(flight.pre_arm(t), PreArm::READY);
    assert_eq!(flight.command(StateCommand::Arm, t), Ok(FlightState::Armed));
    assert_eq!(
        flight.command(StateCommand::Takeoff, t),
        Ok(FlightState::TakingOff)
    );
}

#[test]
fn an_inverted_or_tilted_vehicle_may_not_be_armed() {
    for (roll, pitch) in [(std::f64::consts::PI, 0.0), (0.0, 0.35), (-0.3, 0.0)] {
        let (mut flight, tick) = standing(roll, pitch, WARM);
        let failing = refusal(&mut flight, tick, StateCommand::Arm);
        assert_eq!(
            failing,
            PreArm::failing(&[PreArmCheck::Level]),
            "roll {roll}, pitch {pitch}"
        );
        assert_eq!(flight.state(), FlightState::Disarmed, "nothing changed");
    }
    // 10° is inside the default 15° bound.
    let (mut flight, tick) = standing(0.17, 0.0, WARM);
    let t = time_of(&flight, tick);
    assert_eq!(flight.command(StateCommand::Arm, t), Ok(FlightState::Armed));
}

#[test]
fn without_fresh_motion_capture_arming_and_take_off_are_refused_naming_it() {
    let (mut flight, tick) = standing(0.0, 0.0, WARM);
    let t = time_of(&flight, tick);
    flight.command(StateCommand::Arm, t).expect("armed");
    // 60 ms without a frame: beyond the 50-ms stale bound.
    let later = tick + 120;
    let failing = refusal(&mut flight, later, StateCommand::Takeoff);
    assert!(failing.fails(PreArmCheck::MocapFresh), "{failing}");
    assert!(
        failing
            .to_string()
            .contains("no fresh motion-capture frame"),
        "{failing}"
    );
    assert_eq!(flight.state(), FlightState::Armed);
}

#[test]
fn before_any_frame_every_check_of_the_flight_step_fails() {
    let (mut flight, tick) = standing(0.0, 0.0, 0);
    let failing = refusal(&mut flight, tick, StateCommand::Arm);
    assert_eq!(
        failing,
        PreArm::failing(&[
            PreArmCheck::MocapFresh,
            PreArmCheck::EstimatorRunning,
            PreArmCheck::EstimatorConverged,
            PreArmCheck::Level,
        ])
    );
}

#[test]
fn the_callers_checks_refuse_arming_until_they_pass() {
    let (mut flight, tick) = standing(0.0, 0.0, WARM);
    flight.set_external_checks(PreArm::failing(&[PreArmCheck::DriveLink]));
    let failing = refusal(&mut flight, tick, StateCommand::Arm);
    assert_eq!(failing, PreArm::failing(&[PreArmCheck::DriveLink]));
    assert!(failing.to_string().contains("drive link is down"));
    flight.set_external_checks(PreArm::READY);
    let t = time_of(&flight, tick);
    assert_eq!(flight.command(StateCommand::Arm, t), Ok(FlightState::Armed));
}

#[test]
fn kill_and_disarm_need_no_check() {
    let (mut flight, tick) = standing(std::f64::consts::PI, 0.0, WARM);
    let t = time_of(&flight, tick);
    assert_eq!(
        flight.command(StateCommand::Kill, t),
        Ok(FlightState::Killed)
    );
    assert_eq!(
        flight.command(StateCommand::Reset, t),
        Ok(FlightState::Disarmed)
    );
}
