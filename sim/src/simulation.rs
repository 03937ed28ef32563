//! The closed loop of the simulated Bee++ and the flight step, for batch runs and tests.
//!
//! Each control tick `k` at `t_k = k·T_s` (plus the periods of a stall, when the vehicle flies
//! on through one: [`SimulatedBee`]): the newest mocap frame that has arrived by `t_k` is
//! handed to [`FlightController::step`], and the plant integrates the commanded voltages over
//! `[t_k, t_{k+1})` with its substeps. Unpaced and deterministic: the same configuration,
//! scenario and seed give bit-identical flights.

use crate::plant::{Plant, RigidBodyState};
use crate::scenario::Scenario;
use controller::flight::{
    CommandError, FlightConfig, FlightController, FlightLoop, FlightSample, FlightState, Mode,
    StateCommand, Vehicle,
};
use controller::math::Vec3;
use controller::mocap::MocapFrame;
use controller::trajectory::Trajectory;
use controller::validate::FieldError;
use controller::vehicle::{DRIVE_TIMEOUT_S, VehicleParams, WING_COUNT};

/// Longest wait on the ground for the attitude estimator before a take-off gives up, s.
const WARM_UP_TIMEOUT_S: f64 = 30.0;

/// One tick of a simulated flight: the flight step's record and the plant's true state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimSample {
    /// What the flight step saw and did.
    pub flight: FlightSample,
    /// The true rigid-body state at the tick (before the plant advanced).
    pub truth: RigidBodyState,
    /// True wind velocity at the tick, 𝒩, m/s.
    pub wind_m_s: Vec3,
}

impl SimSample {
    /// True position error r_d − r, m.
    #[must_use]
    pub fn position_error_m(&self) -> Vec3 {
        self.flight.setpoint.position_m - self.truth.position_m
    }
}

/// The simulated Bee++ on the other side of the seam: the plant's mocap model delivers the
/// frames, and the commanded amplitudes drive its actuators over the tick.
///
/// By default its world waits for the loop: a stalled loop stalls the simulation too, so
/// nothing in it sees the stall. [`SimulatedBee::set_keeps_wall_time`] makes it fly on through a
/// stall as a real vehicle does (a drill of what a stall does): on the last command until the
/// drive's timeout, then with the wings off.
#[derive(Debug, Clone)]
pub struct SimulatedBee {
    plant: Plant,
    keeps_wall_time: bool,
    last_voltages_v: [f64; WING_COUNT],
}

impl SimulatedBee {
    /// A vehicle drawn from `nominal` for `scenario` and `seed`, on the ground at the origin.
    ///
    /// # Errors
    /// [`FieldError`] when the scenario or the vehicle is invalid.
    pub fn new(
        nominal: &VehicleParams,
        scenario: &Scenario,
        seed: u64,
    ) -> Result<Self, FieldError> {
        Ok(Self {
            plant: Plant::new(nominal, scenario, seed)?,
            keeps_wall_time: false,
            last_voltages_v: [0.0; WING_COUNT],
        })
    }

    /// Flies on through a stalled loop (`true`) or waits for it (the default).
    pub fn set_keeps_wall_time(&mut self, keeps: bool) {
        self.keeps_wall_time = keeps;
    }

    /// The plant.
    #[must_use]
    pub fn plant(&self) -> &Plant {
        &self.plant
    }
}

impl Vehicle for SimulatedBee {
    fn newest_frame(&mut self, _time_s: f64) -> Option<MocapFrame> {
        self.plant.poll_mocap()
    }

    fn actuate(&mut self, voltages_v: &[f64; WING_COUNT], dt_s: f64) {
        self.last_voltages_v = *voltages_v;
        self.plant.step(voltages_v, dt_s);
    }

    fn truth(&self) -> Option<RigidBodyState> {
        Some(*self.plant.state())
    }

    fn keeps_wall_time(&self) -> bool {
        self.keeps_wall_time
    }

    /// The drive holds the last command until its timeout, then zeroes the wings, as a real
    /// drive must ([`DRIVE_TIMEOUT_S`]).
    fn hold(&mut self, periods: u64, dt_s: f64) {
        let mut held_s = 0.0;
        for _ in 0..periods {
            held_s += dt_s;
            let v = if held_s <= DRIVE_TIMEOUT_S + 0.5 * dt_s {
                self.last_voltages_v
            } else {
                [0.0; WING_COUNT]
            };
            self.plant.step(&v, dt_s);
        }
    }
}

/// A simulated vehicle and its flight controller (cloneable, so a test can fork a flight).
#[derive(Debug, Clone)]
pub struct Simulation {
    flight: FlightLoop<SimulatedBee>,
}

impl Simulation {
    /// A vehicle on the ground at the origin, disarmed, that will fly `mission`.
    ///
    /// # Errors
    /// [`FieldError`] when the scenario is invalid.
    pub fn new(
        config: FlightConfig,
        mode: Mode,
        mission: Trajectory,
        scenario: &Scenario,
        seed: u64,
    ) -> Result<Self, FieldError> {
        let vehicle = SimulatedBee::new(&config.vehicle, scenario, seed)?;
        let flight = FlightController::new(config, mode, mission);
        Ok(Self {
            flight: FlightLoop::new(flight, vehicle),
        })
    }

