//! D11 drifting body torque: a slowly wandering misalignment torque that the hover trim cannot
//! remove because it changes during the flight (actuator creep, piezo heating, a tether whose
//! pull changes as the vehicle moves). Per body axis an Ornstein–Uhlenbeck process with
//! correlation time τ_c and stationary standard deviation σ at hover thrust; like the D3 bias it
//! scales with thrust/weight (a misalignment torque exists only while the wings produce lift).
//!
//! The OU process is discretised exactly, `x ← a x + σ √(1 − a²) ξ`, `a = exp(−dt/τ_c)`, and
//! starts from its stationary distribution, so its statistics do not depend on the tick.

use serde::{Deserialize, Serialize};

use super::wind::ou_factors;
use crate::scenario::TorqueDriftConfig;
use controller::math::Vec3;
use controller::math::memo::Memo;
use controller::math::rng::Rng;

/// The drifting torque of one flight: its configuration, random stream and current value.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TorqueDriftModel {
    config: TorqueDriftConfig,
    rng: Rng,
    /// Current torque at hover thrust, body frame, N·m.
    torque_nm: Vec3,
    /// The OU step's factors, by `[dt, τ_c]` (one tick length per flight).
    #[serde(skip)]
    factors: Memo<2, (f64, f64)>,
}

impl TorqueDriftModel {
    /// A drift drawing from `rng` (its own stream); a disabled model is zero and never draws.
    #[must_use]
    pub fn new(config: &TorqueDriftConfig, mut rng: Rng) -> Self {
        let torque_nm = if config.enabled {
            rng.normal3(1.0).component_mul(&config.std_nm)
        } else {
            Vec3::zeros()
        };
        Self {
            config: *config,
            rng,
            torque_nm,
            factors: Memo::new(),
        }
    }

    /// The drifting torque now at hover thrust, body frame, N·m (zero when disabled).
    #[must_use]
    pub fn torque_nm(&self) -> Vec3 {
        self.torque_nm
    }

    /// Advances the process by `dt_s` (exact discretisation).
    pub fn advance(&mut self, dt_s: f64) {
        if !self.config.enabled {
            return;
        }
        let (a, b) = self
            .factors
            .get([dt_s, self.config.correlation_time_s], ou_factors);
        let xi = self.rng.normal3(1.0);
        self.torque_nm = self.torque_nm * a + self.config.std_nm.component_mul(&xi) * b;
    }
}
