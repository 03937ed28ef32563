//! Reference trajectories for the position law: take-off, hover, the reference paper's circle,
//! a figure-eight, timed waypoints, polynomial transfers and landing (SPEC §6.2), plus a
//! [`TrajectoryPlayer`] that switches between them mid-flight without a step in the commanded
//! acceleration.
//!
//! A [`Trajectory`] is plain serde data and gives a [`Setpoint`] (position, velocity and
//! acceleration in 𝒩, n3 up, SPEC §0; yaw and yaw rate) at any time `t ≥ 0` after its start.
//! Every derivative is analytic. Sampling never allocates, so it may run in the 2 kHz loop;
//! trajectories that own a `Vec` (waypoints) are built and validated off the loop.
//!
//! Choices where SPEC is silent:
//! * Yaw values are taken literally, as continuous angles (no wrapping), so a definition that
//!   wants the short way round gives yaw values within π of each other. The player keeps its
//!   output yaw continuous across switches by adding a multiple of 2π to the new trajectory's yaw.
//! * Segments between rest points (take-off, landing, waypoints) are rest-to-rest minimum-jerk
//!   quintics along the straight line: the path stays inside the convex hull of its end points
//!   and never overshoots, so a dwell (two waypoints at the same place) really hovers.
//! * A finite trajectory holds its last position at rest (zero velocity and acceleration) after
//!   its end; before its start (`t < 0`, or NaN) it gives its start setpoint.

mod player;
pub mod quintic;
mod shapes;
mod validate;

use serde::{Deserialize, Serialize};

use crate::math::Vec3;

pub use player::{BlendDuration, TrajectoryPlayer};
pub use validate::{
    TRANSFER_CHECK_SAMPLES, TrajectoryError, TrajectoryLimits, figure_eight_peak_acceleration_m_s2,
    figure_eight_peak_speed_m_s,
};

/// Hover height of the reference paper's protocol, m (r_d = [0, 0, 10] cm, SPEC §6.2).
pub const PAPER_HEIGHT_M: f64 = 0.10;
/// Radius of the reference paper's circle, m (10 cm, SPEC §6.2).
pub const PAPER_CIRCLE_RADIUS_M: f64 = 0.10;
/// Angular rate of the reference paper's circle, rad/s (counter-clockwise seen from above).
pub const PAPER_CIRCLE_RATE_RAD_S: f64 = 1.0;
/// Duration of the transfer that reaches the circle start, s (SPEC §6.2 says 2–3 s).
pub const PAPER_TRANSFER_DURATION_S: f64 = 2.5;
/// Depth below the ground at which [`Trajectory::landing_to_ground`] ends, m [EST]: a few mm
/// below z = 0 keep the legs pressed onto the ground until the supervisor cuts thrust.
pub const LANDING_SINK_M: f64 = 0.005;

/// What the position law tracks at one instant: the desired state in 𝒩 (SPEC §0, n3 up).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Setpoint {
    /// Desired position r_d in 𝒩, m.
    #[cfg_attr(feature = "openapi", schema(value_type = crate::math::Vec3Schema))]
    pub position_m: Vec3,
    /// Desired velocity ṙ_d in 𝒩, m/s.
    #[cfg_attr(feature = "openapi", schema(value_type = crate::math::Vec3Schema))]
    pub velocity_m_s: Vec3,
    /// Desired acceleration r̈_d in 𝒩 (feed-forward), m/s².
    #[cfg_attr(feature = "openapi", schema(value_type = crate::math::Vec3Schema))]
    pub acceleration_m_s2: Vec3,
    /// Desired yaw ψ_d (Z-Y-X), rad; continuous, not wrapped.
    pub yaw_rad: f64,
    /// Desired yaw rate ψ̇_d, rad/s.
    pub yaw_rate_rad_s: f64,
}

impl Setpoint {
    /// A setpoint at rest at `position_m` (𝒩, m) with heading `yaw_rad` (rad).
    #[must_use]
    pub fn at_rest(position_m: Vec3, yaw_rad: f64) -> Self {
        Self {
            position_m,
            velocity_m_s: Vec3::zeros(),
            acceleration_m_s2: Vec3::zeros(),
            yaw_rad,
            yaw_rate_rad_s: 0.0,
        }
    }

    /// True when every number of the setpoint is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        crate::math::is_finite3(&self.position_m)
            && crate::math::is_finite3(&self.velocity_m_s)
            && crate::math::is_finite3(&self.acceleration_m_s2)
            && self.yaw_rad.is_finite()
            && self.yaw_rate_rad_s.is_finite()
    }
}

/// One timed waypoint of [`Trajectory::Waypoints`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Waypoint {
    /// Time at which the waypoint is reached, s after the trajectory's start (≥ 0, increasing).
    #[cfg_attr(feature = "openapi", schema(minimum = 0.0))]
    pub time_s: f64,
    /// Position in 𝒩, m.
    #[cfg_attr(feature = "openapi", schema(value_type = crate::math::Vec3Schema))]
    pub position_m: Vec3,
    /// Yaw at the waypoint, rad (continuous; interpolated literally).
    pub yaw_rad: f64,
}

