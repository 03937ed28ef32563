//! Quintic polynomials that match value, rate and acceleration at both ends (SPEC §6.2: the
//! "5th-order polynomial transfer"), and the rest-to-rest minimum-jerk progress profile.
//!
//! A quintic over `[0, T]` is written in normalised time `s = t/T ∈ [0, 1]` as
//! `p(s) = Σₖ cₖ sᵏ`, with the end rates scaled as `V = v·T` and accelerations as `A = a·T²`:
//!
//! ```text
//! c0 = p0, c1 = V0, c2 = A0/2,
//! c3 =  10h − 6V0 − 4V1 − 1.5A0 + 0.5A1,
//! c4 = −15h + 8V0 + 7V1 + 1.5A0 −    A1,
//! c5 =   6h − 3V0 − 3V1 − 0.5A0 + 0.5A1,     h = p1 − p0.
//! ```
//!
//! The scaling keeps the coefficients of the same order of magnitude as the data for any `T`.

use std::ops::{Add, Mul, Sub};

use serde::{Deserialize, Serialize};

/// A value and its first two time derivatives (unit of `T`, per s, per s²).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Kinematics<T> {
    /// The value (unit of `T`, e.g. m or rad).
    pub value: T,
    /// First time derivative (unit of `T` per s).
    pub rate: T,
    /// Second time derivative (unit of `T` per s²).
    pub acceleration: T,
}

/// A quintic in time that joins two [`Kinematics`] over `duration_s`; C² at both ends.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Quintic<T> {
    /// Coefficients `c0..c5` in normalised time `s = t/duration_s` (unit of `T`).
    coefficients: [T; 6],
    /// Duration of the polynomial, s (> 0).
    duration_s: f64,
}

impl<T> Quintic<T>
where
    T: Copy + Add<Output = T> + Sub<Output = T> + Mul<f64, Output = T>,
{
    /// The quintic from `start` at t = 0 to `end` at t = `duration_s`; `None` unless
    /// `duration_s` is finite and > 0.
    #[must_use]
    pub fn new(start: &Kinematics<T>, end: &Kinematics<T>, duration_s: f64) -> Option<Self> {
        if !duration_s.is_finite() || duration_s <= 0.0 {
            return None;
        }
        let h = end.value - start.value;
        let v0 = start.rate * duration_s;
        let v1 = end.rate * duration_s;
        let t2 = duration_s * duration_s;
        let a0 = start.acceleration * t2;
        let a1 = end.acceleration * t2;
        let c3 = h * 10.0 - v0 * 6.0 - v1 * 4.0 - a0 * 1.5 + a1 * 0.5;
        let c4 = h * -15.0 + v0 * 8.0 + v1 * 7.0 + a0 * 1.5 - a1;
        let c5 = h * 6.0 - v0 * 3.0 - v1 * 3.0 - a0 * 0.5 + a1 * 0.5;
        Some(Self {
            coefficients: [start.value, v0, a0 * 0.5, c3, c4, c5],
            duration_s,
        })
    }

    /// Duration, s.
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// Value, rate and acceleration at `t_s` ∈ [0, duration] (clamped; NaN evaluates at 0).
    #[must_use]
    pub fn evaluate(&self, t_s: f64) -> Kinematics<T> {
        let s = (t_s / self.duration_s).clamp(0.0, 1.0);
        let s = if s.is_nan() { 0.0 } else { s };
        let [c0, c1, c2, c3, c4, c5] = self.coefficients;
        // Horner's scheme for p, p' and p'' in s.
        let value = c0 + (c1 + (c2 + (c3 + (c4 + c5 * s) * s) * s) * s) * s;
        let d1 = c1 + (c2 * 2.0 + (c3 * 3.0 + (c4 * 4.0 + c5 * (5.0 * s)) * s) * s) * s;
        let d2 = c2 * 2.0 + (c3 * 6.0 + (c4 * 12.0 + c5 * (20.0 * s)) * s) * s;
        let inv_t = 1.0 / self.duration_s;
        Kinematics {
            value,
            rate: d1 * inv_t,
            acceleration: d2 * (inv_t * inv_t),
        }
    }
}

