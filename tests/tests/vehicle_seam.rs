//! The loop flies through the vehicle seam (DESIGN §5): a flight flown with the simulated Bee++,
//! and the same flight flown with a scripted vehicle that is not the simulator (it replays the
//! frames the simulator delivered and keeps the commands it is handed), give the same commands
//! and the same telemetry, tick for tick. The flight step cannot tell what it flies.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, PoisonError};

use controller::flight::{
    FlightConfig, FlightController, FlightLoop, FlightState, Mode, StateCommand, Vehicle,
};
use controller::math::Vec3;
use controller::mocap::MocapFrame;
use controller::trajectory::Trajectory;
use controller::vehicle::{RigidBodyState, WING_COUNT};
use protocol::{EstimatorIssue, TelemetrySample};
use server::flight_loop::{LoopChannels, LoopCommand, LoopCore};
use sim::scenario::Scenario;
use sim::simulation::SimulatedBee;

type Shared<T> = Arc<Mutex<Vec<T>>>;

fn push_to<T>(v: &Shared<T>, x: T) {
    v.lock().unwrap_or_else(PoisonError::into_inner).push(x);
}

fn taken<T>(v: &Shared<T>) -> Vec<T> {
    std::mem::take(&mut *v.lock().unwrap_or_else(PoisonError::into_inner))
}

/// The simulator, with what crosses the seam written down.
#[derive(Debug)]
struct Recorded {
    inner: SimulatedBee,
    frames: Shared<Option<MocapFrame>>,
    commands: Shared<[f64; WING_COUNT]>,
}

impl Vehicle for Recorded {
    fn newest_frame(&mut self, time_s: f64) -> Option<MocapFrame> {
        let frame = self.inner.newest_frame(time_s);
        push_to(&self.frames, frame);
        frame
    }

    fn actuate(&mut self, voltages_v: &[f64; WING_COUNT], dt_s: f64) {
        push_to(&self.commands, *voltages_v);
        self.inner.actuate(voltages_v, dt_s);
    }

    fn truth(&self) -> Option<RigidBodyState> {
        self.inner.truth()
    }

    fn keeps_wall_time(&self) -> bool {
        self.inner.keeps_wall_time()
    }

    fn hold(&mut self, periods: u64, dt_s: f64) {
        self.inner.hold(periods, dt_s);
    }
}

/// A vehicle that is nothing but a script: recorded frames in, commands kept.
#[derive(Debug)]
struct Scripted {
    frames: VecDeque<Option<MocapFrame>>,
    commands: Shared<[f64; WING_COUNT]>,
}

impl Vehicle for Scripted {
    fn newest_frame(&mut self, _time_s: f64) -> Option<MocapFrame> {
        self.frames.pop_front().flatten()
    }

    fn actuate(&mut self, voltages_v: &[f64; WING_COUNT], _dt_s: f64) {
        push_to(&self.commands, *voltages_v);
    }
}

/// Operator commands at fixed ticks: arm, take off, then land after 4 s of hover.
const SCRIPT: [(u64, StateCommand); 3] = [
    (400, StateCommand::Arm),
    (401, StateCommand::Takeoff),
    (14_000, StateCommand::Land),
];
const TICKS: u64 = 20_000;

/// Flies the script on `vehicle` through the station's loop; returns the telemetry.
fn fly(vehicle: Box<dyn Vehicle + Send>) -> Vec<TelemetrySample> {
    let config = FlightConfig::paper();
    let flight = FlightController::new(config, Mode::PAPER, Trajectory::paper_hover());
    let channels = Arc::new(LoopChannels::new(4, 16));
    let mut core = LoopCore::new(FlightLoop::new(flight, vehicle), Arc::clone(&channels));
    let mut telemetry = Vec::new();
    for tick in 0..TICKS {
        if let Some((_, command)) = SCRIPT.iter().find(|(t, _)| *t == tick) {
            tests::queue_command(&channels, tick, LoopCommand::State(*command));
        }
        let clock = channels.clock();
        core.tick(clock);
        while channels.replies.pop().is_some() {}
        while let Some(s) = channels.telemetry.pop() {
            telemetry.push(s);
        }
    }
    telemetry
}

fn bits(commands: &[[f64; WING_COUNT]]) -> Vec<[u64; WING_COUNT]> {
    commands.iter().map(|c| c.map(f64::to_bits)).collect()
}

