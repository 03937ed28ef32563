//! Flight metrics of the reference paper's protocol (SPEC §6.2–6.3), in SI units:
//!
//! * per-axis RMS of the position error of one run over a time window, streamed sample by sample
//!   ([`RmsAccumulator`], no allocation) or from slices ([`rms_per_axis_in_window`]);
//! * mean ± ESD over runs ([`mean_and_esd`], [`mean_and_esd_per_axis`]), the ESD being the
//!   experimental standard deviation √(Σ(x − x̄)²/(N − 1)). With a single run it is undefined and
//!   reported as `None` (not 0), so a report cannot mistake one run for a perfectly repeatable one;
//! * the sample standard deviation σ (N − 1) of each Z-Y-X Euler angle of one run, with roll and yaw
//!   unwrapped so that a crossing of ±π does not inflate σ ([`EulerStdAccumulator`],
//!   [`euler_std_rad`]), and the vibration metric ν = (Σᵢ σᵢ)/N over runs ([`vibration_nu_rad`]);
//! * nearest-rank quantiles ([`quantile`], [`nearest_rank`]), without allocation;
//! * the percentage reduction of SPEC §6.3 ([`percent_reduction`]) and conversions to cm and
//!   degrees, for reports only ([`report_cm_from_m`], [`report_deg_from_rad`], …).
//!
//! RMS and σ weigh every sample equally: they assume uniformly spaced samples (the 2 kHz tick or
//! the 500 Hz mocap frames), as the reference paper's do.

mod attitude;
mod quantile;
mod rms;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::math::Vec3;

pub use attitude::{
    AngleUnwrapper, EulerStdAccumulator, euler_std_rad, unwrap_angles_rad,
    vibration_nu_from_runs_rad, vibration_nu_rad,
};
pub use quantile::{nearest_rank, quantile};
pub use rms::{RmsAccumulator, rms, rms_per_axis, rms_per_axis_in_window};

/// Why a metric could not be computed.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MetricsError {
    /// No sample (in the window).
    #[error("{what}: no samples")]
    Empty {
        /// What was empty.
        what: &'static str,
    },
    /// Fewer samples than the statistic needs (σ with N − 1 needs 2).
    #[error("{what}: {count} samples, at least {required} needed")]
    TooFewSamples {
        /// The statistic.
        what: &'static str,
        /// Samples given.
        count: usize,
        /// Samples needed.
        required: usize,
    },
    /// Times and values differ in length.
    #[error("{times} times but {values} values")]
    LengthMismatch {
        /// Number of times.
        times: usize,
        /// Number of values.
        values: usize,
    },
    /// An input is NaN or infinite.
    #[error("{what}[{index}] = {value} is not finite")]
    NonFinite {
        /// The input.
        what: &'static str,
        /// Index of the sample.
        index: usize,
        /// The (first non-finite component of the) value.
        value: f64,
    },
    /// A time window with non-finite bounds or `end_s ≤ start_s`.
    #[error("time window [{start_s}, {end_s}) s must be finite with end > start")]
    InvalidWindow {
        /// Start, s.
        start_s: f64,
        /// End, s.
        end_s: f64,
    },
    /// A percentage reduction relative to a zero or non-finite benchmark.
    #[error("benchmark value {value} must be finite and non-zero")]
    InvalidBenchmark {
        /// The benchmark value.
        value: f64,
    },
}

type Result<T> = std::result::Result<T, MetricsError>;

/// A half-open time window `[start_s, end_s)` on the flight clock, s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeWindow {
    /// First time included, s.
    pub start_s: f64,
    /// First time excluded, s (> `start_s`).
    pub end_s: f64,
}

impl TimeWindow {
    /// The window `[start_s, end_s)`, s.
    ///
    /// # Errors
    /// [`MetricsError::InvalidWindow`] unless both are finite and `end_s > start_s`.
    pub fn new(start_s: f64, end_s: f64) -> Result<Self> {
        if start_s.is_finite() && end_s.is_finite() && end_s > start_s {
            Ok(Self { start_s, end_s })
        } else {
            Err(MetricsError::InvalidWindow { start_s, end_s })
        }
    }

    /// True when `t_s` (s) is in `[start_s, end_s)`.
    #[must_use]
    pub fn contains(&self, t_s: f64) -> bool {
        (self.start_s..self.end_s).contains(&t_s)
    }
}

fn check_finite(what: &'static str, index: usize, v: &Vec3) -> Result<()> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(&value) => Err(MetricsError::NonFinite { what, index, value }),
        None => Ok(()),
    }
}

/// Streaming mean and sample variance by Welford's method (numerically stable, no allocation).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RunningStats {
    /// Samples seen.
    count: u64,
    /// Running mean (unit of the samples).
    mean: f64,
    /// Running Σ(x − x̄)² (unit²).
    m2: f64,
}

