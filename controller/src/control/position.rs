//! The position law of the paper's eq. 4 and its certified gain set (SPEC §3.1–3.4).
//!
//! `f_d = K_p r_e + K_i ξ + K_d ṙ_e + m r̈_d + m g n3 − f_ad`, with `r_e = r_d − r` and
//! `ξ = ∫ r_e dt`. With a fast attitude loop the error state `z = [ξ; r_e; ṙ_e] ∈ ℝ⁹` obeys
//! `ż = A z + B (d − f_ad)` (eq. 7), which is what certification checks and what the MRAC's
//! reference model (eq. 8) and Lyapunov matrix P (eq. 12) are built from.

use nalgebra::{Complex, Matrix3, SMatrix, SVector, Vector3};
use serde::{Deserialize, Serialize};

use crate::math::lyapunov::{self, LyapunovError};
use crate::math::riccati::{self, RiccatiError};
use crate::math::{GRAVITY_M_S2, Vec3};

/// 9×9 matrix of the error dynamics.
pub type Mat9 = SMatrix<f64, 9, 9>;
/// The 9-dimensional error state `[ξ; r_e; ṙ_e]` (m·s, m, m/s).
pub type Vec9 = SVector<f64, 9>;
/// 9×3 matrix (B, P·B).
pub type Mat9x3 = SMatrix<f64, 9, 3>;

/// Diagonal PID gains of eq. 4 (per axis x, y, z of 𝒩).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PositionGains {
    /// Proportional gain K_p, N/m.
    pub kp_n_per_m: Vec3,
    /// Integral gain K_i, N/(m·s).
    pub ki_n_per_m_s: Vec3,
    /// Derivative gain K_d, N·s/m.
    pub kd_n_s_per_m: Vec3,
}

impl PositionGains {
    /// The paper's hover and circle gains (SPEC §3.1): "LQR, then hand-tuned".
    #[must_use]
    pub fn paper() -> Self {
        Self {
            kp_n_per_m: Vec3::new(1.8e-2, 1.8e-2, 2.0e-2),
            ki_n_per_m_s: Vec3::new(5e-3, 5e-3, 15e-3),
            kd_n_s_per_m: Vec3::new(2e-3, 2e-3, 5e-3),
        }
    }
}

/// Diagonal weights of the Lyapunov equation `AᵀP + PA = −Q` (paper eq. 12), per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LyapunovWeights {
    /// Weight on ξ per axis (the paper: 0).
    pub q_integral: Vec3,
    /// Weight on r_e per axis (the paper: [1, 1, 50]·1e-2).
    pub q_position: Vec3,
    /// Weight on ṙ_e per axis (the paper: [1, 1, 50]·1e-4).
    pub q_velocity: Vec3,
}

impl LyapunovWeights {
    /// The paper's Q = blkdiag(0₃, diag(1, 1, 50)·1e-2, diag(1, 1, 50)·1e-4).
    #[must_use]
    pub fn paper() -> Self {
        Self {
            q_integral: Vec3::zeros(),
            q_position: Vec3::new(1e-2, 1e-2, 0.5),
            q_velocity: Vec3::new(1e-4, 1e-4, 5e-3),
        }
    }

    /// The 9×9 matrix Q.
    #[must_use]
    pub fn matrix(&self) -> Mat9 {
        let mut d = Vec9::zeros();
        for axis in 0..3 {
            d[axis] = self.q_integral[axis];
            d[3 + axis] = self.q_position[axis];
            d[6 + axis] = self.q_velocity[axis];
        }
        Mat9::from_diagonal(&d)
    }

    /// The weights of a diagonal Q made by [`Self::matrix`].
    #[must_use]
    pub fn from_matrix(q: &Mat9) -> Self {
        Self {
            q_integral: Vec3::from_fn(|axis, _| q[(axis, axis)]),
            q_position: Vec3::from_fn(|axis, _| q[(3 + axis, 3 + axis)]),
            q_velocity: Vec3::from_fn(|axis, _| q[(6 + axis, 6 + axis)]),
        }
    }
}

