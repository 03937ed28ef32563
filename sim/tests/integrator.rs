//! The free-flight integrator step (one 0.5-ms RK4 step per tick above 3 cm, five near the
//! ground) against a fixed 0.1-ms step everywhere, on the golden flight of `golden.rs` flown for
//! 10 s: the true trajectories of the two closed-loop flights must agree to well below the
//! motion-capture noise (SPEC D7: 0.1 mm, 0.3°), which is what the controller could ever tell.

use controller::flight::{FlightConfig, Mode};
use controller::math::Vec3;
use controller::math::quat::euler_zyx;
use controller::trajectory::Trajectory;
use sim::scenario::Scenario;
use sim::simulation::{FlightPlan, fly};

/// The true pose every 10th tick and the number of ticks flown above the stiff height.
struct Trace {
    poses: Vec<(Vec3, controller::math::Quat)>,
    free_ticks: usize,
}

fn fly_trace(scenario: &Scenario) -> Trace {
    let mut plan = FlightPlan::paper(Trajectory::paper_hover(), 10.0);
    plan.land = false;
    let mut trace = Trace {
        poses: Vec::new(),
        free_ticks: 0,
    };
    fly(
        FlightConfig::paper(),
        Mode::PAPER,
        &plan,
        scenario,
        7,
        |s| {
            if s.truth.position_m.z >= scenario.physics.stiff_below_height_m {
                trace.free_ticks += 1;
            }
            if s.flight.tick % 10 == 0 {
                trace.poses.push((s.truth.position_m, s.truth.attitude));
            }
        },
    )
    .expect("the golden flight flies");
    trace
}

#[test]
fn one_rk4_step_per_tick_in_free_flight_stays_below_the_mocap_noise() {
    let adaptive = Scenario::paper();
    assert!(adaptive.physics.free_flight_substeps_per_tick < adaptive.physics.substeps_per_tick);
    let mut fixed = adaptive;
    fixed.physics.free_flight_substeps_per_tick = fixed.physics.substeps_per_tick;

    let a = fly_trace(&adaptive);
    let f = fly_trace(&fixed);
    assert_eq!(a.poses.len(), f.poses.len());
    // Most of the flight is free flight, so the comparison covers the coarse step.
    assert!(
        a.free_ticks > a.poses.len() * 7,
        "{} free ticks",
        a.free_ticks
    );

    let (mut max_position_m, mut max_angle_rad) = (0.0_f64, 0.0_f64);
    for ((pa, qa), (pf, qf)) in a.poses.iter().zip(&f.poses) {
        max_position_m = max_position_m.max((pa - pf).norm());
        max_angle_rad = max_angle_rad.max(qa.angle_to(qf));
    }
    let noise = adaptive.mocap_noise;
    eprintln!(
        "free-flight step against a fixed 0.1-ms step: max |Δr| {max_position_m:.2e} m, max Δθ {max_angle_rad:.2e} rad"
    );
    assert!(
        max_position_m < 0.1 * noise.position_std_m,
        "max |Δr| {max_position_m:e} m"
    );
    assert!(
        max_angle_rad < 0.1 * noise.attitude_std_rad,
        "max Δθ {max_angle_rad:e} rad"
    );
    // Both flights really hover: a vacuous comparison of two crashed flights cannot pass.
    let (end, _) = a.poses.last().expect("poses");
    assert!((end.z - 0.10).abs() < 0.02, "end height {}", end.z);
    let e = euler_zyx(&a.poses.last().expect("poses").1);
    assert!(e.x.abs() < 0.2 && e.y.abs() < 0.2);
}
