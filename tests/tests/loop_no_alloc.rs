//! The flight loop allocates nothing after start-up (DESIGN §3): every tick — with commands of
//! every kind in the queue, a kill, a full telemetry ring; and with the arena's vehicle, taking
//! poses and sending drive packets over a real UDP socket — runs under a counting allocator and
//! must leave its counters unchanged. The counters are global, so this binary has no test
//! harness (`harness = false`): no other thread exists that could allocate meanwhile.

use std::alloc::System;
use std::sync::Arc;

use std::net::UdpSocket;

use controller::flight::{
    FlightConfig, FlightController, FlightLoop, FlightState, Mode, PositionController,
    RateEstimator, StateCommand,
};
use controller::math::{Quat, Vec3};
use controller::params::{ParamSet, ParamValue};
use controller::trajectory::Trajectory;
use controller::vehicle::VehicleParams;
use crossbeam_queue::ArrayQueue;
use protocol::drive::{DrivePacket, flags};
use server::arena::vehicle::ArenaVehicle;
use server::arena::vrpn_client::ReceivedPose;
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
    the_arena_vehicles_tick_never_allocates_taking_poses_and_sending_drive_packets();
    println!(
        "test the_arena_vehicles_tick_never_allocates_taking_poses_and_sending_drive_packets ... ok"
    );
}

/// Ticks `core` `ticks` times, a pose offered to `poses` before every fourth (500 Hz), and
/// returns the allocations, reallocations and frees.
fn counted_with_poses(
    core: &mut LoopCore,
    poses: &ArrayQueue<ReceivedPose>,
    ticks: usize,
) -> (usize, usize, usize) {
    let region = Region::new(GLOBAL);
    for k in 0..ticks {
        if k.is_multiple_of(4) {
            let _ = poses.force_push(ReceivedPose {
                received: std::time::Instant::now(),
                sender_time_s: 0.0,
                transit_s: 0.0,
                position_m: Vec3::zeros(),
                attitude: Quat::identity(),
            });
        }
        let clock = core.channels().clock();
        core.tick(clock);
    }
    let c = region.change();
    (c.allocations, c.reallocations, c.deallocations)
}

/// The packets waiting at the drive side.
fn drained(drive: &UdpSocket) -> Vec<DrivePacket> {
    let mut buf = [0u8; 256];
    let mut out = Vec::new();
    while let Ok(n) = drive.recv(&mut buf) {
        out.push(DrivePacket::decode(&buf[..n]).expect("a drive packet"));
    }
    out
}

fn the_arena_vehicles_tick_never_allocates_taking_poses_and_sending_drive_packets() {
    let drive = UdpSocket::bind("127.0.0.1:0").expect("binds");
    drive.set_nonblocking(true).expect("non-blocking");
    let poses = Arc::new(ArrayQueue::new(64));
    let vehicle = ArenaVehicle::new(
        Arc::clone(&poses),
        drive.local_addr().expect("an address"),
        250.0,
    )
    .expect("a socket");
    let controller = FlightController::new(
        FlightConfig::paper(),
        Mode::PAPER,
        Trajectory::paper_hover(),
    );
    let channels = Arc::new(LoopChannels::new(16, 64));
    let mut core = LoopCore::new(
        FlightLoop::new(controller, vehicle).boxed(),
        Arc::clone(&channels),
    );
    let drain = |ch: &LoopChannels| {
        while ch.telemetry.pop().is_some() {}
        while ch.replies.pop().is_some() {}
    };
    // Start-up: the estimator warms on the poses (not counted).
    for _ in 0..4 {
        let _ = counted_with_poses(&mut core, &poses, 100);
        drain(&channels);
    }
    tests::queue_command(&channels, 1, LoopCommand::State(StateCommand::Arm));
    let mut total = counted_with_poses(&mut core, &poses, 1);
    drain(&channels);
    assert_eq!(
        core.flight().flight().state(),
        FlightState::Armed,
        "ready on the poses"
    );
    // Armed: a drive packet every tick, and every pose taken (the drive side reads between
    // rounds, outside the count: a socket holds a few hundred datagrams).
    let mut armed = drained(&drive).len();
    for _ in 0..10 {
        add(&mut total, counted_with_poses(&mut core, &poses, 100));
        drain(&channels);
        armed += drained(&drive).len();
    }
    assert_eq!(armed, 1001, "one packet a tick while armed");
    // The kill: the zero burst.
    let ticket = channels.request_kill(2);
    add(&mut total, counted_with_poses(&mut core, &poses, 10));
    drain(&channels);
    assert!(channels.kill_confirmed(ticket));
    let killed = drained(&drive);
    assert_eq!(killed.len(), protocol::drive::ZERO_BURST, "{killed:?}");
    assert!(killed.iter().all(|p| p.flags & flags::KILLED != 0));
    assert_eq!(
        total,
        (0, 0, 0),
        "allocations, reallocations, frees in the arena vehicle's ticks"
    );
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