    /// The closed loop, to fly through the seam elsewhere (the station's flight loop).
    #[must_use]
    pub fn into_loop(self) -> FlightLoop<SimulatedBee> {
        self.flight
    }

    /// Index of the next tick.
    #[must_use]
    pub fn tick(&self) -> u64 {
        self.flight.tick()
    }

    /// Flight-clock time of the next tick, s.
    #[must_use]
    pub fn time_s(&self) -> f64 {
        self.flight.time_s()
    }

    /// The flight controller.
    #[must_use]
    pub fn flight(&self) -> &FlightController {
        self.flight.flight()
    }

    /// The flight controller, for operator commands between ticks.
    pub fn flight_mut(&mut self) -> &mut FlightController {
        self.flight.flight_mut()
    }

    /// The plant.
    #[must_use]
    pub fn plant(&self) -> &Plant {
        self.flight.vehicle().plant()
    }

    /// Stops (or restores) the delivery of mocap frames to the flight step, as when the
    /// tracking system loses the vehicle.
    pub fn set_mocap_blocked(&mut self, blocked: bool) {
        self.flight.set_mocap_blocked(blocked);
    }

    /// Applies an operator command before the next tick.
    ///
    /// # Errors
    /// As [`FlightController::command`].
    pub fn command(&mut self, command: StateCommand) -> Result<FlightState, CommandError> {
        self.flight.command(command)
    }

    /// Flies on through a stalled loop (`true`) or waits for it (the default): see
    /// [`SimulatedBee`].
    pub fn set_keeps_wall_time(&mut self, keeps: bool) {
        self.flight.vehicle_mut().set_keeps_wall_time(keeps);
    }

    /// The loop stalls for `periods` ticks between this tick and the next: see
    /// [`FlightLoop::stalled_for`]. Returns whether the simulated world moved on.
    pub fn stall_for(&mut self, periods: u64) -> bool {
        self.flight.stalled_for(periods)
    }

    /// Steps on the ground until every pre-arm check passes (the attitude estimator warmed up
    /// and converged, the vehicle level), then arms and takes off.
    ///
    /// # Errors
    /// As [`FlightController::command`], and [`CommandError::NotReady`] with the checks that
    /// still fail when they have not all passed within 30 s (no mocap frames, say).
    pub fn arm_and_take_off(&mut self) -> Result<FlightState, CommandError> {
        let deadline_s = self.time_s() + WARM_UP_TIMEOUT_S;
        loop {
            let failing = self.step().flight.pre_arm;
            if failing.is_ready() {
                break;
            }
            if self.time_s() > deadline_s {
                return Err(CommandError::NotReady(failing));
            }
        }
        self.command(StateCommand::Arm)?;
        self.command(StateCommand::Takeoff)
    }

    /// Runs one control tick.
    pub fn step(&mut self) -> SimSample {
        let plant = self.flight.vehicle().plant();
        let truth = *plant.state();
        let wind_m_s = plant.wind_m_s();
        let flight = self.flight.step();
        SimSample {
            flight,
            truth,
            wind_m_s,
        }
    }
}

/// A scripted flight: wait on the ground, take off, fly the mission for a while, land.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightPlan {
    /// The trajectory flown after take-off.
    pub mission: Trajectory,
    /// Time on the ground before arming (the estimators warm up), s.
    pub settle_s: f64,
    /// How long the mission is flown after the take-off and the transfer blend, s.
    pub mission_s: f64,
    /// Land at the end (else the log stops in flight).
    pub land: bool,
    /// Give up waiting for a phase after this long, s.
    pub timeout_s: f64,
    /// The flight fails if the true CoM is lower than this inside the measured window, m (0: no
    /// check): a vehicle that never lifted off or came down is not a run of the protocol.
    pub floor_height_m: f64,
}

impl FlightPlan {
    /// The paper's protocol for one run: `mission_s` of `mission`, with take-off and landing.
    #[must_use]
    pub fn paper(mission: Trajectory, mission_s: f64) -> Self {
        Self {
            mission,
            settle_s: 0.2,
            mission_s,
            land: true,
            timeout_s: 30.0,
            // At rest on its legs the CoM is at z = 0; the paper hovers at 10 cm.
            floor_height_m: 0.02,
        }
    }
}

/// When the phases of a scripted flight happened (flight clock, s).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct PhaseTimes {
    /// Take-off commanded.
    pub takeoff_s: f64,
    /// Take-off ramp over; the transfer to the mission started.
    pub flying_s: f64,
    /// The measurement window starts (transfer blend over).
    pub window_start_s: f64,
    /// The measurement window ends (landing commanded).
    pub window_end_s: f64,
    /// Landed (or the log's end when not landing).
    pub end_s: f64,
}

