//! The simulated Bee++ (SPEC §1) in the environment of a [`Scenario`] (SPEC §5).
//!
//! [`Plant`] integrates the rigid body of SPEC §1.2 with RK4 at `substeps_per_tick` physics steps
//! per control tick near the ground (default 5 × 0.1 ms at the 0.5 ms tick) and
//! `free_flight_substeps_per_tick` above it (default one 0.5-ms step), driven by the four wing voltages held
//! over the tick. It owns the true vehicle drawn for the flight ([`TruthParams`]), the actuator
//! envelopes (§1.3), drag (§1.2), ground contact (§1.5), the disturbances D1–D11 (§5) and the
//! simulated mocap (§0, §6.1) that produces [`MocapFrame`]s.
//!
//! The robot starts at rest on the ground at r = [0, 0, 0] (or its drawn take-off placement)
//! with zero thrust (SPEC §1.5).
//! [`Plant::step`] and [`Plant::poll_mocap`] do not allocate. If the state ever becomes
//! non-finite the plant keeps its last finite state, flags [`Plant::diverged`] and stops
//! integrating (the clock still advances; no more mocap frames are captured).
//!
//! Modules: [`rigid_body`], [`actuators`], [`aero`], [`ground`], [`wind`], [`torque_drift`],
//! [`disturbances`],
//! [`true_vehicle`] (per-flight draws), [`mocap_model`].

pub mod actuators;
pub mod disturbances;
pub mod ground;
mod loads;
pub mod mocap_model;
pub mod rigid_body;
pub mod torque_drift;
pub mod true_vehicle;
pub mod wind;

use serde::{Deserialize, Serialize};

use crate::scenario::Scenario;
use controller::math::memo::Memo;
use controller::math::rng::Rng;
use controller::math::{Quat, Vec3};
use controller::mocap::MocapFrame;
use controller::validate::FieldError;
use controller::vehicle::{VehicleParams, WING_COUNT};

use actuators::{ActuatorParams, ActuatorState, LagFactors};
use ground::{GroundParams, GroundState, update_anchors};
use loads::{LoadBreakdown, LoadInputs, evaluate};
use mocap_model::{MocapModel, MocapParams, MocapStats};
pub use rigid_body::RigidBodyState;
use rigid_body::{RigidBodyParams, rk4_step};
use torque_drift::TorqueDriftModel;
pub use true_vehicle::TruthParams;
use true_vehicle::streams;
use wind::WindModel;

/// Tolerance when comparing capture times with physics-step ends, s.
const TIME_EPS_S: f64 = 1e-9;

/// The loads acting on the body at the end of the last step (stroke-averaged; for logging).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PlantWrench {
    /// True thrust along b3 including ground effect, N.
    pub thrust_n: f64,
    /// True actuator torque `M_true L` (τ1, τ2, τ3), body frame, N·m.
    pub actuator_torque_nm: Vec3,
    /// Delivered lift of each wing (FL, BL, BR, FR), N.
    pub wing_lift_n: [f64; WING_COUNT],
    /// Aerodynamic drag force, body frame, N.
    pub aero_force_body_n: Vec3,
    /// Aerodynamic drag torque, body frame, N·m.
    pub aero_torque_nm: Vec3,
    /// External disturbance force (D1 tether), 𝒩, N.
    pub disturbance_force_world_n: Vec3,
    /// Disturbance torque (D1 tether + D3 bias + D6 vibration + D11 drift), body frame, N·m.
    pub disturbance_torque_nm: Vec3,
    /// D6 vibration force along b3, N.
    pub vibration_force_n: f64,
    /// Ground contact force, 𝒩, N.
    pub ground_force_world_n: Vec3,
    /// Ground contact torque, body frame, N·m.
    pub ground_torque_nm: Vec3,
    /// Wind velocity, 𝒩, m/s.
    pub wind_m_s: Vec3,
}

