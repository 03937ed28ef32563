//! Sum of all loads on the body at one instant (SPEC §1.2):
//!
//! ```text
//! f_N = R (f_t·GE(z) + f_vib) b3 + R f_aero,B + f_tether + f_ground
//! τ_B = τ_act + τ_aero + τ_vib + τ_bias + τ_tether + τ_ground
//! ```
//!
//! The actuator wrench is held over a physics step (its lift is the exact step average, see
//! [`super::actuators`]); everything that depends on the pose is re-evaluated at each RK4 stage.

use nalgebra::Vector4;

use crate::scenario::Scenario;
use controller::math::{Mat3, Vec3};

use super::disturbances::{
    TetherLoads, bias_torque_nm, ground_effect_factor, tether_loads, vibration_loads,
};
use super::ground::{ContactLoads, GroundParams, GroundState, contact_loads};
use super::rigid_body::{BodyLoads, RigidBodyState};
use super::true_vehicle::TruthParams;
use controller::vehicle::aero::{DragLoads, drag};

/// What the loads depend on besides the pose and time.
pub(crate) struct LoadInputs<'a> {
    pub truth: &'a TruthParams,
    pub scenario: &'a Scenario,
    pub ground: &'a GroundParams,
    pub ground_state: &'a GroundState,
    /// Wind, 𝒩, m/s.
    pub wind_m_s: Vec3,
    /// D11 drifting torque at hover thrust, body, N·m.
    pub drift_torque_nm: Vec3,
    /// Actuator wrench `[f_t (N), τ (N·m)]` before ground effect.
    pub actuator_wrench: Vector4<f64>,
}

/// Every load term, for integration and logging.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct LoadBreakdown {
    /// Thrust along b3 including ground effect, N.
    pub thrust_n: f64,
    /// Actuator torque, body, N·m.
    pub actuator_torque_nm: Vec3,
    pub drag: DragLoads,
    pub tether: TetherLoads,
    /// D3 bias torque, body, N·m.
    pub bias_torque_nm: Vec3,
    /// D11 drifting torque, body, N·m.
    pub drift_torque_nm: Vec3,
    /// D6 force along b3, N.
    pub vibration_force_n: f64,
    /// D6 torque, body, N·m.
    pub vibration_torque_nm: Vec3,
    pub contact: ContactLoads,
}

impl LoadBreakdown {
    /// Net non-gravity force (𝒩) and torque (body) for `rotation` = R(q_NB).
    pub fn body_loads(&self, rotation: &Mat3) -> BodyLoads {
        let body_force =
            Vec3::new(0.0, 0.0, self.thrust_n + self.vibration_force_n) + self.drag.force_body_n;
        BodyLoads {
            force_world_n: rotation * body_force
                + self.tether.force_world_n
                + self.contact.force_world_n,
            torque_body_nm: self.actuator_torque_nm
                + self.drag.torque_body_nm
                + self.tether.torque_body_nm
                + self.bias_torque_nm
                + self.drift_torque_nm
                + self.vibration_torque_nm
                + self.contact.torque_body_nm,
        }
    }
}

/// All loads at time `t_s` for pose `x` with `rotation` = R(x.attitude).
pub(crate) fn evaluate(
    inputs: &LoadInputs<'_>,
    t_s: f64,
    x: &RigidBodyState,
    rotation: &Mat3,
) -> LoadBreakdown {
    let truth = inputs.truth;
    let scenario = inputs.scenario;
    let vehicle = &truth.vehicle;
    let weight_n = truth.weight_n();
    let actuator_thrust_n = inputs.actuator_wrench[0];
    let thrust_n =
        actuator_thrust_n * ground_effect_factor(&scenario.ground_effect, x.position_m.z);
    let actuator_torque_nm = inputs.actuator_wrench.fixed_rows::<3>(1).into_owned();
    let drag = drag(
        vehicle.drag_coeff_n_s_per_m,
        &vehicle.drag_point_m,
        rotation,
        &x.velocity_m_s,
        &inputs.wind_m_s,
        &x.body_rate_rad_s,
    );
    let tether = tether_loads(&scenario.tether, &x.position_m, &x.attitude, rotation);
    // D11 scales with thrust like D3: a misalignment torque exists only while the wings lift.
    let drift_torque_nm = bias_torque_nm(&inputs.drift_torque_nm, actuator_thrust_n, weight_n);
    let bias_torque_nm = bias_torque_nm(&truth.torque_bias_nm, actuator_thrust_n, weight_n);
    let (vibration_force_n, vibration_torque_nm) = if scenario.vibration.enabled {
        vibration_loads(
            &truth.vibration,
            vehicle.flapping_hz,
            t_s,
            actuator_thrust_n,
            weight_n,
        )
    } else {
        (0.0, Vec3::zeros())
    };
    let contact = contact_loads(
        inputs.ground,
        inputs.ground_state,
        rotation,
        &x.position_m,
        &x.velocity_m_s,
        &x.body_rate_rad_s,
    );
    LoadBreakdown {
        thrust_n,
        actuator_torque_nm,
        drag,
        tether,
        bias_torque_nm,
        drift_torque_nm,
        vibration_force_n,
        vibration_torque_nm,
        contact,
    }
}