/// Why a scripted flight could not be flown to its end.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FlightError {
    /// The scenario is invalid.
    #[error(transparent)]
    Scenario(#[from] FieldError),
    /// An operator command was refused.
    #[error("command refused at t = {time_s:.3} s: {error}")]
    Command {
        /// When.
        time_s: f64,
        /// Why.
        error: CommandError,
    },
    /// The vehicle was on (or at) the floor inside the measured window, with no failsafe.
    #[error(
        "the vehicle was at the floor at t = {time_s:.3} s inside the measured window (CoM \
         {height_mm:.1} mm high): it never lifted off or came down"
    )]
    OnTheFloor {
        /// When it was first below the plan's floor height.
        time_s: f64,
        /// How high its CoM was then, mm.
        height_mm: f64,
    },
    /// The vehicle left the scripted phases (failsafe, kill) or a phase timed out.
    #[error(
        "flight ended in {state:?}{} at t = {time_s:.3} s ({why})",
        .failsafe.map(|r| format!(" ({r:?})")).unwrap_or_default()
    )]
    Aborted {
        /// The state it ended in.
        state: FlightState,
        /// Which failsafe fired, if one did.
        failsafe: Option<controller::flight::FailsafeReason>,
        /// When.
        time_s: f64,
        /// What was being waited for.
        why: &'static str,
    },
}

fn run_until(
    sim: &mut Simulation,
    on_sample: &mut impl FnMut(&SimSample),
    until: impl Fn(&SimSample) -> bool,
    timeout_s: f64,
    why: &'static str,
) -> Result<SimSample, FlightError> {
    let deadline = sim.time_s() + timeout_s;
    loop {
        let s = sim.step();
        on_sample(&s);
        if until(&s) {
            return Ok(s);
        }
        let bad = matches!(s.flight.state, FlightState::Killed | FlightState::Failsafe);
        if bad || s.flight.time_s > deadline {
            return Err(FlightError::Aborted {
                state: s.flight.state,
                failsafe: s.flight.failsafe,
                time_s: s.flight.time_s,
                why,
            });
        }
    }
}

/// Flies `plan` on a new simulation, calling `on_sample` for every tick.
///
/// # Errors
/// [`FlightError`] when the scenario is invalid, a command is refused or the flight aborts.
pub fn fly(
    config: FlightConfig,
    mode: Mode,
    plan: &FlightPlan,
    scenario: &Scenario,
    seed: u64,
    mut on_sample: impl FnMut(&SimSample),
) -> Result<PhaseTimes, FlightError> {
    let mut sim = Simulation::new(config, mode, plan.mission.clone(), scenario, seed)?;
    let blend_s = sim.flight().config().phases.transfer.seconds();
    let mut times = PhaseTimes::default();
    let settle_until = plan.settle_s;
    run_until(
        &mut sim,
        &mut on_sample,
        |s| s.flight.time_s >= settle_until && s.flight.ekf_running,
        plan.timeout_s,
        "estimator warm-up",
    )?;
    for command in [StateCommand::Arm, StateCommand::Takeoff] {
        let time_s = sim.time_s();
        sim.command(command)
            .map_err(|error| FlightError::Command { time_s, error })?;
    }
    times.takeoff_s = sim.time_s();
    let flying = run_until(
        &mut sim,
        &mut on_sample,
        |s| s.flight.state == FlightState::Flying,
        plan.timeout_s,
        "take-off",
    )?;
    times.flying_s = flying.flight.time_s;
    times.window_start_s = times.flying_s + blend_s;
    times.window_end_s = times.window_start_s + plan.mission_s;
    // The tick nearest the window's end closes it (tick times are multiples of T_s).
    let end = times.window_end_s - 0.5 * sim.flight().config().dt_s;
    let on_floor = std::cell::Cell::new(None);
    let window_start_s = times.window_start_s;
    run_until(
        &mut sim,
        &mut |s: &SimSample| {
            on_sample(s);
            let z = s.truth.position_m.z;
            if on_floor.get().is_none()
                && s.flight.time_s >= window_start_s
                && z < plan.floor_height_m
            {
                on_floor.set(Some((s.flight.time_s, z)));
            }
        },
        |s| s.flight.time_s >= end || on_floor.get().is_some(),
        plan.mission_s + blend_s + 1.0,
        "mission",
    )?;
    if let Some((time_s, z)) = on_floor.get() {
        return Err(FlightError::OnTheFloor {
            time_s,
            height_mm: z * 1e3,
        });
    }
    if plan.land {
        let time_s = sim.time_s();
        sim.command(StateCommand::Land)
            .map_err(|error| FlightError::Command { time_s, error })?;
        let landed = run_until(
            &mut sim,
            &mut on_sample,
            |s| s.flight.state == FlightState::Landed,
            plan.timeout_s,
            "landing",
        )?;
        times.end_s = landed.flight.time_s;
    } else {
        times.end_s = sim.time_s();
    }
    Ok(times)
}
