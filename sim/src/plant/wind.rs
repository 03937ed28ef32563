//! D2 wind of SPEC §5: an Ornstein–Uhlenbeck velocity per 𝒩 axis with correlation time τ_c and
//! stationary standard deviation σ, plus a constant mean, an optional step and an optional
//! 1-cosine gust. The wind acts only through the drag model of SPEC §1.2.
//!
//! The OU process is discretised exactly: `w ← a w + σ √(1 − a²) ξ`, `a = exp(−dt/τ_c)`,
//! `ξ ~ N(0, 1)`, and starts from its stationary distribution, so its statistics do not depend on
//! the step size.

use serde::{Deserialize, Serialize};

use crate::scenario::WindConfig;
use controller::math::Vec3;
use controller::math::memo::Memo;
use controller::math::rng::Rng;

/// The exact OU step's factors over `dt_s` for correlation time `tau_s`: `a = exp(−dt/τ)` and
/// `√(1 − a²)` (the D2 wind's and the D11 drift's).
pub(crate) fn ou_factors([dt_s, tau_s]: [f64; 2]) -> (f64, f64) {
    let a = (-dt_s / tau_s).exp();
    (a, (1.0 - a * a).max(0.0).sqrt())
}

/// Wind model: configuration plus its own random stream and OU state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct WindModel {
    config: WindConfig,
    rng: Rng,
    /// Current zero-mean OU component, 𝒩, m/s.
    ou_m_s: Vec3,
    /// The OU step's factors, by `[dt, τ_c]` (one tick length per flight).
    #[serde(skip)]
    factors: Memo<2, (f64, f64)>,
}

impl WindModel {
    /// A wind model drawing from `rng` (its own stream); a disabled model never draws.
    #[must_use]
    pub fn new(config: &WindConfig, mut rng: Rng) -> Self {
        let ou_m_s = if config.enabled {
            Vec3::new(
                config.std_m_s.x * rng.gaussian(),
                config.std_m_s.y * rng.gaussian(),
                config.std_m_s.z * rng.gaussian(),
            )
        } else {
            Vec3::zeros()
        };
        Self {
            config: *config,
            rng,
            ou_m_s,
            factors: Memo::new(),
        }
    }

    /// Wind velocity at `t_s` (flight clock), 𝒩, m/s; zero when disabled.
    #[must_use]
    pub fn velocity_m_s(&self, t_s: f64) -> Vec3 {
        let c = &self.config;
        if !c.enabled {
            return Vec3::zeros();
        }
        let mut w = c.mean_m_s + self.ou_m_s;
        if c.step.enabled && t_s >= c.step.start_s {
            w += c.step.velocity_m_s;
        }
        let g = &c.gust;
        if g.enabled && t_s >= g.start_s && t_s <= g.start_s + g.duration_s {
            let phase = std::f64::consts::TAU * (t_s - g.start_s) / g.duration_s;
            w += g.peak_m_s * (0.5 * (1.0 - phase.cos()));
        }
        w
    }

    /// Advances the OU component by `dt_s` (exact discretisation).
    pub fn advance(&mut self, dt_s: f64) {
        if !self.config.enabled {
            return;
        }
        let (a, b) = self
            .factors
            .get([dt_s, self.config.correlation_time_s], ou_factors);
        for axis in 0..3 {
            let xi = self.rng.gaussian();
            self.ou_m_s[axis] = a * self.ou_m_s[axis] + self.config.std_m_s[axis] * b * xi;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gust_peaks_at_its_middle_and_vanishes_outside() {
        let mut c = WindConfig {
            enabled: true,
            std_m_s: Vec3::zeros(),
            ..WindConfig::default()
        };
        c.gust.enabled = true;
        c.gust.start_s = 1.0;
        c.gust.duration_s = 0.4;
        let w = WindModel::new(&c, Rng::new(1));
        assert!((w.velocity_m_s(1.2) - c.gust.peak_m_s).norm() < 1e-12);
        assert!(w.velocity_m_s(0.99).norm() < 1e-15);
        assert!(w.velocity_m_s(1.41).norm() < 1e-15);
    }

    #[test]
    fn step_switches_on_at_its_time() {
        let mut c = WindConfig {
            enabled: true,
            std_m_s: Vec3::zeros(),
            ..WindConfig::default()
        };
        c.step.enabled = true;
        c.step.start_s = 2.0;
        let w = WindModel::new(&c, Rng::new(1));
        assert!(w.velocity_m_s(1.999).norm() < 1e-15);
        assert!((w.velocity_m_s(2.0) - c.step.velocity_m_s).norm() < 1e-15);
    }
}
