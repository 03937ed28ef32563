//! Per-axis RMS of one run's error samples, streamed or from slices (SPEC §6.2).

use serde::{Deserialize, Serialize};

use super::{MetricsError, Result, TimeWindow, check_finite};
use crate::math::Vec3;

/// Streaming per-axis RMS (unit of the values, e.g. m); fed every tick, it never allocates.
/// Non-finite samples are skipped and counted rather than poisoning the result.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RmsAccumulator {
    /// Only samples in this window count; `None` counts all.
    window: Option<TimeWindow>,
    /// Samples counted.
    count: u64,
    /// Per-axis Σ x² of the counted samples.
    sum_squares: Vec3,
    /// Samples in the window that were skipped because a component was not finite.
    skipped_non_finite: u64,
}

impl RmsAccumulator {
    /// An accumulator that counts every sample.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// An accumulator that counts only samples whose time is in `window`.
    #[must_use]
    pub fn with_window(window: TimeWindow) -> Self {
        Self {
            window: Some(window),
            ..Self::default()
        }
    }

    /// Adds the sample `value` (e.g. the position error r − r_d in 𝒩, m) taken at `t_s` (s).
    pub fn push(&mut self, t_s: f64, value: &Vec3) {
        if self.window.is_some_and(|w| !w.contains(t_s)) {
            return;
        }
        if crate::math::is_finite3(value) {
            self.count += 1;
            self.sum_squares += value.component_mul(value);
        } else {
            self.skipped_non_finite += 1;
        }
    }

    /// Number of samples counted.
    #[must_use]
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Number of in-window samples skipped because they were not finite.
    #[must_use]
    pub fn skipped_non_finite(&self) -> u64 {
        self.skipped_non_finite
    }

    /// Per-axis RMS √(Σx²/N) (unit of the values); `None` before the first counted sample.
    #[must_use]
    pub fn rms(&self) -> Option<Vec3> {
        (self.count > 0).then(|| (self.sum_squares / self.count as f64).map(f64::sqrt))
    }

    /// Forgets every sample, keeping the window.
    pub fn reset(&mut self) {
        *self = Self {
            window: self.window,
            ..Self::default()
        };
    }
}

/// RMS √(Σx²/N) of scalar samples (their unit).
///
/// # Errors
/// [`MetricsError::Empty`] or [`MetricsError::NonFinite`].
pub fn rms(values: &[f64]) -> Result<f64> {
    if values.is_empty() {
        return Err(MetricsError::Empty { what: "rms" });
    }
    let mut sum = 0.0;
    for (index, &x) in values.iter().enumerate() {
        if !x.is_finite() {
            return Err(MetricsError::NonFinite {
                what: "values",
                index,
                value: x,
            });
        }
        sum += x * x;
    }
    Ok((sum / values.len() as f64).sqrt())
}

/// Per-axis RMS of 3-vector samples (their unit), all samples counted.
///
/// # Errors
/// [`MetricsError::Empty`] or [`MetricsError::NonFinite`].
pub fn rms_per_axis(values: &[Vec3]) -> Result<Vec3> {
    let mut acc = RmsAccumulator::new();
    for (index, v) in values.iter().enumerate() {
        check_finite("values", index, v)?;
        acc.push(0.0, v);
    }
    acc.rms().ok_or(MetricsError::Empty { what: "rms" })
}

/// Per-axis RMS of the samples `values[i]` whose time `times_s[i]` (s) is in `window`.
///
/// # Errors
/// [`MetricsError::LengthMismatch`], [`MetricsError::NonFinite`] (a time or an in-window value),
/// or [`MetricsError::Empty`] when no sample falls in the window.
pub fn rms_per_axis_in_window(
    times_s: &[f64],
    values: &[Vec3],
    window: TimeWindow,
) -> Result<Vec3> {
    if times_s.len() != values.len() {
        return Err(MetricsError::LengthMismatch {
            times: times_s.len(),
            values: values.len(),
        });
    }
    let mut acc = RmsAccumulator::with_window(window);
    for (index, (&t_s, v)) in times_s.iter().zip(values).enumerate() {
        if !t_s.is_finite() {
            return Err(MetricsError::NonFinite {
                what: "times_s",
                index,
                value: t_s,
            });
        }
        if window.contains(t_s) {
            check_finite("values", index, v)?;
            acc.push(t_s, v);
        }
    }
    acc.rms().ok_or(MetricsError::Empty {
        what: "rms in window",
    })
}
