//! Model-reference adaptive control of the translational dynamics (paper §III, SPEC §3.3–3.8).
//!
//! * Reference model (eq. 8): `ż_r = A z_r`, propagated exactly as `z_r ← Φ z_r`, `Φ = e^{A T_s}`,
//!   initialised `z_r = z` at engagement (SPEC §3.3 rule 1) and optionally re-synced on a
//!   reference-mode change (rule 4).
//! * Modelling error `z̃ = z_r − z`; adaptation law (eq. 13) `Ŵ̇ = −γ φ(x) z̃ᵀ P B`, discretised
//!   `Ŵ ← Ŵ − T_s γ φ eᵀ` with `e = (PB)ᵀ z̃ ∈ ℝ³` — the full P·B product is never formed per tick.
//! * Adaptive force `f_ad = Ŵᵀ φ(x)`, subtracted in eq. 4.
//! * Optional safeguards of SPEC §3.8 (all off by default for fidelity to the paper):
//!   projection, σ-modification, e-modification, a dead-zone, a force limit and freezing while
//!   saturated.

use serde::{Deserialize, Serialize};

use super::position::{CertifiedPositionGains, Vec9};
use super::rbf::{RBF_CAPACITY, RBF_INPUT_DIM, RbfFeatures, RbfNetwork, RbfParams};
use crate::math::Vec3;
use crate::math::sums::{dot, sum_of_squares};

/// Robustness modification of the adaptation law (SPEC §3.8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Modification {
    /// The paper's ideal gradient law.
    None,
    /// σ-modification `Ŵ̇ = −γ(φ eᵀ + σ Ŵ)`; leakage time constant `1/(γσ)`.
    Sigma {
        /// Leakage σ (SPEC: 200 gives a 10-s time constant with γ = 5e-4).
        sigma: f64,
    },
    /// e-modification `Ŵ̇ = −γ(φ eᵀ + μ ‖e‖ Ŵ)`.
    EMod {
        /// Leakage gain μ.
        mu: f64,
    },
    /// Smooth convex projection keeping each column `‖Ŵ_{:,j}‖ ≤ W_max` (Lavretsky & Wise).
    Projection {
        /// Column-norm bound, N.
        weight_max_n: f64,
        /// Tolerance band ε of the projection operator.
        tolerance: f64,
    },
}

/// Validated, flight-constant MRAC parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MracParams {
    /// Adaptation gain γ (the paper: 5e-4).
    pub gamma: f64,
    /// RBF layout.
    pub rbf: RbfParams,
    /// Robustness modification.
    pub modification: Modification,
    /// Per-axis dead-zone on `|e_j|` below which column j does not adapt (0 = off).
    pub deadzone: Vec3,
    /// Per-axis limit on |f_ad|, N (0 = no limit).
    pub force_limit_n: f64,
    /// Freeze adaptation while thrust, tilt or torque saturate (conditional integration).
    pub freeze_on_saturation: bool,
    /// Re-sync `z_r ← z` when the reference mode or the gains change (SPEC §3.3 rule 4).
    pub resync_on_mode_change: bool,
    /// Lift-off detection: height above which the vehicle counts as airborne, m.
    pub engage_height_m: f64,
    /// Lift-off detection: thrust above this fraction of the weight.
    pub engage_thrust_fraction: f64,
    /// Lift-off detection: both conditions must hold this long, s.
    pub engage_hold_s: f64,
    /// Adaptation freezes below this height while landing, m.
    pub landing_freeze_height_m: f64,
}

impl Default for MracParams {
    fn default() -> Self {
        Self {
            gamma: 5e-4,
            rbf: RbfParams::default(),
            modification: Modification::None,
            deadzone: Vec3::zeros(),
            force_limit_n: 0.0,
            freeze_on_saturation: false,
            resync_on_mode_change: true,
            engage_height_m: 0.01,
            engage_thrust_fraction: 0.8,
            engage_hold_s: 0.05,
            landing_freeze_height_m: 0.01,
        }
    }
}

/// The MRAC's immutable part: parameters and the built RBF network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MracConfig {
    /// Parameters.
    pub params: MracParams,
    /// The RBF network built from `params.rbf`.
    pub network: RbfNetwork,
}

impl MracConfig {
    /// Builds the network for validated parameters.
    #[must_use]
    pub fn new(params: MracParams) -> Self {
        Self {
            network: RbfNetwork::new(&params.rbf),
            params,
        }
    }
}