/// A reference trajectory; JSON form `{"kind": "circle", ...}` with snake_case kinds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum Trajectory {
    /// Hold one position and heading.
    Hover {
        /// Position in 𝒩, m.
        #[cfg_attr(feature = "openapi", schema(value_type = crate::math::Vec3Schema))]
        position_m: Vec3,
        /// Heading, rad.
        yaw_rad: f64,
    },
    /// Horizontal circle `c + r [cos(ωt + φ0), sin(ωt + φ0), 0]` at constant yaw.
    Circle {
        /// Centre of the circle in 𝒩, including its height, m.
        #[cfg_attr(feature = "openapi", schema(value_type = crate::math::Vec3Schema))]
        center_m: Vec3,
        /// Radius, m (> 0).
        #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
        radius_m: f64,
        /// Angular rate ω, rad/s; positive is counter-clockwise seen from above (n3 up).
        rate_rad_s: f64,
        /// Phase φ0 at t = 0, rad (0 starts on the +n1 side of the centre).
        phase_rad: f64,
        /// Constant heading, rad.
        yaw_rad: f64,
    },
    /// Horizontal figure-eight (lemniscate of Gerono) `c + [a sin ωt, b sin 2ωt, 0]`, constant yaw;
    /// it starts at the centre moving along +n1 (for ω > 0) and crosses it every π/|ω| s.
    FigureEight {
        /// Centre (the crossing point) in 𝒩, including its height, m.
        #[cfg_attr(feature = "openapi", schema(value_type = crate::math::Vec3Schema))]
        center_m: Vec3,
        /// Half-width a along n1, m (> 0).
        #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
        amplitude_x_m: f64,
        /// Half-width b along n2, m (> 0); each lobe is b wide.
        #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
        amplitude_y_m: f64,
        /// Angular rate ω of the n1 oscillation, rad/s (period 2π/|ω|).
        rate_rad_s: f64,
        /// Constant heading, rad.
        yaw_rad: f64,
    },
    /// Timed waypoints joined by rest-to-rest minimum-jerk segments (C², zero velocity and
    /// acceleration at each waypoint); holds the first point before its time and the last after.
    Waypoints {
        /// The waypoints, non-empty, with strictly increasing times.
        #[cfg_attr(feature = "openapi", schema(min_items = 1))]
        points: Vec<Waypoint>,
    },
    /// Quintic from one setpoint to another over `duration_s`, matching position, velocity and
    /// acceleration at both ends (yaw: yaw and yaw rate, zero yaw acceleration at the ends).
    Transfer {
        /// Setpoint at t = 0.
        from: Setpoint,
        /// Setpoint at t = `duration_s`; held at rest afterwards.
        to: Setpoint,
        /// Duration, s (> 0).
        #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
        duration_s: f64,
    },
    /// Rest-to-rest climb along the straight line `from_m → to_m` (vertical when they share n1, n2).
    Takeoff {
        /// Start position (on the ground) in 𝒩, m.
        #[cfg_attr(feature = "openapi", schema(value_type = crate::math::Vec3Schema))]
        from_m: Vec3,
        /// End position in 𝒩, m; above `from_m`.
        #[cfg_attr(feature = "openapi", schema(value_type = crate::math::Vec3Schema))]
        to_m: Vec3,
        /// Duration, s (> 0).
        #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
        duration_s: f64,
        /// Constant heading, rad (0 when absent from JSON).
        #[serde(default)]
        yaw_rad: f64,
    },
    /// Rest-to-rest vertical descent from `from_m` to the height `to_ground_m` at the same n1, n2.
    Landing {
        /// Start position in 𝒩, m.
        #[cfg_attr(feature = "openapi", schema(value_type = crate::math::Vec3Schema))]
        from_m: Vec3,
        /// Final height z, m: the ground (0) or a few mm below it to ensure contact.
        to_ground_m: f64,
        /// Duration, s (> 0).
        #[cfg_attr(feature = "openapi", schema(exclusive_minimum = 0.0))]
        duration_s: f64,
        /// Constant heading, rad (0 when absent from JSON).
        #[serde(default)]
        yaw_rad: f64,
    },
}

/// A setpoint plus the yaw acceleration (rad/s²) that the player needs for a C² yaw blend.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FullSample {
    setpoint: Setpoint,
    yaw_acceleration_rad_s2: f64,
}

impl Trajectory {
    /// The setpoint at `t_s` s after the trajectory's start (clamped to ≥ 0); never allocates.
    #[must_use]
    pub fn sample(&self, t_s: f64) -> Setpoint {
        self.sample_full(t_s).setpoint
    }

