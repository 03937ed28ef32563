//! [`FlightController`]: the one flight step (DESIGN §3) that the server's real-time loop, batch
//! experiments and tests all call.
//!
//! Per tick, in this order: consume the newest mocap frame → run both rate estimators (so either
//! can be selected mid-flight) → failsafe checks → automatic phase changes → trajectory →
//! position law (eq. 4) with the MRAC (eqs. 8–13) → desired attitude and ω_d → attitude law →
//! mixer. Operator commands are separate methods that the caller applies at tick boundaries.
//! Nothing here allocates after construction, except that `set_trajectory` and `set_config`
//! hand back the replaced value so that a real-time caller can drop it elsewhere.

use crate::control::attitude::{AttitudeState, desired_attitude};
use crate::control::mixer::mix;
use crate::control::mrac::{MracState, rbf_input};
use crate::control::position::{PositionGains, PositionReference, PositionState};
use crate::control::rbf::{RBF_CAPACITY, RbfFeatures};
use crate::estimate::{
    BodyRateFilter, DesiredRateFilter, QuaternionRate, UpdateOutcome, VectorDerivative,
};
use crate::math::Vec3;
use crate::math::memo::Memo;
use crate::mocap::MocapFrame;
use crate::trajectory::{BlendDuration, Setpoint, Trajectory, TrajectoryPlayer};
use crate::vehicle::WING_COUNT;

use super::config::{FailsafeAction, FlightConfig, Mode, PositionController, RateEstimator};
use super::prearm::{PreArm, PreArmCheck};
use super::sample::{FlightSample, SaturationFlags};
use super::supervisor::{FailsafeReason, FlightState, StateCommand, TransitionError, next_state};

mod commands;
mod estimation;
mod laws;
mod phases;
mod safety;

use estimation::Estimate;

/// While landing, a measured height below this with the reference already below it means the
/// legs have touched down, m (the CoM is at 0 when standing).
const TOUCHDOWN_HEIGHT_M: f64 = 0.001;
/// Height below which the vehicle counts as on the ground, m.
const ON_GROUND_HEIGHT_M: f64 = 0.01;
/// Open-loop failsafe descent (mocap lost): thrust ramps from this fraction of the weight to 0.
const BLIND_DESCENT_THRUST_FRACTION: f64 = 0.9;
/// Fastest body rotation a frame-to-frame attitude change may imply, rad/s.
const MAX_BODY_RATE_RAD_S: f64 = 100.0;
/// Attitude change always accepted between frames (noise, body-frame error), rad.
const OUTLIER_ANGLE_MARGIN_RAD: f64 = 0.3;
/// Longest gap between q_d samples the desired-rate filter predicts over; after a longer one
/// (the vehicle was on the ground, or blind) it starts afresh, s.
const DESIRED_FILTER_MAX_GAP_S: f64 = 0.05;
/// Open-loop failsafe descent duration, s.
const BLIND_DESCENT_DURATION_S: f64 = 3.0;
/// A converged attitude estimate is within this of the newest measured attitude, rad.
const PREARM_AGREEMENT_RAD: f64 = 0.1;

/// The inputs of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickInput {
    /// Control tick index.
    pub tick: u64,
    /// Flight-clock time of the tick, s.
    pub time_s: f64,
    /// The newest mocap frame that arrived since the previous tick, if any.
    pub mocap: Option<MocapFrame>,
}

/// Why an operator command was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CommandError {
    /// Not a valid transition from the current state.
    #[error(transparent)]
    Transition(#[from] TransitionError),
    /// A pre-arm check fails (each failing check is in the set).
    #[error("not ready: {0}")]
    NotReady(PreArm),
}

