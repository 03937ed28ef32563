//! MEKF parameters (SPEC §4.2, §4.3): the serde-able [`Params`] and its validated form
//! [`ValidParams`], which is what `predict` and `update` take.

use serde::{Deserialize, Serialize};

use super::model::{ConstantRate, Dynamic, Mat6, ProcessModel};
use crate::math::Mat3;
use crate::params::{Param, key};
use crate::validate::{Bound, FieldError, check_bound};

/// χ²₃(0.999), the default innovation gate (SPEC §4.2): the parameter `ekf.gate_chi2`.
pub const DEFAULT_GATE_CHI2: f64 = <key::ekf::gate_chi2 as Param>::DEFAULT;
/// Default mocap attitude noise σ_m per axis, rad (0.3°, SPEC §4.2): `ekf.sigma_meas_rad`.
pub const DEFAULT_SIGMA_MEAS_RAD: f64 = <key::ekf::sigma_meas_rad as Param>::DEFAULT;
/// Default "measurement" noise of the desired-attitude filter, rad (1°, SPEC §4.3):
/// `ekf_desired.sigma_meas_rad`.
pub const DEFAULT_SIGMA_MEAS_DESIRED_RAD: f64 =
    <key::ekf_desired::sigma_meas_rad as Param>::DEFAULT;
/// Default attitude random walk σ_θw, rad/√s (numerical regularisation, SPEC §4.2):
/// `ekf.sigma_theta_w`.
pub const DEFAULT_SIGMA_THETA_W_RAD_SQRT_S: f64 = <key::ekf::sigma_theta_w as Param>::DEFAULT;
/// Default initial attitude standard deviation, rad (2°, SPEC §4.2).
pub const DEFAULT_INIT_SIGMA_ATTITUDE_RAD: f64 = 2.0 * std::f64::consts::PI / 180.0;
/// Default initial rate standard deviation, rad/s (SPEC §4.2).
pub const DEFAULT_INIT_SIGMA_RATE_RAD_S: f64 = 1.0;
/// Default number of consecutive consistent samples before the filter reports `Running`.
pub const DEFAULT_WARMUP_SAMPLES: u32 = 10;
/// Default number of consecutive gate rejections that re-seed the filter:
/// `ekf.reinit_after_rejections`.
pub const DEFAULT_REINIT_AFTER_REJECTIONS: u32 =
    <key::ekf::reinit_after_rejections as Param>::DEFAULT;

/// How a measurement's age (capture-to-now latency, s) is compensated (SPEC §4.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LatencyMode {
    /// Apply the measurement as if it were current (the age only orders frames: duplicates and
    /// out-of-order frames are still rejected).
    None,
    /// Rotate it forward with the current rate: `q_m ← q_m ⊗ exp(ω̂·age)` (option b).
    Extrapolate,
    /// Apply it at its capture time from the ring buffer and re-propagate the nominal state to
    /// now (option a); the covariance stays at the capture time, the fusion horizon (see
    /// [`super::Mekf::covariance`]).
    Replay,
}

/// MEKF parameters over process model `M`. Validate with [`Params::validate`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params<M> {
    /// The process model and its noise.
    pub model: M,
    /// Measurement noise σ_m per axis of the body-frame attitude error, rad; > 0 (an operator's
    /// bounds are the parameter registry's).
    pub sigma_meas_rad: f64,
    /// Attitude random-walk density σ_θw, rad/√s; ≥ 0.
    pub sigma_theta_w_rad_sqrt_s: f64,
    /// Innovation gate on the NIS `yᵀS⁻¹y` (χ² with 3 degrees of freedom); > 0.
    pub gate_chi2: f64,
    /// Latency compensation applied to each measurement.
    pub latency: LatencyMode,
    /// Initial attitude standard deviation per axis, rad; in (0, π].
    pub init_sigma_attitude_rad: f64,
    /// Initial rate standard deviation per axis, rad/s; > 0.
    pub init_sigma_rate_rad_s: f64,
    /// Consecutive consistent samples, the seed included, before the status is `Running`; ≥ 2
    /// (a seed alone is never trusted).
    pub warmup_samples: u32,
    /// Consecutive gate rejections while running after which the filter re-seeds; ≥ 1.
    pub reinit_after_rejections: u32,
}

