//! Quaternion helpers in the Hamilton, scalar-first convention of SPEC §0.
//!
//! `q = q_NB` maps body-frame vectors into the inertial frame 𝒩: `v_N = q ⊗ [0, v_B] ⊗ q*`.
//! Kinematics: `q̇ = ½ q ⊗ [0, ω]` with `ω` in the body frame, so a body-frame increment is
//! applied on the right: `q ← q ⊗ exp(ω·dt)`.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion};

use super::{Quat, Vec3};

/// Below this rotation angle (rad) the series forms of exp/log are used.
const SMALL_ANGLE_RAD: f64 = 1e-8;

/// Exponential map of a rotation vector `θ` (rad): the unit quaternion `[cos(|θ|/2), sin(|θ|/2) θ/|θ|]`.
#[must_use]
pub fn exp_map(theta_rad: &Vec3) -> Quat {
    let angle = theta_rad.norm();
    let (w, s) = if angle < SMALL_ANGLE_RAD {
        // cos(a/2) ≈ 1 − a²/8, sin(a/2)/a ≈ ½ − a²/48
        (1.0 - angle * angle / 8.0, 0.5 - angle * angle / 48.0)
    } else {
        let half = 0.5 * angle;
        (half.cos(), half.sin() / angle)
    };
    UnitQuaternion::new_normalize(Quaternion::new(
        w,
        s * theta_rad.x,
        s * theta_rad.y,
        s * theta_rad.z,
    ))
}

/// Logarithmic map: the rotation vector (rad) of `q`, taken in the hemisphere `q0 ≥ 0`, so the
/// result has norm ≤ π and `log_map(q) == log_map(-q)`.
#[must_use]
pub fn log_map(q: &Quat) -> Vec3 {
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let vn = v.norm();
    if vn < SMALL_ANGLE_RAD {
        // 2·atan2(|v|, w)/|v| → 2/w as |v| → 0
        return v * (2.0 / w);
    }
    v * (2.0 * vn.atan2(w) / vn)
}

/// Returns `q` or `−q`, whichever is in the same hemisphere as `reference` (`q·reference ≥ 0`).
/// Both represent the same rotation; this keeps differenced and filtered sequences continuous.
#[must_use]
pub fn same_hemisphere(q: &Quat, reference: &Quat) -> Quat {
    if q.coords.dot(&reference.coords) < 0.0 {
        negate(q)
    } else {
        *q
    }
}

/// The other representative `−q` of the same rotation.
#[must_use]
pub fn negate(q: &Quat) -> Quat {
    UnitQuaternion::new_unchecked(-q.into_inner())
}

/// Rotation matrix (columns are the body axes in 𝒩) to quaternion by Shepperd's method: the
/// largest of the four squared components is extracted first, which keeps the division well
/// conditioned for every rotation. The result has `q0 ≥ 0`.
#[must_use]
pub fn from_rotation_matrix(r: &Matrix3<f64>) -> Quat {
    let trace = r[(0, 0)] + r[(1, 1)] + r[(2, 2)];
    let candidates = [trace, r[(0, 0)], r[(1, 1)], r[(2, 2)]];
    let mut best = 0;
    for (i, c) in candidates.iter().enumerate() {
        if *c > candidates[best] {
            best = i;
        }
    }
    let q = match best {
        0 => {
            let s = 2.0 * (1.0 + trace).sqrt(); // s = 4 q0
            Quaternion::new(
                0.25 * s,
                (r[(2, 1)] - r[(1, 2)]) / s,
                (r[(0, 2)] - r[(2, 0)]) / s,
                (r[(1, 0)] - r[(0, 1)]) / s,
            )
        }
        1 => {
            let s = 2.0 * (1.0 + r[(0, 0)] - r[(1, 1)] - r[(2, 2)]).sqrt(); // s = 4 q1
            Quaternion::new(
                (r[(2, 1)] - r[(1, 2)]) / s,
                0.25 * s,
                (r[(0, 1)] + r[(1, 0)]) / s,
                (r[(0, 2)] + r[(2, 0)]) / s,
            )
        }
        2 => {
            let s = 2.0 * (1.0 - r[(0, 0)] + r[(1, 1)] - r[(2, 2)]).sqrt(); // s = 4 q2
            Quaternion::new(
                (r[(0, 2)] - r[(2, 0)]) / s,
                (r[(0, 1)] + r[(1, 0)]) / s,
                0.25 * s,
                (r[(1, 2)] + r[(2, 1)]) / s,
            )
        }
        _ => {
            let s = 2.0 * (1.0 - r[(0, 0)] - r[(1, 1)] + r[(2, 2)]).sqrt(); // s = 4 q3
            Quaternion::new(
                (r[(1, 0)] - r[(0, 1)]) / s,
                (r[(0, 2)] + r[(2, 0)]) / s,
                (r[(1, 2)] + r[(2, 1)]) / s,
                0.25 * s,
            )
        }
    };
    let q = UnitQuaternion::new_normalize(q);
    if q.w < 0.0 { negate(&q) } else { q }
}

