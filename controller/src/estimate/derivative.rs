//! The benchmark low-pass derivative `D(s) = λs/(s + λ)` (SPEC §4.1; reference paper eq. 19).
//!
//! Every discretisation below has the form `y_k = a y_{k−1} + b (u_k − u_{k−1})` with the real
//! interval `T` between the two samples:
//!
//! | [`Discretisation`] | `a` | `b` | ramp slope `s` gives |
//! |---|---|---|---|
//! | `BackwardEuler` (default) | `1/(1 + λT)` | `λ/(1 + λT)` | `s` |
//! | `Tustin` | `(2 − λT)/(2 + λT)` | `2λ/(2 + λT)` | `s` |
//! | `Zoh` (step-invariant) | `e^{−λT}` | `λ` | `s·λT/(1 − e^{−λT})` (+13 % at λT = 0.25) |
//! | `RampInvariant` | `e^{−λT}` | `(1 − e^{−λT})/T` | `s` |
//!
//! `Zoh` is the table entry of SPEC §4.1: it samples the continuous *step* response exactly but,
//! because it treats the input as a staircase, over-reads the slope of a sampled ramp. Its ramp
//! twin `RampInvariant` (first-order hold) is exact for piecewise-linear input and is the one to
//! use if a matched discretisation is wanted. Forward Euler, `a = 1 − λT`, is deliberately not
//! offered: it is unstable for λT > 2 and, for every λT, no better than Backward Euler.
//!
//! **Rate mismatch (SPEC §4.1).** Mocap samples (and q_d, which depends on mocap position) change
//! only every 2 ms. The filters here run on *new samples only*: each `push` carries the sample's
//! capture time, a sample whose time is not later than the previous one is ignored and the
//! output is held, and the real interval between samples is used. Calling `push` with the latest
//! frame on every 2 kHz tick is therefore correct and never differentiates a staircase.
//!
//! **Attitude (q → ω, and q_d → ω_d).** [`QuaternionRate`] enforces hemisphere continuity
//! (`q_k ← −q_k` when `q_k·q_{k−1} < 0`), filters the four components to `q̇_f`, and returns
//! `ω = 2 vec(q* ⊗ q̇_f)` (body frame). The first sample initialises the filter with zero output.

use nalgebra::{Quaternion, SVector};
use serde::{Deserialize, Serialize};

use crate::math::quat::{body_rate_from_derivative, same_hemisphere};
use crate::math::{Quat, Vec3};
use crate::params::{Param, key};
use crate::validate::{Bound, FieldError, check_bound};

/// Default λ for position → velocity, rad/s: the parameter `lpf.position_lambda_rad_s`.
pub const DEFAULT_LAMBDA_POSITION_RAD_S: f64 = <key::lpf::position_lambda_rad_s as Param>::DEFAULT;
/// Default λ for the attitude channels, rad/s: the parameter `lpf.attitude_lambda_rad_s`.
pub const DEFAULT_LAMBDA_ATTITUDE_RAD_S: f64 = <key::lpf::attitude_lambda_rad_s as Param>::DEFAULT;

/// Discretisation of `D(s)`; see the module table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Discretisation {
    /// Backward Euler, `s ≈ (1 − z⁻¹)/T`: unconditionally stable, exact ramp slope.
    #[default]
    BackwardEuler,
    /// Tustin (bilinear), `s ≈ (2/T)(1 − z⁻¹)/(1 + z⁻¹)`: exact ramp slope.
    Tustin,
    /// Zero-order-hold (step-invariant): exact samples of the step response.
    Zoh,
    /// First-order-hold (ramp-invariant): exact samples of the response to a piecewise-linear input.
    RampInvariant,
}

impl Discretisation {
    /// Coefficients `(a, b)` of `y_k = a y_{k−1} + b (u_k − u_{k−1})` for λ in rad/s and a
    /// sample interval `interval_s` > 0; `b` is in 1/s.
    #[must_use]
    pub fn coefficients(self, lambda_rad_s: f64, interval_s: f64) -> (f64, f64) {
        let lt = lambda_rad_s * interval_s;
        match self {
            Self::BackwardEuler => (1.0 / (1.0 + lt), lambda_rad_s / (1.0 + lt)),
            Self::Tustin => ((2.0 - lt) / (2.0 + lt), 2.0 * lambda_rad_s / (2.0 + lt)),
            Self::Zoh => ((-lt).exp(), lambda_rad_s),
            Self::RampInvariant => ((-lt).exp(), -(-lt).exp_m1() / interval_s),
        }
    }
}

