//! Attitude spread of one run and the vibration metric ν over runs (SPEC §6.2).

use serde::{Deserialize, Serialize};

use super::{MetricsError, Result, RunningStats, mean_and_esd_per_axis};
use crate::math::quat::euler_zyx;
use crate::math::{Quat, Vec3};

/// Unwraps a sequence of angles (rad) on the fly: each output differs from the previous one by
/// less than π in magnitude, by adding multiples of 2π to the input.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct AngleUnwrapper {
    /// The previous output, rad.
    previous_rad: Option<f64>,
}

impl AngleUnwrapper {
    /// An unwrapper with no history (the first angle passes unchanged).
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// The unwrapped value (rad) of `angle_rad`: `angle_rad + 2πk` nearest the previous output.
    pub fn unwrap_angle(&mut self, angle_rad: f64) -> f64 {
        let out = match self.previous_rad {
            Some(previous) if angle_rad.is_finite() => {
                let turns = ((previous - angle_rad) / std::f64::consts::TAU).round();
                turns.mul_add(std::f64::consts::TAU, angle_rad)
            }
            _ => angle_rad,
        };
        if out.is_finite() {
            self.previous_rad = Some(out);
        }
        out
    }
}

/// Unwraps `angles_rad` (rad) so consecutive values differ by less than π (allocates).
#[must_use]
pub fn unwrap_angles_rad(angles_rad: &[f64]) -> Vec<f64> {
    let mut u = AngleUnwrapper::new();
    angles_rad.iter().map(|&a| u.unwrap_angle(a)).collect()
}

/// Streaming sample standard deviation (N − 1) of the Z-Y-X Euler angles (roll φ, pitch θ,
/// yaw ψ; rad) of one run's attitudes `q_NB`, roll and yaw unwrapped; no allocation.
/// Non-finite quaternions are skipped and counted.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct EulerStdAccumulator {
    /// Unwrappers for roll and yaw (pitch ∈ [−π/2, π/2] never wraps).
    unwrap_roll: AngleUnwrapper,
    /// See `unwrap_roll`.
    unwrap_yaw: AngleUnwrapper,
    /// Welford statistics of roll, pitch, yaw.
    stats: [RunningStats; 3],
    /// Attitudes skipped because a component was not finite.
    skipped_non_finite: u64,
}

impl EulerStdAccumulator {
    /// An empty accumulator.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one attitude `q_NB`.
    pub fn push(&mut self, attitude: &Quat) {
        if !attitude.coords.iter().all(|x| x.is_finite()) {
            self.skipped_non_finite += 1;
            return;
        }
        let e = euler_zyx(attitude);
        self.stats[0].push(self.unwrap_roll.unwrap_angle(e.x));
        self.stats[1].push(e.y);
        self.stats[2].push(self.unwrap_yaw.unwrap_angle(e.z));
    }

    /// Attitudes counted.
    #[must_use]
    pub fn count(&self) -> u64 {
        self.stats[0].count()
    }

    /// Attitudes skipped because they were not finite.
    #[must_use]
    pub fn skipped_non_finite(&self) -> u64 {
        self.skipped_non_finite
    }

    /// Mean (roll, pitch, yaw) of the unwrapped angles, rad; `None` when empty.
    #[must_use]
    pub fn mean_rad(&self) -> Option<Vec3> {
        let [r, p, y] = self.stats.map(|s| s.mean());
        Some(Vec3::new(r?, p?, y?))
    }

    /// Sample standard deviation (roll, pitch, yaw), rad; `None` with fewer than 2 attitudes.
    #[must_use]
    pub fn std_rad(&self) -> Option<Vec3> {
        let [r, p, y] = self.stats.map(|s| s.sample_std());
        Some(Vec3::new(r?, p?, y?))
    }
}

/// Sample standard deviation (N − 1) of (roll, pitch, yaw) of one run's attitudes, rad.
///
/// # Errors
/// [`MetricsError::NonFinite`], or [`MetricsError::TooFewSamples`] with fewer than 2 attitudes.
pub fn euler_std_rad(attitudes: &[Quat]) -> Result<Vec3> {
    let mut acc = EulerStdAccumulator::new();
    for (index, q) in attitudes.iter().enumerate() {
        if let Some(&value) = q.coords.iter().find(|x| !x.is_finite()) {
            return Err(MetricsError::NonFinite {
                what: "attitudes",
                index,
                value,
            });
        }
        acc.push(q);
    }
    acc.std_rad().ok_or(MetricsError::TooFewSamples {
        what: "euler std",
        count: attitudes.len(),
        required: 2,
    })
}

/// The vibration metric ν = (Σᵢ σᵢ)/N (rad, per Euler angle) from each run's σ (rad).
///
/// # Errors
/// [`MetricsError::Empty`] or [`MetricsError::NonFinite`].
pub fn vibration_nu_rad(per_run_std_rad: &[Vec3]) -> Result<Vec3> {
    Ok(mean_and_esd_per_axis(per_run_std_rad)?.mean)
}

/// The vibration metric ν (rad) straight from each run's attitudes.
///
/// # Errors
/// As [`euler_std_rad`] for any run, or [`MetricsError::Empty`] with no run.
pub fn vibration_nu_from_runs_rad(runs: &[&[Quat]]) -> Result<Vec3> {
    let sigmas = runs
        .iter()
        .map(|run| euler_std_rad(run))
        .collect::<Result<Vec<_>>>()?;
    vibration_nu_rad(&sigmas)
}
