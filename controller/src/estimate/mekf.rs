//! Hybrid multiplicative EKF for attitude and body rate (SPEC §4.2; ω_d filter of SPEC §4.3).
//!
//! Nominal state `q̂ = q_NB`, `ω̂` (body, rad/s); error state `δx = [δθ; δω]` with
//! `q = q̂ ⊗ exp(δθ)` (body-frame error) and `ω = ω̂ + δω`. This is the 6-state form SPEC §9.5
//! asks for in place of the reference paper's additive 7-state eqs. 20–23.
//!
//! * **Predict** (every control tick, `dt_s` is an argument, no clock): `ω̂` by Heun's method on
//!   the model's `ω̂̇`, `q̂ ← q̂ ⊗ exp(ω̄ dt)` with the mean rate ω̄ of the step, normalised
//!   (`exp` of a step's small angle by its Taylor series, exact to rounding, no trigonometry);
//!   `Φ = I + F dt + ½F²dt²` with `F` at the start of the step; `P ← ΦPΦᵀ + Q_d` with Van
//!   Loan's `Q_d = Q dt + ½(FQ + QFᵀ)dt² + ⅓FQFᵀdt³`, `Q = GQ_cGᵀ` (SPEC's first-order
//!   `Q dt` leaves the rate covariance ≈ 4 % too large: mean NEES 5.7 instead of 6).
//! * **Update** (a measured `q_m`): hemisphere fix, `δq = q̂* ⊗ q_m`, `y = log(δq)`, `H = [I 0]`,
//!   `S = P_θθ + R`, χ² gate on `yᵀS⁻¹y`, `K = PHᵀS⁻¹`, Joseph form, multiplicative reset with
//!   the exact reset Jacobian `blkdiag(I − ½[δθ̂×], I)`.
//! * **Latency** ([`LatencyMode`]): the caller passes the measurement's *age* — the time from its
//!   capture to the filter's current time, s (e.g. `now_s − frame.capture_time_s` when the update
//!   is called before this tick's `predict`). `Replay` is described below.
//!
//! **Replay with a delayed fusion horizon** (SPEC §4.2 option a, in the form of PX4's EKF2).
//! The covariance and the update live at the *fusion horizon*, the capture time of the last
//! fused frame; the nominal state `(q̂, ω̂)` that control reads lives at the current time. A ring
//! buffer (`history.rs`) holds, per control tick, the nominal state at its start, its input
//! and its `dt`.
//!
//! * `predict` propagates the current nominal state only (Heun on ω, exponential map on q) and
//!   appends the step to the buffer; P stays at the horizon.
//! * `update` picks the buffered state whose time is nearest the capture time, never older than
//!   the horizon (the sub-tick residual, or the part of the age beyond the buffer, is bridged by
//!   rotating `q_m` with that state's `ω̂`). It propagates P from the horizon to that state with
//!   the full covariance step, linearised at the buffered nominal rates — exactly the steps the
//!   on-time filter took —, gates and fuses there, moves the horizon there, and re-propagates
//!   the *nominal* state alone from the corrected state through the stored inputs to now.
//!
//! This is the full replay (update at `t − L`, then state *and* covariance re-propagated to now)
//! minus the covariance re-propagation to now, which nothing needs: the gate and the gain use P
//! at the capture time, and the nominal steps do not depend on P. The nominal state, the
//! horizon covariance and every gate decision are therefore those of the full replay — the same
//! operations in the same order, so bit-for-bit (a unit test pins this against a reference
//! full replay) — and the current estimate equals the on-time posterior at the capture time
//! predicted to now with the known inputs. Cost per 2 kHz tick: one nominal step (≈ ¼ of a step
//! with covariance); per 500 Hz frame: the ≈ 4 covariance steps since the previous frame (the
//! same work as without latency compensation) plus ≈ L/dt nominal steps. Worst case, the first
//! frame after a dropout longer than the buffer: [`HISTORY_CAPACITY`] covariance steps.
//!
//! **What [`Mekf::covariance`] returns:** P at the fusion horizon, [`Mekf::horizon_age_s`]
//! before now — the covariance of the capture-time state that the last fused frame corrected.
//! Without `Replay` the horizon is always now. [`Mekf::current_covariance`] propagates it to now
//! on demand (the covariance of the current `(q̂, ω̂)`, identical to what the full replay held),
//! for NEES checks and telemetry; it is not on the control path. When the buffer is full and the
//! horizon is its oldest state, `predict` advances the horizon by one step so that it never
//! falls out of the buffer (after dropouts longer than [`HISTORY_CAPACITY`] ticks the horizon
//! trails now by the buffer length). A `predict` without `Replay` (e.g. the on-ground
//! parameters) first brings the horizon to now and empties the buffer. Covariance steps between the horizon and the fused state use
//! the parameters passed to `update` (as the full replay's re-propagation did); a covariance
//! reset to P₀ found on the way is flagged when that part of the horizon is committed.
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
//! estimate, the covariance, the horizon and the replay buffer bit-for-bit unchanged. Nothing
//! allocates.

