//! Angular-rate estimation (SPEC §4): the hybrid multiplicative EKF for ω and ω_d and the
//! benchmark low-pass derivative D(s).
//!
//! * [`derivative`] — `D(s) = λs/(s + λ)` (reference paper eq. 19; SPEC §4.1) in Backward-Euler,
//!   Tustin, ZOH and ramp-invariant forms, for vectors (position → velocity) and for attitude
//!   (q → ω, q_d → ω_d) with hemisphere continuity, run on new samples only and held between
//!   them.
//! * [`mekf`] — the hybrid (continuous-propagation, discrete-update) multiplicative EKF of SPEC
//!   §4.2. The reference paper's model, initialisation, prediction and update (eqs. 20–23) are
//!   additive over a 7-state `[q; ω]` with `H = [I₄ 0]`; as SPEC §9.5 asks, this is instead the
//!   6-state error form `δx = [δθ; δω]`, `q = q̂ ⊗ exp(δθ)`, which keeps `q̂` unit-norm and `P`
//!   full-rank. One filter type, [`Mekf`], is generic over its process model ([`model`]):
//!   [`Dynamic`] (torque-driven rigid body with nominal inertia Ĵ, SPEC §4.2) for the body rate,
//!   and [`ConstantRate`] (SPEC §4.3) for the desired rate from q_d.
//!   Latency compensation (SPEC §4.2 (a)/(b)) and explicit health flags are part of the filter.
//!
//! Conventions (SPEC §0): SI units, Hamilton scalar-first quaternions, `q = q_NB`, body-frame
//! rates. Everything is fixed-size; nothing allocates in `predict`, `update` or `push`; time is
//! always an argument.
//!
//! Pattern (STYLE): validated `Params` (`Params::validate` → [`ValidParams`],
//! `DerivativeParams::validate` → [`ValidDerivativeParams`]), serde-able state ([`Mekf`],
//! [`VectorDerivative`], [`QuaternionRate`]) and step methods returning an outcome value.

pub mod derivative;
mod health;
mod history;
mod kalman;
pub mod mekf;
pub mod model;
mod params;

pub use derivative::{
    DerivativeParams, Discretisation, QuaternionRate, SampleOutcome, ValidDerivativeParams,
    VectorDerivative,
};
pub use health::{Health, PredictOutcome, Status, UpdateOutcome};
pub use history::HISTORY_CAPACITY;
pub use mekf::{BodyRateFilter, DesiredRateFilter, Mekf};
pub use model::{
    ConstantRate, ConstantRateModel, Dynamic, DynamicModel, Mat6, PreparedModel, ProcessModel, Vec6,
};
pub use params::{
    DEFAULT_GATE_CHI2, DEFAULT_INIT_SIGMA_ATTITUDE_RAD, DEFAULT_INIT_SIGMA_RATE_RAD_S,
    DEFAULT_REINIT_AFTER_REJECTIONS, DEFAULT_SIGMA_MEAS_DESIRED_RAD, DEFAULT_SIGMA_MEAS_RAD,
    DEFAULT_SIGMA_THETA_W_RAD_SQRT_S, DEFAULT_WARMUP_SAMPLES, LatencyMode, Params, ValidParams,
};