/// Intrinsic Z-Y-X Euler angles `(roll φ, pitch θ, yaw ψ)` in rad of `q_NB` (SPEC §0; reporting
/// and the ν metric only). Pitch is in [−π/2, π/2]; roll and yaw in (−π, π].
#[must_use]
pub fn euler_zyx(q: &Quat) -> Vec3 {
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    Vec3::new(roll, pitch, yaw_zyx(q))
}

/// The yaw ψ of [`euler_zyx`] alone, rad in (−π, π] (bit for bit its third angle, without the
/// roll and pitch that a per-tick yaw check does not need).
#[must_use]
pub fn yaw_zyx(q: &Quat) -> f64 {
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// Quaternion from intrinsic Z-Y-X Euler angles (rad): `q = q_z(ψ) ⊗ q_y(θ) ⊗ q_x(φ)`.
#[must_use]
pub fn from_euler_zyx(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> Quat {
    UnitQuaternion::from_euler_angles(roll_rad, pitch_rad, yaw_rad)
}

/// Body-frame rate `ω = 2 vec(q* ⊗ q̇)` (rad/s) from a quaternion and its time derivative
/// (used by the D(s) rate path, SPEC §4.1). `q_dot` need not be tangent exactly.
#[must_use]
pub fn body_rate_from_derivative(q: &Quaternion<f64>, q_dot: &Quaternion<f64>) -> Vec3 {
    (q.conjugate() * q_dot).imag() * 2.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn exp_of_log_is_identity_up_to_sign() {
        let q = from_euler_zyx(0.3, -1.2, 2.9);
        let back = exp_map(&log_map(&q));
        assert!((back.coords - q.coords).norm() < 1e-12 || (back.coords + q.coords).norm() < 1e-12);
    }

    #[test]
    fn log_of_half_turn_has_norm_pi() {
        let q = exp_map(&Vec3::new(0.0, PI, 0.0));
        assert!((log_map(&q).norm() - PI).abs() < 1e-9);
    }

    #[test]
    fn shepperd_matches_nalgebra_for_all_branches() {
        for (r, p, y) in [
            (0.1, 0.2, 0.3),
            (3.0, 0.1, 0.0),
            (0.0, 0.1, 3.1),
            (2.0, 1.4, -2.5),
        ] {
            let q = from_euler_zyx(r, p, y);
            let back = from_rotation_matrix(&q.to_rotation_matrix().into_inner());
            assert!(back.angle_to(&q) < 1e-12, "angles {r} {p} {y}");
            assert!(back.w >= 0.0);
        }
    }

    #[test]
    fn euler_round_trip() {
        let e = euler_zyx(&from_euler_zyx(0.4, -0.7, 2.0));
        assert!((e - Vec3::new(0.4, -0.7, 2.0)).norm() < 1e-12);
    }

    #[test]
    fn yaw_is_the_heading_of_the_forward_axis_in_every_quadrant() {
        for yaw in [-3.1, -2.0, -0.5, 0.0, 0.7, 1.9, 3.1] {
            for (roll, pitch) in [(0.0, 0.0), (0.4, -0.3), (-2.9, 1.2)] {
                let q = from_euler_zyx(roll, pitch, yaw);
                let b1_n = q * Vec3::x();
                let heading = b1_n.y.atan2(b1_n.x);
                assert!((yaw_zyx(&q) - yaw).abs() < 1e-9, "yaw {yaw} roll {roll}");
                assert!(
                    (yaw_zyx(&q) - heading).abs() < 1e-9,
                    "yaw {yaw} roll {roll}"
                );
            }
        }
    }

    #[test]
    fn positive_yaw_maps_body_forward_to_inertial_left() {
        // q_NB with ψ = +90°: b1 (forward) points along n2.
        let q = from_euler_zyx(0.0, 0.0, PI / 2.0);
        let b1_n = q * Vec3::x();
        assert!((b1_n - Vec3::y()).norm() < 1e-12);
    }
}
