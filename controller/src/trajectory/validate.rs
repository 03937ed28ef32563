//! Validation of a [`Trajectory`] against a geofence, a speed and an acceleration limit, before
//! it reaches the loop. A bad value is rejected with the field, the value and the bound; nothing
//! is clamped. Peaks are analytic for every kind except [`Trajectory::Transfer`], whose path is
//! sampled densely ([`TRANSFER_CHECK_SAMPLES`] intervals).

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::quintic::{MIN_JERK_PEAK_ACCELERATION, MIN_JERK_PEAK_RATE};
use super::{Setpoint, Trajectory, Waypoint};
use crate::math::Vec3;
use crate::validate::{Bound, FieldError, check_bound, check_finite};

/// Number of intervals over which a transfer's path, speed and acceleration are checked.
pub const TRANSFER_CHECK_SAMPLES: u32 = 4096;

/// Names of the inertial axes in error messages (SPEC §0).
const AXES: [&str; 3] = ["n1", "n2", "n3"];

/// Bounds that every trajectory must respect (𝒩, SI).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrajectoryLimits {
    /// Minimum corner of the geofence box in 𝒩, m.
    pub geofence_min_m: Vec3,
    /// Maximum corner of the geofence box in 𝒩, m (each component > the minimum's).
    pub geofence_max_m: Vec3,
    /// Largest allowed peak speed ‖ṙ_d‖, m/s (> 0).
    pub max_speed_m_s: f64,
    /// Largest allowed peak acceleration ‖r̈_d‖, m/s² (> 0).
    pub max_acceleration_m_s2: f64,
}

impl Default for TrajectoryLimits {
    /// A 1 m × 1 m × 0.5 m arena [EST] whose floor is 2 cm below the ground (room for the landing
    /// sink), 0.5 m/s and 2 m/s² (≈ 11.5° of tilt).
    fn default() -> Self {
        Self {
            geofence_min_m: Vec3::new(-0.5, -0.5, -0.02),
            geofence_max_m: Vec3::new(0.5, 0.5, 0.5),
            max_speed_m_s: 0.5,
            max_acceleration_m_s2: 2.0,
        }
    }
}

/// Why a trajectory (or a limit, or a blend duration) was rejected; `field` is its JSON path.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum TrajectoryError {
    /// A number is not finite or outside its range (a duration > 0, an increasing time, a
    /// landing's final height below its start, …).
    #[error(transparent)]
    Field(#[from] FieldError),
    /// A list that must not be empty is empty.
    #[error("{field} is empty")]
    Empty {
        /// The offending field.
        field: String,
    },
    /// The trajectory reaches outside the geofence box.
    #[error("{field}: {axis} reaches {value_m} m, outside the geofence [{min_m}, {max_m}] m")]
    OutsideGeofence {
        /// The field that puts it outside (e.g. `circle.radius_m`).
        field: String,
        /// The axis, `n1`, `n2` or `n3`.
        axis: &'static str,
        /// The extreme coordinate reached, m.
        value_m: f64,
        /// The geofence's minimum on that axis, m.
        min_m: f64,
        /// The geofence's maximum on that axis, m.
        max_m: f64,
    },
    /// The peak speed exceeds the limit.
    #[error("{field}: peak speed {value_m_s} m/s exceeds the limit {limit_m_s} m/s")]
    SpeedAboveLimit {
        /// The field to change (e.g. `circle.rate_rad_s`).
        field: String,
        /// The peak speed, m/s.
        value_m_s: f64,
        /// The limit, m/s.
        limit_m_s: f64,
    },
    /// The peak acceleration exceeds the limit.
    #[error("{field}: peak acceleration {value_m_s2} m/s² exceeds the limit {limit_m_s2} m/s²")]
    AccelerationAboveLimit {
        /// The field to change.
        field: String,
        /// The peak acceleration, m/s².
        value_m_s2: f64,
        /// The limit, m/s².
        limit_m_s2: f64,
    },
}

impl TrajectoryError {
    /// The JSON path of the offending field (e.g. `waypoints.points[2].time_s`).
    #[must_use]
    pub fn field(&self) -> &str {
        match self {
            Self::Field(e) => e.field(),
            Self::Empty { field }
            | Self::OutsideGeofence { field, .. }
            | Self::SpeedAboveLimit { field, .. }
            | Self::AccelerationAboveLimit { field, .. } => field,
        }
    }
}