/// Why a gain set cannot be flown.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CertificationError {
    /// A gain, the mass or a weight is not finite or not positive where it must be.
    #[error("{what} must be finite and {bound}, got {value}")]
    InvalidInput {
        /// Which input.
        what: &'static str,
        /// Offending value.
        value: f64,
        /// The requirement it broke.
        bound: &'static str,
    },
    /// The closed-loop error dynamics are not asymptotically stable on some axis.
    #[error(
        "closed loop not Hurwitz on axis {axis}: K_d·K_p/m = {kd_kp_over_m:.4e} must exceed K_i = {ki:.4e} (poles {poles})"
    )]
    NotHurwitz {
        /// Axis name (x, y or z).
        axis: &'static str,
        /// Routh product `K_d K_p / m`, N²/(m²)·s/kg.
        kd_kp_over_m: f64,
        /// K_i of that axis, N/(m·s).
        ki: f64,
        /// The axis's closed-loop poles, rad/s, formatted.
        poles: String,
    },
    /// Q is indefinite or the Lyapunov equation could not be solved.
    #[error("Lyapunov equation failed: {0}")]
    Lyapunov(#[from] LyapunovError),
    /// The Lyapunov solution is not positive definite.
    #[error(
        "Lyapunov solution P is not positive definite (smallest eigenvalue {min_eigenvalue:.3e})"
    )]
    NotPositiveDefinite {
        /// Smallest eigenvalue of P.
        min_eigenvalue: f64,
    },
}

/// A gain set that passed certification, with everything the loop needs precomputed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CertifiedPositionGains {
    /// The gains.
    pub gains: PositionGains,
    /// Nominal mass used in `A`, `B` and the feed-forward, kg.
    pub mass_kg: f64,
    /// Error-dynamics matrix `A` of eq. 7.
    pub a: Mat9,
    /// Input matrix `B = [0; 0; −I/m]`.
    pub b: Mat9x3,
    /// Lyapunov weight Q.
    pub q: Mat9,
    /// Solution P of `AᵀP + PA = −Q`.
    pub p: Mat9,
    /// `P·B`, precomputed for the adaptation law.
    pub pb: Mat9x3,
    /// Discrete reference-model transition `Φ = e^{A·dt}`.
    pub transition: Mat9,
    /// The control period Φ was computed for, s.
    pub dt_s: f64,
    /// Φ restricted to each axis's (ξ, r_e, ṙ_e): the axes are decoupled (diagonal gains), so
    /// the loop propagates three 3×3 blocks instead of the 9×9 matrix.
    pub axis_transition: [Matrix3<f64>; 3],
    /// P·B restricted to each axis: column `axis` of P·B at rows (axis, 3+axis, 6+axis).
    pub axis_pb: [Vector3<f64>; 3],
    /// Closed-loop poles per axis (x, y, z), rad/s, as (re, im).
    pub poles: [[(f64, f64); 3]; 3],
    /// Eigenvalue range of P, (min, max).
    pub p_eigenvalue_range: (f64, f64),
}

impl CertifiedPositionGains {
    /// `gains` certified with this set's mass, Lyapunov weights and control period.
    ///
    /// # Errors
    /// As [`certify`].
    pub fn with_gains(&self, gains: &PositionGains) -> Result<Self, CertificationError> {
        certify(
            gains,
            self.mass_kg,
            &LyapunovWeights::from_matrix(&self.q),
            self.dt_s,
        )
    }
}

const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];

fn require_positive(what: &'static str, value: f64) -> Result<(), CertificationError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(CertificationError::InvalidInput {
            what,
            value,
            bound: "> 0",
        })
    }
}

fn require_non_negative(what: &'static str, value: f64) -> Result<(), CertificationError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(CertificationError::InvalidInput {
            what,
            value,
            bound: ">= 0",
        })
    }
}

/// The matrices `A` and `B` of eq. 7 for diagonal gains and mass `m`.
#[must_use]
pub fn error_dynamics(gains: &PositionGains, mass_kg: f64) -> (Mat9, Mat9x3) {
    let mut a = Mat9::zeros();
    let mut b = Mat9x3::zeros();
    for axis in 0..3 {
        a[(axis, 3 + axis)] = 1.0;
        a[(3 + axis, 6 + axis)] = 1.0;
        a[(6 + axis, axis)] = -gains.ki_n_per_m_s[axis] / mass_kg;
        a[(6 + axis, 3 + axis)] = -gains.kp_n_per_m[axis] / mass_kg;
        a[(6 + axis, 6 + axis)] = -gains.kd_n_s_per_m[axis] / mass_kg;
        b[(6 + axis, axis)] = -1.0 / mass_kg;
    }
    (a, b)
}

