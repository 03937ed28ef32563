//! Criterion benchmarks of the two hot paths (issue: control tick ≤ 2 µs, plant tick ≤ 3 µs
//! median on the 2-core CI machine):
//!
//! * `control_tick`: one `FlightController::step` of a closed-loop hover with the MRAC (40 RBFs)
//!   adapting, both rate filters, the attitude law and the mixer; a mocap frame arrives every
//!   4th tick (500 Hz). The simulated vehicle flies on the commands; only the step is timed.
//! * `plant_tick`: one control period of the simulated Bee++ in free flight in the `paper`
//!   scenario (one RK4 step, every disturbance of the scenario on, mocap model included);
//!   `plant_tick_near_ground`: five substeps.

use std::hint::black_box;
use std::time::{Duration, Instant};

use controller::flight::{FlightConfig, FlightLoop, FlightState, Mode, TickInput, Vehicle};
use controller::math::Vec3;
use controller::params::{ParamSet, ParamValue};
use controller::trajectory::Trajectory;
use controller::vehicle::VehicleParams;
use criterion::{Criterion, criterion_group, criterion_main};
use sim::plant::{Plant, RigidBodyState, nominal_hover_voltage_v};
use sim::scenario::Scenario;
use sim::simulation::{SimulatedBee, Simulation};

/// The nominal vehicle (seed 1) and its controller with `config`, hovering 5 s after the
/// take-off, as the closed loop's two sides.
fn hovering(config: FlightConfig) -> FlightLoop<SimulatedBee> {
    let mut sim = Simulation::new(
        config,
        Mode::PAPER,
        Trajectory::paper_hover(),
        &Scenario::nominal(),
        1,
    )
    .expect("nominal scenario");
    sim.arm_and_take_off().expect("take off");
    let airborne_s = sim.time_s();
    while sim.time_s() < airborne_s + 5.0 {
        sim.step();
    }
    assert_eq!(sim.flight().state(), FlightState::Flying);
    sim.into_loop()
}

/// Benchmarks `FlightController::step` in a closed-loop hover: the simulated vehicle flies on
/// the commands, and only the step itself is timed (`iter_custom`; the two clock reads around
/// it are in the figure). The controller must still fly, with the MRAC engaged, at the end.
fn bench_hover(c: &mut Criterion, name: &str, config: FlightConfig) {
    let mut closed_loop = hovering(config);
    let mut tick = closed_loop.tick();
    let dt = closed_loop.flight().config().dt_s;
    c.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut timed = Duration::ZERO;
            for _ in 0..iters {
                let time_s = tick as f64 * dt;
                let mocap = closed_loop.vehicle_mut().newest_frame(time_s);
                let input = TickInput {
                    tick,
                    time_s,
                    mocap,
                };
                let start = Instant::now();
                let sample = closed_loop.flight_mut().step(black_box(&input));
                timed += start.elapsed();
                closed_loop.vehicle_mut().actuate(&sample.voltages_v, dt);
                tick += 1;
            }
            timed
        });
    });
    let flight = closed_loop.flight();
    assert_eq!(
        flight.state(),
        FlightState::Flying,
        "{name} measured a controller that stopped flying"
    );
    assert!(
        flight.mrac().engaged,
        "{name} ended without the MRAC engaged"
    );
}

fn control_tick(c: &mut Criterion) {
    bench_hover(c, "control_tick", FlightConfig::paper());
}

/// The same tick without latency replay, to show what the 4-ms replay costs.
fn control_tick_without_replay(c: &mut Criterion) {
    let p = ParamSet::defaults()
        .with("ekf.latency_mode", ParamValue::Text("none".into()))
        .expect("valid");
    let cfg =
        FlightConfig::from_params(&p, &VehicleParams::bee_plus_plus(), 5e-4).expect("certifies");
    bench_hover(c, "control_tick_no_replay", cfg);
}

/// One plant tick hovering open loop at `height_m` (put back when it drifts 5 cm away or below
/// 1 cm): free flight at 10 cm takes one RK4 step per tick, near the ground five.
fn bench_plant(c: &mut Criterion, name: &str, height_m: f64) {
    let vehicle = VehicleParams::bee_plus_plus();
    let hover = RigidBodyState::at_rest(Vec3::new(0.0, 0.0, height_m));
    let mut plant = Plant::new(&vehicle, &Scenario::paper(), 1)
        .expect("paper scenario")
        .with_initial_state(hover);
    let v = nominal_hover_voltage_v(&vehicle);
    c.bench_function(name, |b| {
        b.iter(|| {
            plant.step(black_box(&[v; 4]), 5e-4);
            // Open loop the vehicle drifts away; put it back to keep measuring the same regime.
            let z = plant.state().position_m.z;
            if !(height_m - 0.05..height_m + 0.05).contains(&z) || z < 0.01 || plant.diverged() {
                plant.set_state(hover);
            }
            black_box(plant.poll_mocap())
        });
    });
}

fn plant_tick(c: &mut Criterion) {
    bench_plant(c, "plant_tick", 0.1);
}

fn plant_tick_near_ground(c: &mut Criterion) {
    bench_plant(c, "plant_tick_near_ground", 0.02);
}

criterion_group!(
    benches,
    control_tick,
    control_tick_without_replay,
    plant_tick,
    plant_tick_near_ground
);
criterion_main!(benches);