#[test]
fn a_scripted_vehicle_fed_the_simulators_frames_is_flown_exactly_like_the_simulator() {
    let config = FlightConfig::paper();
    let frames = Shared::default();
    let sim_commands = Shared::default();
    let simulated = Recorded {
        inner: SimulatedBee::new(&config.vehicle, &Scenario::nominal(), 7).expect("valid"),
        frames: Arc::clone(&frames),
        commands: Arc::clone(&sim_commands),
    };
    let with_sim = fly(Box::new(simulated));
    let script_commands = Shared::default();
    let scripted = Scripted {
        frames: taken(&frames).into(),
        commands: Arc::clone(&script_commands),
    };
    let with_script = fly(Box::new(scripted));

    let (sim_commands, script_commands) = (taken(&sim_commands), taken(&script_commands));
    assert_eq!(sim_commands.len() as u64, TICKS);
    assert_eq!(
        bits(&sim_commands),
        bits(&script_commands),
        "the same commands"
    );
    // It was a flight: airborne, then landed, with the wings driven.
    let states: Vec<FlightState> = with_sim.iter().map(|s| s.state).collect();
    assert!(states.contains(&FlightState::Flying) && states.last() == Some(&FlightState::Landed));
    assert!(sim_commands.iter().any(|c| c.iter().all(|v| *v > 100.0)));
    // The same telemetry, except that only the simulator knows where the vehicle truly is.
    assert_eq!(with_sim.len(), with_script.len());
    for (a, b) in with_sim.iter().zip(&with_script) {
        assert!(a.true_position_m.is_some() && b.true_position_m.is_none());
        assert!(a.true_attitude_wxyz.is_some() && b.true_rate_rad_s.is_none());
        let a = TelemetrySample {
            true_position_m: None,
            true_velocity_m_s: None,
            true_attitude_wxyz: None,
            true_rate_rad_s: None,
            unix_time_ns: 0,
            ..*a
        };
        let b = TelemetrySample {
            unix_time_ns: 0,
            ..*b
        };
        assert_eq!(a, b, "tick {}", a.tick);
    }
}

/// A vehicle standing still whose motion capture, from `spin_from_tick` on, reports its yaw
/// jumping between 0 and 0.45 rad every frame: each jump small enough for the flight step's
/// intake, the whole impossible for the estimator's model.
#[derive(Debug)]
struct Spinning {
    tick: u64,
    spin_from_tick: u64,
}

impl Vehicle for Spinning {
    fn newest_frame(&mut self, time_s: f64) -> Option<MocapFrame> {
        let k = self.tick;
        self.tick += 1;
        if !k.is_multiple_of(4) {
            return None;
        }
        let jumps = k.saturating_sub(self.spin_from_tick) / 4;
        let yaw_rad = 0.45 * jumps as f64;
        Some(MocapFrame {
            sequence: k / 4 + 1,
            capture_time_s: time_s,
            arrival_time_s: time_s,
            position_m: Vec3::zeros(),
            attitude: controller::math::Quat::from_axis_angle(&Vec3::z_axis(), yaw_rad),
        })
    }

    fn actuate(&mut self, _voltages_v: &[f64; WING_COUNT], _dt_s: f64) {}
}

#[test]
fn the_estimator_re_initialising_is_reported_by_the_loop_itself() {
    let flight = FlightController::new(
        FlightConfig::paper(),
        Mode::PAPER,
        Trajectory::paper_hover(),
    );
    let vehicle = Spinning {
        tick: 0,
        spin_from_tick: 1200,
    };
    let channels = Arc::new(LoopChannels::new(4, 16));
    let mut core = LoopCore::new(
        FlightLoop::new(flight, Box::new(vehicle)),
        Arc::clone(&channels),
    );
    let mut reported = Vec::new();
    for tick in 0..4000 {
        let clock = channels.clock();
        core.tick(clock);
        while channels.telemetry.pop().is_some() {}
        while let Some(e) = channels.events.pop() {
            if let server::flight_loop::LoopEventKind::Estimator { issue, count } = e.kind {
                assert_eq!(e.tick, tick);
                reported.push((issue, count, e.time_s));
            }
        }
    }
    let h = core.flight().flight().estimator_health();
    let of = |issue| {
        reported
            .iter()
            .filter(|(i, _, _)| *i == issue)
            .map(|&(_, count, t)| (count, t))
            .collect::<Vec<_>>()
    };
    let reinit = of(EstimatorIssue::Reinitialised);
    assert_eq!(
        reinit.last().map(|r| r.0),
        Some(h.reinitialisations),
        "{reported:?}"
    );
    // The warm-up restarts at every frame after that: reported at most once a second, with
    // the running count.
    let restarts = of(EstimatorIssue::WarmupRestarted);
    assert!(
        h.warmup_restarts > 100 && restarts.len() <= 2,
        "{restarts:?}"
    );
    assert!(restarts.windows(2).all(|w| w[1].1 - w[0].1 >= 1.0));
    assert!(restarts.last().is_some_and(|r| r.0 > 1), "{restarts:?}");
}
