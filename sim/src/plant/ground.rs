//! Ground contact of SPEC §1.5: a unilateral spring-damper on each of four leg tips with Coulomb
//! friction, on the plane z = 0 of 𝒩.
//!
//! * Normal force per leg: `N = max(0, −k z_tip − c ż_tip)` while the tip is below the plane.
//! * Friction: an elasto-plastic stiction model. Each leg in contact holds an anchor point on the
//!   plane; the tangential force is `−k_t (p_tip − anchor) − c_t v_tip`, limited to `μ N`. After
//!   every physics step, an anchor farther than `μN/k_t` from its tip is dragged along (sliding),
//!   and a leg that leaves the plane forgets its anchor. A robot at rest therefore sticks exactly
//!   — no creep under sub-threshold loads — while a sliding one feels `μ N`.
//! * Geometry: four legs under the wings (azimuth 45° + k·90°) at `leg_radius_m`. Their tips sit
//!   at body height `−m g/(4 k)`: exactly the static sag, so that r = [0, 0, 0] with zero thrust
//!   is the contact equilibrium and the robot starts without any transient.

use serde::{Deserialize, Serialize};

use crate::scenario::GroundConfig;
use controller::math::{GRAVITY_M_S2, Mat3, Quat, Vec3};
use controller::vehicle::WING_AZIMUTH_RAD;

/// Number of legs.
pub const LEG_COUNT: usize = 4;

/// Contact parameters (per leg) and leg geometry.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GroundParams {
    /// Normal stiffness per leg, N/m.
    pub stiffness_n_per_m: f64,
    /// Normal damping per leg, N·s/m.
    pub damping_n_s_per_m: f64,
    /// Coulomb friction coefficient.
    pub friction_coeff: f64,
    /// Tangential stiction stiffness per leg, N/m.
    pub tangential_stiffness_n_per_m: f64,
    /// Tangential damping per leg, N·s/m.
    pub tangential_damping_n_s_per_m: f64,
    /// Leg-tip positions, body frame, m.
    pub leg_tips_body_m: [Vec3; LEG_COUNT],
    /// Farthest leg tip from the CoM, m (computed from `leg_tips_body_m` by [`Self::new`]).
    reach_m: f64,
}

impl GroundParams {
    /// False when no leg tip can reach the ground from this CoM position (m), whatever the
    /// attitude: the cheap test that keeps contact out of the hot path in flight.
    #[must_use]
    pub fn may_touch(&self, position_m: &Vec3) -> bool {
        position_m.z <= self.reach_m
    }

    /// Parameters from the scenario's contact settings and the true mass (kg).
    #[must_use]
    pub fn new(config: &GroundConfig, mass_kg: f64) -> Self {
        let sag_m = mass_kg * GRAVITY_M_S2 / (LEG_COUNT as f64 * config.stiffness_n_per_m);
        let mut leg_tips_body_m = [Vec3::zeros(); LEG_COUNT];
        for (tip, azimuth) in leg_tips_body_m.iter_mut().zip(WING_AZIMUTH_RAD) {
            let (s, c) = azimuth.sin_cos();
            *tip = Vec3::new(config.leg_radius_m * c, config.leg_radius_m * s, -sag_m);
        }
        Self {
            stiffness_n_per_m: config.stiffness_n_per_m,
            damping_n_s_per_m: config.damping_n_s_per_m,
            friction_coeff: config.friction_coeff,
            tangential_stiffness_n_per_m: config.tangential_stiffness_n_per_m,
            tangential_damping_n_s_per_m: config.tangential_damping_n_s_per_m,
            leg_tips_body_m,
            reach_m: leg_tips_body_m
                .iter()
                .map(nalgebra::Matrix::norm)
                .fold(0.0, f64::max),
        }
    }
}

/// Contact memory: the stiction anchor of each leg on the plane (𝒩 x, y; m), if in contact.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct GroundState {
    /// Anchor of each leg in 𝒩 (z ignored), m; `None` when the leg is off the ground.
    pub anchors_m: [Option<Vec3>; LEG_COUNT],
}

/// Contact loads on the body.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactLoads {
    /// Total contact force, 𝒩, N.
    pub force_world_n: Vec3,
    /// Contact torque about the CoM, body frame, N·m.
    pub torque_body_nm: Vec3,
    /// Number of legs pressing on the ground.
    pub legs_in_contact: usize,
}

/// Tip position and velocity in 𝒩 of a body-frame point.
fn tip_kinematics(
    tip_b: &Vec3,
    rotation: &Mat3,
    position_m: &Vec3,
    velocity_m_s: &Vec3,
    body_rate_rad_s: &Vec3,
) -> (Vec3, Vec3) {
    let p = position_m + rotation * tip_b;
    let v = velocity_m_s + rotation * body_rate_rad_s.cross(tip_b);
    (p, v)
}

