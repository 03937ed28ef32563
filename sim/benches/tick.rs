//! Criterion benchmarks of the two hot paths (issue: control tick ≤ 2 µs, plant tick ≤ 3 µs
//! median on the 2-core CI machine):
//!
//! * `control_tick`: one `FlightController::step` while hovering with the MRAC (40 RBFs), both
//!   rate filters, the attitude law and the mixer; a mocap frame arrives every 4th tick (500 Hz).
//! * `plant_tick`: one control period of the simulated Bee++ in free flight in the `paper`
//!   scenario (5 RK4 substeps, every disturbance of the scenario on, mocap model included).

use std::hint::black_box;

use controller::flight::{FlightConfig, FlightController, FlightState, Mode, TickInput};
use controller::math::Vec3;
use controller::mocap::MocapFrame;
use controller::params::{ParamSet, ParamValue};
use controller::trajectory::Trajectory;
use controller::vehicle::VehicleParams;
use criterion::{Criterion, criterion_group, criterion_main};
use sim::plant::{Plant, RigidBodyState, nominal_hover_voltage_v};
use sim::scenario::Scenario;
use sim::simulation::Simulation;

/// A controller that is flying a hover, and the tick it is at.
fn hovering_controller() -> (FlightController, u64, MocapFrame) {
    let mut sim = Simulation::new(
        FlightConfig::paper(),
        Mode::PAPER,
        Trajectory::paper_hover(),
        &Scenario::nominal(),
        1,
    )
    .expect("nominal scenario");
    sim.arm_and_take_off().expect("take off");
    let mut last = sim.step();
    while sim.time_s() < 5.0 {
        last = sim.step();
    }
    assert_eq!(last.flight.state, FlightState::Flying);
    let frame = *sim.flight().last_frame().expect("mocap frames");
    (sim.flight().clone(), last.flight.tick + 1, frame)
}

/// Benchmarks `flight.step` hovering, with a synthetic 500-Hz frame stream continuing the
/// recorded one.
fn bench_hover(
    c: &mut Criterion,
    name: &str,
    mut flight: FlightController,
    mut tick: u64,
    template: MocapFrame,
) {
    let dt = flight.config().dt_s;
    let mut sequence = template.sequence;
    c.bench_function(name, |b| {
        b.iter(|| {
            let time_s = tick as f64 * dt;
            let mocap = tick.is_multiple_of(4).then(|| {
                sequence += 1;
                MocapFrame {
                    sequence,
                    capture_time_s: time_s - 4e-3,
                    arrival_time_s: time_s,
                    ..template
                }
            });
            let sample = flight.step(&TickInput {
                tick,
                time_s,
                mocap,
            });
            tick += 1;
            black_box(sample.voltages_v)
        });
    });
}

fn control_tick(c: &mut Criterion) {
    let (flight, tick, template) = hovering_controller();
    bench_hover(c, "control_tick", flight, tick, template);
}

/// The same tick without latency replay, to show what the 4-ms replay costs.
fn control_tick_without_replay(c: &mut Criterion) {
    let (mut flight, tick, template) = hovering_controller();
    let p = ParamSet::defaults()
        .with("ekf.latency_mode", ParamValue::Text("none".into()))
        .expect("valid");
    let cfg =
        FlightConfig::from_params(&p, &VehicleParams::bee_plus_plus(), 5e-4).expect("certifies");
    drop(flight.set_config(cfg));
    bench_hover(c, "control_tick_no_replay", flight, tick, template);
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