/// Parameters of one `D(s)` channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DerivativeParams {
    /// Filter bandwidth λ, rad/s; finite and > 0.
    pub lambda_rad_s: f64,
    /// Discretisation (default Backward Euler).
    pub discretisation: Discretisation,
}

impl DerivativeParams {
    /// Position → velocity: λ = 125 rad/s, Backward Euler.
    #[must_use]
    pub const fn position_default() -> Self {
        Self {
            lambda_rad_s: DEFAULT_LAMBDA_POSITION_RAD_S,
            discretisation: Discretisation::BackwardEuler,
        }
    }

    /// Attitude → rate (q → ω or q_d → ω_d): λ = 100 rad/s, Backward Euler.
    #[must_use]
    pub const fn attitude_default() -> Self {
        Self {
            lambda_rad_s: DEFAULT_LAMBDA_ATTITUDE_RAD_S,
            discretisation: Discretisation::BackwardEuler,
        }
    }

    /// Checks λ.
    ///
    /// # Errors
    /// [`FieldError`] naming `lambda_rad_s` when it is not finite and positive.
    pub fn validate(&self) -> Result<ValidDerivativeParams, FieldError> {
        check_bound("lambda_rad_s", self.lambda_rad_s, Bound::Above(0.0))?;
        Ok(ValidDerivativeParams(*self))
    }
}

/// [`DerivativeParams`] that passed validation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValidDerivativeParams(DerivativeParams);

impl ValidDerivativeParams {
    /// The validated parameters.
    #[must_use]
    pub fn params(&self) -> &DerivativeParams {
        &self.0
    }
}

/// What one `push` did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SampleOutcome {
    /// First sample: the filter is initialised and its output is zero.
    First,
    /// A new sample was filtered with the real interval since the previous one.
    Updated,
    /// The sample time was not later than the previous one: output held, nothing changed.
    Held,
    /// The sample or its time was NaN or infinite: ignored.
    RejectedNonFinite,
    /// A quaternion sample was not unit-norm to 1e-3: ignored.
    RejectedInvalid,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct LastSample<const N: usize> {
    input: SVector<f64, N>,
    time_s: f64,
}

/// `D(s)` applied componentwise to an N-vector.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct Channels<const N: usize> {
    last: Option<LastSample<N>>,
    output: SVector<f64, N>,
}

impl<const N: usize> Channels<N> {
    const fn new() -> Self {
        Self {
            last: None,
            output: SVector::from_array_storage(nalgebra::ArrayStorage([[0.0; N]; 1])),
        }
    }

    fn is_new(&self, time_s: f64) -> bool {
        self.last.is_none_or(|l| time_s > l.time_s)
    }

    /// Filters a finite sample; the caller has checked finiteness.
    fn push(
        &mut self,
        p: &ValidDerivativeParams,
        u: &SVector<f64, N>,
        time_s: f64,
    ) -> SampleOutcome {
        let Some(last) = self.last else {
            self.last = Some(LastSample { input: *u, time_s });
            self.output = SVector::zeros();
            return SampleOutcome::First;
        };
        if time_s <= last.time_s {
            return SampleOutcome::Held;
        }
        let p = p.params();
        let (a, b) = p
            .discretisation
            .coefficients(p.lambda_rad_s, time_s - last.time_s);
        self.output = self.output * a + (u - last.input) * b;
        self.last = Some(LastSample { input: *u, time_s });
        SampleOutcome::Updated
    }
}

/// `D(s)` on a 3-vector, e.g. position (m, 𝒩) → velocity (m/s, 𝒩); serde-able state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VectorDerivative {
    channels: Channels<3>,
}

impl Default for VectorDerivative {
    fn default() -> Self {
        Self::new()
    }
}

