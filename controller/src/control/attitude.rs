//! Quaternion attitude control (SPEC §2; the Calderón 2019 → Bena 2022/2023 scheme the paper
//! uses unchanged): desired attitude from the desired force and yaw, thrust as the projection of
//! f_d on the current b3, and the torque law
//! `τ = −s K_q q_e,v − K_ω ω_e + ω̂ × (Ĵ ω̂)` with `q_e = q_d* ⊗ q̂` and a hysteretic sign s.

use serde::{Deserialize, Serialize};

use crate::math::quat::{from_rotation_matrix, same_hemisphere};
use crate::math::{Mat3, Quat, Vec3};

/// Gains and limits of the attitude loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AttitudeParams {
    /// Attitude gain K_q per body axis (roll, pitch, yaw), N·m (per unit of q_e,v).
    pub kq_nm: Vec3,
    /// Rate gain K_ω per body axis, N·m·s.
    pub kw_nm_s: Vec3,
    /// Optional attitude integral gain per axis, N·m/s (0 = off, the paper's choice).
    pub ki_nm_per_s: Vec3,
    /// Largest tilt of the desired thrust direction from n3, rad.
    pub tilt_max_rad: f64,
    /// Smallest vertical component of the desired force, as a fraction of the weight.
    pub thrust_min_fraction: f64,
    /// Hysteresis half-width δ of the sign of q_e0.
    pub sign_hysteresis: f64,
    /// Add the gyroscopic compensation ω̂ × Ĵω̂.
    pub gyroscopic_compensation: bool,
    /// Nominal inertia Ĵ (body axes), kg·m².
    pub inertia_kg_m2: Mat3,
    /// Per-axis torque limits (roll, pitch, yaw), N·m.
    pub torque_limit_nm: Vec3,
    /// Thrust limit, N.
    pub thrust_max_n: f64,
    /// Nominal weight m·g, N.
    pub weight_n: f64,
}

impl AttitudeParams {
    /// Defaults for a vehicle: roll/pitch ω_n = 40 rad/s, yaw ω_n = 20 rad/s, ζ = 0.9, i.e.
    /// K_q = 2Jω_n², K_ω = 2ζω_nJ (the registry's defaults). SPEC §2.3 suggests 60/30 rad/s;
    /// with the 8-ms actuator envelope lag that rate loop (K_ω/J ≈ 108 rad/s) is unstable in the
    /// simulated Bee++, and 40/20 is the fastest that flies with both rate estimators.
    #[must_use]
    pub fn for_vehicle(vehicle: &crate::vehicle::VehicleParams) -> Self {
        let j = vehicle.inertia_diag_kg_m2;
        let wn = Vec3::new(40.0, 40.0, 20.0);
        let zeta = 0.9;
        Self {
            kq_nm: Vec3::from_fn(|i, _| 2.0 * j[i] * wn[i] * wn[i]),
            kw_nm_s: Vec3::from_fn(|i, _| 2.0 * zeta * wn[i] * j[i]),
            ki_nm_per_s: Vec3::zeros(),
            tilt_max_rad: 35f64.to_radians(),
            thrust_min_fraction: 0.2,
            sign_hysteresis: 0.1,
            gyroscopic_compensation: true,
            inertia_kg_m2: vehicle.inertia_kg_m2(),
            torque_limit_nm: vehicle.torque_limits_nm(),
            thrust_max_n: vehicle.thrust_max_n,
            weight_n: vehicle.weight_n(),
        }
    }
}

/// State of the attitude loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AttitudeState {
    /// Hysteretic sign s ∈ {−1, +1} of q_e0 (starts at +1).
    pub sign: f64,
    /// Previous desired attitude, for hemisphere continuity.
    pub last_desired: Quat,
    /// Integral of s·q_e,v, s (only used when an integral gain is set).
    pub integral_s: Vec3,
}

impl Default for AttitudeState {
    fn default() -> Self {
        Self {
            sign: 1.0,
            last_desired: Quat::identity(),
            integral_s: Vec3::zeros(),
        }
    }
}

/// Desired attitude and what the guards did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesiredAttitude {
    /// q_d (continuous with the previous one).
    pub attitude: Quat,
    /// True when the tilt or minimum-thrust guard changed the direction of f_d.
    pub tilt_limited: bool,
}