fn axis_poles(a: &Mat9, axis: usize) -> [(f64, f64); 3] {
    let idx = [axis, 3 + axis, 6 + axis];
    let block = Matrix3::from_fn(|i, j| a[(idx[i], idx[j])]);
    let eig: Vector3<Complex<f64>> = block.complex_eigenvalues();
    let mut poles = [
        (eig[0].re, eig[0].im),
        (eig[1].re, eig[1].im),
        (eig[2].re, eig[2].im),
    ];
    poles.sort_by(|l, r| l.0.total_cmp(&r.0).then(l.1.total_cmp(&r.1)));
    poles
}

/// Certifies a gain set: every gain positive, the closed loop Hurwitz on every axis (Routh:
/// `K_d K_p / m > K_i`), `P` from the Lyapunov equation positive definite; precomputes `P·B` and
/// `Φ = e^{A·dt}`. Runs off the flight loop.
///
/// # Errors
/// The first requirement that fails, naming the axis and the numbers.
pub fn certify(
    gains: &PositionGains,
    mass_kg: f64,
    weights: &LyapunovWeights,
    dt_s: f64,
) -> Result<CertifiedPositionGains, CertificationError> {
    require_positive("mass_kg", mass_kg)?;
    require_positive("dt_s", dt_s)?;
    for axis in 0..3 {
        require_positive("K_p", gains.kp_n_per_m[axis])?;
        require_positive("K_i", gains.ki_n_per_m_s[axis])?;
        require_positive("K_d", gains.kd_n_s_per_m[axis])?;
        require_non_negative("Q (integral)", weights.q_integral[axis])?;
        require_non_negative("Q (position)", weights.q_position[axis])?;
        require_non_negative("Q (velocity)", weights.q_velocity[axis])?;
    }
    let (a, b) = error_dynamics(gains, mass_kg);
    let mut poles = [[(0.0, 0.0); 3]; 3];
    for axis in 0..3 {
        poles[axis] = axis_poles(&a, axis);
        let kd_kp_over_m = gains.kd_n_s_per_m[axis] * gains.kp_n_per_m[axis] / mass_kg;
        let ki = gains.ki_n_per_m_s[axis];
        if kd_kp_over_m <= ki || poles[axis].iter().any(|p| p.0 >= 0.0) {
            let formatted = poles[axis]
                .iter()
                .map(|(re, im)| format!("{re:.3}{im:+.3}j"))
                .collect::<Vec<_>>()
                .join(", ");
            return Err(CertificationError::NotHurwitz {
                axis: AXIS_NAMES[axis],
                kd_kp_over_m,
                ki,
                poles: formatted,
            });
        }
    }
    let q = weights.matrix();
    let p = lyapunov::solve_continuous(&a, &q)?;
    let eig = p.symmetric_eigenvalues();
    let (min_e, max_e) = eig
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &e| {
            (lo.min(e), hi.max(e))
        });
    if min_e.is_nan() || min_e <= 0.0 || p.cholesky().is_none() {
        return Err(CertificationError::NotPositiveDefinite {
            min_eigenvalue: min_e,
        });
    }
    let pb = p * b;
    let transition = (a * dt_s).exp();
    let axis_transition: [Matrix3<f64>; 3] = std::array::from_fn(|axis| {
        let idx = [axis, 3 + axis, 6 + axis];
        Matrix3::from_fn(|i, j| transition[(idx[i], idx[j])])
    });
    let axis_pb: [Vector3<f64>; 3] = std::array::from_fn(|axis| {
        Vector3::new(pb[(axis, axis)], pb[(3 + axis, axis)], pb[(6 + axis, axis)])
    });
    Ok(CertifiedPositionGains {
        gains: *gains,
        mass_kg,
        a,
        b,
        q,
        p,
        pb,
        transition,
        dt_s,
        axis_transition,
        axis_pb,
        poles,
        p_eigenvalue_range: (min_e, max_e),
    })
}