type Result<T = ()> = std::result::Result<T, TrajectoryError>;

pub(super) fn finite(field: &str, value: f64) -> Result {
    Ok(check_finite(field, value)?)
}

fn finite3(field: &str, v: &Vec3) -> Result {
    for (i, x) in v.iter().enumerate() {
        finite(&format!("{field}[{i}]"), *x)?;
    }
    Ok(())
}

fn finite_setpoint(field: &str, s: &Setpoint) -> Result {
    finite3(&format!("{field}.position_m"), &s.position_m)?;
    finite3(&format!("{field}.velocity_m_s"), &s.velocity_m_s)?;
    finite3(&format!("{field}.acceleration_m_s2"), &s.acceleration_m_s2)?;
    finite(&format!("{field}.yaw_rad"), s.yaw_rad)?;
    finite(&format!("{field}.yaw_rate_rad_s"), s.yaw_rate_rad_s)
}

pub(super) fn non_negative(field: &str, value: f64) -> Result {
    Ok(check_bound(field, value, Bound::AtLeast(0.0))?)
}

fn greater(field: &str, value: f64, bound: f64) -> Result {
    Ok(check_bound(field, value, Bound::Above(bound))?)
}

impl TrajectoryLimits {
    /// Checks that the limits are finite, the box non-empty and both limits > 0.
    ///
    /// # Errors
    /// The first offending field, prefixed `limits.`.
    pub fn validate(&self) -> Result {
        finite3("limits.geofence_min_m", &self.geofence_min_m)?;
        for i in 0..3 {
            greater(
                &format!("limits.geofence_max_m[{i}]"),
                self.geofence_max_m[i],
                self.geofence_min_m[i],
            )?;
        }
        greater("limits.max_speed_m_s", self.max_speed_m_s, 0.0)?;
        greater(
            "limits.max_acceleration_m_s2",
            self.max_acceleration_m_s2,
            0.0,
        )
    }

    /// Checks that the axis-aligned extent `[lo_m, hi_m]` (m) of `field` lies in the geofence.
    fn contains(&self, field: &str, lo_m: &Vec3, hi_m: &Vec3) -> Result {
        for i in 0..3 {
            let (min_m, max_m) = (self.geofence_min_m[i], self.geofence_max_m[i]);
            for value_m in [lo_m[i], hi_m[i]] {
                if !(min_m..=max_m).contains(&value_m) {
                    return Err(TrajectoryError::OutsideGeofence {
                        field: field.to_owned(),
                        axis: AXES[i],
                        value_m,
                        min_m,
                        max_m,
                    });
                }
            }
        }
        Ok(())
    }

    fn contains_point(&self, field: &str, p_m: &Vec3) -> Result {
        self.contains(field, p_m, p_m)
    }

    fn speed(&self, field: &str, peak_m_s: f64) -> Result {
        if peak_m_s > self.max_speed_m_s {
            return Err(TrajectoryError::SpeedAboveLimit {
                field: field.to_owned(),
                value_m_s: peak_m_s,
                limit_m_s: self.max_speed_m_s,
            });
        }
        Ok(())
    }

    fn acceleration(&self, field: &str, peak_m_s2: f64) -> Result {
        if peak_m_s2 > self.max_acceleration_m_s2 {
            return Err(TrajectoryError::AccelerationAboveLimit {
                field: field.to_owned(),
                value_m_s2: peak_m_s2,
                limit_m_s2: self.max_acceleration_m_s2,
            });
        }
        Ok(())
    }

    /// A rest-to-rest minimum-jerk segment of length `distance_m` over `duration_s`.
    fn segment(&self, field: &str, distance_m: f64, duration_s: f64) -> Result {
        self.speed(field, MIN_JERK_PEAK_RATE * distance_m / duration_s)?;
        self.acceleration(
            field,
            MIN_JERK_PEAK_ACCELERATION * distance_m / (duration_s * duration_s),
        )
    }
}

