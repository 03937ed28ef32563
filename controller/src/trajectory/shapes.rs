//! The analytic setpoint of each trajectory kind at a time `t ≥ 0` after its start.

use super::quintic::{Kinematics, Quintic, min_jerk};
use super::{FullSample, Setpoint, Waypoint};
use crate::math::Vec3;

/// At rest at `position_m` with heading `yaw_rad`.
pub(super) fn at_rest(position_m: Vec3, yaw_rad: f64) -> FullSample {
    FullSample {
        setpoint: Setpoint::at_rest(position_m, yaw_rad),
        yaw_acceleration_rad_s2: 0.0,
    }
}

/// `c + r [cos φ, sin φ, 0]`, φ = ωt + φ0.
pub(super) fn circle(
    center_m: &Vec3,
    radius_m: f64,
    rate_rad_s: f64,
    phase_rad: f64,
    yaw_rad: f64,
    t_s: f64,
) -> FullSample {
    let (s, c) = rate_rad_s.mul_add(t_s, phase_rad).sin_cos();
    let radial = Vec3::new(c, s, 0.0);
    let tangent = Vec3::new(-s, c, 0.0);
    FullSample {
        setpoint: Setpoint {
            position_m: center_m + radial * radius_m,
            velocity_m_s: tangent * (radius_m * rate_rad_s),
            acceleration_m_s2: radial * (-radius_m * rate_rad_s * rate_rad_s),
            yaw_rad,
            yaw_rate_rad_s: 0.0,
        },
        yaw_acceleration_rad_s2: 0.0,
    }
}

/// `c + [a sin φ, b sin 2φ, 0]`, φ = ωt.
pub(super) fn figure_eight(
    center_m: &Vec3,
    amplitude_x_m: f64,
    amplitude_y_m: f64,
    rate_rad_s: f64,
    yaw_rad: f64,
    t_s: f64,
) -> FullSample {
    let phase = rate_rad_s * t_s;
    let (s1, c1) = phase.sin_cos();
    let (s2, c2) = (2.0 * phase).sin_cos();
    let (a, b, w) = (amplitude_x_m, amplitude_y_m, rate_rad_s);
    FullSample {
        setpoint: Setpoint {
            position_m: center_m + Vec3::new(a * s1, b * s2, 0.0),
            velocity_m_s: Vec3::new(a * w * c1, 2.0 * b * w * c2, 0.0),
            acceleration_m_s2: Vec3::new(-a * w * w * s1, -4.0 * b * w * w * s2, 0.0),
            yaw_rad,
            yaw_rate_rad_s: 0.0,
        },
        yaw_acceleration_rad_s2: 0.0,
    }
}

/// Rest-to-rest minimum-jerk motion along the segment `from_m → to_m` (and yaw `from → to`)
/// over `duration_s`; exactly `from` for t ≤ 0 and exactly `to` for t ≥ duration.
pub(super) fn rest_to_rest(
    from_m: &Vec3,
    to_m: &Vec3,
    yaw_from_rad: f64,
    yaw_to_rad: f64,
    duration_s: f64,
    t_s: f64,
) -> FullSample {
    if duration_s.is_nan() || duration_s <= 0.0 || t_s >= duration_s {
        return at_rest(*to_m, yaw_to_rad);
    }
    if t_s.is_nan() || t_s <= 0.0 {
        return at_rest(*from_m, yaw_from_rad);
    }
    let s = min_jerk(t_s, duration_s);
    let delta = to_m - from_m;
    let delta_yaw = yaw_to_rad - yaw_from_rad;
    FullSample {
        setpoint: Setpoint {
            position_m: from_m + delta * s.value,
            velocity_m_s: delta * s.rate,
            acceleration_m_s2: delta * s.acceleration,
            yaw_rad: delta_yaw.mul_add(s.value, yaw_from_rad),
            yaw_rate_rad_s: delta_yaw * s.rate,
        },
        yaw_acceleration_rad_s2: delta_yaw * s.acceleration,
    }
}

