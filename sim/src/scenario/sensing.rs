//! Sensing sections of a [`super::Scenario`]: mocap format (SPEC §0, §6.1), D7 noise and D8
//! latency, dropouts and outliers (SPEC §5).

use serde::{Deserialize, Serialize};

use controller::math::Vec3;

use controller::validate::{FieldError, check, check_positive, check3};

/// Motion-capture output format (SPEC §0, §6.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MocapConfig {
    /// Capture rate, Hz (500 Hz: a frame captured at every multiple of 2 ms).
    pub rate_hz: f64,
    /// Report `q` or `−q` at random (both are the same rotation; SPEC §2.2, §4.1).
    pub random_hemisphere: bool,
}

impl Default for MocapConfig {
    fn default() -> Self {
        Self {
            rate_hz: 500.0,
            random_hemisphere: false,
        }
    }
}

/// D7: mocap measurement noise and body-frame definition error (SPEC §5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MocapNoiseConfig {
    /// Whether the noise acts.
    pub enabled: bool,
    /// White position noise σ_p per 𝒩 axis, m (0.1 mm; 0.02–0.3 mm).
    pub position_std_m: f64,
    /// White attitude noise σ_m per body axis of a rotation vector, rad (0.3°; 0.1–1°).
    pub attitude_std_rad: f64,
    /// Fixed body-frame definition error, body-frame rotation vector, rad (1° about b1; 0–3°).
    pub body_frame_error_rad: Vec3,
    /// Fixed error of the reported origin, 𝒩, m.
    pub position_bias_m: Vec3,
}

impl Default for MocapNoiseConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            position_std_m: 1e-4,
            attitude_std_rad: 0.3f64.to_radians(),
            body_frame_error_rad: Vec3::new(1f64.to_radians(), 0.0, 0.0),
            position_bias_m: Vec3::zeros(),
        }
    }
}

/// D8: mocap latency, jitter, Gilbert–Elliott dropouts and 180° outliers (SPEC §5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MocapLinkConfig {
    /// Whether the link is imperfect (off: zero latency, every frame delivered).
    pub enabled: bool,
    /// Constant latency, s (4 ms; 2–8 ms).
    pub latency_s: f64,
    /// Half-width of the uniform latency jitter, s (0.5 ms; at most `latency_s`).
    pub jitter_s: f64,
    /// Gilbert–Elliott probability per frame of entering a dropout burst (0.005).
    pub dropout_start_prob: f64,
    /// Mean dropout burst length, frames (10 = 20 ms at 500 Hz; ≥ 1).
    pub dropout_mean_burst_frames: f64,
    /// Probability per frame of an attitude flipped 180° about a random axis (1e-4).
    pub outlier_flip_prob: f64,
}

impl Default for MocapLinkConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            latency_s: 4e-3,
            jitter_s: 0.5e-3,
            dropout_start_prob: 0.005,
            dropout_mean_burst_frames: 10.0,
            outlier_flip_prob: 1e-4,
        }
    }
}

impl MocapConfig {
    /// Rejects non-finite or out-of-range values (field paths `mocap.*`).
    ///
    /// # Errors
    /// [`FieldError`] for the first offending field.
    pub fn validate(&self) -> Result<(), FieldError> {
        check_positive("mocap.rate_hz", self.rate_hz, 10_000.0)
    }
}

impl MocapNoiseConfig {
    /// Rejects non-finite or out-of-range values (field paths `mocap_noise.*`).
    ///
    /// # Errors
    /// [`FieldError`] for the first offending field.
    pub fn validate(&self) -> Result<(), FieldError> {
        check("mocap_noise.position_std_m", self.position_std_m, 0.0, 0.1)?;
        check(
            "mocap_noise.attitude_std_rad",
            self.attitude_std_rad,
            0.0,
            0.5,
        )?;
        check3(
            "mocap_noise.body_frame_error_rad",
            &self.body_frame_error_rad,
            -0.5,
            0.5,
        )?;
        check3(
            "mocap_noise.position_bias_m",
            &self.position_bias_m,
            -0.1,
            0.1,
        )
    }
}

impl MocapLinkConfig {
    /// Rejects non-finite or out-of-range values (field paths `mocap_link.*`); the jitter must
    /// not exceed the latency, so no frame arrives before it was captured.
    ///
    /// # Errors
    /// [`FieldError`] for the first offending field.
    pub fn validate(&self) -> Result<(), FieldError> {
        check("mocap_link.latency_s", self.latency_s, 0.0, 0.1)?;
        check("mocap_link.jitter_s", self.jitter_s, 0.0, self.latency_s)?;
        check(
            "mocap_link.dropout_start_prob",
            self.dropout_start_prob,
            0.0,
            1.0,
        )?;
        let burst = self.dropout_mean_burst_frames;
        check("mocap_link.dropout_mean_burst_frames", burst, 1.0, 1e6)?;
        check(
            "mocap_link.outlier_flip_prob",
            self.outlier_flip_prob,
            0.0,
            1.0,
        )
    }
}