impl RunningStats {
    /// Empty statistics.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one sample.
    pub fn push(&mut self, x: f64) {
        self.count += 1;
        let delta = x - self.mean;
        self.mean += delta / self.count as f64;
        self.m2 += delta * (x - self.mean);
    }

    /// Samples seen.
    #[must_use]
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Mean (unit of the samples); `None` when empty.
    #[must_use]
    pub fn mean(&self) -> Option<f64> {
        (self.count > 0).then_some(self.mean)
    }

    /// Sample standard deviation √(Σ(x − x̄)²/(N − 1)) (unit of the samples); `None` if N < 2.
    #[must_use]
    pub fn sample_std(&self) -> Option<f64> {
        (self.count > 1).then(|| (self.m2 / (self.count - 1) as f64).sqrt())
    }
}

/// Mean and ESD over runs of a scalar (unit of the values, e.g. m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunStatistics {
    /// Mean over the runs.
    pub mean: f64,
    /// Experimental standard deviation (N − 1); `None` for a single run.
    pub esd: Option<f64>,
    /// Number of runs N.
    pub runs: usize,
}

/// Per-axis mean and ESD over runs of a 3-vector (unit of the values, e.g. RMS error in m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AxisRunStatistics {
    /// Per-axis mean over the runs.
    pub mean: Vec3,
    /// Per-axis experimental standard deviation (N − 1); `None` for a single run.
    pub esd: Option<Vec3>,
    /// Number of runs N.
    pub runs: usize,
}

/// Mean and ESD of one value per run (two-pass, so exact for small N).
///
/// # Errors
/// [`MetricsError::Empty`] or [`MetricsError::NonFinite`].
pub fn mean_and_esd(values: &[f64]) -> Result<RunStatistics> {
    if values.is_empty() {
        return Err(MetricsError::Empty { what: "runs" });
    }
    if let Some((index, &value)) = values.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        return Err(MetricsError::NonFinite {
            what: "runs",
            index,
            value,
        });
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let esd = (values.len() > 1)
        .then(|| (values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
    Ok(RunStatistics {
        mean,
        esd,
        runs: values.len(),
    })
}

/// Per-axis mean and ESD of one 3-vector per run (two-pass).
///
/// # Errors
/// [`MetricsError::Empty`] or [`MetricsError::NonFinite`].
pub fn mean_and_esd_per_axis(values: &[Vec3]) -> Result<AxisRunStatistics> {
    if values.is_empty() {
        return Err(MetricsError::Empty { what: "runs" });
    }
    for (index, v) in values.iter().enumerate() {
        check_finite("runs", index, v)?;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<Vec3>() / n;
    let esd = (values.len() > 1).then(|| {
        let ss: Vec3 = values
            .iter()
            .map(|v| (v - mean).component_mul(&(v - mean)))
            .sum();
        (ss / (n - 1.0)).map(f64::sqrt)
    });
    Ok(AxisRunStatistics {
        mean,
        esd,
        runs: values.len(),
    })
}

/// Reduction of `candidate` relative to `benchmark` in percent, 100 (b − c)/b (SPEC §6.3):
/// positive when the candidate (MRAC) is smaller than the benchmark.
///
/// # Errors
/// [`MetricsError::InvalidBenchmark`] for a zero or non-finite benchmark;
/// [`MetricsError::NonFinite`] for a non-finite candidate.
pub fn percent_reduction(benchmark: f64, candidate: f64) -> Result<f64> {
    if !benchmark.is_finite() || benchmark == 0.0 {
        return Err(MetricsError::InvalidBenchmark { value: benchmark });
    }
    if !candidate.is_finite() {
        return Err(MetricsError::NonFinite {
            what: "candidate",
            index: 0,
            value: candidate,
        });
    }
    Ok(100.0 * (benchmark - candidate) / benchmark)
}

/// Per-axis [`percent_reduction`], percent.
///
/// # Errors
/// As [`percent_reduction`] for the first failing axis.
pub fn percent_reduction_per_axis(benchmark: &Vec3, candidate: &Vec3) -> Result<Vec3> {
    Ok(Vec3::new(
        percent_reduction(benchmark.x, candidate.x)?,
        percent_reduction(benchmark.y, candidate.y)?,
        percent_reduction(benchmark.z, candidate.z)?,
    ))
}

/// Metres to centimetres, for reports and plots only.
#[must_use]
pub fn report_cm_from_m(value_m: f64) -> f64 {
    value_m * 100.0
}

/// Per-axis metres to centimetres, for reports and plots only.
#[must_use]
pub fn report_cm3_from_m(value_m: &Vec3) -> Vec3 {
    value_m * 100.0
}

/// Radians to degrees, for reports and plots only.
#[must_use]
pub fn report_deg_from_rad(value_rad: f64) -> f64 {
    value_rad.to_degrees()
}

/// Per-axis radians to degrees, for reports and plots only.
#[must_use]
pub fn report_deg3_from_rad(value_rad: &Vec3) -> Vec3 {
    value_rad.map(f64::to_degrees)
}