/// Normal force of one tip at height `z` (m) with vertical speed `vz` (m/s), N ≥ 0.
fn normal_force(params: &GroundParams, z: f64, vz: f64) -> f64 {
    if z >= 0.0 {
        return 0.0;
    }
    (-params.stiffness_n_per_m * z - params.damping_n_s_per_m * vz).max(0.0)
}

/// Contact loads for the body pose (`rotation` = R(q_NB); position, velocity in 𝒩; ω body).
#[must_use]
pub fn contact_loads(
    params: &GroundParams,
    state: &GroundState,
    rotation: &Mat3,
    position_m: &Vec3,
    velocity_m_s: &Vec3,
    body_rate_rad_s: &Vec3,
) -> ContactLoads {
    let mut out = ContactLoads::default();
    if !params.may_touch(position_m) {
        return out;
    }
    for (tip_b, anchor) in params.leg_tips_body_m.iter().zip(&state.anchors_m) {
        let (p, v) = tip_kinematics(tip_b, rotation, position_m, velocity_m_s, body_rate_rad_s);
        let n = normal_force(params, p.z, v.z);
        if n <= 0.0 {
            continue;
        }
        let stretch = anchor.map_or(Vec3::zeros(), |a| Vec3::new(p.x - a.x, p.y - a.y, 0.0));
        let mut tangential = -params.tangential_stiffness_n_per_m * stretch
            - params.tangential_damping_n_s_per_m * Vec3::new(v.x, v.y, 0.0);
        let limit = params.friction_coeff * n;
        let magnitude = tangential.norm();
        if magnitude > limit {
            tangential *= limit / magnitude;
        }
        let force = tangential + Vec3::new(0.0, 0.0, n);
        out.force_world_n += force;
        out.torque_body_nm += tip_b.cross(&rotation.tr_mul(&force));
        out.legs_in_contact += 1;
    }
    out
}

/// After a physics step: set anchors of legs that touched down, drag sliding anchors, drop the
/// anchors of legs in the air. Returns the number of legs pressing on the ground. The attitude's
/// rotation is only computed when a leg may touch, so this costs one comparison in flight.
pub fn update_anchors(
    params: &GroundParams,
    state: &mut GroundState,
    attitude: &Quat,
    position_m: &Vec3,
    velocity_m_s: &Vec3,
    body_rate_rad_s: &Vec3,
) -> usize {
    let mut count = 0;
    if !params.may_touch(position_m) {
        state.anchors_m = [None; LEG_COUNT];
        return 0;
    }
    let rotation = &attitude.to_rotation_matrix().into_inner();
    for (tip_b, anchor) in params
        .leg_tips_body_m
        .iter()
        .zip(state.anchors_m.iter_mut())
    {
        let (p, v) = tip_kinematics(tip_b, rotation, position_m, velocity_m_s, body_rate_rad_s);
        let n = normal_force(params, p.z, v.z);
        if n <= 0.0 {
            *anchor = None;
            continue;
        }
        count += 1;
        let tip = Vec3::new(p.x, p.y, 0.0);
        let a = anchor.get_or_insert(tip);
        let offset = tip - *a;
        let slip_radius = params.friction_coeff * n / params.tangential_stiffness_n_per_m;
        let distance = offset.norm();
        if distance > slip_radius {
            *a = tip - offset * (slip_radius / distance);
        }
    }
    count
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standing_at_the_origin_carries_the_weight_exactly() {
        let mass = 95e-6;
        let p = GroundParams::new(&GroundConfig::default(), mass);
        let mut s = GroundState::default();
        let zero = Vec3::zeros();
        let r = Mat3::identity();
        assert_eq!(
            update_anchors(&p, &mut s, &Quat::identity(), &zero, &zero, &zero),
            LEG_COUNT
        );
        let loads = contact_loads(&p, &s, &r, &zero, &zero, &zero);
        let weight = mass * GRAVITY_M_S2;
        assert!((loads.force_world_n - Vec3::new(0.0, 0.0, weight)).norm() < 1e-15 * weight);
        assert!(loads.torque_body_nm.norm() < 1e-20);
    }

    #[test]
    fn friction_never_exceeds_mu_times_normal_force() {
        let p = GroundParams::new(&GroundConfig::default(), 95e-6);
        let mut s = GroundState::default();
        let (zero, r) = (Vec3::zeros(), Mat3::identity());
        update_anchors(&p, &mut s, &Quat::identity(), &zero, &zero, &zero);
        let fast = Vec3::new(1.0, 0.0, 0.0);
        let loads = contact_loads(&p, &s, &r, &Vec3::new(0.01, 0.0, 0.0), &fast, &zero);
        let f = loads.force_world_n;
        assert!(f.x < 0.0);
        assert!(f.x.abs() <= p.friction_coeff * f.z * (1.0 + 1e-12));
    }
}