impl VectorDerivative {
    /// A filter that has seen no sample.
    #[must_use]
    pub const fn new() -> Self {
        Self {
            channels: Channels::new(),
        }
    }

    /// Feeds `sample` captured at `sample_time_s` (s, any fixed origin). Only a time later than
    /// the previous sample's filters anything; otherwise the output is held.
    pub fn push(
        &mut self,
        params: &ValidDerivativeParams,
        sample: &Vec3,
        sample_time_s: f64,
    ) -> SampleOutcome {
        if !(sample.iter().all(|x| x.is_finite()) && sample_time_s.is_finite()) {
            return SampleOutcome::RejectedNonFinite;
        }
        self.channels.push(params, sample, sample_time_s)
    }

    /// The filtered derivative, input units per second (held between samples; zero at first).
    #[must_use]
    pub fn output(&self) -> Vec3 {
        self.channels.output
    }

    /// Forgets all samples.
    pub fn reset(&mut self) {
        *self = Self::new();
    }
}

/// `D(s)` body rate from an attitude stream: q → ω, or q_d → ω_d (SPEC §4.1); serde-able state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct QuaternionRate {
    channels: Channels<4>,
    last_attitude: Option<Quat>,
    rate_rad_s: Vec3,
}

impl Default for QuaternionRate {
    fn default() -> Self {
        Self::new()
    }
}

impl QuaternionRate {
    /// A filter that has seen no sample.
    #[must_use]
    pub const fn new() -> Self {
        Self {
            channels: Channels::new(),
            last_attitude: None,
            rate_rad_s: Vec3::new(0.0, 0.0, 0.0),
        }
    }

    /// Feeds the attitude `q_NB` (either sign) captured at `sample_time_s`, s. Only a time later
    /// than the previous sample's filters anything; otherwise the output is held.
    pub fn push(
        &mut self,
        params: &ValidDerivativeParams,
        attitude: &Quat,
        sample_time_s: f64,
    ) -> SampleOutcome {
        if !(attitude.coords.iter().all(|x| x.is_finite()) && sample_time_s.is_finite()) {
            return SampleOutcome::RejectedNonFinite;
        }
        let norm = attitude.coords.norm();
        if (norm - 1.0).abs() > 1e-3 {
            return SampleOutcome::RejectedInvalid;
        }
        if !self.channels.is_new(sample_time_s) {
            return SampleOutcome::Held;
        }
        let q = Quat::new_unchecked(attitude.into_inner() / norm);
        let q = match &self.last_attitude {
            Some(prev) => same_hemisphere(&q, prev),
            None => q,
        };
        let outcome = self.channels.push(params, &q.coords, sample_time_s);
        let q_dot = Quaternion::from_vector(self.channels.output);
        self.rate_rad_s = body_rate_from_derivative(q.quaternion(), &q_dot);
        self.last_attitude = Some(q);
        outcome
    }

    /// The filtered body rate ω, rad/s, body frame (held between samples; zero at first).
    #[must_use]
    pub fn rate_rad_s(&self) -> Vec3 {
        self.rate_rad_s
    }