impl<M: Default> Params<M> {
    fn with_model_defaults(sigma_meas_rad: f64, latency: LatencyMode) -> Self {
        Self {
            model: M::default(),
            sigma_meas_rad,
            sigma_theta_w_rad_sqrt_s: DEFAULT_SIGMA_THETA_W_RAD_SQRT_S,
            gate_chi2: DEFAULT_GATE_CHI2,
            latency,
            init_sigma_attitude_rad: DEFAULT_INIT_SIGMA_ATTITUDE_RAD,
            init_sigma_rate_rad_s: DEFAULT_INIT_SIGMA_RATE_RAD_S,
            warmup_samples: DEFAULT_WARMUP_SAMPLES,
            reinit_after_rejections: DEFAULT_REINIT_AFTER_REJECTIONS,
        }
    }
}

impl Default for Params<Dynamic> {
    /// The body-rate filter of SPEC §4.2: Bee++ inertia, σ_α = 10, σ_m = 0.3°, replay latency.
    fn default() -> Self {
        Self::with_model_defaults(DEFAULT_SIGMA_MEAS_RAD, LatencyMode::Replay)
    }
}

impl Default for Params<ConstantRate> {
    /// The desired-rate filter of SPEC §4.3: σ_α,d = 60, R_d = (1°)², no latency (q_d is current).
    fn default() -> Self {
        Self::with_model_defaults(DEFAULT_SIGMA_MEAS_DESIRED_RAD, LatencyMode::None)
    }
}

impl<M: ProcessModel> Params<M> {
    /// Checks every field and precomputes R, P₀ and the model constants.
    ///
    /// # Errors
    /// A [`FieldError`] naming the first invalid field, its value and the bound.
    pub fn validate(&self) -> Result<ValidParams<M>, FieldError> {
        ValidParams::new(*self)
    }
}

/// Validated parameters with the constants derived from them; immutable during a step.
#[derive(Debug, Clone, Copy)]
pub struct ValidParams<M: ProcessModel> {
    params: Params<M>,
    model: M::Prepared,
    meas_cov: Mat3,
    initial_cov: Mat6,
    noise_density: Mat6,
}