/// Adaptive state: weights, reference model and engagement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MracState {
    /// Ŵ (n×3) by columns: `weights[j][i]` = Ŵ_ij, one column per axis of 𝒩 (rows beyond the
    /// network size stay 0), N. Column-major so the per-axis loops vectorise.
    pub weights: [Vec<f64>; 3],
    /// Reference-model state z_r.
    pub reference_state: Vec9,
    /// True once lift-off was detected and the reference model initialised.
    pub engaged: bool,
    /// How long the lift-off conditions have held, s.
    pub liftoff_timer_s: f64,
    /// Last `e = (PB)ᵀ z̃` (for telemetry).
    pub last_error: Vec3,
    /// Last adaptive force f_ad in 𝒩, N.
    pub last_force_n: Vec3,
    /// Whether the last tick adapted.
    pub adapted: bool,
    /// Set `z_r ← z` at the next adaptation step (a mode, gain or reference change).
    pub resync_pending: bool,
}

impl Default for MracState {
    fn default() -> Self {
        Self {
            weights: std::array::from_fn(|_| vec![0.0; RBF_CAPACITY]),
            reference_state: Vec9::zeros(),
            engaged: false,
            liftoff_timer_s: 0.0,
            last_error: Vec3::zeros(),
            last_force_n: Vec3::zeros(),
            adapted: false,
            resync_pending: false,
        }
    }
}

/// The RBF input `x = [r; ṙ]` (m, m/s).
#[must_use]
pub fn rbf_input(position_m: &Vec3, velocity_m_s: &Vec3) -> [f64; RBF_INPUT_DIM] {
    [
        position_m.x,
        position_m.y,
        position_m.z,
        velocity_m_s.x,
        velocity_m_s.y,
        velocity_m_s.z,
    ]
}

impl MracState {
    /// `f_ad = Ŵᵀ φ` (N, in 𝒩), limited per axis when a limit is configured; zero before
    /// engagement.
    pub fn force(&mut self, config: &MracConfig, phi: &RbfFeatures) -> Vec3 {
        let mut f = Vec3::zeros();
        if self.engaged {
            let n = config.network.count();
            for (axis, column) in self.weights.iter().enumerate() {
                f[axis] = dot(&column[..n], &phi[..n]);
            }
            let limit = config.params.force_limit_n;
            if limit > 0.0 {
                f = f.map(|v| v.clamp(-limit, limit));
            }
        }
        self.last_force_n = f;
        f
    }

    /// Lift-off detection (SPEC §3.3 rule 1): engages after `height > h_engage` and
    /// `thrust > fraction·m g` held for `engage_hold_s`, initialising `z_r = z`. Returns true on
    /// the tick it engages.
    pub fn detect_liftoff(
        &mut self,
        config: &MracConfig,
        height_m: f64,
        thrust_n: f64,
        weight_n: f64,
        error_state: &Vec9,
        dt_s: f64,
    ) -> bool {
        if self.engaged {
            return false;
        }
        let p = &config.params;
        if height_m > p.engage_height_m && thrust_n > p.engage_thrust_fraction * weight_n {
            self.liftoff_timer_s += dt_s;
        } else {
            self.liftoff_timer_s = 0.0;
        }
        if self.liftoff_timer_s >= p.engage_hold_s {
            self.engaged = true;
            self.reference_state = *error_state;
            return true;
        }
        false
    }

    /// Re-syncs the reference model to the measured error state (mode or gain change).
    pub fn resync(&mut self, error_state: &Vec9) {
        self.reference_state = *error_state;
    }

    /// Asks the next [`MracState::adapt`] to re-sync `z_r ← z` first. The MRAC stays engaged,
    /// so f_ad keeps flowing through the switch.
    pub fn request_resync(&mut self) {
        self.resync_pending = true;
    }

    /// One adaptation step (eq. 13) and one reference-model step (eq. 8). `allow` is false while
    /// adaptation is frozen (ground, landing, saturation); the reference model keeps running.
    pub fn adapt(
        &mut self,
        config: &MracConfig,
        gains: &CertifiedPositionGains,
        phi: &RbfFeatures,
        error_state: &Vec9,
        allow: bool,
        dt_s: f64,
    ) {
        self.adapted = false;
        if !self.engaged {
            return;
        }
        if self.resync_pending {
            self.reference_state = *error_state;
            self.resync_pending = false;
        }
        let z_tilde = self.reference_state - error_state;
        // e = (PB)ᵀ z̃ and z_r ← Φ z_r, axis by axis (PB and Φ are block-diagonal per axis).
        let mut e = Vec3::zeros();
        for axis in 0..3 {
            let zt = Vec3::new(z_tilde[axis], z_tilde[3 + axis], z_tilde[6 + axis]);
            e[axis] = gains.axis_pb[axis].dot(&zt);
        }
        self.last_error = e;
        if allow {
            self.adapted = self.apply_update(config, phi, &e, dt_s);
        }
        for axis in 0..3 {
            let r = &mut self.reference_state;
            let zr = gains.axis_transition[axis] * Vec3::new(r[axis], r[3 + axis], r[6 + axis]);
            r[axis] = zr.x;
            r[3 + axis] = zr.y;
            r[6 + axis] = zr.z;
        }
    }