/// What the attitude law sees in one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeInput {
    /// The force to realise, 𝒩, N.
    pub desired_force_n: Vec3,
    /// Attitude estimate q_NB.
    pub attitude: Quat,
    /// Body-rate estimate, rad/s.
    pub rate_rad_s: Vec3,
    /// Desired attitude q_d.
    pub desired_attitude: Quat,
    /// Desired body rate ω_d, rad/s.
    pub desired_rate_rad_s: Vec3,
    /// Advance the optional attitude integral this tick (airborne).
    pub integrate: bool,
}

/// The commanded wrench and its saturation flags.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AttitudeOutput {
    /// Thrust magnitude along b3, N, in [0, T_max].
    pub thrust_n: f64,
    /// Body torque, N·m, within the per-axis limits.
    pub torque_nm: Vec3,
    /// Attitude error rotation vector 2·s·q_e,v (rad, approximately), for telemetry.
    pub attitude_error_rad: Vec3,
    /// Thrust hit a limit.
    pub thrust_saturated: bool,
    /// Some torque axis hit its limit.
    pub torque_saturated: bool,
}

/// SPEC §2.1: `b3_d = f_d/‖f_d‖` (with the tilt and minimum-thrust guards), `x_c` from ψ_d,
/// `b2_d = b3_d × x_c / ‖·‖`, `b1_d = b2_d × b3_d`, then Shepperd's method and hemisphere
/// continuity with the previous q_d.
#[must_use]
pub fn desired_attitude(
    params: &AttitudeParams,
    desired_force_n: &Vec3,
    yaw_rad: f64,
    previous: &Quat,
) -> DesiredAttitude {
    let mut f = *desired_force_n;
    let mut limited = false;
    let f_min = params.thrust_min_fraction * params.weight_n;
    if f.z.is_nan() || f.z < f_min {
        f.z = f_min;
        limited = true;
    }
    let horizontal = f.xy().norm();
    let horizontal_max = f.z * params.tilt_max_rad.tan();
    if horizontal > horizontal_max {
        let scale = horizontal_max / horizontal;
        f.x *= scale;
        f.y *= scale;
        limited = true;
    }
    let b3 = f.normalize();
    let (s, c) = yaw_rad.sin_cos();
    let x_c = Vec3::new(c, s, 0.0);
    // |b3 × x_c| ≥ cos(θ_max) > 0 because the tilt is clamped below 90°.
    let b2 = b3.cross(&x_c).normalize();
    let b1 = b2.cross(&b3);
    let r = Mat3::from_columns(&[b1, b2, b3]);
    let q = same_hemisphere(&from_rotation_matrix(&r), previous);
    DesiredAttitude {
        attitude: q,
        tilt_limited: limited,
    }
}