/// Timed waypoints; binary search for the segment, so O(log n) and no allocation. An empty list
/// (rejected by validation) gives the origin at rest.
pub(super) fn waypoints(points: &[Waypoint], t_s: f64) -> FullSample {
    let (Some(first), Some(last)) = (points.first(), points.last()) else {
        return at_rest(Vec3::zeros(), 0.0);
    };
    // Number of waypoints already reached: segment `next - 1 → next` is active.
    let next = points.partition_point(|w| w.time_s <= t_s);
    if next == 0 {
        return at_rest(first.position_m, first.yaw_rad);
    }
    if next == points.len() {
        return at_rest(last.position_m, last.yaw_rad);
    }
    let (a, b) = (&points[next - 1], &points[next]);
    rest_to_rest(
        &a.position_m,
        &b.position_m,
        a.yaw_rad,
        b.yaw_rad,
        b.time_s - a.time_s,
        t_s - a.time_s,
    )
}

/// The quintic transfer `from → to`: exactly `from` at t = 0, exactly `to` (with its velocity)
/// at t = duration, and `to` at rest after it.
pub(super) fn transfer(from: &Setpoint, to: &Setpoint, duration_s: f64, t_s: f64) -> FullSample {
    if t_s > duration_s || duration_s.is_nan() || duration_s <= 0.0 {
        return at_rest(to.position_m, to.yaw_rad);
    }
    if t_s >= duration_s || t_s.is_nan() || t_s <= 0.0 {
        return FullSample {
            setpoint: if t_s > 0.0 { *to } else { *from },
            yaw_acceleration_rad_s2: 0.0,
        };
    }
    let position = Quintic::new(
        &Kinematics {
            value: from.position_m,
            rate: from.velocity_m_s,
            acceleration: from.acceleration_m_s2,
        },
        &Kinematics {
            value: to.position_m,
            rate: to.velocity_m_s,
            acceleration: to.acceleration_m_s2,
        },
        duration_s,
    );
    let yaw = Quintic::new(
        &Kinematics {
            value: from.yaw_rad,
            rate: from.yaw_rate_rad_s,
            acceleration: 0.0,
        },
        &Kinematics {
            value: to.yaw_rad,
            rate: to.yaw_rate_rad_s,
            acceleration: 0.0,
        },
        duration_s,
    );
    let (Some(position), Some(yaw)) = (position, yaw) else {
        return at_rest(to.position_m, to.yaw_rad);
    };
    let p = position.evaluate(t_s);
    let y = yaw.evaluate(t_s);
    FullSample {
        setpoint: Setpoint {
            position_m: p.value,
            velocity_m_s: p.rate,
            acceleration_m_s2: p.acceleration,
            yaw_rad: y.value,
            yaw_rate_rad_s: y.rate,
        },
        yaw_acceleration_rad_s2: y.acceleration,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trajectory::{figure_eight_peak_acceleration_m_s2, figure_eight_peak_speed_m_s};

    #[test]
    fn figure_eight_analytic_peaks_are_the_maxima_of_one_densely_sampled_period() {
        for (a, b, w) in [(0.1, 0.05, 1.3_f64), (0.2, 0.01, -0.7), (0.01, 0.1, 2.0)] {
            let period_s = std::f64::consts::TAU / w.abs();
            let (mut v_max, mut a_max) = (0.0_f64, 0.0_f64);
            for i in 0..100_000 {
                let t_s = period_s * f64::from(i) / 1e5;
                let s = figure_eight(&Vec3::zeros(), a, b, w, 0.0, t_s).setpoint;
                v_max = v_max.max(s.velocity_m_s.norm());
                a_max = a_max.max(s.acceleration_m_s2.norm());
            }
            let v_peak = figure_eight_peak_speed_m_s(a, b, w);
            let a_peak = figure_eight_peak_acceleration_m_s2(a, b, w);
            assert!((v_peak - v_max).abs() < 1e-12, "speed {a} {b} {w}");
            assert!(
                a_peak >= a_max - 1e-12 && a_peak - a_max < 1e-6 * a_max,
                "{a} {b} {w}"
            );
        }
    }
}
