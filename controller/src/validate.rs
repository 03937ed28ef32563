//! One way to say that a field is out of bounds: the closed or half-open range a value must lie
//! in ([`Bound`]), the error naming the field, the value and the range ([`FieldError`]), and the
//! checks. The nominal vehicle and the simulator's scenarios validate with them; a value is
//! refused, never clamped.

use crate::math::Vec3;

/// Why a value was rejected: the dotted path of its field, the value, and what was wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FieldError {
    /// A value is NaN or infinite.
    #[error("`{field}` = {value} is not finite")]
    NonFinite {
        /// Dotted path of the field, e.g. `mocap_noise.position_std_m`.
        field: String,
        /// The rejected value.
        value: f64,
    },
    /// A value lies outside its allowed range.
    #[error("`{field}` = {value} is out of range: must be {bound}")]
    OutOfRange {
        /// Dotted path of the field, e.g. `wind.std_m_s[2]`.
        field: String,
        /// The rejected value.
        value: f64,
        /// The violated bound, e.g. `in [0, 10]`.
        bound: String,
    },
}

impl FieldError {
    /// The dotted path of the field that failed.
    #[must_use]
    pub fn field(&self) -> &str {
        match self {
            Self::NonFinite { field, .. } | Self::OutOfRange { field, .. } => field,
        }
    }
}

/// An allowed range: closed `[lo, hi]` or half-open `(lo, hi]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// `lo ≤ x ≤ hi`.
    Closed(f64, f64),
    /// `lo < x ≤ hi`.
    AboveUpTo(f64, f64),
}

impl std::fmt::Display for Bound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Closed(lo, hi) => write!(f, "in [{lo}, {hi}]"),
            Self::AboveUpTo(lo, hi) => write!(f, "in ({lo}, {hi}]"),
        }
    }
}

/// Checks one scalar against `[lo, hi]`; `path` is the dotted field path used in the error.
///
/// # Errors
/// [`FieldError`] naming `path`.
pub fn check(path: &str, value: f64, lo: f64, hi: f64) -> Result<(), FieldError> {
    check_bound(path, value, Bound::Closed(lo, hi))
}

/// Checks one scalar that must be in `(0, hi]`.
///
/// # Errors
/// [`FieldError`] naming `path`.
pub fn check_positive(path: &str, value: f64, hi: f64) -> Result<(), FieldError> {
    check_bound(path, value, Bound::AboveUpTo(0.0, hi))
}

/// Checks one scalar against `bound`.
///
/// # Errors
/// [`FieldError`] naming `path`.
pub fn check_bound(path: &str, value: f64, bound: Bound) -> Result<(), FieldError> {
    if !value.is_finite() {
        return Err(FieldError::NonFinite {
            field: path.to_owned(),
            value,
        });
    }
    let ok = match bound {
        Bound::Closed(lo, hi) => (lo..=hi).contains(&value),
        Bound::AboveUpTo(lo, hi) => value > lo && value <= hi,
    };
    if ok {
        Ok(())
    } else {
        Err(FieldError::OutOfRange {
            field: path.to_owned(),
            value,
            bound: bound.to_string(),
        })
    }
}

/// Checks every component of a vector against `[lo, hi]`; errors name `path[i]`.
///
/// # Errors
/// [`FieldError`] naming `path[i]`.
pub fn check3(path: &str, v: &Vec3, lo: f64, hi: f64) -> Result<(), FieldError> {
    for (i, c) in v.iter().enumerate() {
        check(&format!("{path}[{i}]"), *c, lo, hi)?;
    }
    Ok(())
}