use std::marker::PhantomData;

use serde::{Deserialize, Serialize};

use super::health::{Health, PredictOutcome, Status, UpdateOutcome};
use super::history::{HISTORY_CAPACITY, History, Snapshot};
use super::kalman::{
    Correction, Estimate, corrected, covariance_is_sane, propagated_covariance, propagated_nominal,
};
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
/// snapshot it with serde and it resumes exactly, replay buffer and horizon included (with a
/// lossless format; serde_json's text parser needs its `float_roundtrip` feature for that).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Mekf<M: ProcessModel> {
    status: Status,
    /// Nominal attitude `q̂ = q_NB` at the current time.
    attitude: Quat,
    /// Nominal body rate `ω̂` at the current time, rad/s.
    rate_rad_s: Vec3,
    /// Error-state covariance at the fusion horizon.
    horizon_covariance: Mat6,
    /// Ticks before now of the fusion horizon: the state at the start of buffered step
    /// `horizon_back − 1` (0 = now). Never more than the buffer length; 0 unless `Replay`.
    horizon_back: usize,
    health: Health,
    history: History<M::Input>,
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
            attitude: Quat::identity(),
            rate_rad_s: Vec3::zeros(),
            horizon_covariance: Mat6::identity(),
            horizon_back: 0,
            health: Health {
                not_initialised: true,
                ..Health::default()
            },
            history: History::default(),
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

    /// Estimated attitude `q̂ = q_NB` now (identity before initialisation).
    #[must_use]
    pub fn attitude(&self) -> Quat {
        self.attitude
    }

    /// Estimated body angular rate `ω̂` now, rad/s, body frame (zero before initialisation).
    #[must_use]
    pub fn rate_rad_s(&self) -> Vec3 {
        self.rate_rad_s
    }

    /// Error-state covariance P over `[δθ (rad, body); δω (rad/s, body)]` at the fusion
    /// horizon, [`Self::horizon_age_s`] before now: with `Replay`, the covariance of the state
    /// at the capture time of the last fused frame, just after that fusion and propagated no
    /// further (the gate and the gain of the next frame start from it); otherwise (horizon age
    /// 0) the covariance of the current estimate. For the covariance of the current
    /// [`Self::attitude`] and [`Self::rate_rad_s`] in every mode, see
    /// [`Self::current_covariance`].
    #[must_use]
    pub fn covariance(&self) -> &Mat6 {
        &self.horizon_covariance
    }

    /// How long before now the fusion horizon (the time of [`Self::covariance`]) is, s: the
    /// sum of the buffered steps' `dt` after it; 0 unless `Replay`.
    #[must_use]
    pub fn horizon_age_s(&self) -> f64 {
        (0..self.horizon()).map(|k| self.history.back(k).dt_s).sum()
    }

    /// The error-state covariance of the current estimate: [`Self::covariance`] propagated from
    /// the fusion horizon to now through the buffered steps, linearised at the buffered nominal
    /// rates, with `params` (those of the steps' `predict` calls, for an exact result). Equal to
    /// [`Self::covariance`] when the horizon is now. Costs one covariance step per buffered tick
    /// after the horizon (≈ `L/dt` with `Replay`); not needed by the filter itself. A covariance
    /// that turns non-finite on the way is replaced by P₀, as the filter would.
    #[must_use]
    pub fn current_covariance(&self, params: &ValidParams<M>) -> Mat6 {
        self.horizon_advanced(params, 0).0
    }

    /// Health flags and counters.
    #[must_use]
    pub fn health(&self) -> &Health {
        &self.health
    }

    /// The error state `[log(q̂* ⊗ q); ω − ω̂]` (rad; rad/s, body) of a known truth (simulation),
    /// for the current estimate.
    #[must_use]
    pub fn error_state(&self, true_attitude: &Quat, true_rate_rad_s: &Vec3) -> Vec6 {
        let dtheta = log_map(&(self.attitude.inverse() * true_attitude));
        let dw = true_rate_rad_s - self.rate_rad_s;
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
    /// for the dynamic model). Starts a new tick: the health flags are cleared first. With
    /// `Replay` only the nominal state moves (the covariance stays at the fusion horizon).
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
        let mut outcome = PredictOutcome::Propagated;
        let mut input = *input;
        let mut next = None;
        if M::input_is_finite(&input) {
            next = propagated_nominal(params, &self.attitude, &self.rate_rad_s, &input, dt_s);
        }
        if next.is_none() {
            // Non-finite, or finite but so large that the state would overflow.
            self.health.reject_input();
            outcome = PredictOutcome::PropagatedWithoutInput;
            input = M::Input::default();
            next = propagated_nominal(params, &self.attitude, &self.rate_rad_s, &input, dt_s);
        }
        let Some((attitude, rate_rad_s)) = next else {
            self.fail_numerically();
            return outcome;
        };
        if params.params().latency == LatencyMode::Replay {
            if self.horizon() == HISTORY_CAPACITY {
                // The push below drops the horizon's step: take it first.
                self.commit_horizon(params, HISTORY_CAPACITY - 1);
            }
            self.history.push(Snapshot {
                attitude: self.attitude,
                rate_rad_s: self.rate_rad_s,
                input,
                dt_s,
            });
            self.horizon_back = self.horizon() + 1;
        } else {
            // The horizon is now; after a switch away from `Replay`, bring it there first.
            self.commit_horizon(params, 0);
            self.history.clear();
            let p = propagated_covariance(
                params,
                &self.rate_rad_s,
                &input,
                dt_s,
                &self.horizon_covariance,
            );
            self.horizon_covariance = if covariance_is_sane(&p) {
                p
            } else {
                self.health.reset_covariance();
                *params.initial_cov()
            };
        }
        self.attitude = attitude;
        self.rate_rad_s = rate_rad_s;
        self.last_capture_age_s = self.last_capture_age_s.map(|a| a + dt_s);
        outcome
    }

    /// Ticks before now of the fusion horizon (clamped to the buffer, which only a hand-edited
    /// snapshot could violate).
    fn horizon(&self) -> usize {
        self.horizon_back.min(self.history.len())
    }

    /// The horizon covariance propagated to `back` ticks before now (`back ≤ horizon_back`),
    /// and how many times it had to be reset to P₀ on the way.
    fn horizon_advanced(&self, params: &ValidParams<M>, back: usize) -> (Mat6, u64) {
        let mut p = self.horizon_covariance;
        let mut resets = 0;
        for k in (back..self.horizon()).rev() {
            let s = self.history.back(k);
            p = propagated_covariance(params, &s.rate_rad_s, &s.input, s.dt_s, &p);
            if !covariance_is_sane(&p) {
                p = *params.initial_cov();
                resets += 1;
            }
        }
        (p, resets)
    }

    /// Moves the horizon forward to `back` ticks before now (`back ≤ horizon_back`).
    fn commit_horizon(&mut self, params: &ValidParams<M>, back: usize) {
        if back >= self.horizon() {
            return;
        }
        let (p, resets) = self.horizon_advanced(params, back);
        self.flag_resets(resets);
        self.horizon_covariance = p;
        self.horizon_back = back;
    }

    fn flag_resets(&mut self, resets: u64) {
        for _ in 0..resets {
            self.health.reset_covariance();
        }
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
        let (attitude, rate_rad_s) = self.nominal_at(target.back);
        let (covariance, resets) = self.horizon_advanced(params, target.back);
        let prior = Estimate {
            attitude,
            rate_rad_s,
            covariance,
        };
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
                self.flag_resets(resets);
                self.commit(params, target.back, &posterior);
                self.last_capture_age_s = Some(age_s);
                self.accept(params, nis)
            }
            Correction::Rejected { nis } => self.reject_by_gate(params, &q_m, age_s, nis),
            Correction::SingularInnovation => {
                self.horizon_covariance = *params.initial_cov();
                self.horizon_back = 0;
                self.history.clear();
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
        self.attitude = if q_m.w < 0.0 { negate(q_m) } else { *q_m };
        self.rate_rad_s = Vec3::zeros();
        self.horizon_covariance = *params.initial_cov();
        self.horizon_back = 0;
        self.history.clear();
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

    /// The buffered state whose time is nearest `now − age_s`, never older than the fusion
    /// horizon (the state the last measurement was fused into: its information would be
    /// overwritten, and P is not known before it).
    fn replay_target(&self, age_s: f64) -> Target {
        let reachable = self.horizon();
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

    /// The nominal state `back` ticks before now.
    fn nominal_at(&self, back: usize) -> (Quat, Vec3) {
        if back == 0 {
            (self.attitude, self.rate_rad_s)
        } else {
            let s = self.history.back(back - 1);
            (s.attitude, s.rate_rad_s)
        }
    }

    /// Makes `posterior` the fusion horizon, `back` ticks before now, and re-propagates the
    /// nominal state alone through the buffered inputs to now.
    fn commit(&mut self, params: &ValidParams<M>, back: usize, posterior: &Estimate) {
        self.horizon_covariance = posterior.covariance;
        self.horizon_back = back;
        let (mut attitude, mut rate_rad_s) = (posterior.attitude, posterior.rate_rad_s);
        for b in (0..back).rev() {
            let s = self.history.back_mut(b);
            (s.attitude, s.rate_rad_s) = (attitude, rate_rad_s);
            let (input, dt_s) = (s.input, s.dt_s);
            let Some(next) = propagated_nominal(params, &attitude, &rate_rad_s, &input, dt_s)
            else {
                self.fail_numerically();
                return;
            };
            (attitude, rate_rad_s) = next;
        }
        self.attitude = attitude;
        self.rate_rad_s = rate_rad_s;
    }
}

#[cfg(test)]
#[path = "mekf_tests.rs"]
mod tests;