impl PlantWrench {
    fn from_breakdown(b: &LoadBreakdown, wing_lift_n: [f64; WING_COUNT], wind_m_s: Vec3) -> Self {
        Self {
            thrust_n: b.thrust_n,
            actuator_torque_nm: b.actuator_torque_nm,
            wing_lift_n,
            aero_force_body_n: b.drag.force_body_n,
            aero_torque_nm: b.drag.torque_body_nm,
            disturbance_force_world_n: b.tether.force_world_n,
            disturbance_torque_nm: b.tether.torque_body_nm
                + b.bias_torque_nm
                + b.drift_torque_nm
                + b.vibration_torque_nm,
            vibration_force_n: b.vibration_force_n,
            ground_force_world_n: b.contact.force_world_n,
            ground_torque_nm: b.contact.torque_body_nm,
            wind_m_s,
        }
    }
}

/// Equal-wing voltage amplitude at which the nominal map balances the nominal weight, V
/// (`4 cos β k_L V² = m g`, mean gain of the four wings).
#[must_use]
pub fn nominal_hover_voltage_v(vehicle: &VehicleParams) -> f64 {
    let k_mean = vehicle.lift_gain_n_per_v2.iter().sum::<f64>() / WING_COUNT as f64;
    let per_wing_lift_n =
        vehicle.weight_n() / (WING_COUNT as f64 * vehicle.wings.stroke_tilt_rad.cos());
    (per_wing_lift_n / k_mean).sqrt()
}

/// The simulated Bee++ with its environment; see the module documentation.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Plant {
    scenario: Scenario,
    truth: TruthParams,
    body_params: RigidBodyParams,
    actuator_params: ActuatorParams,
    ground_params: GroundParams,
    state: RigidBodyState,
    actuators: ActuatorState,
    ground: GroundState,
    wind: WindModel,
    torque_drift: TorqueDriftModel,
    mocap: MocapModel,
    time_s: f64,
    legs_in_contact: usize,
    diverged: bool,
    /// The envelope lag's factors by substep length (the same every tick of a flight).
    #[serde(skip)]
    lag_factors: Memo<1, LagFactors>,
}

impl Plant {
    /// A plant for the nominal vehicle in `scenario`, with every per-flight truth perturbation
    /// drawn from `seed` (one independent stream per disturbance). The robot stands at rest on
    /// the ground at the origin with zero thrust, at t = 0.
    ///
    /// # Errors
    /// [`FieldError`] if the scenario or the nominal vehicle (fields `vehicle.*`) is invalid.
    pub fn new(
        nominal: &VehicleParams,
        scenario: &Scenario,
        seed: u64,
    ) -> Result<Self, FieldError> {
        scenario.validate()?;
        controller::vehicle::validate(nominal)?;
        let root = Rng::new(seed);
        let truth = TruthParams::draw(nominal, scenario, &root);
        let body_params = RigidBodyParams::new(truth.vehicle.mass_kg, truth.inertia_kg_m2)
            .ok_or_else(|| FieldError::NotPositiveDefinite {
                field: "vehicle.inertia_diag_kg_m2".to_owned(),
            })?;
        let dyn_cfg = &scenario.actuator_dynamics;
        let dac_step_v = if dyn_cfg.enabled && dyn_cfg.dac_bits > 0 {
            nominal.voltage_max_v / (2f64.powf(f64::from(dyn_cfg.dac_bits)) - 1.0)
        } else {
            0.0
        };
        let actuator_params = ActuatorParams {
            voltage_max_v: nominal.voltage_max_v,
            dac_step_v,
            lift_gain_n_per_v2: truth.vehicle.lift_gain_n_per_v2,
            lift_gain_drift_rel_per_s: truth.lift_gain_drift_rel_per_s,
            lift_offset_n: truth.lift_offset_n,
            offset_engaged_lift_n: nominal.weight_n()
                / (WING_COUNT as f64 * nominal.wings.stroke_tilt_rad.cos()),
            time_constant_s: truth.actuator_time_constant_s,
            lag_enabled: dyn_cfg.enabled,
            mixing_matrix: truth.mixing_matrix,
        };
        let ground_params = GroundParams::new(&scenario.ground, truth.vehicle.mass_kg);
        let mocap = MocapModel::new(
            MocapParams::new(scenario, truth.mocap_frame_error),
            root.fork(streams::MOCAP_NOISE),
            root.fork(streams::MOCAP_LINK),
            root.fork(streams::HEMISPHERE),
        );
        let mut plant = Self {
            scenario: *scenario,
            truth,
            body_params,
            actuator_params,
            ground_params,
            state: RigidBodyState::default(),
            actuators: ActuatorState::default(),
            ground: GroundState::default(),
            wind: WindModel::new(&scenario.wind, root.fork(streams::WIND)),
            torque_drift: TorqueDriftModel::new(
                &scenario.torque_drift,
                root.fork(streams::TORQUE_DRIFT),
            ),
            mocap,
            time_s: 0.0,
            legs_in_contact: 0,
            diverged: false,
            lag_factors: Memo::new(),
        };
        plant.set_state(RigidBodyState {
            position_m: truth.placement_m,
            ..RigidBodyState::default()
        });
        Ok(plant)
    }

