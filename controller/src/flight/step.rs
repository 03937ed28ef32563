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
use crate::math::quat::same_hemisphere;
use crate::math::{Quat, Vec3, is_finite3};
use crate::mocap::MocapFrame;
use crate::trajectory::{BlendDuration, Setpoint, Trajectory, TrajectoryPlayer};
use crate::vehicle::WING_COUNT;
use crate::vehicle::aero::drag;

use super::config::{FailsafeAction, FlightConfig, Mode, PositionController, RateEstimator};
use super::sample::{FlightSample, SaturationFlags};
use super::supervisor::{FailsafeReason, FlightState, StateCommand, TransitionError, next_state};

mod commands;
mod safety;

use safety::setpoint_z_below;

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
    /// The vehicle is not ready (e.g. no fresh mocap or the estimator not warmed up).
    #[error("not ready: {0}")]
    NotReady(&'static str),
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
    last_saturated: bool,
    airborne: bool,
    features: RbfFeatures,
    features_ready: bool,
    desired_filter_time_s: Option<f64>,
    outliers_rejected: u64,
    /// Gains in force before a `set_config`, until the next step has re-based ξ.
    pending_gain_rebase: Option<PositionGains>,
    /// A controller switch (`true`: to the MRAC) whose ξ re-base the next step applies.
    pending_mrac_toggle: Option<bool>,
}

