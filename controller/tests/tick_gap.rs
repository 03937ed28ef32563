//! The flight step's estimators follow the time that passed between two ticks (issue 17 §4):
//! after a gap in the flight clock (a stalled loop, with a vehicle that flew on), the MEKF's
//! prediction covers the whole gap, not one control period.

use controller::flight::{FlightConfig, FlightController, Mode, TickInput};
use controller::math::{Quat, Vec3};
use controller::mocap::MocapFrame;
use controller::trajectory::Trajectory;

/// The vehicle turns about its vertical axis at this rate (standing, disarmed), rad/s.
const YAW_RATE_RAD_S: f64 = 2.0;

fn yaw_of(q: &Quat) -> f64 {
    controller::math::quat::euler_zyx(q).z
}

#[test]
fn after_a_gap_in_the_flight_clock_the_attitude_estimate_has_moved_on_by_the_whole_gap() {
    let config = FlightConfig::paper();
    let dt = config.dt_s;
    let mut flight = FlightController::new(config, Mode::PAPER, Trajectory::paper_hover());
    // Two seconds of 500-Hz frames of a vehicle turning steadily: the MEKF has its rate.
    let frame = |tick: u64, time_s: f64| MocapFrame {
        sequence: tick / 4 + 1,
        capture_time_s: time_s,
        arrival_time_s: time_s,
        position_m: Vec3::zeros(),
        attitude: Quat::from_axis_angle(&Vec3::z_axis(), YAW_RATE_RAD_S * time_s),
    };
    let mut last = None;
    for tick in 0..4000_u64 {
        let time_s = tick as f64 * dt;
        last = Some(flight.step(&TickInput {
            tick,
            time_s,
            mocap: tick.is_multiple_of(4).then(|| frame(tick, time_s)),
        }));
    }
    let last = last.expect("stepped");
    assert!(
        (last.ekf_rate_rad_s.z - YAW_RATE_RAD_S).abs() < 0.1,
        "the rate is known: {:?}",
        last.ekf_rate_rad_s
    );
    // The next tick comes 30 ms late, without a frame.
    let gap_s = 0.03;
    let after = flight.step(&TickInput {
        tick: 4000,
        time_s: last.time_s + gap_s,
        mocap: None,
    });
    let turned = yaw_of(&after.attitude) - yaw_of(&last.attitude);
    assert!(
        (turned - YAW_RATE_RAD_S * gap_s).abs() < 0.01,
        "turned {turned} rad in the gap, expected {}",
        YAW_RATE_RAD_S * gap_s
    );
}