/// Peak ‖r̈‖ (m/s²) of `[a sin φ, b sin 2φ]`, φ = ωt: with s = sin²φ, ‖r̈‖²/ω⁴ = a²s + 64b²s(1 − s),
/// maximal at s = ½ + a²/(128 b²) clamped to [0, 1].
#[must_use]
pub fn figure_eight_peak_acceleration_m_s2(
    amplitude_x_m: f64,
    amplitude_y_m: f64,
    rate_rad_s: f64,
) -> f64 {
    let (a2, b2) = (amplitude_x_m.powi(2), amplitude_y_m.powi(2));
    let s = if b2 > 0.0 {
        (0.5 + a2 / (128.0 * b2)).clamp(0.0, 1.0)
    } else {
        1.0
    };
    rate_rad_s.powi(2) * (a2 * s + 64.0 * b2 * s * (1.0 - s)).sqrt()
}

/// Peak ‖ṙ‖ (m/s) of `[a sin φ, b sin 2φ]`, φ = ωt: |ω| √(a² + 4b²), reached at the crossing.
#[must_use]
pub fn figure_eight_peak_speed_m_s(amplitude_x_m: f64, amplitude_y_m: f64, rate_rad_s: f64) -> f64 {
    rate_rad_s.abs() * amplitude_x_m.hypot(2.0 * amplitude_y_m)
}

impl Trajectory {
    /// Checks every number, the geofence, the peak speed and the peak acceleration.
    ///
    /// # Errors
    /// The first violation, naming the field (its JSON path), the value and the bound.
    pub fn validate(&self, limits: &TrajectoryLimits) -> Result {
        limits.validate()?;
        match self {
            Self::Hover {
                position_m,
                yaw_rad,
            } => {
                finite3("hover.position_m", position_m)?;
                finite("hover.yaw_rad", *yaw_rad)?;
                limits.contains_point("hover.position_m", position_m)
            }
            Self::Circle {
                center_m,
                radius_m,
                rate_rad_s,
                phase_rad,
                yaw_rad,
            } => {
                finite("circle.phase_rad", *phase_rad)?;
                finite("circle.yaw_rad", *yaw_rad)?;
                validate_circle(center_m, *radius_m, *rate_rad_s, limits)
            }
            Self::FigureEight {
                center_m,
                amplitude_x_m,
                amplitude_y_m,
                rate_rad_s,
                yaw_rad,
            } => {
                finite("figure_eight.yaw_rad", *yaw_rad)?;
                let amplitude_m = (*amplitude_x_m, *amplitude_y_m);
                validate_figure_eight(center_m, amplitude_m, *rate_rad_s, limits)
            }
            Self::Waypoints { points } => validate_waypoints(points, limits),
            Self::Transfer {
                from,
                to,
                duration_s,
            } => validate_transfer(self, from, to, *duration_s, limits),
            Self::Takeoff {
                from_m,
                to_m,
                duration_s,
                yaw_rad,
            } => {
                finite3("takeoff.from_m", from_m)?;
                finite3("takeoff.to_m", to_m)?;
                greater("takeoff.duration_s", *duration_s, 0.0)?;
                finite("takeoff.yaw_rad", *yaw_rad)?;
                limits.contains_point("takeoff.from_m", from_m)?;
                limits.contains_point("takeoff.to_m", to_m)?;
                greater("takeoff.to_m[2]", to_m.z, from_m.z)?;
                limits.segment("takeoff.duration_s", (to_m - from_m).norm(), *duration_s)
            }
            Self::Landing {
                from_m,
                to_ground_m,
                duration_s,
                yaw_rad,
            } => {
                finite("landing.yaw_rad", *yaw_rad)?;
                validate_landing(from_m, *to_ground_m, *duration_s, limits)
            }
        }
    }
}

fn validate_circle(
    center_m: &Vec3,
    radius_m: f64,
    rate_rad_s: f64,
    limits: &TrajectoryLimits,
) -> Result {
    finite3("circle.center_m", center_m)?;
    greater("circle.radius_m", radius_m, 0.0)?;
    finite("circle.rate_rad_s", rate_rad_s)?;
    limits.contains_point("circle.center_m", center_m)?;
    let reach = Vec3::new(radius_m, radius_m, 0.0);
    limits.contains("circle.radius_m", &(center_m - reach), &(center_m + reach))?;
    limits.speed("circle.rate_rad_s", radius_m * rate_rad_s.abs())?;
    limits.acceleration("circle.rate_rad_s", radius_m * rate_rad_s * rate_rad_s)
}

