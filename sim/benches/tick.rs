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

/// A controller that is flying a hover, the tick it is at, and the motion-capture frames the
/// flight delivered over the next two seconds (500 Hz, noisy: no two poses alike).
fn hovering_controller() -> (FlightController, u64, Vec<MocapFrame>) {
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
    let flight = sim.flight().clone();
    let mut frames = Vec::new();
    while sim.time_s() < 7.0 {
        if sim.step().flight.new_frame {
            frames.extend(sim.flight().last_frame().copied());
        }
    }
    (flight, last.flight.tick + 1, frames)
}

/// Benchmarks `flight.step` hovering, fed the recorded frames again and again (a frame every
/// fourth tick, renumbered and re-stamped with the recording's latency), and checks that it
/// was still flying at the end: a controller that failed safe (a frozen pose, say) would
/// measure a cheaper tick than the one that flies.
fn bench_hover(
    c: &mut Criterion,
    name: &str,
    mut flight: FlightController,
    mut tick: u64,
    frames: &[MocapFrame],
) {
    let dt = flight.config().dt_s;
    let mut sequence = frames.last().expect("frames").sequence;
    let mut next = frames.iter().cycle();
    c.bench_function(name, |b| {
        b.iter(|| {
            let time_s = tick as f64 * dt;
            let mocap = tick.is_multiple_of(4).then(|| {
                let recorded = next.next().expect("a cycle never ends");
                sequence += 1;
                MocapFrame {
                    sequence,
                    capture_time_s: time_s - (recorded.arrival_time_s - recorded.capture_time_s),
                    arrival_time_s: time_s,
                    ..*recorded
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
    assert_eq!(
        flight.state(),
        FlightState::Flying,
        "{name} measured a controller that stopped flying"
    );
}

fn control_tick(c: &mut Criterion) {
    let (flight, tick, frames) = hovering_controller();
    bench_hover(c, "control_tick", flight, tick, &frames);
}

/// The same tick without latency replay, to show what the 4-ms replay costs.
fn control_tick_without_replay(c: &mut Criterion) {
    let (mut flight, tick, frames) = hovering_controller();
    let p = ParamSet::defaults()
        .with("ekf.latency_mode", ParamValue::Text("none".into()))
        .expect("valid");
    let cfg =
        FlightConfig::from_params(&p, &VehicleParams::bee_plus_plus(), 5e-4).expect("certifies");
    drop(flight.set_config(cfg));
    bench_hover(c, "control_tick_no_replay", flight, tick, &frames);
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
