//! One way to say that a field is invalid: the range a value must lie in ([`Bound`]), the error
//! naming the field, the value and the range ([`FieldError`]), and the checks. The nominal
//! vehicle, the estimators' parameters and the simulator's scenarios validate with them; a value
//! is refused, never clamped.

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
        /// The violated bound.
        bound: Bound,
    },
    /// A matrix is not symmetric (relative asymmetry given).
    #[error("`{field}` is not symmetric (max |A − Aᵀ| / max |A| = {asymmetry})")]
    NotSymmetric {
        /// Dotted path of the field.
        field: String,
        /// Largest asymmetry relative to the largest entry.
        asymmetry: f64,
    },
    /// A matrix is symmetric but not positive definite (or not invertible).
    #[error("`{field}` is not positive definite")]
    NotPositiveDefinite {
        /// Dotted path of the field.
        field: String,
    },
}

impl FieldError {
    /// The dotted path of the field that failed.
    #[must_use]
    pub fn field(&self) -> &str {
        match self {
            Self::NonFinite { field, .. }
            | Self::OutOfRange { field, .. }
            | Self::NotSymmetric { field, .. }
            | Self::NotPositiveDefinite { field } => field,
        }
    }
}

/// An allowed range: closed `[lo, hi]`, half-open `(lo, hi]`, or unbounded above.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// `lo ≤ x ≤ hi`.
    Closed(f64, f64),
    /// `lo < x ≤ hi`.
    AboveUpTo(f64, f64),
    /// `x > lo`.
    Above(f64),
    /// `x ≥ lo`.
    AtLeast(f64),
    /// `x < hi`.
    Below(f64),
}

impl Bound {
    /// True when `value` lies in the range (false for NaN).
    #[must_use]
    pub fn admits(self, value: f64) -> bool {
        match self {
            Self::Closed(lo, hi) => (lo..=hi).contains(&value),
            Self::AboveUpTo(lo, hi) => value > lo && value <= hi,
            Self::Above(lo) => value > lo,
            Self::AtLeast(lo) => value >= lo,
            Self::Below(hi) => value < hi,
        }
    }
}

impl std::fmt::Display for Bound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Closed(lo, hi) => write!(f, "in [{lo}, {hi}]"),
            Self::AboveUpTo(lo, hi) => write!(f, "in ({lo}, {hi}]"),
            Self::Above(lo) => write!(f, "> {lo}"),
            Self::AtLeast(lo) => write!(f, ">= {lo}"),
            Self::Below(hi) => write!(f, "< {hi}"),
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

/// Checks that one scalar is finite.
///
/// # Errors
/// [`FieldError::NonFinite`] naming `path`.
pub fn check_finite(path: &str, value: f64) -> Result<(), FieldError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(FieldError::NonFinite {
            field: path.to_owned(),
            value,
        })
    }
}

/// Checks one scalar against `bound`.
///
/// # Errors
/// [`FieldError`] naming `path`.
pub fn check_bound(path: &str, value: f64, bound: Bound) -> Result<(), FieldError> {
    check_finite(path, value)?;
    if bound.admits(value) {
        Ok(())
    } else {
        Err(FieldError::OutOfRange {
            field: path.to_owned(),
            value,
            bound,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_message_names_the_field_the_value_and_the_bound() {
        let err = check_bound("lambda_rad_s", -3.0, Bound::Above(0.0)).unwrap_err();
        assert_eq!(
            err.to_string(),
            "`lambda_rad_s` = -3 is out of range: must be > 0"
        );
        let err = check("wind.std_m_s[2]", 11.0, 0.0, 10.0).unwrap_err();
        assert_eq!(err.field(), "wind.std_m_s[2]");
        assert!(err.to_string().ends_with("must be in [0, 10]"), "{err}");
    }

    #[test]
    fn nan_is_not_finite_rather_than_out_of_range() {
        let err = check_bound("gate_chi2", f64::NAN, Bound::AtLeast(1.0)).unwrap_err();
        assert!(matches!(err, FieldError::NonFinite { ref field, .. } if field == "gate_chi2"));
    }

    #[test]
    fn each_bound_admits_exactly_its_range() {
        assert!(Bound::AboveUpTo(0.0, 0.5).admits(0.5));
        assert!(!Bound::AboveUpTo(0.0, 0.5).admits(0.0));
        assert!(Bound::Closed(0.0, 0.5).admits(0.0));
        assert!(!Bound::Above(0.0).admits(0.0) && Bound::AtLeast(0.0).admits(0.0));
        assert!(!Bound::AtLeast(2.0).admits(f64::NAN));
        assert!(Bound::Below(1.0).admits(0.5) && !Bound::Below(1.0).admits(1.0));
    }
}
