//! The flight loop allocates nothing after start-up (DESIGN §3): every tick — with commands of
//! every kind in the queue, a kill, a full telemetry ring — runs under a counting allocator and
//! must leave its counters unchanged. The counters are global, so this binary has no test
//! harness (`harness = false`): no other thread exists that could allocate meanwhile.

use std::alloc::System;
use std::sync::Arc;

use controller::flight::{
    FlightConfig, FlightState, Mode, PositionController, RateEstimator, StateCommand,
};
use controller::params::{ParamSet, ParamValue};
use controller::trajectory::Trajectory;
use controller::vehicle::VehicleParams;
use server::flight_loop::{LoopChannels, LoopCommand, LoopCore, Outcome, Refusal};
use sim::scenario::Scenario;
use sim::simulation::Simulation;
use stats_alloc::{INSTRUMENTED_SYSTEM, Region, StatsAlloc};

#[global_allocator]
static GLOBAL: &StatsAlloc<System> = &INSTRUMENTED_SYSTEM;

/// Runs `ticks` ticks and returns how many allocations, reallocations and frees they made.
fn counted(core: &mut LoopCore, ticks: usize) -> (usize, usize, usize) {
    let region = Region::new(GLOBAL);
    for _ in 0..ticks {
        let clock = core.channels().clock();
        core.tick(clock);
    }
    let c = region.change();
    (c.allocations, c.reallocations, c.deallocations)
}

/// Adds one counted run to the running total.
fn add(total: &mut (usize, usize, usize), c: (usize, usize, usize)) {
    *total = (total.0 + c.0, total.1 + c.1, total.2 + c.2);
}

fn main() {
    the_flight_loop_tick_never_allocates_after_start_up();
    println!("test the_flight_loop_tick_never_allocates_after_start_up ... ok");
}

fn the_flight_loop_tick_never_allocates_after_start_up() {
    let config = FlightConfig::paper();
    let sim = Simulation::new(
        config.clone(),
        Mode::PAPER,
        Trajectory::paper_hover(),
        &Scenario::paper(),
        3,
    )
    .expect("valid test setup");
    let channels = Arc::new(LoopChannels::new(16, 64));
    let mut core = LoopCore::new(sim.into_loop().boxed(), Arc::clone(&channels));
    let drain = |ch: &LoopChannels| {
        while ch.telemetry.pop().is_some() {}
        let mut replies = Vec::new();
        while let Some(r) = ch.replies.pop() {
            replies.push(r);
        }
        replies
    };
    // Start-up: warm the estimator on the ground (not counted).
    for _ in 0..200 {
        let clock = channels.clock();
        core.tick(clock);
        drain(&channels);
    }
    // Arm and take off through the queue; fly with a draining consumer.
    tests::queue_command(&channels, 1, LoopCommand::State(StateCommand::Arm));
    let mut total = counted(&mut core, 1);
    tests::queue_command(&channels, 2, LoopCommand::State(StateCommand::Takeoff));
    for _ in 0..60 {
        add(&mut total, counted(&mut core, 100));
        drain(&channels);
    }
    assert_eq!(core.flight().flight().state(), FlightState::Flying);
    // Every other command kind, prepared off the loop, applied at the next tick.
    let stiffer = ParamSet::defaults()
        .with("position.kp_xy", ParamValue::Number(2.0e-2))
        .expect("valid test setup");
    let new_config =
        FlightConfig::from_params(&stiffer, &VehicleParams::bee_plus_plus(), config.dt_s)
            .expect("valid test setup");
    // One command is offered at a time (the hub's write lock): each is taken at its own tick.
    let commands = vec![
        LoopCommand::Config {
            config: new_config,
            ground_only: false,
        },
        LoopCommand::Trajectory(Trajectory::paper_circle()),
        LoopCommand::Mode(Mode {
            controller: PositionController::Benchmark,
            estimator: RateEstimator::Lpf,
        }),
        LoopCommand::MocapBlocked(false),
        LoopCommand::State(StateCommand::Arm), // refused: flying
    ];
    let mut replies = Vec::new();
    for (id, command) in (3..).zip(commands) {
        tests::queue_command(&channels, id, command);
        add(&mut total, counted(&mut core, 1));
        replies.extend(drain(&channels));
    }
    assert_eq!(replies.len(), 5);
    assert!(matches!(replies[0].outcome, Outcome::Config(Ok(_))));
    assert!(matches!(
        replies[4].outcome,
        Outcome::State { result: Err(_), .. }
    ));
    // A command whose offer was replaced (withdrawn, then another offered): refused, handed back.
    tests::queue_command(&channels, 8, LoopCommand::MocapBlocked(true));
    channels.offer(9);
    add(&mut total, counted(&mut core, 1));
    assert!(matches!(
        drain(&channels)[0].outcome,
        Outcome::Refused {
            reason: Refusal::Withdrawn,
            ..
        }
    ));
    // A full telemetry ring (nobody drains for 500 ticks): drops, counted, no allocation.
    add(&mut total, counted(&mut core, 500));
    assert!(
        channels
            .telemetry_drops
            .load(std::sync::atomic::Ordering::Relaxed)
            > 400
    );
    drain(&channels);
    // Kill through its counter, with a Reset queued before it (refused, handed back).
    tests::queue_command(&channels, 10, LoopCommand::State(StateCommand::Reset));
    let ticket = channels.request_kill(10);
    add(&mut total, counted(&mut core, 10));
    assert_eq!(core.flight().flight().state(), FlightState::Killed);
    assert!(channels.kill_confirmed(ticket));
    assert!(matches!(
        drain(&channels)[0].outcome,
        Outcome::Refused {
            reason: Refusal::KilledAfter,
            ..
        }
    ));
    assert_eq!(
        total,
        (0, 0, 0),
        "allocations, reallocations, frees in the loop"
    );
}