/// LQR weights for designing `K = [K_i K_p K_d]` per axis on the triple integrator of eq. 6.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LqrWeights {
    /// State weights on (ξ, r_e, ṙ_e).
    pub q_state: [f64; 3],
    /// Control weight on the feedback force, 1/N².
    pub r_force: f64,
}

/// Designs one axis's `[K_i, K_p, K_d]` by LQR: `ż = A₀z + (1/m)e₃ u`, `u = −K z` is the
/// feedback force (the paper: "LQR, then hand-tuned").
///
/// # Errors
/// When the Riccati equation has no stabilising solution.
pub fn design_axis_lqr(mass_kg: f64, weights: &LqrWeights) -> Result<[f64; 3], RiccatiError> {
    let a = Matrix3::new(0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0);
    let b = SMatrix::<f64, 3, 1>::new(0.0, 0.0, 1.0 / mass_kg);
    let q = Matrix3::from_diagonal(&Vector3::from(weights.q_state));
    let r = SMatrix::<f64, 1, 1>::new(weights.r_force);
    let k = riccati::lqr(&a, &b, &q, &r)?;
    // u = −K z with u = −f_fb  ⇒  f_fb = K z: gains are K itself.
    Ok([k[(0, 0)], k[(0, 1)], k[(0, 2)]])
}

/// Integrator state of the position law.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct PositionState {
    /// ξ = ∫ r_e dt per axis, m·s.
    pub integral_m_s: Vec3,
}

/// One evaluation of eq. 4.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionOutput {
    /// Desired total force f_d in 𝒩, N (the adaptive term already subtracted).
    pub desired_force_n: Vec3,
    /// Error state `z = [ξ; r_e; ṙ_e]` at this tick (before the integrator advances).
    pub error_state: Vec9,
}

/// The translational reference r_d, ṙ_d, r̈_d in 𝒩 that eq. 4 tracks.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PositionReference {
    /// Desired position r_d, m.
    pub position_m: Vec3,
    /// Desired velocity ṙ_d, m/s.
    pub velocity_m_s: Vec3,
    /// Desired acceleration r̈_d, m/s².
    pub acceleration_m_s2: Vec3,
}

impl PositionReference {
    /// A fixed point with zero velocity and acceleration.
    #[must_use]
    pub fn hold(position_m: Vec3) -> Self {
        Self {
            position_m,
            ..Self::default()
        }
    }

    /// Position error r_e = r_d − r (m) and its rate ṙ_e (m/s).
    #[must_use]
    pub fn errors(&self, position_m: &Vec3, velocity_m_s: &Vec3) -> (Vec3, Vec3) {
        (
            self.position_m - position_m,
            self.velocity_m_s - velocity_m_s,
        )
    }
}

/// What eq. 4 sees in one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PositionInput {
    /// The reference r_d, ṙ_d, r̈_d.
    pub reference: PositionReference,
    /// Measured position r, 𝒩, m.
    pub position_m: Vec3,
    /// Estimated velocity ṙ, 𝒩, m/s.
    pub velocity_m_s: Vec3,
    /// Adaptive force f_ad, 𝒩, N (0 with the benchmark).
    pub adaptive_force_n: Vec3,
    /// Advance ξ this tick (conditional integration: the caller freezes it on the ground or in
    /// saturation).
    pub integrate: bool,
}

impl PositionState {
    /// Evaluates eq. 4 with the current integral, then advances ξ by `dt_s` when
    /// `input.integrate` is true.
    pub fn step(
        &mut self,
        gains: &CertifiedPositionGains,
        input: &PositionInput,
        dt_s: f64,
    ) -> PositionOutput {
        let PositionInput {
            reference,
            position_m,
            velocity_m_s,
            adaptive_force_n,
            integrate,
        } = input;
        let integrate = *integrate;
        let (r_e, v_e) = reference.errors(position_m, velocity_m_s);
        let k = &gains.gains;
        let feedback = k.kp_n_per_m.component_mul(&r_e)
            + k.ki_n_per_m_s.component_mul(&self.integral_m_s)
            + k.kd_n_s_per_m.component_mul(&v_e);
        let feedforward = reference.acceleration_m_s2 * gains.mass_kg
            + Vec3::new(0.0, 0.0, gains.mass_kg * GRAVITY_M_S2);
        let mut z = Vec9::zeros();
        z.fixed_rows_mut::<3>(0).copy_from(&self.integral_m_s);
        z.fixed_rows_mut::<3>(3).copy_from(&r_e);
        z.fixed_rows_mut::<3>(6).copy_from(&v_e);
        if integrate {
            self.integral_m_s += r_e * dt_s;
        }
        PositionOutput {
            desired_force_n: feedback + feedforward - adaptive_force_n,
            error_state: z,
        }
    }