impl AttitudeState {
    /// Thrust `f_t = f_dᵀ R(q̂) n3` clamped to [0, T_max] and the torque law of SPEC §2.3.
    /// `rate_rad_s` is ω̂ (body), `desired_rate_rad_s` is ω_d (desired body frame).
    pub fn step(
        &mut self,
        params: &AttitudeParams,
        input: &AttitudeInput,
        dt_s: f64,
    ) -> AttitudeOutput {
        let AttitudeInput {
            desired_force_n,
            attitude,
            rate_rad_s,
            desired_attitude,
            desired_rate_rad_s,
            integrate,
        } = input;
        let integrate = *integrate;
        let b3 = attitude * Vec3::z();
        let thrust_raw = desired_force_n.dot(&b3);
        let thrust_n = thrust_raw.clamp(0.0, params.thrust_max_n);
        let thrust_saturated = !(0.0..=params.thrust_max_n).contains(&thrust_raw);
        self.last_desired = *desired_attitude;

        let q_e = desired_attitude.inverse() * attitude;
        if self.sign * q_e.w < -params.sign_hysteresis {
            self.sign = -self.sign;
        }
        let q_ev = q_e.imag();
        let omega_e = rate_rad_s - q_e.inverse_transform_vector(desired_rate_rad_s);
        let mut torque = -(params.kq_nm.component_mul(&q_ev) * self.sign)
            - params.kw_nm_s.component_mul(&omega_e);
        if params.gyroscopic_compensation {
            torque += rate_rad_s.cross(&(params.inertia_kg_m2 * rate_rad_s));
        }
        torque -= params.ki_nm_per_s.component_mul(&self.integral_s);
        let limited = torque.zip_map(&params.torque_limit_nm, |t, l| t.clamp(-l, l));
        let torque_saturated = limited != torque;
        if integrate && !torque_saturated && params.ki_nm_per_s.iter().any(|k| *k > 0.0) {
            self.integral_s += q_ev * (self.sign * dt_s);
        }
        AttitudeOutput {
            thrust_n,
            torque_nm: limited,
            attitude_error_rad: q_ev * (2.0 * self.sign),
            thrust_saturated,
            torque_saturated,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::quat::{exp_map, negate};
    use crate::vehicle::VehicleParams;

    fn params() -> AttitudeParams {
        AttitudeParams::for_vehicle(&VehicleParams::bee_plus_plus())
    }

    #[test]
    fn default_gains_follow_the_documented_bandwidths() {
        // K_q = 2Jω_n², K_ω = 2ζω_nJ with ω_n = 40/20 rad/s, ζ = 0.9, J = 2.2/1.6e-9 kg·m².
        let p = params();
        assert!((p.kq_nm.x - 7.04e-6).abs() < 1e-12);
        assert!((p.kw_nm_s.x - 1.584e-7).abs() < 1e-13);
        assert!((p.kq_nm.z - 1.28e-6).abs() < 1e-12);
        assert!((p.kw_nm_s.z - 5.76e-8).abs() < 1e-13);
        // …and equal the registry's defaults, which are what flies.
        let c = crate::flight::FlightConfig::paper();
        assert!((c.attitude.kq_nm - p.kq_nm).norm() < 1e-18);
        assert!((c.attitude.kw_nm_s - p.kw_nm_s).norm() < 1e-18);
    }

    #[test]
    fn force_towards_plus_x_tilts_b3_towards_plus_x() {
        let p = params();
        let f = Vec3::new(0.1 * p.weight_n, 0.0, p.weight_n);
        let d = desired_attitude(&p, &f, 0.0, &Quat::identity());
        let b3 = d.attitude * Vec3::z();
        assert!((b3 - f.normalize()).norm() < 1e-12);
        assert!(!d.tilt_limited);
    }

    #[test]
    fn tilt_is_clamped_to_the_limit() {
        let p = params();
        let d = desired_attitude(
            &p,
            &Vec3::new(p.weight_n, 0.0, 0.1 * p.weight_n),
            0.0,
            &Quat::identity(),
        );
        let b3 = d.attitude * Vec3::z();
        assert!((b3.z.acos() - p.tilt_max_rad).abs() < 1e-12);
        assert!(d.tilt_limited);
    }

    #[test]
    fn desired_yaw_points_b1_along_the_heading() {
        let p = params();
        let d = desired_attitude(&p, &Vec3::new(0.0, 0.0, p.weight_n), 1.0, &Quat::identity());
        let b1 = d.attitude * Vec3::x();
        assert!((b1 - Vec3::new(1f64.cos(), 1f64.sin(), 0.0)).norm() < 1e-12);
    }

    #[test]
    fn roll_error_gives_restoring_torque() {
        let p = params();
        let mut s = AttitudeState::default();
        let q = exp_map(&Vec3::new(0.1, 0.0, 0.0));
        let out = s.step(
            &p,
            &AttitudeInput {
                desired_force_n: Vec3::new(0.0, 0.0, p.weight_n),
                attitude: q,
                rate_rad_s: Vec3::zeros(),
                desired_attitude: Quat::identity(),
                desired_rate_rad_s: Vec3::zeros(),
                integrate: false,
            },
            5e-4,
        );
        assert!(out.torque_nm.x < 0.0);
        assert!(out.torque_nm.y.abs() < 1e-15 && out.torque_nm.z.abs() < 1e-15);
    }

    #[test]
    fn quaternion_and_its_negative_give_the_same_torque() {
        let p = params();
        let q = exp_map(&Vec3::new(0.3, -0.2, 0.5));
        let w = Vec3::new(0.4, 0.1, -0.3);
        let f = Vec3::new(0.0, 0.0, p.weight_n);
        let run = |qq: &Quat| {
            let mut s = AttitudeState::default();
            s.step(
                &p,
                &AttitudeInput {
                    desired_force_n: f,
                    attitude: *qq,
                    rate_rad_s: w,
                    desired_attitude: Quat::identity(),
                    desired_rate_rad_s: Vec3::zeros(),
                    integrate: false,
                },
                5e-4,
            )
        };
        let (a, b) = (run(&q), run(&negate(&q)));
        assert!((a.torque_nm - b.torque_nm).norm() < 1e-18);
        assert!((a.thrust_n - b.thrust_n).abs() < 1e-18);
    }
}
