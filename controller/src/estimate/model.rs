//! Process models of the MEKF: the torque-driven rigid body of SPEC §4.2 ([`Dynamic`]) and the
//! constant-rate model of the desired-attitude filter, SPEC §4.3 ([`ConstantRate`]).
//!
//! A model comes in two forms: the configuration (`Dynamic`, `ConstantRate`: plain serde-able
//! fields with units in their names) and its validated, precomputed form
//! ([`DynamicModel`], [`ConstantRateModel`]) that the filter uses on the hot path. The only way
//! to get the second is [`ProcessModel::prepare`], which rejects invalid values.
//!
//! Error state `δx = [δθ; δω]` with `q = q̂ ⊗ exp(δθ)` (body frame) and `ω = ω̂ + δω`:
//!
//! ```text
//! δẋ = F δx + G w,  F = [[−[ω̂×], I], [0, F_ωω]],  G = blkdiag(I, G_ω)
//! Dynamic:       ω̂̇ = Ĵ⁻¹(τ − ω̂ × Ĵω̂),  F_ωω = Ĵ⁻¹([(Ĵω̂)×] − [ω̂×]Ĵ),  G_ω = Ĵ⁻¹, w_ω = w_τ
//! ConstantRate:  ω̂̇ = 0,                   F_ωω = 0,                     G_ω = I,   w_ω = w_α
//! ```

use std::fmt::Debug;

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize, de::DeserializeOwned};

use crate::math::{Mat3, Vec3, is_finite3, skew};
use crate::params::{Param, key};
use crate::validate::{Bound, FieldError, check_bound};
use crate::vehicle::VehicleParams;

/// A 6×6 matrix over the error state `[δθ (rad); δω (rad/s)]`.
pub type Mat6 = SMatrix<f64, 6, 6>;
/// A 6-vector over the error state `[δθ (rad); δω (rad/s)]`.
pub type Vec6 = SVector<f64, 6>;

/// Default torque noise density σ_τ, N·m·√s: σ_α = 10 rad·s⁻¹·⁵ times J ≈ 2.2e-9 kg·m² (SPEC §4.2).
pub const DEFAULT_SIGMA_TORQUE_NM_SQRT_S: f64 = 2.2e-8;
/// Default angular-acceleration noise density of the desired-rate filter, rad·s⁻¹·⁵ (SPEC §4.3).
/// The parameter `ekf_desired.sigma_alpha`.
pub const DEFAULT_SIGMA_ALPHA_DESIRED_RAD_S15: f64 =
    <key::ekf_desired::sigma_alpha as Param>::DEFAULT;

/// Configuration of a process model; [`ProcessModel::prepare`] validates it.
pub trait ProcessModel: Copy + Debug + PartialEq {
    /// The known input of one prediction step (commanded torque, or nothing).
    type Input: Copy + Debug + Default + PartialEq + Serialize + DeserializeOwned;
    /// The validated, precomputed form used by the filter.
    type Prepared: PreparedModel<Input = Self::Input>;

    /// Validates the configuration and precomputes what the hot path needs.
    ///
    /// # Errors
    /// A [`FieldError`] naming the first invalid field.
    fn prepare(&self) -> Result<Self::Prepared, FieldError>;

    /// True when every number in `input` is finite.
    fn input_is_finite(input: &Self::Input) -> bool;
}

/// A validated process model: the nominal rate dynamics, their Jacobian and the noise density.
pub trait PreparedModel: Copy + Debug {
    /// The known input of one prediction step.
    type Input;

    /// Nominal body angular acceleration `ω̂̇`, rad/s², at body rate `omega_rad_s`.
    fn rate_derivative(&self, omega_rad_s: &Vec3, input: &Self::Input) -> Vec3;

    /// The error-state Jacobian `F` (SPEC §4.2) at body rate `omega_rad_s`, 1/s.
    fn jacobian(&self, omega_rad_s: &Vec3, input: &Self::Input) -> Mat6;

    /// `G_ω Q_ω G_ωᵀ`, the rate-block process-noise density, (rad/s)²/s.
    fn rate_noise_density(&self) -> Mat3;
}

/// The attitude-kinematics part of `F` shared by both models: `[[−[ω̂×], I], [0, F_ωω]]`.
fn jacobian_with_rate_block(omega_rad_s: &Vec3, f_ww: &Mat3) -> Mat6 {
    let mut f = Mat6::zeros();
    f.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(-skew(omega_rad_s)));
    f.fixed_view_mut::<3, 3>(0, 3).copy_from(&Mat3::identity());
    f.fixed_view_mut::<3, 3>(3, 3).copy_from(f_ww);
    f
}

