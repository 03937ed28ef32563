//! The Bee++ vehicle model shared by the plant (truth) and the controller (nominal): mass,
//! inertia, limits and the four-wing actuator geometry of SPEC §1.1 and §1.3.
//!
//! Wing i sits at azimuth α_i ∈ {45°, 135°, 225°, 315°} (front-left, back-left, back-right,
//! front-right) with its stroke plane tilted by s_i β, s = (+1, −1, +1, −1). Its mean force is
//! `F_i = L_i (cos β b3 + s_i sin β t_i)` at `p_i = (R cos α_i, R sin α_i, h)`, so the
//! stroke-averaged wrench is `u = [f_t, τ1, τ2, τ3]ᵀ = M L`.

pub mod aero;
mod rigid_body_state;
mod validate;

use nalgebra::{Matrix4, Vector4};
use serde::{Deserialize, Serialize};

use crate::math::{Mat3, Vec3};

pub use rigid_body_state::RigidBodyState;
pub use validate::validate;

/// Number of wings (and actuators) of the Bee++.
pub const WING_COUNT: usize = 4;

/// The wings' drive electronics zero their outputs when no command arrived for this long, s:
/// a requirement on a real drive (the drive link's timeout, `protocol::drive`), which the
/// simulated vehicle keeps too.
pub const DRIVE_TIMEOUT_S: f64 = 0.020;

/// Per-wing azimuth about b3, rad: FL, BL, BR, FR.
pub const WING_AZIMUTH_RAD: [f64; WING_COUNT] = [
    std::f64::consts::FRAC_PI_4,
    3.0 * std::f64::consts::FRAC_PI_4,
    5.0 * std::f64::consts::FRAC_PI_4,
    7.0 * std::f64::consts::FRAC_PI_4,
];

/// Per-wing sign of the stroke-plane tilt.
pub const WING_TILT_SIGN: [f64; WING_COUNT] = [1.0, -1.0, 1.0, -1.0];

/// Geometry of the four-wing actuation (SPEC §1.3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WingGeometry {
    /// Radius of each wing's centre of pressure from the body z-axis, m (SPEC: 11 mm).
    pub cop_radius_m: f64,
    /// Height of the centres of pressure above the CoM, m (SPEC: 5 mm).
    pub cop_height_m: f64,
    /// Stroke-plane inclination β, rad (SPEC: 20°).
    pub stroke_tilt_rad: f64,
}

impl Default for WingGeometry {
    fn default() -> Self {
        Self {
            cop_radius_m: 11e-3,
            cop_height_m: 5e-3,
            stroke_tilt_rad: 20f64.to_radians(),
        }
    }
}

impl WingGeometry {
    /// The actuator map `M` (rows f_t [N], τ1, τ2, τ3 [N·m]; columns per-wing lift L_i [N]).
    #[must_use]
    pub fn mixing_matrix(&self) -> Matrix4<f64> {
        let (sb, cb) = self.stroke_tilt_rad.sin_cos();
        let (r, h) = (self.cop_radius_m, self.cop_height_m);
        let mut m = Matrix4::zeros();
        for i in 0..WING_COUNT {
            let (sa, ca) = WING_AZIMUTH_RAD[i].sin_cos();
            let s = WING_TILT_SIGN[i];
            m[(0, i)] = cb;
            m[(1, i)] = r * cb * sa - s * h * sb * ca;
            m[(2, i)] = -r * cb * ca - s * h * sb * sa;
            m[(3, i)] = s * r * sb;
        }
        m
    }

    /// Position of wing i's centre of pressure in the body frame, m.
    #[must_use]
    pub fn cop_position_m(&self, wing: usize) -> Vec3 {
        let (sa, ca) = WING_AZIMUTH_RAD[wing].sin_cos();
        Vec3::new(
            self.cop_radius_m * ca,
            self.cop_radius_m * sa,
            self.cop_height_m,
        )
    }

    /// Unit direction of wing i's mean force in the body frame.
    #[must_use]
    pub fn force_direction(&self, wing: usize) -> Vec3 {
        let (sb, cb) = self.stroke_tilt_rad.sin_cos();
        let (sa, ca) = WING_AZIMUTH_RAD[wing].sin_cos();
        let s = WING_TILT_SIGN[wing];
        Vec3::new(-s * sb * sa, s * sb * ca, cb)
    }
}

/// Physical parameters of one vehicle (nominal values: SPEC §1.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// Mass, kg (95 mg).
    pub mass_kg: f64,
    /// Principal moments of inertia (body axes), kg·m².
    pub inertia_diag_kg_m2: Vec3,
    /// Largest total stroke-averaged thrust, N.
    pub thrust_max_n: f64,
    /// Roll and pitch torque limit (symmetric), N·m.
    pub torque_max_roll_pitch_nm: f64,
    /// Yaw torque limit (symmetric), N·m.
    pub torque_max_yaw_nm: f64,
    /// Wing and stroke-plane geometry.
    pub wings: WingGeometry,
    /// Per-wing lift gain k_L in `L_i = k_L V_i²`, N/V².
    pub lift_gain_n_per_v2: [f64; WING_COUNT],
    /// Largest drive-voltage amplitude, V.
    pub voltage_max_v: f64,
    /// Stroke-averaged aerodynamic drag coefficient b_w, N·s/m.
    pub drag_coeff_n_s_per_m: f64,
    /// Point where the drag acts, body frame, m.
    pub drag_point_m: Vec3,
    /// First-order time constant of the actuator amplitude envelope, s.
    pub actuator_time_constant_s: f64,
    /// Flapping frequency, Hz.
    pub flapping_hz: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self::bee_plus_plus()
    }
}

