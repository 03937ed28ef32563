//! Hybrid multiplicative EKF for attitude and body rate (SPEC §4.2; ω_d filter of SPEC §4.3).
//!
//! Nominal state `q̂ = q_NB`, `ω̂` (body, rad/s); error state `δx = [δθ; δω]` with
//! `q = q̂ ⊗ exp(δθ)` (body-frame error) and `ω = ω̂ + δω`. This is the 6-state form SPEC §9.5
//! asks for in place of the reference paper's additive 7-state eqs. 20–23.
//!
//! * **Predict** (every control tick, `dt_s` is an argument, no clock): `ω̂` by Heun's method on
//!   the model's `ω̂̇`, `q̂ ← q̂ ⊗ exp(ω̄ dt)` with the mean rate ω̄ of the step, normalised;
//!   `Φ = I + F dt + ½F²dt²` with `F` at the start of the step; `P ← ΦPΦᵀ + Q_d` with Van
//!   Loan's `Q_d = Q dt + ½(FQ + QFᵀ)dt² + ⅓FQFᵀdt³`, `Q = GQ_cGᵀ` (SPEC's first-order
//!   `Q dt` leaves the rate covariance ≈ 4 % too large: mean NEES 5.7 instead of 6).
//! * **Update** (a measured `q_m`): hemisphere fix, `δq = q̂* ⊗ q_m`, `y = log(δq)`, `H = [I 0]`,
//!   `S = P_θθ + R`, χ² gate on `yᵀS⁻¹y`, `K = PHᵀS⁻¹`, Joseph form, multiplicative reset with
//!   the exact reset Jacobian `blkdiag(I − ½[δθ̂×], I)`.
//! * **Latency** ([`LatencyMode`]): the caller passes the measurement's *age* — the time from its
//!   capture to the filter's current time, s (e.g. `now_s − frame.capture_time_s` when the update
//!   is called before this tick's `predict`). `Replay` applies the update to the buffered state
//!   whose time is nearest the capture time (the sub-tick residual, or the part of the age beyond
//!   the buffer, is bridged by rotating `q_m` with that state's `ω̂`) and re-propagates the stored
//!   inputs to now.
//!
//! **Initialisation.** Until a first valid sample arrives there is no estimate: `predict` does
//! nothing, `attitude()` is the identity and `rate_rad_s()` zero. The first valid sample seeds
//! `q̂₀ = q_m` (taken with `q0 ≥ 0`), `ω̂₀ = 0`, `P₀ = diag(σ_θ0² I, σ_ω0² I)`; from then on the
//! full predict/update cycle runs and the estimate evolves normally, but the status is
//! `Initialising` until `warmup_samples` (default 10) consecutive consistent samples, the seed
//! included, have been seen. During warm-up a gate rejection re-seeds the filter from the
//! rejected sample (so a bad seed cannot lock the filter out), and a non-finite or invalid sample
//! restarts the count without touching the state.
//!
//! Non-finite or out-of-domain inputs never reach the state; rejected measurements leave the
//! estimate, the covariance and the replay buffer bit-for-bit unchanged. Nothing allocates.

use std::marker::PhantomData;

use serde::{Deserialize, Serialize};

use super::health::{Health, PredictOutcome, Status, UpdateOutcome};
use super::history::{History, Snapshot};
use super::kalman::{Correction, Estimate, corrected, covariance_is_sane, propagated};
use super::model::{Mat6, ProcessModel, Vec6};
use super::params::{LatencyMode, ValidParams};
use crate::math::quat::{exp_map, log_map, negate};
use crate::math::{Quat, Vec3};

/// A measured quaternion whose norm differs from 1 by more than this is rejected.
pub const UNIT_NORM_TOLERANCE: f64 = 1e-3;
/// Capture times closer than this, s, are the same capture (a duplicate frame).
const SAME_CAPTURE_S: f64 = 1e-7;

/// Where a measurement is fused: `back` ticks before now (0 = the current state), whose time is
/// `age_s` before now, and whether the buffer was too short to reach the capture time.
struct Target {
    back: usize,
    age_s: f64,
    beyond_buffer: bool,
}