/// Torque-driven rigid body with nominal inertia Ĵ (SPEC §4.2); input: commanded torque, N·m, body.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dynamic {
    /// Nominal inertia Ĵ about the CoM in body axes, kg·m² (symmetric positive definite).
    pub inertia_kg_m2: Mat3,
    /// Torque noise density σ_τ, N·m·√s (= N·m/√Hz); σ_α = σ_τ/J. Must be > 0.
    pub sigma_torque_nm_sqrt_s: f64,
}

impl Default for Dynamic {
    fn default() -> Self {
        Self::from_vehicle(
            &VehicleParams::bee_plus_plus(),
            DEFAULT_SIGMA_TORQUE_NM_SQRT_S,
        )
    }
}

impl Dynamic {
    /// The model with the nominal inertia of `vehicle` and torque noise σ_τ in N·m·√s.
    #[must_use]
    pub fn from_vehicle(vehicle: &VehicleParams, sigma_torque_nm_sqrt_s: f64) -> Self {
        Self {
            inertia_kg_m2: vehicle.inertia_kg_m2(),
            sigma_torque_nm_sqrt_s,
        }
    }
}

/// Validated [`Dynamic`]: Ĵ, Ĵ⁻¹ and the rate noise density Ĵ⁻¹σ_τ²Ĵ⁻ᵀ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicModel {
    inertia_kg_m2: Mat3,
    inertia_inv: Mat3,
    rate_noise: Mat3,
}

impl DynamicModel {
    /// Nominal inertia Ĵ, kg·m², body axes.
    #[must_use]
    pub fn inertia_kg_m2(&self) -> &Mat3 {
        &self.inertia_kg_m2
    }
}

impl ProcessModel for Dynamic {
    type Input = Vec3;
    type Prepared = DynamicModel;

    fn prepare(&self) -> Result<DynamicModel, FieldError> {
        const FIELD: &str = "inertia_kg_m2";
        let j = &self.inertia_kg_m2;
        if let Some(&value) = j.iter().find(|x| !x.is_finite()) {
            return Err(FieldError::NonFinite {
                field: FIELD.to_owned(),
                value,
            });
        }
        let scale = j.amax();
        if scale == 0.0 {
            return Err(FieldError::NotPositiveDefinite {
                field: FIELD.to_owned(),
            });
        }
        let asymmetry = (j - j.transpose()).amax() / scale;
        if asymmetry > 1e-9 {
            return Err(FieldError::NotSymmetric {
                field: FIELD.to_owned(),
                asymmetry,
            });
        }
        let Some(chol) = j.cholesky() else {
            return Err(FieldError::NotPositiveDefinite {
                field: FIELD.to_owned(),
            });
        };
        check_bound(
            "sigma_torque_nm_sqrt_s",
            self.sigma_torque_nm_sqrt_s,
            Bound::Above(0.0),
        )?;
        let inertia_inv = chol.inverse();
        let s2 = self.sigma_torque_nm_sqrt_s * self.sigma_torque_nm_sqrt_s;
        Ok(DynamicModel {
            inertia_kg_m2: *j,
            inertia_inv,
            rate_noise: inertia_inv * inertia_inv.transpose() * s2,
        })
    }

    fn input_is_finite(input: &Vec3) -> bool {
        is_finite3(input)
    }
}

impl PreparedModel for DynamicModel {
    type Input = Vec3;

    fn rate_derivative(&self, omega_rad_s: &Vec3, torque_nm: &Vec3) -> Vec3 {
        let h = self.inertia_kg_m2 * omega_rad_s;
        self.inertia_inv * (torque_nm - omega_rad_s.cross(&h))
    }

    fn jacobian(&self, omega_rad_s: &Vec3, _torque_nm: &Vec3) -> Mat6 {
        let h = self.inertia_kg_m2 * omega_rad_s;
        let f_ww = self.inertia_inv * (skew(&h) - skew(omega_rad_s) * self.inertia_kg_m2);
        jacobian_with_rate_block(omega_rad_s, &f_ww)
    }

    fn rate_noise_density(&self) -> Mat3 {
        self.rate_noise
    }
}

/// Constant-rate model of the desired-attitude filter (SPEC §4.3): `ω̇ = w_α`; no input.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConstantRate {
    /// Angular-acceleration noise density σ_α, rad·s⁻¹·⁵ (default 60, range 20–200). Must be > 0.
    pub sigma_alpha_rad_s15: f64,
}

impl Default for ConstantRate {
    fn default() -> Self {
        Self {
            sigma_alpha_rad_s15: DEFAULT_SIGMA_ALPHA_DESIRED_RAD_S15,
        }
    }
}

/// Validated [`ConstantRate`]: the rate noise density σ_α² I.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantRateModel {
    rate_noise: Mat3,
}

impl ProcessModel for ConstantRate {
    type Input = ();
    type Prepared = ConstantRateModel;

