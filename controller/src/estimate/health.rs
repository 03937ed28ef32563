//! Explicit estimator health (STYLE, "flight stacks"): status, per-tick flags, counters, and the
//! outcome of each `predict`/`update` call. No logging.

use serde::{Deserialize, Serialize};

/// Lifecycle of an MEKF.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Status {
    /// No valid sample yet: no estimate exists; `predict` does nothing.
    Uninitialised,
    /// Seeded and filtering, but fewer than `warmup_samples` consecutive consistent samples.
    Initialising {
        /// Consecutive consistent samples since the seed (seed included) or since the last
        /// rejected sample.
        valid_samples: u32,
    },
    /// Warmed up: the estimate may be used for control.
    Running,
}

/// Health of an MEKF. The flags describe the current control tick: `predict` clears them first,
/// then every call sets those that apply to it. The counters accumulate since construction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[expect(
    clippy::struct_excessive_bools,
    reason = "independent health flags, one per failure mode, are the point (STYLE)"
)]
pub struct Health {
    /// A measurement failed the χ² innovation gate this tick (state unchanged).
    pub innovation_rejected: bool,
    /// A non-finite or out-of-domain input (quaternion, age, torque or dt) was ignored this tick.
    pub input_rejected: bool,
    /// The covariance was found non-finite or non-positive this tick and reset to P₀.
    pub covariance_reset: bool,
    /// The status is not `Running`.
    pub not_initialised: bool,
    /// A measurement was older than the replay buffer and was extrapolated instead (this tick).
    pub latency_beyond_buffer: bool,
    /// The filter re-seeded from a measurement this tick after repeated gate rejections.
    pub reinitialised: bool,
    /// Measurements accepted (including warm-up updates, excluding seeds).
    pub accepted_updates: u64,
    /// Measurements rejected by the gate while running.
    pub gate_rejections: u64,
    /// Consecutive gate rejections while running (reset by an accepted update).
    pub consecutive_gate_rejections: u32,
    /// Inputs rejected as non-finite or out of domain.
    pub input_rejections: u64,
    /// Measurements rejected as duplicates or out of order (capture time not increasing).
    pub out_of_order_rejections: u64,
    /// Covariance resets to P₀.
    pub covariance_resets: u64,
    /// Replay measurements that fell back to extrapolation.
    pub latency_fallbacks: u64,
    /// Re-seeds after `reinit_after_rejections` consecutive gate rejections.
    pub reinitialisations: u64,
    /// Warm-up restarts: a sample inconsistent with the warm-up estimate became the new seed.
    pub warmup_restarts: u64,
}

impl Health {
    /// Clears the per-tick flags (not the counters or `not_initialised`).
    pub(crate) fn begin_tick(&mut self) {
        self.innovation_rejected = false;
        self.input_rejected = false;
        self.covariance_reset = false;
        self.latency_beyond_buffer = false;
        self.reinitialised = false;
    }

    pub(crate) fn reject_input(&mut self) {
        self.input_rejected = true;
        self.input_rejections = self.input_rejections.saturating_add(1);
    }

    pub(crate) fn reset_covariance(&mut self) {
        self.covariance_reset = true;
        self.covariance_resets = self.covariance_resets.saturating_add(1);
    }
}

/// What one `predict` call did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PredictOutcome {
    /// The state and covariance were propagated by `dt_s` with the given input.
    Propagated,
    /// The input was non-finite: propagated by `dt_s` with the default (zero) input instead.
    PropagatedWithoutInput,
    /// Nothing to propagate yet (no valid sample seen).
    NotInitialised,
    /// `dt_s` was not finite and positive: nothing was changed.
    RejectedInvalidDt,
}

/// What one `update` call did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UpdateOutcome {
    /// The measurement was fused; `nis` is the normalised innovation squared `yᵀS⁻¹y`.
    Accepted {
        /// Normalised innovation squared, dimensionless (χ²₃ when consistent).
        nis: f64,
    },
    /// The NIS exceeded the gate: nothing but the health counters changed.
    RejectedByGate {
        /// Normalised innovation squared, dimensionless.
        nis: f64,
    },
    /// The quaternion or the age was NaN or infinite: ignored.
    RejectedNonFinite,
    /// The quaternion was not unit-norm (|‖q‖ − 1| > 1e-3) or the age was negative: ignored.
    RejectedInvalid,
    /// The capture time (now − age) is not later than that of the last fused or seeding sample
    /// (a duplicate or out-of-order frame): ignored.
    RejectedOutOfOrder,
    /// The innovation covariance was not positive definite: P was reset to P₀, sample dropped.
    CovarianceReset,
    /// The sample seeded the filter or was fused during warm-up; the status is not yet `Running`.
    Initialising {
        /// Consecutive consistent samples so far, seed included.
        valid_samples: u32,
    },
}
