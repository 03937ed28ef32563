//! Parameter-validation errors of the estimators. A value outside its documented range is
//! rejected with the field, the value and the bound; it is never clamped (STYLE, "flight stacks").

use std::fmt;

/// One side of an admissible interval, as printed in a [`ParamError`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// The value must be strictly greater than this.
    GreaterThan(f64),
    /// The value must be greater than or equal to this.
    AtLeast(f64),
    /// The value must be less than or equal to this.
    AtMost(f64),
}

impl Bound {
    /// True when `value` satisfies this bound (false for NaN).
    #[must_use]
    pub fn admits(self, value: f64) -> bool {
        match self {
            Self::GreaterThan(b) => value > b,
            Self::AtLeast(b) => value >= b,
            Self::AtMost(b) => value <= b,
        }
    }
}

impl fmt::Display for Bound {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::GreaterThan(b) => write!(f, "> {b}"),
            Self::AtLeast(b) => write!(f, ">= {b}"),
            Self::AtMost(b) => write!(f, "<= {b}"),
        }
    }
}

/// A rejected estimator parameter.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// The field is NaN or infinite.
    #[error("{field} = {value} is not finite")]
    NotFinite {
        /// Name of the offending field, as spelled in the `Params` struct.
        field: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// The field is finite but violates a bound.
    #[error("{field} = {value} is out of range: it must be {bound}")]
    OutOfRange {
        /// Name of the offending field.
        field: &'static str,
        /// The rejected value.
        value: f64,
        /// The bound it violates.
        bound: Bound,
    },
    /// A matrix field is not symmetric (relative asymmetry given).
    #[error("{field} is not symmetric (max |A - Aᵀ| / max |A| = {asymmetry})")]
    NotSymmetric {
        /// Name of the offending field.
        field: &'static str,
        /// Largest asymmetry relative to the largest entry.
        asymmetry: f64,
    },
    /// A matrix field is symmetric but not positive definite.
    #[error("{field} is not positive definite")]
    NotPositiveDefinite {
        /// Name of the offending field.
        field: &'static str,
    },
}

impl ParamError {
    /// The name of the field that failed, as spelled in its parameter struct.
    #[must_use]
    pub fn field(&self) -> &'static str {
        match self {
            Self::NotFinite { field, .. }
            | Self::OutOfRange { field, .. }
            | Self::NotSymmetric { field, .. }
            | Self::NotPositiveDefinite { field } => field,
        }
    }
}

/// Checks that `value` is finite and satisfies every bound in `bounds`.
///
/// # Errors
/// [`ParamError::NotFinite`] or [`ParamError::OutOfRange`] naming `field`.
pub(crate) fn check(field: &'static str, value: f64, bounds: &[Bound]) -> Result<(), ParamError> {
    if !value.is_finite() {
        return Err(ParamError::NotFinite { field, value });
    }
    match bounds.iter().find(|b| !b.admits(value)) {
        Some(&bound) => Err(ParamError::OutOfRange {
            field,
            value,
            bound,
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn message_names_field_value_and_bound() {
        let err = check("lambda_rad_s", -3.0, &[Bound::GreaterThan(0.0)]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "lambda_rad_s = -3 is out of range: it must be > 0"
        );
    }

    #[test]
    fn nan_is_reported_as_not_finite() {
        let err = check("gate_chi2", f64::NAN, &[Bound::GreaterThan(0.0)]).unwrap_err();
        assert!(matches!(
            err,
            ParamError::NotFinite {
                field: "gate_chi2",
                ..
            }
        ));
    }

    #[test]
    fn upper_bound_is_checked_after_lower() {
        let bounds = [Bound::GreaterThan(0.0), Bound::AtMost(0.5)];
        assert!(check("sigma_meas_rad", 0.5, &bounds).is_ok());
        let err = check("sigma_meas_rad", 0.6, &bounds).unwrap_err();
        assert!(matches!(
            err,
            ParamError::OutOfRange {
                bound: Bound::AtMost(_),
                ..
            }
        ));
    }
}