/// The hybrid MEKF over process model `M`. This struct is the serde-able filter `State`:
/// snapshot it with serde and it resumes exactly, replay buffer included (with a lossless
/// format; serde_json's text parser needs its `float_roundtrip` feature for that).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Mekf<M: ProcessModel> {
    status: Status,
    estimate: Estimate,
    health: Health,
    history: History<M::Input>,
    /// Ticks before now of the state the last fused measurement was applied to.
    last_fused_back: usize,
    /// Age of the last fused (or seeding) capture relative to now, s.
    last_capture_age_s: Option<f64>,
    #[serde(skip)]
    model: PhantomData<M>,
}

/// The body-rate filter of SPEC §4.2 (input: commanded torque, N·m, body frame).
pub type BodyRateFilter = Mekf<super::model::Dynamic>;
/// The desired-rate filter of SPEC §4.3 (input: none).
pub type DesiredRateFilter = Mekf<super::model::ConstantRate>;

impl<M: ProcessModel> Default for Mekf<M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<M: ProcessModel> Mekf<M> {
    /// An uninitialised filter (no estimate until the first valid sample).
    #[must_use]
    pub fn new() -> Self {
        Self {
            status: Status::Uninitialised,
            estimate: Estimate {
                attitude: Quat::identity(),
                rate_rad_s: Vec3::zeros(),
                covariance: Mat6::identity(),
            },
            health: Health {
                not_initialised: true,
                ..Health::default()
            },
            history: History::default(),
            last_fused_back: 0,
            last_capture_age_s: None,
            model: PhantomData,
        }
    }

    /// Lifecycle status.
    #[must_use]
    pub fn status(&self) -> Status {
        self.status
    }

    /// True once warmed up (`Status::Running`): the estimate may be used for control.
    #[must_use]
    pub fn is_running(&self) -> bool {
        self.status == Status::Running
    }

    /// Estimated attitude `q̂ = q_NB` (identity before initialisation).
    #[must_use]
    pub fn attitude(&self) -> Quat {
        self.estimate.attitude
    }

    /// Estimated body angular rate `ω̂`, rad/s, body frame (zero before initialisation).
    #[must_use]
    pub fn rate_rad_s(&self) -> Vec3 {
        self.estimate.rate_rad_s
    }

    /// Error-state covariance P over `[δθ (rad, body); δω (rad/s, body)]`.
    #[must_use]
    pub fn covariance(&self) -> &Mat6 {
        &self.estimate.covariance
    }

    /// Health flags and counters.
    #[must_use]
    pub fn health(&self) -> &Health {
        &self.health
    }

    /// The error state `[log(q̂* ⊗ q); ω − ω̂]` (rad; rad/s, body) of a known truth (simulation).
    #[must_use]
    pub fn error_state(&self, true_attitude: &Quat, true_rate_rad_s: &Vec3) -> Vec6 {
        let dtheta = log_map(&(self.estimate.attitude.inverse() * true_attitude));
        let dw = true_rate_rad_s - self.estimate.rate_rad_s;
        Vec6::new(dtheta.x, dtheta.y, dtheta.z, dw.x, dw.y, dw.z)
    }

    /// Forgets everything but the health counters and returns to `Uninitialised`.
    pub fn reset(&mut self) {
        let health = self.health;
        *self = Self::new();
        self.health = Health {
            not_initialised: true,
            ..health
        };
    }

    fn set_status(&mut self, status: Status) {
        self.status = status;
        self.health.not_initialised = status != Status::Running;
    }

    /// Propagates the state by `dt_s` seconds with the known `input` (torque, N·m, body frame,
    /// for the dynamic model). Starts a new tick: the health flags are cleared first.
    pub fn predict(
        &mut self,
        params: &ValidParams<M>,
        input: &M::Input,
        dt_s: f64,
    ) -> PredictOutcome {
        self.health.begin_tick();
        if !(dt_s.is_finite() && dt_s > 0.0) {
            self.health.reject_input();
            return PredictOutcome::RejectedInvalidDt;
        }
        if self.status == Status::Uninitialised {
            return PredictOutcome::NotInitialised;
        }
        let current = self.estimate;
        let mut outcome = PredictOutcome::Propagated;
        let mut input = *input;
        let mut next = None;
        if M::input_is_finite(&input) {
            next = self.step(params, &current, &input, dt_s);
        }
        if next.is_none() {
            // Non-finite, or finite but so large that the state would overflow.
            self.health.reject_input();
            outcome = PredictOutcome::PropagatedWithoutInput;
            input = M::Input::default();
            next = self.step(params, &current, &input, dt_s);
        }
        let Some(next) = next else {
            self.fail_numerically();
            return outcome;
        };
        if params.params().latency == LatencyMode::Replay {
            let mut snapshot = Snapshot {
                input,
                dt_s,
                ..Snapshot::default()
            };
            self.estimate.store(&mut snapshot);
            self.history.push(snapshot);
        }
        self.estimate = next;
        self.last_fused_back = self.last_fused_back.saturating_add(1);
        self.last_capture_age_s = self.last_capture_age_s.map(|a| a + dt_s);
        outcome
    }