    /// This plant started from `state` instead of standing at the origin (tests, drop tests).
    #[must_use]
    pub fn with_initial_state(mut self, state: RigidBodyState) -> Self {
        self.set_state(state);
        self
    }

    /// Replaces the body state (time unchanged); ground contact memory is reset. A non-finite
    /// state marks the plant diverged.
    pub fn set_state(&mut self, state: RigidBodyState) {
        self.state = state;
        self.ground = GroundState::default();
        self.diverged = !state.is_finite();
        if !self.diverged {
            self.legs_in_contact = self.update_contacts();
        }
    }

    /// Integrates one control tick of `tick_dt_s` (s) with the wing amplitudes `voltages_v` (V;
    /// FL, BL, BR, FR) held constant. The drive electronics can only produce [0, V_max]: commands
    /// are clamped there (non-finite → 0 V), which is a physical limit, not a controller feature.
    /// A non-finite or non-positive `tick_dt_s` does nothing.
    pub fn step(&mut self, voltages_v: &[f64; WING_COUNT], tick_dt_s: f64) {
        if !(tick_dt_s.is_finite() && tick_dt_s > 0.0) {
            return;
        }
        let start_s = self.time_s;
        if !self.diverged {
            self.actuator_params
                .apply_voltages(&mut self.actuators, voltages_v);
            let substeps = self.substeps_for_this_tick();
            let h = tick_dt_s / f64::from(substeps);
            let params = &self.actuator_params;
            let lag = self.lag_factors.get([h], |[h]| params.lag_over(h));
            for k in 0..substeps {
                let t0 = start_s + f64::from(k) * h;
                if !self.substep(t0, h, &lag) {
                    self.diverged = true;
                    break;
                }
            }
            // The OU wind and drift move once per control tick (0.5 ms ≪ their 0.5-s and 5-s
            // correlation times): held over the tick's substeps, three normal draws per tick each.
            self.wind.advance(tick_dt_s);
            self.torque_drift.advance(tick_dt_s);
        }
        self.time_s = start_s + tick_dt_s;
    }

    /// `physics.substeps_per_tick` near the ground or with D6 vibration, else the free-flight
    /// count (see [`crate::scenario::PhysicsConfig`]).
    fn substeps_for_this_tick(&self) -> u32 {
        let physics = &self.scenario.physics;
        let stiff = self.scenario.vibration.enabled
            || self.legs_in_contact > 0
            || self.state.position_m.z < physics.stiff_below_height_m;
        if stiff {
            physics.substeps_per_tick
        } else {
            physics.free_flight_substeps_per_tick
        }
    }

    /// One physics step from `t0` of length `h`; false if the result was not finite.
    fn substep(&mut self, t0: f64, h: f64, lag: &LagFactors) -> bool {
        let lifts = self.actuator_params.advance(&mut self.actuators, t0, lag);
        let inputs = self.load_inputs(&lifts, self.wind.velocity_m_s(t0));
        let next = rk4_step(&self.body_params, &self.state, t0, h, |t, x| {
            let rotation = x.rotation();
            evaluate(&inputs, t, x, &rotation).body_loads(&rotation)
        });
        if !next.is_finite() {
            return false;
        }
        let t1 = t0 + h;
        while self.mocap.next_capture_time_s() <= t1 + TIME_EPS_S {
            let alpha = ((self.mocap.next_capture_time_s() - t0) / h).clamp(0.0, 1.0);
            let position = self.state.position_m.lerp(&next.position_m, alpha);
            let attitude = nlerp(&self.state.attitude, &next.attitude, alpha);
            self.mocap.capture(&position, &attitude);
        }
        self.state = next;
        self.legs_in_contact = self.update_contacts();
        true
    }