/// Peak of `ds/dτ` of the rest-to-rest profile [`min_jerk`] (at τ = ½): 15/8.
pub const MIN_JERK_PEAK_RATE: f64 = 1.875;

/// Peak of `|d²s/dτ²|` of [`min_jerk`] (at τ = ½ ∓ √3/6): 10/√3.
pub const MIN_JERK_PEAK_ACCELERATION: f64 = 5.773_502_691_896_258;

/// Rest-to-rest minimum-jerk progress `s = 10τ³ − 15τ⁴ + 6τ⁵` and its time derivatives (1, 1/s,
/// 1/s²) at `t_s` of `duration_s`, τ = t/T clamped to [0, 1]; monotonic from 0 to 1. A
/// non-positive or NaN duration gives the end (s = 1); a NaN time gives the start.
#[must_use]
pub fn min_jerk(t_s: f64, duration_s: f64) -> Kinematics<f64> {
    let at_rest = |value| Kinematics {
        value,
        rate: 0.0,
        acceleration: 0.0,
    };
    if duration_s.is_nan() || duration_s <= 0.0 || t_s >= duration_s {
        return at_rest(1.0);
    }
    let tau = t_s / duration_s;
    if tau.is_nan() || tau <= 0.0 {
        return at_rest(0.0);
    }
    let u = 1.0 - tau;
    Kinematics {
        value: tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau)),
        rate: 30.0 * tau * tau * u * u / duration_s,
        acceleration: 60.0 * tau * u * (1.0 - 2.0 * tau) / (duration_s * duration_s),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vec3;

    fn k(value: f64, rate: f64, acceleration: f64) -> Kinematics<f64> {
        Kinematics {
            value,
            rate,
            acceleration,
        }
    }

    #[test]
    fn quintic_matches_both_boundaries_exactly() {
        let (a, b) = (k(0.3, -0.2, 1.5), k(-1.1, 0.7, -0.4));
        let q = Quintic::new(&a, &b, 2.7).expect("positive duration");
        let (s, e) = (q.evaluate(0.0), q.evaluate(2.7));
        for (got, want) in [(s, a), (e, b)] {
            assert!((got.value - want.value).abs() < 1e-12);
            assert!((got.rate - want.rate).abs() < 1e-12);
            assert!((got.acceleration - want.acceleration).abs() < 1e-12);
        }
    }

    #[test]
    fn vector_quintic_is_componentwise() {
        let z = Vec3::zeros();
        let start = Kinematics {
            value: Vec3::new(1.0, 2.0, 3.0),
            rate: z,
            acceleration: z,
        };
        let end = Kinematics {
            value: Vec3::new(2.0, 2.0, 1.0),
            rate: z,
            acceleration: z,
        };
        let q = Quintic::new(&start, &end, 1.0).expect("positive duration");
        let mid = q.evaluate(0.5);
        assert!((mid.value - Vec3::new(1.5, 2.0, 2.0)).norm() < 1e-12);
        assert!((mid.rate - Vec3::new(1.875, 0.0, -3.75)).norm() < 1e-12);
    }

    #[test]
    fn zero_or_nan_duration_is_rejected() {
        assert!(Quintic::new(&k(0.0, 0.0, 0.0), &k(1.0, 0.0, 0.0), 0.0).is_none());
        assert!(Quintic::new(&k(0.0, 0.0, 0.0), &k(1.0, 0.0, 0.0), f64::NAN).is_none());
    }

    #[test]
    fn min_jerk_peaks_match_the_constants() {
        let n = 200_000;
        let (mut peak_rate, mut peak_acc) = (0.0_f64, 0.0_f64);
        for i in 0..=n {
            let s = min_jerk(f64::from(i) / f64::from(n), 1.0);
            peak_rate = peak_rate.max(s.rate);
            peak_acc = peak_acc.max(s.acceleration.abs());
        }
        assert!((peak_rate - MIN_JERK_PEAK_RATE).abs() < 1e-9);
        assert!((peak_acc - MIN_JERK_PEAK_ACCELERATION).abs() < 1e-6);
        assert!((min_jerk(1.0, 1.0).value - 1.0).abs() < 1e-15);
    }
}