    /// One propagation with the covariance sanity check (a bad P is reset to P₀ and flagged).
    fn step(
        &mut self,
        params: &ValidParams<M>,
        est: &Estimate,
        input: &M::Input,
        dt_s: f64,
    ) -> Option<Estimate> {
        let mut next = propagated(params, est, input, dt_s)?;
        if !covariance_is_sane(&next.covariance) {
            next.covariance = *params.initial_cov();
            self.health.reset_covariance();
        }
        Some(next)
    }

    /// The state became non-finite despite finite inputs: start over from the next sample.
    fn fail_numerically(&mut self) {
        self.reset();
        self.health.reset_covariance();
        self.health.reinitialised = true;
        self.health.reinitialisations = self.health.reinitialisations.saturating_add(1);
    }

    /// Fuses the measured attitude `measured` (`q_NB`, either sign) captured `age_s` seconds
    /// before the filter's current time (≥ 0; 0 when the sample is current).
    pub fn update(
        &mut self,
        params: &ValidParams<M>,
        measured: &Quat,
        age_s: f64,
    ) -> UpdateOutcome {
        if !(measured.coords.iter().all(|x| x.is_finite()) && age_s.is_finite()) {
            self.reject_sample();
            return UpdateOutcome::RejectedNonFinite;
        }
        let norm = measured.coords.norm();
        if (norm - 1.0).abs() > UNIT_NORM_TOLERANCE || age_s < 0.0 {
            self.reject_sample();
            return UpdateOutcome::RejectedInvalid;
        }
        let q_m = Quat::new_unchecked(measured.into_inner() / norm);
        if self.status == Status::Uninitialised {
            return self.seed(params, &q_m, age_s);
        }
        if self
            .last_capture_age_s
            .is_some_and(|last| age_s > last - SAME_CAPTURE_S)
        {
            self.health.out_of_order_rejections =
                self.health.out_of_order_rejections.saturating_add(1);
            return UpdateOutcome::RejectedOutOfOrder;
        }
        let target = match params.params().latency {
            LatencyMode::None => Target {
                back: 0,
                age_s,
                beyond_buffer: false,
            },
            LatencyMode::Extrapolate => Target {
                back: 0,
                age_s: 0.0,
                beyond_buffer: false,
            },
            LatencyMode::Replay => self.replay_target(age_s),
        };
        let prior = self.state_at(target.back);
        // Bring q_m from its capture time to the target's time with the target's rate.
        let q_at_target = q_m * exp_map(&(prior.rate_rad_s * (age_s - target.age_s)));
        match corrected(
            &prior,
            &q_at_target,
            params.meas_cov(),
            params.params().gate_chi2,
        ) {
            Correction::Accepted { nis, posterior } => {
                if target.beyond_buffer {
                    self.health.latency_beyond_buffer = true;
                    self.health.latency_fallbacks = self.health.latency_fallbacks.saturating_add(1);
                }
                self.commit(params, target.back, &posterior);
                self.last_capture_age_s = Some(age_s);
                self.accept(params, nis)
            }
            Correction::Rejected { nis } => self.reject_by_gate(params, &q_m, age_s, nis),
            Correction::SingularInnovation => {
                self.estimate.covariance = *params.initial_cov();
                self.history.clear();
                self.last_fused_back = 0;
                self.health.reset_covariance();
                UpdateOutcome::CovarianceReset
            }
        }
    }

    fn reject_sample(&mut self) {
        self.health.reject_input();
        if let Status::Initialising { .. } = self.status {
            self.set_status(Status::Initialising { valid_samples: 0 });
        }
    }