    fn prepare(&self) -> Result<ConstantRateModel, FieldError> {
        check_bound(
            "sigma_alpha_rad_s15",
            self.sigma_alpha_rad_s15,
            Bound::Above(0.0),
        )?;
        Ok(ConstantRateModel {
            rate_noise: Mat3::identity() * (self.sigma_alpha_rad_s15 * self.sigma_alpha_rad_s15),
        })
    }

    fn input_is_finite((): &()) -> bool {
        true
    }
}

impl PreparedModel for ConstantRateModel {
    type Input = ();

    fn rate_derivative(&self, _omega_rad_s: &Vec3, (): &()) -> Vec3 {
        Vec3::zeros()
    }

    fn jacobian(&self, omega_rad_s: &Vec3, (): &()) -> Mat6 {
        jacobian_with_rate_block(omega_rad_s, &Mat3::zeros())
    }

    fn rate_noise_density(&self) -> Mat3 {
        self.rate_noise
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torque_free_axisymmetric_spin_about_symmetry_axis_is_steady() {
        let model = Dynamic::default().prepare().unwrap();
        let acc = model.rate_derivative(&Vec3::new(0.0, 0.0, 7.0), &Vec3::zeros());
        assert!(acc.norm() < 1e-12, "{acc}");
    }

    #[test]
    fn pure_roll_torque_gives_roll_acceleration_torque_over_inertia() {
        let model = Dynamic::default().prepare().unwrap();
        let acc = model.rate_derivative(&Vec3::zeros(), &Vec3::new(1e-7, 0.0, 0.0));
        assert!(
            (acc - Vec3::new(1e-7 / 2.2e-9, 0.0, 0.0)).norm() < 1e-9,
            "{acc}"
        );
    }

    #[test]
    fn gyroscopic_term_has_euler_sign() {
        // Euler: Jxx ω̇x = (Jyy − Jzz) ωy ωz, with Jyy − Jzz = 0.6e-9 > 0.
        let model = Dynamic::default().prepare().unwrap();
        let acc = model.rate_derivative(&Vec3::new(0.0, 2.0, 3.0), &Vec3::zeros());
        let expected = 0.6e-9 * 6.0 / 2.2e-9;
        assert!((acc.x - expected).abs() < 1e-9, "{acc}");
    }

    #[test]
    fn rate_noise_is_torque_noise_over_inertia_squared() {
        let model = Dynamic::default().prepare().unwrap();
        let q = model.rate_noise_density();
        let expected_xx = (2.2e-8 / 2.2e-9_f64).powi(2);
        assert!((q[(0, 0)] - expected_xx).abs() < 1e-9 * expected_xx);
        assert!((q[(2, 2)] - (2.2e-8 / 1.6e-9_f64).powi(2)).abs() < 1e-6);
    }

    #[test]
    fn non_positive_definite_inertia_is_rejected() {
        let bad = Dynamic {
            inertia_kg_m2: Mat3::from_diagonal(&Vec3::new(2.2e-9, -1e-9, 1.6e-9)),
            ..Dynamic::default()
        };
        assert_eq!(
            bad.prepare().unwrap_err(),
            FieldError::NotPositiveDefinite {
                field: "inertia_kg_m2".to_owned()
            }
        );
    }

    #[test]
    fn asymmetric_inertia_is_rejected() {
        let mut j = Dynamic::default().inertia_kg_m2;
        j[(0, 1)] = 1e-10;
        let bad = Dynamic {
            inertia_kg_m2: j,
            ..Dynamic::default()
        };
        assert!(matches!(
            bad.prepare(),
            Err(FieldError::NotSymmetric { ref field, .. }) if field == "inertia_kg_m2"));
    }

    #[test]
    fn zero_or_nan_noise_is_rejected_naming_the_field() {
        let bad = Dynamic {
            sigma_torque_nm_sqrt_s: 0.0,
            ..Dynamic::default()
        };
        let msg = bad.prepare().unwrap_err().to_string();
        assert!(
            msg.contains("sigma_torque_nm_sqrt_s") && msg.contains("> 0"),
            "{msg}"
        );
        let bad = ConstantRate {
            sigma_alpha_rad_s15: f64::NAN,
        };
        assert!(matches!(
            bad.prepare(),
            Err(FieldError::NonFinite { ref field, .. }) if field == "sigma_alpha_rad_s15"));
    }

    #[test]
    fn constant_rate_jacobian_has_zero_rate_block() {
        let model = ConstantRate::default().prepare().unwrap();
        let f = model.jacobian(&Vec3::new(1.0, 2.0, 3.0), &());
        assert_eq!(f.fixed_view::<3, 3>(3, 0).into_owned(), Mat3::zeros());
        assert_eq!(f.fixed_view::<3, 3>(3, 3).into_owned(), Mat3::zeros());
        assert_eq!(f.fixed_view::<3, 3>(0, 3).into_owned(), Mat3::identity());
        assert!((f[(0, 1)] - 3.0).abs() < 1e-15); // −[ω×]₀₁ = +ω_z
    }
}