impl VehicleParams {
    /// The nominal 95-mg Bee++ of SPEC §1.1.
    #[must_use]
    pub fn bee_plus_plus() -> Self {
        Self {
            mass_kg: 95e-6,
            inertia_diag_kg_m2: Vec3::new(2.2e-9, 2.2e-9, 1.6e-9),
            thrust_max_n: 1.4e-3,
            torque_max_roll_pitch_nm: 2.0e-6,
            // SPEC §1.1: ±0.2–1.0 µN·m [EST], 0.6 suggested. The top of the range: the yaw
            // imbalance of SPEC's own draws (per-wing gains ±20 %, lift offsets ±5 %, τ_bias)
            // reaches 0.7 µN·m at hover (`paper` seed 1011: 0.66), beyond 0.6, and the nominal
            // mixer delivers ≈ 1.5 µN·m at the hover thrust (wings 1, 3 up and 2, 4 down by
            // the lift headroom to 250 V, times R sin β).
            torque_max_yaw_nm: 1.0e-6,
            wings: WingGeometry::default(),
            lift_gain_n_per_v2: [5.6e-9; WING_COUNT],
            voltage_max_v: 250.0,
            drag_coeff_n_s_per_m: 3e-4,
            drag_point_m: Vec3::new(0.0, 0.0, 5e-3),
            actuator_time_constant_s: 8e-3,
            flapping_hz: 150.0,
        }
    }

    /// The inertia matrix, kg·m².
    #[must_use]
    pub fn inertia_kg_m2(&self) -> Mat3 {
        Mat3::from_diagonal(&self.inertia_diag_kg_m2)
    }

    /// Weight m·g, N.
    #[must_use]
    pub fn weight_n(&self) -> f64 {
        self.mass_kg * crate::math::GRAVITY_M_S2
    }

    /// Largest lift of one wing (at `voltage_max_v`), N.
    #[must_use]
    pub fn wing_lift_max_n(&self, wing: usize) -> f64 {
        self.lift_gain_n_per_v2[wing] * self.voltage_max_v * self.voltage_max_v
    }

    /// Per-axis torque limits (roll, pitch, yaw), N·m.
    #[must_use]
    pub fn torque_limits_nm(&self) -> Vec3 {
        Vec3::new(
            self.torque_max_roll_pitch_nm,
            self.torque_max_roll_pitch_nm,
            self.torque_max_yaw_nm,
        )
    }
}

/// Per-wing lift (N) to wrench `[f_t, τ1, τ2, τ3]` through a mixing matrix.
#[must_use]
pub fn wrench_from_lifts(m: &Matrix4<f64>, lifts_n: &Vector4<f64>) -> Vector4<f64> {
    m * lifts_n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_lifts_give_pure_thrust() {
        let m = WingGeometry::default().mixing_matrix();
        let u = wrench_from_lifts(&m, &Vector4::repeat(1e-4));
        assert!((u[0] - 4e-4 * 20f64.to_radians().cos()).abs() < 1e-15);
        assert!(u.fixed_rows::<3>(1).norm() < 1e-18);
    }

    #[test]
    fn positive_roll_torque_raises_left_wing_side() {
        // More lift on the left wings (FL, BL: y > 0) must give τ1 > 0, i.e. a right-hand
        // rotation about b1 (forward) that raises the left side.
        let m = WingGeometry::default().mixing_matrix();
        let u = wrench_from_lifts(&m, &Vector4::new(1e-4, 1e-4, 0.0, 0.0));
        assert!(u[1] > 0.0);
    }

    #[test]
    fn front_wings_pitch_the_nose_up_with_negative_pitch_torque() {
        // Lift on the front pair (x > 0) rotates about −b2: the nose goes up.
        let m = WingGeometry::default().mixing_matrix();
        let u = wrench_from_lifts(&m, &Vector4::new(1e-4, 0.0, 0.0, 1e-4));
        assert!(u[2] < 0.0);
    }

    #[test]
    fn yaw_comes_from_the_diagonal_pairs() {
        let m = WingGeometry::default().mixing_matrix();
        let u = wrench_from_lifts(&m, &Vector4::new(1e-4, 0.0, 1e-4, 0.0));
        assert!(u[3] > 0.0);
        assert!(u[1].abs() < 1e-18 && u[2].abs() < 1e-18);
    }

    #[test]
    fn mixing_matrix_matches_the_cross_product_of_each_wing() {
        let g = WingGeometry::default();
        let m = g.mixing_matrix();
        for i in 0..WING_COUNT {
            let f = g.force_direction(i);
            let tau = g.cop_position_m(i).cross(&f);
            assert!((m[(0, i)] - f.z).abs() < 1e-15);
            for a in 0..3 {
                assert!((m[(a + 1, i)] - tau[a]).abs() < 1e-15);
            }
        }
        assert!(m.try_inverse().is_some());
    }
}