    fn seed(&mut self, params: &ValidParams<M>, q_m: &Quat, age_s: f64) -> UpdateOutcome {
        let attitude = if q_m.w < 0.0 { negate(q_m) } else { *q_m };
        self.estimate = Estimate {
            attitude,
            rate_rad_s: Vec3::zeros(),
            covariance: *params.initial_cov(),
        };
        self.history.clear();
        self.last_fused_back = 0;
        self.last_capture_age_s = Some(age_s);
        self.set_status(Status::Initialising { valid_samples: 1 });
        UpdateOutcome::Initialising { valid_samples: 1 }
    }

    fn accept(&mut self, params: &ValidParams<M>, nis: f64) -> UpdateOutcome {
        self.health.accepted_updates = self.health.accepted_updates.saturating_add(1);
        self.health.consecutive_gate_rejections = 0;
        match self.status {
            Status::Initialising { valid_samples } => {
                let n = valid_samples.saturating_add(1);
                if n >= params.params().warmup_samples {
                    self.set_status(Status::Running);
                    UpdateOutcome::Accepted { nis }
                } else {
                    self.set_status(Status::Initialising { valid_samples: n });
                    UpdateOutcome::Initialising { valid_samples: n }
                }
            }
            Status::Running | Status::Uninitialised => UpdateOutcome::Accepted { nis },
        }
    }

    fn reject_by_gate(
        &mut self,
        params: &ValidParams<M>,
        q_m: &Quat,
        age_s: f64,
        nis: f64,
    ) -> UpdateOutcome {
        self.health.innovation_rejected = true;
        if self.status != Status::Running {
            self.health.warmup_restarts = self.health.warmup_restarts.saturating_add(1);
            return self.seed(params, q_m, age_s);
        }
        let h = &mut self.health;
        h.gate_rejections = h.gate_rejections.saturating_add(1);
        h.consecutive_gate_rejections = h.consecutive_gate_rejections.saturating_add(1);
        if h.consecutive_gate_rejections >= params.params().reinit_after_rejections {
            h.reinitialised = true;
            h.reinitialisations = h.reinitialisations.saturating_add(1);
            h.consecutive_gate_rejections = 0;
            return self.seed(params, q_m, age_s);
        }
        UpdateOutcome::RejectedByGate { nis }
    }

    /// The buffered state whose time is nearest `now − age_s`, never older than the state the
    /// last measurement was fused into (its information would be overwritten).
    fn replay_target(&self, age_s: f64) -> Target {
        let reachable = self.history.len().min(self.last_fused_back);
        let (mut back, mut back_age_s) = (0, 0.0);
        for k in 1..=reachable {
            let older_age_s = back_age_s + self.history.back(k - 1).dt_s;
            if (older_age_s - age_s).abs() >= (age_s - back_age_s).abs() {
                break;
            }
            (back, back_age_s) = (k, older_age_s);
        }
        let half_tick_s = if back == 0 {
            0.0
        } else {
            0.5 * self.history.back(back - 1).dt_s
        };
        let residual_s = age_s - back_age_s;
        Target {
            back,
            age_s: back_age_s,
            beyond_buffer: back == self.history.len() && residual_s > half_tick_s + SAME_CAPTURE_S,
        }
    }

    fn state_at(&self, back: usize) -> Estimate {
        if back == 0 {
            self.estimate
        } else {
            Estimate::of(self.history.back(back - 1))
        }
    }

    /// Writes `posterior` at `back` ticks before now and re-propagates the buffered inputs.
    fn commit(&mut self, params: &ValidParams<M>, back: usize, posterior: &Estimate) {
        self.last_fused_back = back;
        if back == 0 {
            self.estimate = *posterior;
            return;
        }
        posterior.store(self.history.back_mut(back - 1));
        for b in (0..back).rev() {
            let s = self.history.back(b);
            let (start, input, dt_s) = (Estimate::of(s), s.input, s.dt_s);
            let Some(next) = self.step(params, &start, &input, dt_s) else {
                self.fail_numerically();
                return;
            };
            if b == 0 {
                self.estimate = next;
            } else {
                next.store(self.history.back_mut(b - 1));
            }
        }
    }
}

#[cfg(test)]
#[path = "mekf_tests.rs"]
mod tests;