impl<M: ProcessModel> ValidParams<M> {
    /// Validates `params`.
    ///
    /// # Errors
    /// A [`FieldError`] naming the first invalid field, its value and the bound.
    pub fn new(params: Params<M>) -> Result<Self, FieldError> {
        let p = &params;
        // What the filter's mathematics needs; how far an operator may go is the parameter
        // registry's bound (`ekf.sigma_meas_rad`, `ekf_desired.sigma_meas_rad`, …), kept there only.
        check_bound("sigma_meas_rad", p.sigma_meas_rad, Bound::Above(0.0))?;
        check_bound(
            "sigma_theta_w_rad_sqrt_s",
            p.sigma_theta_w_rad_sqrt_s,
            Bound::AtLeast(0.0),
        )?;
        check_bound("gate_chi2", p.gate_chi2, Bound::Above(0.0))?;
        check_bound(
            "init_sigma_attitude_rad",
            p.init_sigma_attitude_rad,
            Bound::AboveUpTo(0.0, std::f64::consts::PI),
        )?;
        check_bound(
            "init_sigma_rate_rad_s",
            p.init_sigma_rate_rad_s,
            Bound::Above(0.0),
        )?;
        check_bound(
            "warmup_samples",
            f64::from(p.warmup_samples),
            Bound::AtLeast(2.0),
        )?;
        check_bound(
            "reinit_after_rejections",
            f64::from(p.reinit_after_rejections),
            Bound::AtLeast(1.0),
        )?;
        let model = p.model.prepare()?;

        let meas_cov = Mat3::identity() * (p.sigma_meas_rad * p.sigma_meas_rad);
        let mut initial_cov = Mat6::zeros();
        let (sa, sr) = (p.init_sigma_attitude_rad, p.init_sigma_rate_rad_s);
        for i in 0..3 {
            initial_cov[(i, i)] = sa * sa;
            initial_cov[(i + 3, i + 3)] = sr * sr;
        }
        let mut noise_density = Mat6::zeros();
        let sw = p.sigma_theta_w_rad_sqrt_s;
        noise_density
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Mat3::identity() * (sw * sw)));
        noise_density
            .fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&super::model::PreparedModel::rate_noise_density(&model));
        Ok(Self {
            params,
            model,
            meas_cov,
            initial_cov,
            noise_density,
        })
    }

    /// The validated parameters.
    #[must_use]
    pub fn params(&self) -> &Params<M> {
        &self.params
    }

    /// The validated process model.
    #[must_use]
    pub fn model(&self) -> &M::Prepared {
        &self.model
    }

    /// Measurement covariance R = σ_m² I, rad².
    #[must_use]
    pub fn meas_cov(&self) -> &Mat3 {
        &self.meas_cov
    }

    /// Initial covariance P₀ = diag(σ_θ0² I, σ_ω0² I), rad² and (rad/s)².
    #[must_use]
    pub fn initial_cov(&self) -> &Mat6 {
        &self.initial_cov
    }

    /// Continuous process-noise density `G Q_c Gᵀ`, per second.
    #[must_use]
    pub fn noise_density(&self) -> &Mat6 {
        &self.noise_density
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate() {
        assert!(Params::<Dynamic>::default().validate().is_ok());
        assert!(Params::<ConstantRate>::default().validate().is_ok());
    }

    #[test]
    fn desired_rate_defaults_follow_spec_4_3() {
        let p = Params::<ConstantRate>::default();
        assert!((p.sigma_meas_rad.to_degrees() - 1.0).abs() < 1e-12);
        assert!((p.model.sigma_alpha_rad_s15 - 60.0).abs() < 1e-12);
        assert_eq!(p.latency, LatencyMode::None);
        assert_eq!(Params::<Dynamic>::default().latency, LatencyMode::Replay);
    }

    #[test]
    fn out_of_range_fields_are_named_not_clamped() {
        let p = Params {
            sigma_meas_rad: 0.0,
            ..Params::<Dynamic>::default()
        };
        assert!(matches!(
            p.validate(),
            Err(FieldError::OutOfRange { ref field, value, .. }) if field == "sigma_meas_rad" && value == 0.0
        ));
        let p = Params {
            warmup_samples: 0,
            ..Params::<Dynamic>::default()
        };
        let msg = p.validate().unwrap_err().to_string();
        assert_eq!(msg, "`warmup_samples` = 0 is out of range: must be >= 2");
        let p = Params {
            gate_chi2: f64::INFINITY,
            ..Params::<Dynamic>::default()
        };
        assert!(matches!(
            p.validate(),
            Err(FieldError::NonFinite { ref field, .. }) if field == "gate_chi2"));
    }

    #[test]
    fn model_errors_propagate() {
        let p = Params {
            model: Dynamic {
                sigma_torque_nm_sqrt_s: -1.0,
                ..Dynamic::default()
            },
            ..Params::<Dynamic>::default()
        };
        assert!(matches!(
            p.validate(),
            Err(FieldError::OutOfRange { ref field, .. }) if field == "sigma_torque_nm_sqrt_s"));
    }

    #[test]
    fn params_round_trip_through_json() {
        let p = Params::<Dynamic>::default();
        let json = serde_json::to_string(&p).unwrap();
        let back: Params<Dynamic> = serde_json::from_str(&json).unwrap();
        assert_eq!(p, back);
    }
}