/// The complete flight-control state of one vehicle.
#[expect(
    clippy::struct_excessive_bools,
    reason = "independent latches of the flight step"
)]
#[derive(Debug, Clone)]
pub struct FlightController {
    config: FlightConfig,
    mode: Mode,
    state: FlightState,
    failsafe: Option<FailsafeReason>,
    failsafe_started_s: f64,
    failsafe_blind: bool,
    /// Since when the yaw error has been beyond its limit (the yaw-lost failsafe's timer).
    yaw_error_since_s: Option<f64>,
    /// The yaw error followed through whole turns, rad.
    yaw_error_rad: f64,
    /// The reference yaw of the last tick, rad (the yaw-lost check's, a tick behind).
    reference_yaw_rad: f64,
    /// The trajectory flown after take-off, while it waits; `None` exactly while the player is
    /// flying it (so that it moves between them instead of being cloned in the loop).
    mission: Option<Trajectory>,
    player: TrajectoryPlayer,
    position: PositionState,
    mrac: MracState,
    attitude: AttitudeState,
    ekf: BodyRateFilter,
    ekf_desired: DesiredRateFilter,
    velocity_lpf: VectorDerivative,
    rate_lpf: QuaternionRate,
    desired_lpf: QuaternionRate,
    last_frame: Option<MocapFrame>,
    last_torque_nm: Vec3,
    realised_torque_nm: Vec3,
    /// Running mean of the MEKF's torque input while airborne with fresh mocap, N·m.
    standing_torque_nm: Vec3,
    last_saturated: bool,
    airborne: bool,
    features: RbfFeatures,
    features_ready: bool,
    desired_filter_time_s: Option<f64>,
    outliers_rejected: u64,
    /// Mocap frames dropped in flight because they repeated the previous pose bit for bit.
    frozen_rejected: u64,
    /// Gains in force before a `set_config`, until the next step has re-based ξ.
    pending_gain_rebase: Option<PositionGains>,
    /// A controller switch (`true`: to the MRAC) whose ξ re-base the next step applies.
    pending_mrac_toggle: Option<bool>,
    /// The pre-arm checks the caller makes (vehicle link, loop timing) that fail.
    external_checks: PreArm,
    /// Flight-clock time of the previous tick, s (`None` before the first).
    previous_tick_s: Option<f64>,
    /// Time since the previous tick, s: the control period, or more after the loop stalled
    /// in a world that did not wait for it.
    tick_gap_s: f64,
    /// The actuator-lag blend `1 − e^{−dt/τ}` of the MEKF's torque input, by `[dt, τ]`.
    lag_blend: Memo<2, f64>,
    /// The standing-torque mean's blend, by `[dt, τ]`.
    standing_blend: Memo<2, f64>,
    /// Cosines of the configuration's tilt limits, computed with the configuration.
    tilt_cosines: TiltCosines,
    /// ‖Ŵ‖ per axis over the network's rows, while the weights have not changed since it was
    /// computed (`None`: compute it at the next sample).
    weight_norms_n: Option<Vec3>,
}

impl FlightController {
    /// A disarmed controller that will fly `mission` after take-off.
    #[must_use]
    pub fn new(config: FlightConfig, mode: Mode, mission: Trajectory) -> Self {
        let tilt_cosines = TiltCosines::of(&config);
        Self {
            config,
            mode,
            state: FlightState::Disarmed,
            failsafe: None,
            failsafe_started_s: 0.0,
            failsafe_blind: false,
            yaw_error_since_s: None,
            yaw_error_rad: 0.0,
            reference_yaw_rad: 0.0,
            player: TrajectoryPlayer::new(
                Trajectory::Hover {
                    position_m: Vec3::zeros(),
                    yaw_rad: 0.0,
                },
                0.0,
            ),
            mission: Some(mission),
            position: PositionState::default(),
            mrac: MracState::default(),
            attitude: AttitudeState::default(),
            ekf: BodyRateFilter::new(),
            ekf_desired: DesiredRateFilter::new(),
            velocity_lpf: VectorDerivative::new(),
            rate_lpf: QuaternionRate::new(),
            desired_lpf: QuaternionRate::new(),
            last_frame: None,
            last_torque_nm: Vec3::zeros(),
            realised_torque_nm: Vec3::zeros(),
            standing_torque_nm: Vec3::zeros(),
            last_saturated: false,
            airborne: false,
            features: [0.0; RBF_CAPACITY],
            features_ready: false,
            desired_filter_time_s: None,
            outliers_rejected: 0,
            frozen_rejected: 0,
            pending_gain_rebase: None,
            pending_mrac_toggle: None,
            external_checks: PreArm::READY,
            previous_tick_s: None,
            tick_gap_s: 0.0,
            tilt_cosines,
            lag_blend: Memo::new(),
            standing_blend: Memo::new(),
            weight_norms_n: None,
        }
    }

    /// The flight state.
    #[must_use]
    pub fn state(&self) -> FlightState {
        self.state
    }

    /// The controller/estimator combination.
    #[must_use]
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The configuration in use.
    #[must_use]
    pub fn config(&self) -> &FlightConfig {
        &self.config
    }