    /// Re-bases ξ so that a gain swap from `old` to `new` leaves the commanded force unchanged at
    /// the current errors (bumpless transfer): `K_i' ξ' = K_i ξ + (K_p − K_p') r_e + (K_d − K_d') ṙ_e`.
    pub fn rebase_for_new_gains(
        &mut self,
        old: &PositionGains,
        new: &PositionGains,
        position_error_m: &Vec3,
        velocity_error_m_s: &Vec3,
    ) {
        for axis in 0..3 {
            let held = old.ki_n_per_m_s[axis] * self.integral_m_s[axis]
                + (old.kp_n_per_m[axis] - new.kp_n_per_m[axis]) * position_error_m[axis]
                + (old.kd_n_s_per_m[axis] - new.kd_n_s_per_m[axis]) * velocity_error_m_s[axis];
            self.integral_m_s[axis] = held / new.ki_n_per_m_s[axis];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_gains_have_the_spec_poles() {
        let c = certify(
            &PositionGains::paper(),
            9.5e-5,
            &LyapunovWeights::paper(),
            5e-4,
        )
        .unwrap();
        // SPEC §3.2: x/y poles −10.38 ± 8.70j and −0.287; z poles −48.34, −3.30, −0.99.
        let x = c.poles[0];
        assert!((x[2].0 + 0.287).abs() < 1e-3, "{x:?}");
        assert!((x[0].0 + 10.38).abs() < 1e-2 && (x[0].1.abs() - 8.70).abs() < 1e-2);
        let z = c.poles[2];
        assert!((z[0].0 + 48.34).abs() < 1e-2 && (z[1].0 + 3.30).abs() < 1e-2);
        assert!((z[2].0 + 0.99).abs() < 1e-2);
    }

    #[test]
    fn too_much_integral_gain_is_not_hurwitz() {
        let mut g = PositionGains::paper();
        g.ki_n_per_m_s.y = 1.0; // K_d K_p/m = 0.379 < 1
        let err = certify(&g, 9.5e-5, &LyapunovWeights::paper(), 5e-4).unwrap_err();
        assert!(
            matches!(err, CertificationError::NotHurwitz { axis: "y", .. }),
            "{err}"
        );
    }

    #[test]
    fn gain_swap_rebase_keeps_the_force_continuous() {
        let c_old = certify(
            &PositionGains::paper(),
            9.5e-5,
            &LyapunovWeights::paper(),
            5e-4,
        )
        .unwrap();
        let mut g_new = PositionGains::paper();
        g_new.kp_n_per_m *= 1.5;
        g_new.ki_n_per_m_s *= 0.7;
        let c_new = certify(&g_new, 9.5e-5, &LyapunovWeights::paper(), 5e-4).unwrap();
        let sp = PositionReference::hold(Vec3::new(0.0, 0.0, 0.1));
        let (r, v) = (Vec3::new(0.01, -0.02, 0.09), Vec3::new(0.05, 0.0, -0.01));
        let mut s = PositionState {
            integral_m_s: Vec3::new(0.003, -0.01, 0.002),
        };
        let input = PositionInput {
            reference: sp,
            position_m: r,
            velocity_m_s: v,
            adaptive_force_n: Vec3::zeros(),
            integrate: false,
        };
        let before = s.clone().step(&c_old, &input, 5e-4);
        let (re, ve) = sp.errors(&r, &v);
        s.rebase_for_new_gains(&c_old.gains, &c_new.gains, &re, &ve);
        let after = s.step(&c_new, &input, 5e-4);
        assert!((before.desired_force_n - after.desired_force_n).norm() < 1e-15);
    }
}
