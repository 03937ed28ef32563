//! Stroke-averaged aerodynamic damping of SPEC §1.2 (after Fuller's RoboFly simulator):
//!
//! ```text
//! v_w = Rᵀ (v − v_wind) + ω × r_w      (air-relative velocity of the drag point, body frame)
//! f   = −b_w v_w                        (body frame)
//! τ   = r_w × f
//! ```
//!
//! With `r_w` above the CoM this is the pendulum-like coupling of flapping fliers: a lateral
//! velocity tilts the body so that the thrust opposes the motion.

use crate::math::{Mat3, Vec3};

/// Drag force and torque on the body.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DragLoads {
    /// Drag force, body frame, N.
    pub force_body_n: Vec3,
    /// Drag torque about the CoM, body frame, N·m.
    pub torque_body_nm: Vec3,
}

/// Drag of SPEC §1.2 for drag coefficient `b_w` (N·s/m) acting at `drag_point_m` (body, m), with
/// `rotation` = R(q_NB), CoM velocity and wind in 𝒩 (m/s) and body rate ω (rad/s).
#[must_use]
pub fn drag(
    drag_coeff_n_s_per_m: f64,
    drag_point_m: &Vec3,
    rotation: &Mat3,
    velocity_m_s: &Vec3,
    wind_m_s: &Vec3,
    body_rate_rad_s: &Vec3,
) -> DragLoads {
    let v_w = rotation.tr_mul(&(velocity_m_s - wind_m_s)) + body_rate_rad_s.cross(drag_point_m);
    let force_body_n = -drag_coeff_n_s_per_m * v_w;
    DragLoads {
        force_body_n,
        torque_body_nm: drag_point_m.cross(&force_body_n),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forward_motion_gives_nose_up_torque() {
        let r_w = Vec3::new(0.0, 0.0, 5e-3);
        let d = drag(
            3e-4,
            &r_w,
            &Mat3::identity(),
            &Vec3::x(),
            &Vec3::zeros(),
            &Vec3::zeros(),
        );
        assert!((d.force_body_n - Vec3::new(-3e-4, 0.0, 0.0)).norm() < 1e-18);
        // Rotation about −b2 raises the nose (b1 gains +n3).
        assert!(d.torque_body_nm.y < 0.0);
        assert!(d.torque_body_nm.x.abs() < 1e-20);
    }

    #[test]
    fn moving_with_the_wind_has_no_drag() {
        let r_w = Vec3::new(0.0, 0.0, 5e-3);
        let v = Vec3::new(0.2, -0.1, 0.05);
        let d = drag(3e-4, &r_w, &Mat3::identity(), &v, &v, &Vec3::zeros());
        assert!(d.force_body_n.norm() < 1e-20);
    }
}
