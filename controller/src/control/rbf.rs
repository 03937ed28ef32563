//! Gaussian radial basis functions for the disturbance model `d = Wᵀ φ(x)` (paper eqs. 2–3).
//!
//! The paper's eq. 3 prints the exponent without its minus sign; SPEC §3.6 and §9.1 fix it:
//! `φ_i(x) = exp(−‖x − c_i‖² / (2σ_i²))` with `x = [rᵀ ṙᵀ]ᵀ ∈ ℝ⁶` in SI units.

use serde::{Deserialize, Serialize};

use crate::math::rng::Rng;

/// Largest number of RBFs the fixed-size network can hold (the paper uses 40).
pub const RBF_CAPACITY: usize = 64;
/// Dimension of the RBF input `x = [r; ṙ]` (m, m/s).
pub const RBF_INPUT_DIM: usize = 6;

/// How the centres and widths are laid out (SPEC §3.6; the paper's text is ambiguous).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RbfLayout {
    /// Interpretation A (default): `c_i = ĉ_i·1₆` with `ĉ = linspace(c_min, c_max, n)` and
    /// `σ = linspace(σ_min, σ_max, n)`, paired index-wise.
    Diagonal,
    /// Interpretation B: centres uniform in `[c_min, c_max]⁶`, widths uniform in
    /// `[σ_min, σ_max]`, drawn from a seed.
    Random,
}

/// Layout parameters of the network.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RbfParams {
    /// Number of basis functions, 1..=[`RBF_CAPACITY`].
    pub count: usize,
    /// Centre layout.
    pub layout: RbfLayout,
    /// Lowest centre coordinate (SI: m and m/s alike, as in the paper).
    pub center_min: f64,
    /// Highest centre coordinate.
    pub center_max: f64,
    /// Smallest width σ.
    pub sigma_min: f64,
    /// Largest width σ.
    pub sigma_max: f64,
    /// Seed of the random layout (ignored by the diagonal layout).
    pub seed: u64,
}

impl Default for RbfParams {
    fn default() -> Self {
        Self {
            count: 40,
            layout: RbfLayout::Diagonal,
            center_min: -5.0,
            center_max: 5.0,
            sigma_min: 0.01,
            sigma_max: 5.0,
            seed: 0,
        }
    }
}

/// A built network: centres and precomputed `1/(2σ²)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RbfNetwork {
    count: usize,
    centers: Vec<[f64; RBF_INPUT_DIM]>,
    inv_two_sigma2: Vec<f64>,
}

/// Feature vector storage; only the first `count` entries are meaningful.
pub type RbfFeatures = [f64; RBF_CAPACITY];

fn linspace(lo: f64, hi: f64, n: usize, i: usize) -> f64 {
    if n <= 1 {
        0.5 * (lo + hi)
    } else {
        lo + (hi - lo) * (i as f64) / ((n - 1) as f64)
    }
}

impl RbfNetwork {
    /// Builds the network described by `params` (which must already be validated).
    #[must_use]
    pub fn new(params: &RbfParams) -> Self {
        let n = params.count.clamp(1, RBF_CAPACITY);
        let mut rng = Rng::new(params.seed);
        let mut centers = Vec::with_capacity(n);
        let mut inv_two_sigma2 = Vec::with_capacity(n);
        for i in 0..n {
            let (c, sigma) = match params.layout {
                RbfLayout::Diagonal => (
                    [linspace(params.center_min, params.center_max, n, i); RBF_INPUT_DIM],
                    linspace(params.sigma_min, params.sigma_max, n, i),
                ),
                RbfLayout::Random => {
                    let mut c = [0.0; RBF_INPUT_DIM];
                    for v in &mut c {
                        *v = rng.uniform(params.center_min, params.center_max);
                    }
                    (c, rng.uniform(params.sigma_min, params.sigma_max))
                }
            };
            centers.push(c);
            inv_two_sigma2.push(1.0 / (2.0 * sigma * sigma));
        }
        Self {
            count: n,
            centers,
            inv_two_sigma2,
        }
    }

    /// Number of basis functions.
    #[must_use]
    pub fn count(&self) -> usize {
        self.count
    }

    /// Evaluates `φ(x)` into `out` (entries beyond `count` are set to 0). Never overflows: a far
    /// input underflows to 0.
    pub fn evaluate(&self, x: &[f64; RBF_INPUT_DIM], out: &mut RbfFeatures) {
        out.fill(0.0);
        for (i, (c, k)) in self.centers.iter().zip(&self.inv_two_sigma2).enumerate() {
            let d2: f64 = c.iter().zip(x).map(|(ci, xi)| (xi - ci) * (xi - ci)).sum();
            out[i] = (-d2 * k).exp();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feature_is_one_at_its_centre() {
        let net = RbfNetwork::new(&RbfParams::default());
        let mut phi = [0.0; RBF_CAPACITY];
        let c = linspace(-5.0, 5.0, 40, 7);
        net.evaluate(&[c; RBF_INPUT_DIM], &mut phi);
        assert!((phi[7] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn feature_falls_below_1e3_beyond_3_72_sigma() {
        // exp(−d²/2σ²) = 1e-3 at d = √(2 ln 1000)·σ = 3.717σ. (SPEC §8.1 says "< 1e-3 at 3.7σ";
        // the exact value there is 1.06e-3, so the check is made at 3.72σ.)
        let params = RbfParams {
            count: 1,
            center_min: 0.0,
            center_max: 0.0,
            sigma_min: 0.5,
            sigma_max: 0.5,
            ..RbfParams::default()
        };
        let net = RbfNetwork::new(&params);
        let mut phi = [0.0; RBF_CAPACITY];
        net.evaluate(&[3.7 * 0.5, 0.0, 0.0, 0.0, 0.0, 0.0], &mut phi);
        assert!((phi[0] - (-3.7f64 * 3.7 / 2.0).exp()).abs() < 1e-15);
        net.evaluate(&[0.0, 0.0, 0.0, 0.0, 3.72 * 0.5, 0.0], &mut phi);
        assert!(phi[0] < 1e-3 && phi[0] > 0.0);
    }

    #[test]
    fn far_input_underflows_to_zero_without_overflow() {
        let params = RbfParams {
            count: 1,
            center_min: 0.0,
            center_max: 0.0,
            sigma_min: 0.01,
            sigma_max: 0.01,
            ..RbfParams::default()
        };
        let net = RbfNetwork::new(&params);
        let mut phi = [1.0; RBF_CAPACITY];
        net.evaluate(&[10.0, 0.0, 0.0, 0.0, 0.0, 0.0], &mut phi);
        assert_eq!(phi[0].to_bits(), 0);
        assert!(phi.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn paper_layout_at_hover_matches_spec_sums() {
        // SPEC §3.6: x = [0, 0, 0.1, 0, 0, 0] gives Σφ = 11.3, Σφ² = 7.57, max φ = 0.994.
        let net = RbfNetwork::new(&RbfParams::default());
        let mut phi = [0.0; RBF_CAPACITY];
        net.evaluate(&[0.0, 0.0, 0.1, 0.0, 0.0, 0.0], &mut phi);
        let sum: f64 = phi.iter().sum();
        let sum2: f64 = phi.iter().map(|p| p * p).sum();
        let max = phi.iter().copied().fold(0.0, f64::max);
        assert!((sum - 11.3).abs() < 0.05, "Σφ = {sum}");
        assert!((sum2 - 7.57).abs() < 0.02, "Σφ² = {sum2}");
        assert!((max - 0.994).abs() < 1e-3, "max φ = {max}");
    }
}
