//! Rigid-body equations of SPEC §1.2, integrated with classical RK4 on `(r, v, q, ω)` and the
//! quaternion renormalised after every step.
//!
//! ```text
//! ṙ = v,   m v̇ = f_N − m g n3,   q̇ = ½ q ⊗ [0, ω],   J ω̇ = τ_B − ω × (J ω)
//! ```
//!
//! `f_N` (all non-gravity forces, 𝒩) and `τ_B` (all torques, body frame) come from a loads
//! callback evaluated at each RK4 stage.

use nalgebra::Quaternion;
use serde::{Deserialize, Serialize};

use controller::math::{GRAVITY_M_S2, Mat3, Quat, Vec3};

pub use controller::vehicle::RigidBodyState;

/// True mass properties used by the integrator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RigidBodyParams {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Inertia about the CoM, body frame, kg·m² (symmetric positive definite).
    pub inertia_kg_m2: Mat3,
    /// Inverse of `inertia_kg_m2`, 1/(kg·m²).
    pub inertia_inv: Mat3,
}

impl RigidBodyParams {
    /// Parameters from mass (kg) and inertia (kg·m², body); `None` if J is not invertible.
    #[must_use]
    pub fn new(mass_kg: f64, inertia_kg_m2: Mat3) -> Option<Self> {
        let inertia_inv = inertia_kg_m2.try_inverse()?;
        Some(Self {
            mass_kg,
            inertia_kg_m2,
            inertia_inv,
        })
    }

    /// Rotational kinetic energy ½ ωᵀ J ω, J.
    #[must_use]
    pub fn rotational_energy_j(&self, body_rate_rad_s: &Vec3) -> f64 {
        0.5 * body_rate_rad_s.dot(&(self.inertia_kg_m2 * body_rate_rad_s))
    }

    /// Angular momentum about the CoM in 𝒩, `R J ω`, kg·m²/s.
    #[must_use]
    pub fn angular_momentum_world(&self, state: &RigidBodyState) -> Vec3 {
        state.attitude * (self.inertia_kg_m2 * state.body_rate_rad_s)
    }
}

/// Non-gravity loads on the body at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyLoads {
    /// Sum of all forces except gravity, 𝒩, N.
    pub force_world_n: Vec3,
    /// Sum of all torques about the CoM, body frame, N·m.
    pub torque_body_nm: Vec3,
}

/// Time derivative of a [`RigidBodyState`] (quaternion derivative as a raw 4-vector).
#[derive(Debug, Clone, Copy)]
struct Derivative {
    position: Vec3,
    velocity: Vec3,
    attitude: Quaternion<f64>,
    body_rate: Vec3,
}

fn derivative(p: &RigidBodyParams, x: &RigidBodyState, loads: &BodyLoads) -> Derivative {
    let w = x.body_rate_rad_s;
    let accel = loads.force_world_n / p.mass_kg - Vec3::new(0.0, 0.0, GRAVITY_M_S2);
    let gyro = w.cross(&(p.inertia_kg_m2 * w));
    Derivative {
        position: x.velocity_m_s,
        velocity: accel,
        attitude: x.attitude.into_inner() * Quaternion::from_imag(w) * 0.5,
        body_rate: p.inertia_inv * (loads.torque_body_nm - gyro),
    }
}

fn advanced(x: &RigidBodyState, d: &Derivative, h: f64) -> RigidBodyState {
    RigidBodyState {
        position_m: x.position_m + d.position * h,
        velocity_m_s: x.velocity_m_s + d.velocity * h,
        attitude: Quat::new_normalize(x.attitude.into_inner() + d.attitude * h),
        body_rate_rad_s: x.body_rate_rad_s + d.body_rate * h,
    }
}

/// One classical RK4 step of length `dt_s` from time `t_s`; `loads(t, state)` gives the
/// non-gravity loads at each stage. The quaternion is renormalised at every stage and at the end.
/// The result may be non-finite if the loads are; the caller checks [`RigidBodyState::is_finite`].
pub fn rk4_step<F>(
    params: &RigidBodyParams,
    state: &RigidBodyState,
    t_s: f64,
    dt_s: f64,
    mut loads: F,
) -> RigidBodyState
where
    F: FnMut(f64, &RigidBodyState) -> BodyLoads,
{
    let half = 0.5 * dt_s;
    let k1 = derivative(params, state, &loads(t_s, state));
    let x2 = advanced(state, &k1, half);
    let k2 = derivative(params, &x2, &loads(t_s + half, &x2));
    let x3 = advanced(state, &k2, half);
    let k3 = derivative(params, &x3, &loads(t_s + half, &x3));
    let x4 = advanced(state, &k3, dt_s);
    let k4 = derivative(params, &x4, &loads(t_s + dt_s, &x4));
    let sixth = dt_s / 6.0;
    let q_raw = state.attitude.into_inner()
        + (k1.attitude + k2.attitude * 2.0 + k3.attitude * 2.0 + k4.attitude) * sixth;
    RigidBodyState {
        position_m: state.position_m
            + (k1.position + 2.0 * k2.position + 2.0 * k3.position + k4.position) * sixth,
        velocity_m_s: state.velocity_m_s
            + (k1.velocity + 2.0 * k2.velocity + 2.0 * k3.velocity + k4.velocity) * sixth,
        attitude: Quat::new_normalize(q_raw),
        body_rate_rad_s: state.body_rate_rad_s
            + (k1.body_rate + 2.0 * k2.body_rate + 2.0 * k3.body_rate + k4.body_rate) * sixth,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> RigidBodyParams {
        RigidBodyParams::new(1e-4, Mat3::from_diagonal(&Vec3::new(2e-9, 3e-9, 1e-9))).expect("J")
    }

    #[test]
    fn constant_body_rate_about_a_principal_axis_rotates_uniformly() {
        let p = params();
        let mut x = RigidBodyState::at_rest(Vec3::zeros());
        x.body_rate_rad_s = Vec3::new(0.0, 0.0, 2.0);
        let dt = 1e-3;
        for k in 0..1000 {
            x = rk4_step(&p, &x, f64::from(k) * dt, dt, |_, _| BodyLoads {
                force_world_n: Vec3::new(0.0, 0.0, p.mass_kg * GRAVITY_M_S2),
                torque_body_nm: Vec3::zeros(),
            });
        }
        let yaw = controller::math::quat::euler_zyx(&x.attitude).z;
        assert!((yaw - 2.0).abs() < 1e-9, "yaw {yaw}");
        assert!(x.position_m.norm() < 1e-15);
    }

    #[test]
    fn constant_force_gives_constant_acceleration() {
        let p = params();
        let mut x = RigidBodyState::at_rest(Vec3::zeros());
        let f = Vec3::new(1e-4, 0.0, p.mass_kg * GRAVITY_M_S2);
        for k in 0..100 {
            x = rk4_step(&p, &x, f64::from(k) * 1e-3, 1e-3, |_, _| BodyLoads {
                force_world_n: f,
                torque_body_nm: Vec3::zeros(),
            });
        }
        assert!((x.position_m.x - 0.5 * 1.0 * 0.1 * 0.1).abs() < 1e-12);
    }
}