impl FlightController {
    /// A disarmed controller that will fly `mission` after take-off.
    #[must_use]
    pub fn new(config: FlightConfig, mode: Mode, mission: Trajectory) -> Self {
        Self {
            config,
            mode,
            state: FlightState::Disarmed,
            failsafe: None,
            failsafe_started_s: 0.0,
            failsafe_blind: false,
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
            last_saturated: false,
            airborne: false,
            features: [0.0; RBF_CAPACITY],
            features_ready: false,
            desired_filter_time_s: None,
            outliers_rejected: 0,
            pending_gain_rebase: None,
            pending_mrac_toggle: None,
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

    /// Runs one control tick.
    #[expect(
        clippy::too_many_lines,
        reason = "the tick reads top to bottom in DESIGN §3 order"
    )]
    pub fn step(&mut self, input: &TickInput) -> FlightSample {
        let t = input.time_s;
        let dt = self.config.dt_s;

        // 1–2. Mocap and both estimators.
        let new_frame = self.ingest(input.mocap);
        let cfg = &self.config;
        // The MEKF's torque input: τ_cmd through the nominal actuator lag (SPEC §1.1 τ_act), so
        // that the filter does not believe in torque the wings have not produced yet — and zero
        // until lift-off, while the legs' ground reaction (which the model lacks) cancels it.
        let lag = cfg.ekf_actuator_lag_s;
        self.realised_torque_nm = if !self.airborne {
            Vec3::zeros()
        } else if lag > 0.0 {
            self.realised_torque_nm
                + (self.last_torque_nm - self.realised_torque_nm) * (1.0 - (-dt / lag).exp())
        } else {
            self.last_torque_nm
        };
        let ekf_params = if self.airborne {
            &cfg.ekf
        } else {
            &cfg.ekf_ground
        };
        let drag_torque_nm = if cfg.ekf_drag_torque_input && self.airborne && self.ekf.is_running()
        {
            // The pendulum coupling of SPEC §1.2 from the nominal drag model in still air: the
            // torque the body feels from its own motion, which τ_cmd alone does not explain.
            let v = &cfg.vehicle;
            drag(
                v.drag_coeff_n_s_per_m,
                &v.drag_point_m,
                &self.ekf.attitude().to_rotation_matrix().into_inner(),
                &self.velocity_lpf.output(),
                &Vec3::zeros(),
                &self.ekf.rate_rad_s(),
            )
            .torque_body_nm
        } else {
            Vec3::zeros()
        };
        let _ = self
            .ekf
            .predict(ekf_params, &(self.realised_torque_nm + drag_torque_nm), dt);
        let mut ekf_rejected = false;
        if let Some(f) = new_frame {
            let age = (t - f.arrival_time_s).max(0.0) + cfg.assumed_latency_s;
            let ekf_params = if self.airborne {
                &cfg.ekf
            } else {
                &cfg.ekf_ground
            };
            ekf_rejected = matches!(
                self.ekf.update(ekf_params, &f.attitude, age),
                UpdateOutcome::RejectedByGate { .. }
            );
            let _ = self
                .rate_lpf
                .push(&cfg.rate_filter, &f.attitude, f.capture_time_s);
            let _ = self
                .velocity_lpf
                .push(&cfg.velocity_filter, &f.position_m, f.capture_time_s);
        }
        let frame = self.last_frame;
        let position = frame.map_or(Vec3::zeros(), |f| f.position_m);
        let velocity = self.velocity_lpf.output();
        let measured_q = frame.map_or(Quat::identity(), |f| {
            same_hemisphere(&f.attitude, &self.attitude.last_desired)
        });
        // Without mocap (blind descent) the held D(s) output would be a constant false rate: the
        // MEKF's prediction flies then whatever the mode, or, lacking it, no rate feedback.
        let blind_now = self.state == FlightState::Failsafe && self.failsafe_blind;
        let use_ekf =
            (self.mode.estimator == RateEstimator::Ekf || blind_now) && self.ekf.is_running();
        let (q_hat, w_hat) = if use_ekf {
            (self.ekf.attitude(), self.ekf.rate_rad_s())
        } else if blind_now {
            (measured_q, Vec3::zeros())
        } else {
            (measured_q, self.rate_lpf.rate_rad_s())
        };

        // 3. Failsafe checks while powered.
        let touching_down = self.state == FlightState::Landing && position.z < TOUCHDOWN_HEIGHT_M;
        if self.state.is_powered() && self.failsafe.is_none() && !touching_down {
            let fs = &cfg.failsafe;
            let reason = if self.mocap_age_s(t) > fs.mocap_stale_s {
                Some(FailsafeReason::MocapStale)
            } else if (0..3)
                .any(|i| position[i] < fs.geofence_min_m[i] || position[i] > fs.geofence_max_m[i])
            {
                Some(FailsafeReason::Geofence)
            } else if (q_hat * Vec3::z()).z < fs.tilt_limit_rad.cos() {
                Some(FailsafeReason::Tilt)
            } else if !(is_finite3(&position) && is_finite3(&velocity) && is_finite3(&w_hat)) {
                Some(FailsafeReason::NonFinite)
            } else {
                None
            };
            if let Some(reason) = reason {
                self.enter_failsafe(reason, t, &position);
            }
        } else if self.state == FlightState::Failsafe {
            // A position-controlled descent still needs the mocap and finite numbers: losing
            // either turns it into the blind descent, or a kill.
            let finite = is_finite3(&position) && is_finite3(&velocity) && is_finite3(&w_hat);
            if !finite {
                self.failsafe = Some(FailsafeReason::NonFinite);
                self.state = FlightState::Killed;
            } else if !self.failsafe_blind && self.mocap_age_s(t) > cfg.failsafe.mocap_stale_s {
                self.failsafe = Some(FailsafeReason::MocapStale);
                self.failsafe_blind = true;
                self.failsafe_started_s = t;
            }
        }
        if matches!(self.state, FlightState::Killed | FlightState::Landed) {
            // Back on the ground (or falling): the estimators use their ground models again.
            self.airborne = false;
        }
        let cfg = &self.config;

        // 4. Automatic phase changes.
        if self.state == FlightState::TakingOff && self.player.is_finished(t) {
            self.state = FlightState::Flying;
            if let Some(mission) = self.mission.take() {
                // The take-off trajectory it replaces holds no heap memory.
                drop(self.player.switch_to(t, mission, cfg.phases.transfer));
            }
            if cfg.mrac.params.resync_on_mode_change && self.mrac.engaged {
                self.mrac.request_resync();
            }
        } else if self.state == FlightState::Landing
            && (self.player.is_finished(t)
                || (position.z < TOUCHDOWN_HEIGHT_M
                    && setpoint_z_below(&self.player, t, TOUCHDOWN_HEIGHT_M)))
        {
            // Touchdown: the legs carry the weight, so the motors stop (and a tilt on the ground
            // is not a flight failsafe).
            self.state = FlightState::Landed;
        }
        let descent_over = self.state == FlightState::Failsafe
            && if self.failsafe_blind {
                t - self.failsafe_started_s >= BLIND_DESCENT_DURATION_S
            } else {
                self.player.is_finished(t)
            };

        let setpoint = self.player.sample(t);
        let mut sample = FlightSample {
            tick: input.tick,
            time_s: t,
            state: self.state,
            failsafe: self.failsafe,
            mode: self.mode,
            setpoint,
            trajectory_time_s: t - self.player.start_time_s(),
            blending: self.player.is_blending(t),
            new_frame: new_frame.is_some(),
            mocap_age_s: self.mocap_age_s(t),
            position_m: position,
            velocity_m_s: velocity,
            attitude: q_hat,
            rate_rad_s: w_hat,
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
            ekf_rejected,
            ekf_health: *self.ekf.health(),
        };
        if !self.state.is_powered() || descent_over {
            // Nothing flies, so there is nothing to keep bumpless: the next flight starts afresh.
            self.pending_gain_rebase = None;
            self.pending_mrac_toggle = None;
            sample.mrac_weight_norms_n = self.mrac.weight_norms();
            self.last_torque_nm = Vec3::zeros();
            return sample;
        }
        let cfg = &self.config;

        // 5. Position law with the MRAC.
        let reference = reference_of(&setpoint);
        // x = [r; ṙ] only changes when a frame arrives: evaluate the 40 Gaussians at 500 Hz.
        if new_frame.is_some() || !self.features_ready {
            cfg.mrac
                .network
                .evaluate(&rbf_input(&position, &velocity), &mut self.features);
            self.features_ready = true;
        }
        let mrac_on = self.mode.controller == PositionController::Mrac;
        // Ŵᵀφ is evaluated in every mode (and kept in `last_force_n`), so that a switch to the
        // MRAC can absorb it into ξ bumplessly; the benchmark applies none of it.
        let f_ad_model = self.mrac.force(&cfg.mrac, &self.features);
        let f_ad = if mrac_on { f_ad_model } else { Vec3::zeros() };
        // Bumpless changes (DESIGN §4): re-base ξ so that this tick's f_d is what the old gains
        // or the old controller would have commanded.
        if let Some(old) = self.pending_gain_rebase.take() {
            let (r_e, v_e) = reference.errors(&position, &velocity);
            self.position
                .rebase_for_new_gains(&old, &cfg.position.gains, &r_e, &v_e);
        }
        if let Some(now_mrac) = self.pending_mrac_toggle.take() {
            let delta = if now_mrac { f_ad_model } else { -f_ad_model };
            self.position.integral_m_s += delta.component_div(&cfg.position.gains.ki_n_per_m_s);
        }
        let frozen = cfg.anti_windup && self.last_saturated;
        let out = self.position.step(
            &cfg.position,
            &reference,
            &position,
            &velocity,
            &f_ad,
            self.airborne && !frozen,
            dt,
        );
        let weight = cfg.vehicle.weight_n();
        let thrust_estimate = out.desired_force_n.dot(&(q_hat * Vec3::z()));
        let mp = &cfg.mrac.params;
        if !self.mrac.engaged
            && self.mrac.detect_liftoff(
                &cfg.mrac,
                position.z,
                thrust_estimate,
                weight,
                &out.error_state,
                dt,
            )
        {
            self.airborne = true;
        }
        {
            // The reference model runs in every mode (SPEC §3.3 rule 4); only the MRAC adapts,
            // and never near the ground (contact forces are not a disturbance to learn).
            let landing_low =
                self.state == FlightState::Landing && position.z < mp.landing_freeze_height_m;
            let near_ground = position.z < mp.engage_height_m;
            let saturated = mp.freeze_on_saturation && self.last_saturated;
            let allow = mrac_on
                && self.airborne
                && !landing_low
                && !near_ground
                && !saturated
                && self.state != FlightState::Failsafe;
            self.mrac.adapt(
                &cfg.mrac,
                &cfg.position,
                &self.features,
                &out.error_state,
                allow,
                dt,
            );
        }

        // 6. Desired attitude and its rate.
        let (blind, f_d) = if self.state == FlightState::Failsafe && self.failsafe_blind {
            let left = 1.0 - (t - self.failsafe_started_s) / BLIND_DESCENT_DURATION_S;
            (
                true,
                Vec3::new(
                    0.0,
                    0.0,
                    BLIND_DESCENT_THRUST_FRACTION * weight * left.max(0.0),
                ),
            )
        } else {
            (false, out.desired_force_n)
        };
        let desired = desired_attitude(
            &cfg.attitude,
            &f_d,
            setpoint.yaw_rad,
            &self.attitude.last_desired,
        );
        if new_frame.is_some() {
            // The constant-rate model keeps ω̂_d constant between its 500-Hz updates, so one
            // prediction per frame over the whole interval is the same as four at 2 kHz.
            match self.desired_filter_time_s.map(|t0| t - t0) {
                Some(gap_s) if gap_s > 0.0 && gap_s <= DESIRED_FILTER_MAX_GAP_S => {
                    let _ = self.ekf_desired.predict(&cfg.ekf_desired, &(), gap_s);
                }
                Some(_) => self.ekf_desired.reset(),
                None => {}
            }
            let _ = self
                .ekf_desired
                .update(&cfg.ekf_desired, &desired.attitude, 0.0);
            self.desired_filter_time_s = Some(t);
            let _ = self
                .desired_lpf
                .push(&cfg.desired_rate_filter, &desired.attitude, t);
        }
        let w_d = if blind {
            Vec3::zeros()
        } else if use_ekf && self.ekf_desired.is_running() {
            self.ekf_desired.rate_rad_s()
        } else {
            self.desired_lpf.rate_rad_s()
        };

        // 7. Attitude law and mixer.
        let att = self.attitude.step(
            &cfg.attitude,
            &f_d,
            &q_hat,
            &w_hat,
            &desired.attitude,
            &w_d,
            self.airborne,
            dt,
        );
        let mixed = mix(&cfg.mixer, att.thrust_n, &att.torque_nm);
        let saturation = SaturationFlags {
            thrust: att.thrust_saturated,
            torque: att.torque_saturated,
            tilt: desired.tilt_limited,
            mixer: mixed.saturation.active(),
        };
        self.last_saturated = saturation.any();
        if mixed.voltages_v.iter().any(|v| !v.is_finite()) {
            self.state = FlightState::Killed;
            self.last_torque_nm = Vec3::zeros();
            sample.state = FlightState::Killed;
            return sample;
        }
        // The MEKF is driven by the torque the mixer could actually realise.
        self.last_torque_nm = mixed.torque_nm;

        sample.desired_attitude = desired.attitude;
        sample.desired_rate_rad_s = w_d;
        sample.desired_force_n = f_d;
        sample.adaptive_force_n = f_ad;
        sample.mrac_error = self.mrac.last_error;
        sample.mrac_weight_norms_n = self.mrac.weight_norms();
        sample.mrac_engaged = self.mrac.engaged;
        sample.position_integral_m_s = self.position.integral_m_s;
        sample.thrust_n = att.thrust_n;
        sample.torque_nm = att.torque_nm;
        sample.voltages_v = mixed.voltages_v;
        sample.saturation = saturation;
        sample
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