    /// Forgets all samples.
    pub fn reset(&mut self) {
        *self = Self::new();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::quat::{exp_map, negate};

    const T_S: f64 = 2e-3;

    fn all() -> [Discretisation; 4] {
        [
            Discretisation::BackwardEuler,
            Discretisation::Tustin,
            Discretisation::Zoh,
            Discretisation::RampInvariant,
        ]
    }

    #[test]
    fn non_positive_or_nan_lambda_is_rejected() {
        for lambda in [0.0, -5.0] {
            let p = DerivativeParams {
                lambda_rad_s: lambda,
                ..DerivativeParams::position_default()
            };
            let msg = p.validate().unwrap_err().to_string();
            assert!(
                msg.starts_with("`lambda_rad_s` = ") && msg.ends_with("> 0"),
                "{msg}"
            );
        }
        let p = DerivativeParams {
            lambda_rad_s: f64::NAN,
            ..DerivativeParams::position_default()
        };
        assert!(matches!(p.validate(), Err(FieldError::NonFinite { .. })));
    }

    #[test]
    fn every_discretisation_is_stable_even_for_large_lambda_t() {
        for d in all() {
            for lt in [0.01, 0.25, 2.5, 40.0] {
                let (a, _) = d.coefficients(lt / T_S, T_S);
                assert!(a.abs() < 1.0, "{d:?} at λT = {lt}: a = {a}");
            }
        }
    }

    #[test]
    fn zoh_samples_the_continuous_step_response_exactly() {
        // Unit step at k = 0 (u_{-1} = 0): continuous y(t) = λ e^{−λt}.
        let p = DerivativeParams {
            lambda_rad_s: 125.0,
            discretisation: Discretisation::Zoh,
        }
        .validate()
        .unwrap();
        let mut d = VectorDerivative::new();
        d.push(&p, &Vec3::zeros(), -T_S);
        for k in 0..20 {
            let t = f64::from(k) * T_S;
            d.push(&p, &Vec3::x(), t);
            let expected = 125.0 * (-125.0 * t).exp();
            assert!((d.output().x - expected).abs() < 1e-9 * 125.0, "k = {k}");
        }
    }

    #[test]
    fn repeated_or_older_timestamps_hold_the_output() {
        let p = DerivativeParams::position_default().validate().unwrap();
        let mut d = VectorDerivative::new();
        assert_eq!(d.push(&p, &Vec3::zeros(), 0.0), SampleOutcome::First);
        assert_eq!(d.push(&p, &Vec3::x(), T_S), SampleOutcome::Updated);
        let held = d.output();
        assert!(held.x > 0.0);
        assert_eq!(d.push(&p, &(Vec3::x() * 5.0), T_S), SampleOutcome::Held);
        assert_eq!(
            d.push(&p, &(Vec3::x() * 5.0), 0.5 * T_S),
            SampleOutcome::Held
        );
        assert_eq!(d.output(), held);
    }

    #[test]
    fn non_finite_samples_leave_the_state_untouched() {
        let p = DerivativeParams::attitude_default().validate().unwrap();
        let mut d = QuaternionRate::new();
        d.push(&p, &Quat::identity(), 0.0);
        d.push(&p, &exp_map(&Vec3::new(0.01, 0.0, 0.0)), T_S);
        let before = d;
        let bad = Quat::new_unchecked(Quaternion::new(f64::NAN, 0.0, 0.0, 0.0));
        assert_eq!(
            d.push(&p, &bad, 2.0 * T_S),
            SampleOutcome::RejectedNonFinite
        );
        let bad = Quat::new_unchecked(Quaternion::new(2.0, 0.0, 0.0, 0.0));
        assert_eq!(d.push(&p, &bad, 2.0 * T_S), SampleOutcome::RejectedInvalid);
        assert_eq!(
            d.push(&p, &Quat::identity(), f64::NAN),
            SampleOutcome::RejectedNonFinite
        );
        assert_eq!(d, before);
    }

    #[test]
    fn sign_flipped_samples_give_the_same_rate() {
        let p = DerivativeParams::attitude_default().validate().unwrap();
        let (mut plain, mut flipped) = (QuaternionRate::new(), QuaternionRate::new());
        let w = Vec3::new(0.5, -1.0, 2.0);
        for k in 0..50 {
            let t = f64::from(k) * T_S;
            let q = exp_map(&(w * t));
            plain.push(&p, &q, t);
            let q_sent = if k % 3 == 1 { negate(&q) } else { q };
            flipped.push(&p, &q_sent, t);
            assert!(
                (plain.rate_rad_s() - flipped.rate_rad_s()).norm() < 1e-12,
                "k = {k}"
            );
        }
        assert!(plain.rate_rad_s().norm() > 1.0);
    }

    #[test]
    fn state_round_trips_through_json() {
        let p = DerivativeParams::attitude_default().validate().unwrap();
        let mut d = QuaternionRate::new();
        d.push(&p, &Quat::identity(), 0.0);
        d.push(&p, &exp_map(&Vec3::new(0.0, 0.01, 0.0)), T_S);
        let back: QuaternionRate =
            serde_json::from_value(serde_json::to_value(d).unwrap()).unwrap();
        assert_eq!(back, d);
    }
}