    /// What the loads depend on besides the pose and time, with the wings' `lifts` and the
    /// wind `wind_m_s`.
    fn load_inputs(&self, lifts: &[f64; WING_COUNT], wind_m_s: Vec3) -> LoadInputs<'_> {
        LoadInputs {
            truth: &self.truth,
            scenario: &self.scenario,
            ground: &self.ground_params,
            ground_state: &self.ground,
            wind_m_s,
            drift_torque_nm: self.torque_drift.torque_nm(),
            actuator_wrench: self.actuator_params.wrench(lifts),
        }
    }

    fn update_contacts(&mut self) -> usize {
        let s = &self.state;
        update_anchors(
            &self.ground_params,
            &mut self.ground,
            &s.attitude,
            &s.position_m,
            &s.velocity_m_s,
            &s.body_rate_rad_s,
        )
    }

    /// True body state at [`Plant::time_s`].
    #[must_use]
    pub fn state(&self) -> &RigidBodyState {
        &self.state
    }

    /// Flight clock, s (0 at construction).
    #[must_use]
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// The newest mocap frame that has arrived by [`Plant::time_s`] and was not yet returned;
    /// `None` if there is none (one frame per mocap period when nothing is dropped).
    pub fn poll_mocap(&mut self) -> Option<MocapFrame> {
        self.mocap.poll(self.time_s)
    }

    /// True loads at the end of the last step (for logging), evaluated when asked: a flight
    /// that does not log them does not pay a fifth load evaluation per tick.
    #[must_use]
    pub fn wrench(&self) -> PlantWrench {
        let lifts = self.actuator_params.delivered_lifts_n(&self.actuators);
        let wind_m_s = self.wind.velocity_m_s(self.time_s);
        let inputs = self.load_inputs(&lifts, wind_m_s);
        let rotation = self.state.rotation();
        let b = evaluate(&inputs, self.time_s, &self.state, &rotation);
        PlantWrench::from_breakdown(&b, lifts, wind_m_s)
    }

    /// The true vehicle drawn for this flight.
    #[must_use]
    pub fn truth(&self) -> &TruthParams {
        &self.truth
    }

    /// True while at least one leg presses on the ground.
    #[must_use]
    pub fn is_on_ground(&self) -> bool {
        self.legs_in_contact > 0
    }

    /// Number of legs pressing on the ground (0–4).
    #[must_use]
    pub fn legs_in_contact(&self) -> usize {
        self.legs_in_contact
    }

    /// True once the state became non-finite; the plant then no longer integrates.
    #[must_use]
    pub fn diverged(&self) -> bool {
        self.diverged
    }

    /// The scenario this plant runs.
    #[must_use]
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Amplitudes applied in the last tick after clamping and quantization, V.
    #[must_use]
    pub fn applied_voltages_v(&self) -> [f64; WING_COUNT] {
        self.actuators.applied_voltage_v
    }

    /// The D11 drifting torque now at hover thrust, body frame, N·m (zero when disabled).
    #[must_use]
    pub fn drift_torque_nm(&self) -> Vec3 {
        self.torque_drift.torque_nm()
    }

    /// Wind velocity now, 𝒩, m/s.
    #[must_use]
    pub fn wind_m_s(&self) -> Vec3 {
        self.wind.velocity_m_s(self.time_s)
    }

    /// Mocap counters (captured, dropped, outliers, delivered).
    #[must_use]
    pub fn mocap_stats(&self) -> MocapStats {
        self.mocap.stats()
    }

    /// True mass, inertia and inverse inertia used by the integrator.
    #[must_use]
    pub fn rigid_body_params(&self) -> &RigidBodyParams {
        &self.body_params
    }
}

/// Normalised linear interpolation of two nearby attitudes (same hemisphere first).
fn nlerp(a: &Quat, b: &Quat, alpha: f64) -> Quat {
    let b = controller::math::quat::same_hemisphere(b, a);
    Quat::new_normalize(a.into_inner() * (1.0 - alpha) + b.into_inner() * alpha)
}