    fn sample_full(&self, t_s: f64) -> FullSample {
        let t_s = t_s.max(0.0);
        match self {
            Self::Hover {
                position_m,
                yaw_rad,
            } => shapes::at_rest(*position_m, *yaw_rad),
            Self::Circle {
                center_m,
                radius_m,
                rate_rad_s,
                phase_rad,
                yaw_rad,
            } => shapes::circle(center_m, *radius_m, *rate_rad_s, *phase_rad, *yaw_rad, t_s),
            Self::FigureEight {
                center_m,
                amplitude_x_m,
                amplitude_y_m,
                rate_rad_s,
                yaw_rad,
            } => shapes::figure_eight(
                center_m,
                *amplitude_x_m,
                *amplitude_y_m,
                *rate_rad_s,
                *yaw_rad,
                t_s,
            ),
            Self::Waypoints { points } => shapes::waypoints(points, t_s),
            Self::Transfer {
                from,
                to,
                duration_s,
            } => shapes::transfer(from, to, *duration_s, t_s),
            Self::Takeoff {
                from_m,
                to_m,
                duration_s,
                yaw_rad,
            } => shapes::rest_to_rest(from_m, to_m, *yaw_rad, *yaw_rad, *duration_s, t_s),
            Self::Landing {
                from_m,
                to_ground_m,
                duration_s,
                yaw_rad,
            } => {
                let to_m = Vec3::new(from_m.x, from_m.y, *to_ground_m);
                shapes::rest_to_rest(from_m, &to_m, *yaw_rad, *yaw_rad, *duration_s, t_s)
            }
        }
    }

    /// Duration, s: `None` for the periodic or endless kinds (hover, circle, figure-eight).
    #[must_use]
    pub fn duration_s(&self) -> Option<f64> {
        match self {
            Self::Hover { .. } | Self::Circle { .. } | Self::FigureEight { .. } => None,
            Self::Waypoints { points } => Some(points.last().map_or(0.0, |w| w.time_s.max(0.0))),
            Self::Transfer { duration_s, .. }
            | Self::Takeoff { duration_s, .. }
            | Self::Landing { duration_s, .. } => Some(*duration_s),
        }
    }

    /// `n + 1` points along the trajectory, m, for drawing it: one period of a circle or a
    /// figure-eight, the whole of the others (a hover's one point, repeated).
    #[must_use]
    pub fn path_points_m(&self, n: u32) -> Vec<Vec3> {
        let span_s = match self {
            Self::Circle { rate_rad_s, .. } | Self::FigureEight { rate_rad_s, .. } => {
                std::f64::consts::TAU / rate_rad_s.abs().max(1e-3)
            }
            other => other.duration_s().unwrap_or(0.0),
        };
        let n = n.max(1);
        (0..=n)
            .map(|i| self.sample(span_s * f64::from(i) / f64::from(n)).position_m)
            .collect()
    }

    /// The serde `kind` tag of this trajectory (`"circle"`, `"figure_eight"`, …).
    #[must_use]
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Hover { .. } => "hover",
            Self::Circle { .. } => "circle",
            Self::FigureEight { .. } => "figure_eight",
            Self::Waypoints { .. } => "waypoints",
            Self::Transfer { .. } => "transfer",
            Self::Takeoff { .. } => "takeoff",
            Self::Landing { .. } => "landing",
        }
    }

    /// The reference paper's hover: r_d = [0, 0, 0.10] m, yaw 0 (SPEC §6.2).
    #[must_use]
    pub fn paper_hover() -> Self {
        Self::Hover {
            position_m: Vec3::new(0.0, 0.0, PAPER_HEIGHT_M),
            yaw_rad: 0.0,
        }
    }

    /// The reference paper's circle r_d = [0.1 cos t, 0.1 sin t, 0.1] m (t from its own start):
    /// radius 0.10 m, 1 rad/s, centre [0, 0, 0.10] m, starting at [0.10, 0, 0.10] m, yaw 0.
    #[must_use]
    pub fn paper_circle() -> Self {
        Self::Circle {
            center_m: Vec3::new(0.0, 0.0, PAPER_HEIGHT_M),
            radius_m: PAPER_CIRCLE_RADIUS_M,
            rate_rad_s: PAPER_CIRCLE_RATE_RAD_S,
            phase_rad: 0.0,
            yaw_rad: 0.0,
        }
    }

    /// A vertical take-off from `ground_m` (𝒩, m) to `height_m` (m) over `duration_s` (s).
    #[must_use]
    pub fn vertical_takeoff(ground_m: Vec3, height_m: f64, duration_s: f64, yaw_rad: f64) -> Self {
        Self::Takeoff {
            from_m: ground_m,
            to_m: Vec3::new(ground_m.x, ground_m.y, height_m),
            duration_s,
            yaw_rad,
        }
    }

    /// A vertical landing from `from_m` (𝒩, m) to [`LANDING_SINK_M`] below z = 0 over `duration_s`.
    #[must_use]
    pub fn landing_to_ground(from_m: Vec3, duration_s: f64, yaw_rad: f64) -> Self {
        Self::Landing {
            from_m,
            to_ground_m: -LANDING_SINK_M,
            duration_s,
            yaw_rad,
        }
    }

    /// A [`Trajectory::Transfer`] from `from` to the start setpoint of `next` (its position,
    /// velocity and acceleration at t = 0) over `duration_s`, s: SPEC §6.2's way to the circle.
    #[must_use]
    pub fn transfer_to_start(from: Setpoint, next: &Self, duration_s: f64) -> Self {
        Self::Transfer {
            from,
            to: next.sample(0.0),
            duration_s,
        }
    }
}