    /// The trajectory flown after take-off (and the one being flown while `Flying`).
    #[must_use]
    pub fn mission(&self) -> &Trajectory {
        self.mission
            .as_ref()
            .unwrap_or_else(|| self.player.active())
    }

    /// Keeps `previous` (what the player stopped flying) as the mission if it was the mission;
    /// anything else it flew (take-off, landing, descent) holds no heap memory and is dropped.
    fn park(&mut self, previous: Trajectory) {
        if self.mission.is_none() {
            self.mission = Some(previous);
        }
    }

    /// The MRAC state (weights, reference model), for inspection.
    #[must_use]
    pub fn mrac(&self) -> &MracState {
        &self.mrac
    }

    /// The newest mocap frame consumed.
    #[must_use]
    pub fn last_frame(&self) -> Option<&MocapFrame> {
        self.last_frame.as_ref()
    }

    /// Sets the pre-arm checks that only the caller can make (the vehicle's drive link, the
    /// loop's timing): `failing` replaces what it set before.
    pub fn set_external_checks(&mut self, failing: PreArm) {
        self.external_checks = failing;
    }

    /// The pre-arm checks that fail at `time_s`: the flight step's own (motion capture fresh,
    /// the estimator running and agreeing with the newest measured attitude, the vehicle level)
    /// and the caller's. (The MEKF's rate estimate of a vehicle at rest is mocap noise
    /// differentiated, several rad/s at 500 Hz, so it says nothing about convergence.)
    #[must_use]
    pub fn pre_arm(&self, time_s: f64) -> PreArm {
        let fs = &self.config.failsafe;
        let running = self.ekf.is_running();
        let frame = self.last_frame.as_ref();
        let level =
            frame.is_some_and(|f| (f.attitude * Vec3::z()).z >= self.tilt_cosines.pre_arm_level);
        // The angle between two attitudes is 2·acos|⟨q₁, q₂⟩|, whichever hemisphere either is in.
        let converged = running
            && frame.is_some_and(|f| {
                self.ekf.attitude().coords.dot(&f.attitude.coords).abs()
                    >= self.tilt_cosines.pre_arm_agreement
            });
        self.external_checks
            .with(
                PreArmCheck::MocapFresh,
                self.mocap_age_s(time_s) > fs.mocap_stale_s,
            )
            .with(PreArmCheck::EstimatorRunning, !running)
            .with(PreArmCheck::EstimatorConverged, !converged)
            .with(PreArmCheck::Level, !level)
    }

    /// The time since the previous tick: the control period exactly, unless the clock moved on
    /// by more than one and a half (a missed period adds a whole one); the period at the first
    /// tick, and when the clock did not move forward (a caller that steps without a clock).
    fn gap_since_previous_tick(&mut self, time_s: f64) -> f64 {
        let dt = self.config.dt_s;
        let gap = self
            .previous_tick_s
            .map_or(dt, |previous| time_s - previous);
        self.previous_tick_s = Some(time_s);
        if gap.is_finite() && gap > 1.5 * dt {
            gap
        } else {
            dt
        }
    }

    fn on_ground(&self) -> bool {
        self.last_frame
            .is_none_or(|f| f.position_m.z < ON_GROUND_HEIGHT_M)
    }

    fn mocap_age_s(&self, time_s: f64) -> f64 {
        self.last_frame
            .map_or(f64::INFINITY, |f| time_s - f.arrival_time_s)
    }

    fn current_setpoint(&self, time_s: f64) -> Setpoint {
        self.player.sample(time_s)
    }