    fn apply_update(
        &mut self,
        config: &MracConfig,
        phi: &RbfFeatures,
        e: &Vec3,
        dt_s: f64,
    ) -> bool {
        let p = &config.params;
        let n = config.network.count();
        let mut any = false;
        let e_norm = e.norm();
        for axis in 0..3 {
            if p.deadzone[axis] > 0.0 && e[axis].abs() < p.deadzone[axis] {
                continue;
            }
            any = true;
            let rows = self.weights[axis].iter_mut().zip(&phi[..n]);
            let step = dt_s * p.gamma;
            match p.modification {
                Modification::None => {
                    let k = step * e[axis];
                    for (w, f) in rows {
                        *w -= k * f;
                    }
                }
                Modification::Sigma { sigma } => {
                    for (w, f) in rows {
                        *w -= step * (f * e[axis] + sigma * *w);
                    }
                }
                Modification::EMod { mu } => {
                    for (w, f) in rows {
                        *w -= step * (f * e[axis] + mu * e_norm * *w);
                    }
                }
                Modification::Projection {
                    weight_max_n,
                    tolerance,
                } => self.projected_update(
                    axis,
                    n,
                    phi,
                    -p.gamma * e[axis],
                    weight_max_n,
                    tolerance,
                    dt_s,
                ),
            }
        }
        any
    }

    /// Column update `θ̇ = Proj(θ, y)`, `y = −γ φ e_j`, with the convex function
    /// `f(θ) = ((1+ε)‖θ‖² − θ_max²)/(ε θ_max²)`.
    #[expect(
        clippy::too_many_arguments,
        reason = "one column of the projection operator"
    )]
    fn projected_update(
        &mut self,
        axis: usize,
        n: usize,
        phi: &RbfFeatures,
        scale: f64,
        theta_max: f64,
        eps: f64,
        dt_s: f64,
    ) {
        let column = &self.weights[axis][..n];
        let theta2 = sum_of_squares(column);
        let grad_dot_y = scale * dot(column, &phi[..n]);
        let t2 = theta_max * theta_max;
        let f = ((1.0 + eps) * theta2 - t2) / (eps * t2);
        // ∇f = 2(1+ε)θ/(ε θ_max²); the correction y − f ∇f ∇fᵀ y / ‖∇f‖² only needs θ·y/‖θ‖².
        let correction = if f > 0.0 && grad_dot_y > 0.0 && theta2 > 0.0 {
            f * grad_dot_y / theta2
        } else {
            0.0
        };
        for (w, f) in self.weights[axis].iter_mut().zip(&phi[..n]) {
            let y = scale * f - correction * *w;
            *w += dt_s * y;
        }
    }

    /// Column norms ‖Ŵ_{:,j}‖ (N), for telemetry and tests.
    #[must_use]
    pub fn weight_norms(&self) -> Vec3 {
        self.weight_norms_over(RBF_CAPACITY)
    }

    /// Column norms over the first `rows` rows: the network's size, beyond which the rows stay
    /// 0 (the flight step's per-tick figure, without summing the unused rows).
    #[must_use]
    pub fn weight_norms_over(&self, rows: usize) -> Vec3 {
        Vec3::from_fn(|axis, _| {
            let column = &self.weights[axis];
            sum_of_squares(&column[..rows.min(column.len())]).sqrt()
        })
    }

    /// Back to the pre-take-off state without allocating: not engaged, reference model and
    /// telemetry cleared, and the weights kept (warm start) or zeroed.
    pub fn restart(&mut self, keep_weights: bool) {
        if !keep_weights {
            self.reset_weights();
        }
        self.reference_state = Vec9::zeros();
        self.engaged = false;
        self.liftoff_timer_s = 0.0;
        self.last_error = Vec3::zeros();
        self.last_force_n = Vec3::zeros();
        self.adapted = false;
        self.resync_pending = false;
    }

    /// Forgets the learned weights (between flights, when configured).
    pub fn reset_weights(&mut self) {
        for column in &mut self.weights {
            column.fill(0.0);
        }
    }
}