fn validate_figure_eight(
    center_m: &Vec3,
    (a, b): (f64, f64),
    rate_rad_s: f64,
    limits: &TrajectoryLimits,
) -> Result {
    finite3("figure_eight.center_m", center_m)?;
    greater("figure_eight.amplitude_x_m", a, 0.0)?;
    greater("figure_eight.amplitude_y_m", b, 0.0)?;
    finite("figure_eight.rate_rad_s", rate_rad_s)?;
    limits.contains_point("figure_eight.center_m", center_m)?;
    let reach_x = Vec3::new(a, 0.0, 0.0);
    let reach_y = Vec3::new(0.0, b, 0.0);
    let field_x = "figure_eight.amplitude_x_m";
    limits.contains(field_x, &(center_m - reach_x), &(center_m + reach_x))?;
    let field_y = "figure_eight.amplitude_y_m";
    limits.contains(field_y, &(center_m - reach_y), &(center_m + reach_y))?;
    let field = "figure_eight.rate_rad_s";
    limits.speed(field, figure_eight_peak_speed_m_s(a, b, rate_rad_s))?;
    limits.acceleration(field, figure_eight_peak_acceleration_m_s2(a, b, rate_rad_s))
}

/// Waypoints: each point in the fence, times increasing from ≥ 0, and each rest-to-rest
/// segment's analytic peaks (1.875 d/T and 5.77 d/T²) within the limits.
fn validate_waypoints(points: &[Waypoint], limits: &TrajectoryLimits) -> Result {
    if points.is_empty() {
        return Err(TrajectoryError::Empty {
            field: "waypoints.points".to_owned(),
        });
    }
    for (i, w) in points.iter().enumerate() {
        let field = format!("waypoints.points[{i}]");
        let time_field = format!("{field}.time_s");
        finite3(&format!("{field}.position_m"), &w.position_m)?;
        finite(&format!("{field}.yaw_rad"), w.yaw_rad)?;
        limits.contains_point(&format!("{field}.position_m"), &w.position_m)?;
        let Some(previous) = i.checked_sub(1).map(|j| &points[j]) else {
            non_negative(&time_field, w.time_s)?;
            continue;
        };
        greater(&time_field, w.time_s, previous.time_s)?;
        let distance_m = (w.position_m - previous.position_m).norm();
        limits.segment(&time_field, distance_m, w.time_s - previous.time_s)?;
    }
    Ok(())
}

fn validate_landing(
    from_m: &Vec3,
    to_ground_m: f64,
    duration_s: f64,
    limits: &TrajectoryLimits,
) -> Result {
    finite3("landing.from_m", from_m)?;
    finite("landing.to_ground_m", to_ground_m)?;
    greater("landing.duration_s", duration_s, 0.0)?;
    limits.contains_point("landing.from_m", from_m)?;
    check_bound("landing.to_ground_m", to_ground_m, Bound::Below(from_m.z))?;
    let end_m = Vec3::new(from_m.x, from_m.y, to_ground_m);
    limits.contains_point("landing.to_ground_m", &end_m)?;
    limits.segment("landing.duration_s", from_m.z - to_ground_m, duration_s)
}

/// A transfer: its end points analytically, its path by dense sampling.
fn validate_transfer(
    trajectory: &Trajectory,
    from: &Setpoint,
    to: &Setpoint,
    duration_s: f64,
    limits: &TrajectoryLimits,
) -> Result {
    finite_setpoint("transfer.from", from)?;
    finite_setpoint("transfer.to", to)?;
    greater("transfer.duration_s", duration_s, 0.0)?;
    for (name, s) in [("transfer.from", from), ("transfer.to", to)] {
        limits.contains_point(&format!("{name}.position_m"), &s.position_m)?;
        limits.speed(&format!("{name}.velocity_m_s"), s.velocity_m_s.norm())?;
        let field = format!("{name}.acceleration_m_s2");
        limits.acceleration(&field, s.acceleration_m_s2.norm())?;
    }
    let n = f64::from(TRANSFER_CHECK_SAMPLES);
    for i in 0..=TRANSFER_CHECK_SAMPLES {
        let s = trajectory.sample(duration_s * f64::from(i) / n);
        limits.contains_point("transfer.path", &s.position_m)?;
        limits.speed("transfer.duration_s", s.velocity_m_s.norm())?;
        limits.acceleration("transfer.duration_s", s.acceleration_m_s2.norm())?;
    }
    Ok(())
}
