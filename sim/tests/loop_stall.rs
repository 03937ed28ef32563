//! A stalled flight loop (issue 17 §4) as the flight sees it. A simulation that waits for the
//! loop sees nothing: its clock and its world stop with the loop. A vehicle whose world moves on
//! (a real one, or the simulation told to keep wall time) flies on through the stall, on its
//! last command until the drive's 20-ms timeout and with the wings off after it; the flight clock then jumps by the missed periods while the ticks stay numbered in
//! order, the estimators propagate over the whole gap, and a gap past `failsafe.loop_stall_s`
//! (50 ms) fires the loop-stalled failsafe, whose position-controlled descent lands the vehicle.

use controller::flight::{FailsafeReason, FlightConfig, FlightState, Mode};
use controller::trajectory::Trajectory;
use sim::scenario::Scenario;
use sim::simulation::{SimSample, Simulation};

const DT_S: f64 = 5e-4;

/// The nominal vehicle (seed 1) three seconds into its hover, flying on through stalls or not.
fn hovering(keeps_wall_time: bool) -> Simulation {
    let mut sim = Simulation::new(
        FlightConfig::paper(),
        Mode::PAPER,
        Trajectory::paper_hover(),
        &Scenario::nominal(),
        1,
    )
    .expect("the scenario");
    sim.set_keeps_wall_time(keeps_wall_time);
    sim.arm_and_take_off().expect("takes off");
    while sim.step().flight.state != FlightState::Flying {
        assert!(sim.time_s() < 30.0, "never flying");
    }
    for _ in 0..6000 {
        sim.step();
    }
    sim
}

fn fly_for(sim: &mut Simulation, seconds: f64) -> Vec<SimSample> {
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "a positive tick count"
    )]
    let ticks = (seconds / DT_S).round() as usize;
    (0..ticks).map(|_| sim.step()).collect()
}

#[test]
fn a_simulation_that_waits_for_the_loop_sees_no_stall() {
    let mut sim = hovering(false);
    let before = sim.step();
    let plant_s = sim.plant().time_s();
    assert!(!sim.stall_for(60), "the world waited");
    let after = sim.step();
    assert_eq!(after.flight.tick, before.flight.tick + 1);
    assert!((after.flight.time_s - before.flight.time_s - DT_S).abs() < 1e-12);
    assert!((sim.plant().time_s() - plant_s - DT_S).abs() < 1e-12);
}

#[test]
fn a_30_ms_stall_in_a_world_that_moves_on_is_on_the_flight_clock_and_flown_through() {
    let mut sim = hovering(true);
    let before = sim.step();
    assert!(sim.stall_for(60), "the world moved on");
    let after = sim.step();
    // One tick later by number, 30.5 ms later by the clock; the plant flew the gap.
    assert_eq!(after.flight.tick, before.flight.tick + 1);
    assert!(
        (after.flight.time_s - before.flight.time_s - 61.0 * DT_S).abs() < 1e-9,
        "{} s",
        after.flight.time_s - before.flight.time_s
    );
    assert!((sim.plant().time_s() - sim.time_s()).abs() < 1e-9);
    let samples = fly_for(&mut sim, 3.0);
    assert!(
        samples
            .iter()
            .all(|s| s.flight.failsafe.is_none() && s.flight.state == FlightState::Flying),
        "flown through"
    );
    let worst_m = samples
        .iter()
        .map(|s| s.position_error_m().norm())
        .fold(0.0, f64::max);
    // 30 ms unattended (20 ms on the last command, then the drive's timeout zeroes the wings)
    // costs 8.4 mm, against 0.4 mm without a stall. With the estimators blind to the gap (one
    // period of prediction) it cost 11.3 mm.
    assert!(worst_m < 0.010, "worst error {worst_m} m after the stall");
}

#[test]
fn a_stall_past_the_bound_fails_safe_with_loop_stalled_and_the_descent_lands() {
    let mut sim = hovering(true);
    let bound_s = FlightConfig::paper().failsafe.loop_stall_s;
    let before = sim.step();
    // 100 ms on the last command.
    assert!(sim.stall_for(200));
    let after = sim.step();
    assert!(after.flight.time_s - before.flight.time_s > bound_s);
    assert_eq!(after.flight.state, FlightState::Failsafe);
    assert_eq!(after.flight.failsafe, Some(FailsafeReason::LoopStalled));
    let samples = fly_for(&mut sim, 10.0);
    assert!(
        samples
            .iter()
            .all(|s| s.flight.state != FlightState::Killed),
        "a descent, not a kill"
    );
    let last = samples.last().expect("samples");
    assert!(
        last.truth.position_m.z < 0.01,
        "on the ground: z {} m",
        last.truth.position_m.z
    );
    assert!(
        samples
            .iter()
            .all(|s| s.flight.failsafe == Some(FailsafeReason::LoopStalled)),
        "the reason stays what fired"
    );
}
