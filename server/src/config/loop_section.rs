//! `[loop]`: the flight loop's pacing, priority, core and buffers.

use std::time::Duration;

use controller::flight::CONTROL_PERIOD_S;
use serde::{Deserialize, Serialize};

use crate::flight_loop::{Pacing, PacingError};

use super::ConfigError;

/// `[loop]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopSection {
    /// Pace against the wall clock.
    pub paced: bool,
    /// Flight seconds per wall second when paced.
    pub speed: f64,
    /// Spin window before each deadline, µs.
    pub spin_window_us: f64,
    /// Ask for SCHED_FIFO.
    pub realtime_priority: bool,
    /// Pin the loop thread.
    pub pin_core: bool,
    /// The core to pin to (default: the last).
    pub core: Option<usize>,
    /// Telemetry ring capacity, samples.
    pub telemetry_ring: usize,
    /// Command queue capacity.
    pub command_queue: usize,
    /// Seconds of `beeline doctor`'s probe at start-up, before the loop starts (0: none).
    pub preflight_s: f64,
}

impl LoopSection {
    /// The start-up probe's seconds, checked.
    pub(super) fn preflight_s(&self) -> Result<f64, ConfigError> {
        if self.preflight_s.is_finite() && (0.0..=60.0).contains(&self.preflight_s) {
            Ok(self.preflight_s)
        } else {
            Err(ConfigError::Invalid {
                key: "loop.preflight_s",
                value: self.preflight_s.to_string(),
                reason: "must be in [0, 60] s".to_owned(),
            })
        }
    }

    /// The pacing these settings ask for.
    ///
    /// # Errors
    /// A speed outside (0, 100] or a spin window outside [0, the wall-clock tick), by key.
    pub(super) fn pacing(&self) -> Result<Pacing, ConfigError> {
        let invalid = |key, value: f64, reason: String| ConfigError::Invalid {
            key,
            value: value.to_string(),
            reason,
        };
        // Checked: NaN, negative and huge values are refused, not a panic.
        let spin_window =
            Duration::try_from_secs_f64(self.spin_window_us * 1e-6).map_err(|_| {
                invalid(
                    "loop.spin_window_us",
                    self.spin_window_us,
                    "must be a duration of at least 0 µs".to_owned(),
                )
            })?;
        let pacing = Pacing {
            paced: self.paced,
            speed: self.speed,
            period_s: CONTROL_PERIOD_S,
            spin_window,
        };
        pacing.validate().map_err(|e| match e {
            PacingError::Speed(speed) => {
                invalid("loop.speed", speed, "must be in (0, 100]".to_owned())
            }
            PacingError::SpinWindow { spin_us, period_us } => invalid(
                "loop.spin_window_us",
                spin_us,
                format!("must be shorter than the wall-clock tick of {period_us} µs"),
            ),
        })?;
        Ok(pacing)
    }
}

impl Default for LoopSection {
    fn default() -> Self {
        Self {
            paced: true,
            speed: 1.0,
            spin_window_us: 150.0,
            realtime_priority: true,
            pin_core: true,
            core: None,
            telemetry_ring: 8192,
            command_queue: 64,
            preflight_s: 1.0,
        }
    }
}
