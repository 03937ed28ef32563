//! Deterministic external and internal disturbances of SPEC §5 evaluated at one instant; the
//! random parts are drawn once per flight in [`super::truth`] and the wind lives in
//! [`super::wind`].
//!
//! * D1 tether: `f = −k_tet (r − r_anchor) − w_wire ℓ n3` applied at `r_att` (torque
//!   `r_att × Rᵀ f`), plus the optional angular stiffness `τ = −k_θ [φ, θ, 0]`.
//! * D3 torque bias: `τ_bias · f_t/(m g)`. A misalignment torque exists only while the wings
//!   produce thrust; at hover it is the drawn constant, on the ground with the wings off it is 0.
//! * D6 vibration: `(f_t/(m g)) [a_f sin(2π f t + φ1) + a_2f sin(4π f t + φ2)]` as body torque and
//!   `κ f_t sin(4π f t + φ3)` along b3 (SPEC §1.4 equivalent form).
//! * D10 ground effect: thrust multiplier `1 + g exp(−z/h)` with z the CoM height (≥ 0).

use std::f64::consts::TAU;

use crate::scenario::{GroundEffectConfig, TetherConfig};
use controller::math::quat::euler_zyx;
use controller::math::{Mat3, Quat, Vec3};

use super::true_vehicle::VibrationTruth;

/// Tether loads.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TetherLoads {
    /// Tether force, 𝒩, N.
    pub force_world_n: Vec3,
    /// Tether torque about the CoM, body frame, N·m.
    pub torque_body_nm: Vec3,
}

/// D1 tether loads for the CoM at `position_m` (𝒩, m) with attitude `attitude` = q_NB;
/// `rotation` = R(q_NB). Zero when disabled.
#[must_use]
pub fn tether_loads(
    config: &TetherConfig,
    position_m: &Vec3,
    attitude: &Quat,
    rotation: &Mat3,
) -> TetherLoads {
    if !config.enabled {
        return TetherLoads::default();
    }
    let force_world_n = -config.stiffness_n_per_m * (position_m - config.anchor_world_m)
        - Vec3::new(0.0, 0.0, config.wire_weight_n);
    let mut torque_body_nm = config
        .attachment_point_body_m
        .cross(&rotation.tr_mul(&force_world_n));
    if config.angular_stiffness_nm_per_rad > 0.0 {
        let euler = euler_zyx(attitude);
        torque_body_nm -= config.angular_stiffness_nm_per_rad * Vec3::new(euler.x, euler.y, 0.0);
    }
    TetherLoads {
        force_world_n,
        torque_body_nm,
    }
}

/// D3 bias torque at thrust `thrust_n` for a vehicle of weight `weight_n`, body frame, N·m.
#[must_use]
pub fn bias_torque_nm(torque_bias_nm: &Vec3, thrust_n: f64, weight_n: f64) -> Vec3 {
    torque_bias_nm * (thrust_n / weight_n)
}

/// D6 vibration at `t_s` for thrust `thrust_n`: (force along b3 in N, body torque in N·m).
#[must_use]
pub fn vibration_loads(
    vibration: &VibrationTruth,
    flapping_hz: f64,
    t_s: f64,
    thrust_n: f64,
    weight_n: f64,
) -> (f64, Vec3) {
    let phase = TAU * flapping_hz * t_s;
    let [p1, p2, p3] = vibration.phases_rad;
    let scale = thrust_n / weight_n;
    let torque = (vibration.torque_at_f_nm * (phase + p1).sin()
        + vibration.torque_at_2f_nm * (2.0 * phase + p2).sin())
        * scale;
    let force = vibration.force_at_2f_rel_thrust * thrust_n * (2.0 * phase + p3).sin();
    (force, torque)
}

/// D10 thrust multiplier at CoM height `height_m` (m); 1 when disabled.
#[must_use]
pub fn ground_effect_factor(config: &GroundEffectConfig, height_m: f64) -> f64 {
    if !config.enabled {
        return 1.0;
    }
    1.0 + config.thrust_gain * (-height_m.max(0.0) / config.decay_height_m).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wire_weight_below_the_com_gives_no_torque_when_level() {
        let c = TetherConfig {
            enabled: true,
            ..TetherConfig::default()
        };
        let q = Quat::identity();
        let t = tether_loads(&c, &Vec3::zeros(), &q, &Mat3::identity());
        assert!((t.force_world_n.z + c.wire_weight_n).abs() < 1e-18);
        assert!(t.torque_body_nm.norm() < 1e-24);
    }

    #[test]
    fn tether_below_the_com_rights_a_rolled_body() {
        // The hanging wire acts like a pendulum weight below the CoM: it rolls the body back.
        let c = TetherConfig {
            enabled: true,
            ..TetherConfig::default()
        };
        let q = controller::math::quat::from_euler_zyx(0.2, 0.0, 0.0);
        let r = q.to_rotation_matrix().into_inner();
        let t = tether_loads(&c, &Vec3::zeros(), &q, &r);
        assert!(t.torque_body_nm.x < 0.0);
    }

    #[test]
    fn ground_effect_adds_ten_percent_at_the_ground_and_fades() {
        let c = GroundEffectConfig {
            enabled: true,
            ..GroundEffectConfig::default()
        };
        assert!((ground_effect_factor(&c, 0.0) - 1.1).abs() < 1e-15);
        assert!((ground_effect_factor(&c, 5e-3) - (1.0 + 0.1 / std::f64::consts::E)).abs() < 1e-15);
        assert!(ground_effect_factor(&c, 0.1) < 1.0 + 1e-9);
    }
}