    /// Runs one control tick: estimate (stages 1–2), supervise (3–4), then, while powered, the
    /// position law (5), the desired attitude (6), and the attitude law and mixer (7).
    pub fn step(&mut self, input: &TickInput) -> FlightSample {
        let t = input.time_s;
        self.tick_gap_s = self.gap_since_previous_tick(t);
        let est = self.estimate(input);
        self.check_failsafes(t, &est);
        let descent_over = self.advance_phases(t, &est.position_m);
        let setpoint = self.player.sample(t);
        self.reference_yaw_rad = setpoint.yaw_rad;
        let mut sample = self.record(input, &est, setpoint);
        if !self.state.is_powered() || descent_over {
            // Nothing flies, so there is nothing to keep bumpless: the next flight starts afresh.
            self.pending_gain_rebase = None;
            self.pending_mrac_toggle = None;
            sample.mrac_weight_norms_n = self.weight_norms();
            self.last_torque_nm = Vec3::zeros();
            return sample;
        }
        let force = self.position_law(&est, &setpoint);
        let desired = self.desired_attitude(t, &est, &force, setpoint.yaw_rad);
        let Some(actuation) = self.attitude_and_mix(&est, &desired) else {
            sample.state = FlightState::Killed;
            return sample;
        };
        sample.desired_attitude = desired.attitude;
        sample.desired_rate_rad_s = desired.rate_rad_s;
        sample.desired_force_n = desired.force_n;
        sample.adaptive_force_n = force.adaptive_force_n;
        sample.mrac_error = self.mrac.last_error;
        sample.mrac_weight_norms_n = self.weight_norms();
        sample.mrac_engaged = self.mrac.engaged;
        sample.position_integral_m_s = self.position.integral_m_s;
        sample.thrust_n = actuation.thrust_n;
        sample.torque_nm = actuation.torque_nm;
        sample.voltages_v = actuation.voltages_v;
        sample.saturation = actuation.saturation;
        sample
    }

    /// ‖Ŵ‖ per axis over the network's rows, computed again only after the weights (or the
    /// network) may have changed: every tick the MRAC adapts, never while the benchmark flies.
    fn weight_norms(&mut self) -> Vec3 {
        let rows = self.config.mrac.network.count();
        *self
            .weight_norms_n
            .get_or_insert_with(|| self.mrac.weight_norms_over(rows))
    }

    /// The sample of a tick before the laws run: what was measured and estimated, and nothing
    /// commanded yet.
    fn record(&self, input: &TickInput, est: &Estimate, setpoint: Setpoint) -> FlightSample {
        let t = input.time_s;
        FlightSample {
            tick: input.tick,
            time_s: t,
            state: self.state,
            failsafe: self.failsafe,
            mode: self.mode,
            setpoint,
            trajectory_time_s: t - self.player.start_time_s(),
            blending: self.player.is_blending(t),
            new_frame: est.new_frame,
            mocap_age_s: self.mocap_age_s(t),
            position_m: est.position_m,
            mocap_attitude: self.last_frame.map(|f| f.attitude),
            velocity_m_s: est.velocity_m_s,
            attitude: est.attitude,
            rate_rad_s: est.rate_rad_s,
            desired_attitude: self.attitude.last_desired,
            desired_rate_rad_s: Vec3::zeros(),
            ekf_rate_rad_s: self.ekf.rate_rad_s(),
            lpf_rate_rad_s: self.rate_lpf.rate_rad_s(),
            desired_force_n: Vec3::zeros(),
            adaptive_force_n: Vec3::zeros(),
            mrac_error: self.mrac.last_error,
            mrac_weight_norms_n: Vec3::zeros(),
            mrac_engaged: self.mrac.engaged,
            position_integral_m_s: self.position.integral_m_s,
            thrust_n: 0.0,
            torque_nm: Vec3::zeros(),
            voltages_v: [0.0; WING_COUNT],
            saturation: SaturationFlags::default(),
            ekf_running: self.ekf.is_running(),
            ekf_rejected: est.ekf_rejected,
            ekf_health: *self.ekf.health(),
            pre_arm: self.pre_arm(t),
        }
    }
}

/// Cosines of the tilt limits that the flight step compares `b3·n3` (or `|⟨q₁, q₂⟩|`) with
/// every tick, computed once per configuration.
#[derive(Debug, Clone, Copy)]
struct TiltCosines {
    /// `cos` of the tilt failsafe's limit.
    failsafe: f64,
    /// `cos` of the pre-arm check's level limit.
    pre_arm_level: f64,
    /// `cos` of half the pre-arm agreement angle.
    pre_arm_agreement: f64,
}

impl TiltCosines {
    fn of(config: &FlightConfig) -> Self {
        let fs = &config.failsafe;
        Self {
            failsafe: fs.tilt_limit_rad.cos(),
            pre_arm_level: fs.prearm_tilt_limit_rad.cos(),
            pre_arm_agreement: (0.5 * PREARM_AGREEMENT_RAD).cos(),
        }
    }
}

/// The translational part of a setpoint.
fn reference_of(sp: &Setpoint) -> PositionReference {
    PositionReference {
        position_m: sp.position_m,
        velocity_m_s: sp.velocity_m_s,
        acceleration_m_s2: sp.acceleration_m_s2,
    }
}
