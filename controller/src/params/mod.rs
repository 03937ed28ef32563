//! The parameter registry and its validation (DESIGN §4).
//!
//! Every tunable number is declared once in [`registry`] with key, unit, default, bounds, step,
//! whether it may change in flight and a one-line doc; the schema ([`REGISTRY`]), the typed keys
//! ([`key`], read with [`ParamSet::value`]) and the choice enums come from that one row
//! ([`declare`]). A [`ParamSet`] holds one
//! value per parameter; [`ParamSet::with_changes`] applies a batch of changes atomically — all
//! valid or nothing changes — and reports every bad entry with its key, value and bound. Values
//! outside the bounds are rejected, never clamped. The typed configuration of the flight step is
//! then built from a set by [`crate::flight::FlightConfig::from_params`], which adds the
//! cross-parameter checks (gain certification).

pub mod declare;
pub mod registry;

use serde::{Deserialize, Serialize};

pub use declare::{Choice, Param, Stored};
pub use registry::{ModificationKind, REGISTRY, TYPED_KEYS, key};

/// The type of a parameter's value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case", tag = "type", content = "choices")]
pub enum ParamKind {
    /// A real number.
    Real,
    /// An integer (stored exactly in an `f64`).
    Integer,
    /// A boolean.
    Bool,
    /// One of a fixed list of names.
    Choice(&'static [&'static str]),
}

/// The declaration of one parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ParamSpec {
    /// Dotted key, e.g. `position.kp_xy`.
    pub key: &'static str,
    /// SI unit (or `1` for dimensionless, `bool`, `choice`).
    pub unit: &'static str,
    /// Value type.
    pub kind: ParamKind,
    /// Default value (booleans 0/1, choices the index).
    pub default: f64,
    /// Smallest allowed value (inclusive).
    pub min: f64,
    /// Largest allowed value (inclusive).
    pub max: f64,
    /// Suggested UI step.
    pub step: f64,
    /// Whether the value may change while the vehicle flies.
    pub in_flight: bool,
    /// One-line description with the source of the default.
    pub doc: &'static str,
}

/// A parameter value as it crosses the API: a number, a boolean or a choice name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum ParamValue {
    /// Real or integer parameters.
    Number(f64),
    /// Boolean parameters.
    Bool(bool),
    /// Choice parameters.
    Text(String),
}

impl std::fmt::Display for ParamValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Number(x) => write!(f, "{x}"),
            Self::Bool(b) => write!(f, "{b}"),
            Self::Text(s) => write!(f, "{s:?}"),
        }
    }
}

/// Why one parameter change was refused (the `details` entry of a 422 answer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[error("{key} = {value}: {reason}")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ParamError {
    /// The key as given.
    pub key: String,
    /// The value as given, rendered.
    pub value: String,
    /// What was wrong.
    pub reason: String,
    /// Lower bound, when a bound applies.
    pub min: Option<f64>,
    /// Upper bound, when a bound applies.
    pub max: Option<f64>,
}

impl ParamError {
    /// An error that is not about a bound.
    #[must_use]
    pub fn new(key: &str, value: impl std::fmt::Display, reason: impl Into<String>) -> Self {
        Self {
            key: key.to_owned(),
            value: value.to_string(),
            reason: reason.into(),
            min: None,
            max: None,
        }
    }
}

/// One value per registry entry, in registry order.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSet {
    values: Vec<f64>,
}

impl Default for ParamSet {
    fn default() -> Self {
        Self::defaults()
    }
}

/// Finds a parameter's declaration.
#[must_use]
pub fn spec(key: &str) -> Option<(usize, &'static ParamSpec)> {
    REGISTRY.iter().enumerate().find(|(_, s)| s.key == key)
}

impl ParamSpec {
    /// Checks a value against this declaration and returns its stored form.
    ///
    /// # Errors
    /// Wrong type, non-finite, not an integer, unknown choice, or out of `[min, max]`.
    pub fn encode(&self, value: &ParamValue) -> Result<f64, ParamError> {
        let bound_error = |x: f64| ParamError {
            key: self.key.to_owned(),
            value: value.to_string(),
            reason: format!("{x} is outside [{}, {}] {}", self.min, self.max, self.unit),
            min: Some(self.min),
            max: Some(self.max),
        };
        match (self.kind, value) {
            (ParamKind::Real | ParamKind::Integer, ParamValue::Number(x)) => {
                if !x.is_finite() {
                    return Err(ParamError::new(self.key, value, "must be a finite number"));
                }
                if self.kind == ParamKind::Integer && x.fract() != 0.0 {
                    return Err(ParamError::new(self.key, value, "must be an integer"));
                }
                if *x < self.min || *x > self.max {
                    return Err(bound_error(*x));
                }
                Ok(*x)
            }
            (ParamKind::Bool, ParamValue::Bool(b)) => Ok(if *b { 1.0 } else { 0.0 }),
            (ParamKind::Choice(names), ParamValue::Text(t)) => names
                .iter()
                .position(|n| n == t)
                .map(|i| i as f64)
                .ok_or_else(|| {
                    ParamError::new(
                        self.key,
                        value,
                        format!("must be one of {}", names.join(", ")),
                    )
                }),
            (kind, _) => Err(ParamError::new(
                self.key,
                value,
                format!("wrong type: expected {}", kind_name(kind)),
            )),
        }
    }

    /// The API form of a stored value.
    #[must_use]
    pub fn decode(&self, stored: f64) -> ParamValue {
        match self.kind {
            ParamKind::Real | ParamKind::Integer => ParamValue::Number(stored),
            ParamKind::Bool => ParamValue::Bool(stored != 0.0),
            ParamKind::Choice(names) => {
                #[expect(
                    clippy::cast_possible_truncation,
                    clippy::cast_sign_loss,
                    reason = "validated index"
                )]
                let i = stored as usize;
                ParamValue::Text(names.get(i).copied().unwrap_or_default().to_owned())
            }
        }
    }
}

fn kind_name(kind: ParamKind) -> &'static str {
    match kind {
        ParamKind::Real => "a number",
        ParamKind::Integer => "an integer",
        ParamKind::Bool => "a boolean",
        ParamKind::Choice(_) => "a string naming one of the choices",
    }
}

/// One applied change, for the audit trail and events.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ParamChange {
    /// The key.
    pub key: String,
    /// Value before.
    pub old: ParamValue,
    /// Value after.
    pub new: ParamValue,
}

impl ParamSet {
    /// Every parameter at its default.
    #[must_use]
    pub fn defaults() -> Self {
        Self {
            values: REGISTRY.iter().map(|s| s.default).collect(),
        }
    }

    /// The API value of `key`.
    #[must_use]
    pub fn get(&self, key: &str) -> Option<ParamValue> {
        spec(key).map(|(i, s)| s.decode(self.values[i]))
    }

    /// Every parameter as (key, value), in registry order.
    pub fn iter(&self) -> impl Iterator<Item = (&'static str, ParamValue)> + '_ {
        REGISTRY
            .iter()
            .zip(&self.values)
            .map(|(s, v)| (s.key, s.decode(*v)))
    }

    /// The value of a parameter, by its typed key ([`key`]).
    ///
    /// ```
    /// use controller::params::{ParamSet, key};
    /// let kp: f64 = ParamSet::defaults().value(key::position::kp_xy);
    /// assert!((kp - 1.8e-2).abs() < 1e-15);
    /// ```
    ///
    /// A misspelt key does not compile:
    ///
    /// ```compile_fail
    /// use controller::params::{ParamSet, key};
    /// let kp: f64 = ParamSet::defaults().value(key::position::kp_yx);
    /// ```
    #[must_use]
    pub fn value<P: Param>(&self, _key: P) -> P::Value {
        self.value_of::<P>()
    }

    /// The value of the parameter `P`.
    #[must_use]
    pub fn value_of<P: Param>(&self) -> P::Value {
        P::Value::from_stored(self.values[P::INDEX])
    }

    /// The set with `changes` applied, or every problem found; `self` is never modified.
    /// `in_flight` refuses parameters that may not change while flying.
    ///
    /// # Errors
    /// Unknown keys, wrong types, non-finite or out-of-range values, in-flight edits of
    /// ground-only parameters, and keys given twice — all of them, not just the first.
    pub fn with_changes(
        &self,
        changes: &[(String, ParamValue)],
        in_flight: bool,
    ) -> Result<(Self, Vec<ParamChange>), Vec<ParamError>> {
        let mut next = self.clone();
        let mut errors = Vec::new();
        let mut applied = Vec::new();
        let mut seen = std::collections::BTreeSet::new();
        for (key, value) in changes {
            if !seen.insert(key.as_str()) {
                errors.push(ParamError::new(key, value, "given more than once"));
                continue;
            }
            let Some((i, s)) = spec(key) else {
                errors.push(ParamError::new(key, value, "unknown parameter"));
                continue;
            };
            if in_flight && !s.in_flight {
                errors.push(ParamError::new(key, value, "cannot be changed in flight"));
                continue;
            }
            match s.encode(value) {
                Ok(v) => {
                    if v.to_bits() != next.values[i].to_bits() {
                        applied.push(ParamChange {
                            key: key.clone(),
                            old: s.decode(next.values[i]),
                            new: s.decode(v),
                        });
                    }
                    next.values[i] = v;
                }
                Err(e) => errors.push(e),
            }
        }
        if errors.is_empty() {
            Ok((next, applied))
        } else {
            Err(errors)
        }
    }

    /// Convenience for a single change.
    ///
    /// # Errors
    /// As [`ParamSet::with_changes`].
    pub fn with(&self, key: &str, value: ParamValue) -> Result<Self, Vec<ParamError>> {
        self.with_changes(&[(key.to_owned(), value)], false)
            .map(|(s, _)| s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_default_is_valid_and_keys_are_unique() {
        let mut keys = std::collections::BTreeSet::new();
        for s in REGISTRY {
            assert!(keys.insert(s.key), "duplicate key {}", s.key);
            assert!(
                s.min <= s.default && s.default <= s.max,
                "{} default out of bounds",
                s.key
            );
            assert!(
                !s.doc.is_empty() && !s.unit.is_empty(),
                "{} lacks doc or unit",
                s.key
            );
            assert!(s.encode(&s.decode(s.default)).is_ok(), "{}", s.key);
        }
    }

    #[test]
    fn every_declared_parameter_is_in_the_schema_and_its_typed_key_agrees() {
        assert_eq!(
            TYPED_KEYS.len(),
            REGISTRY.len(),
            "one typed key per schema entry"
        );
        let defaults = ParamSet::defaults();
        for (i, typed) in TYPED_KEYS.iter().enumerate() {
            let (index, s) = spec(typed.key).expect("in the schema");
            assert_eq!((typed.index, index), (i, i), "{}", typed.key);
            assert!(
                s.min <= s.max && s.step > 0.0,
                "{} has bounds and a step",
                s.key
            );
            assert_eq!(
                (typed.default)().to_bits(),
                s.default.to_bits(),
                "{}: the typed default is the schema's",
                s.key
            );
            assert_eq!((typed.read)(&defaults).to_bits(), s.default.to_bits());
            // The largest value the schema admits reads back through the typed key.
            let top = s.decode(s.max);
            let set = defaults
                .with(s.key, top.clone())
                .unwrap_or_else(|e| panic!("{} = {top}: {e:?}", s.key));
            assert_eq!((typed.read)(&set).to_bits(), s.max.to_bits(), "{}", s.key);
            assert_eq!(set.get(s.key), Some(top));
        }
    }

    #[test]
    fn every_choice_of_every_choice_parameter_can_be_selected() {
        let names = |key: &str| match spec(key).unwrap().1.kind {
            ParamKind::Choice(names) => names,
            _ => panic!("{key} is not a choice"),
        };
        assert_eq!(
            names(key::lpf::discretisation::KEY),
            ["backward_euler", "tustin", "zoh", "ramp_invariant"]
        );
        let set = ParamSet::defaults()
            .with(
                "lpf.discretisation",
                ParamValue::Text("ramp_invariant".into()),
            )
            .unwrap();
        assert_eq!(
            set.value(key::lpf::discretisation),
            crate::estimate::Discretisation::RampInvariant
        );
    }

    #[test]
    fn library_defaults_are_the_registry_defaults() {
        use crate::estimate::{DEFAULT_REINIT_AFTER_REJECTIONS, DerivativeParams};
        assert_eq!(DEFAULT_REINIT_AFTER_REJECTIONS, 5);
        assert_eq!(
            DerivativeParams::attitude_default().lambda_rad_s.to_bits(),
            spec("lpf.attitude_lambda_rad_s")
                .unwrap()
                .1
                .default
                .to_bits()
        );
    }

    #[test]
    fn out_of_range_value_is_rejected_with_key_value_and_bound() {
        let set = ParamSet::defaults();
        let err = set
            .with("position.kp_xy", ParamValue::Number(5.0))
            .unwrap_err();
        assert_eq!(err[0].key, "position.kp_xy");
        assert_eq!(err[0].value, "5");
        assert_eq!(err[0].max, Some(spec("position.kp_xy").unwrap().1.max));
    }

    #[test]
    fn batch_with_one_bad_entry_changes_nothing_and_reports_all_errors() {
        let set = ParamSet::defaults();
        let changes = vec![
            ("position.kp_xy".to_owned(), ParamValue::Number(0.02)),
            ("position.kd_z".to_owned(), ParamValue::Number(f64::NAN)),
            ("no.such.key".to_owned(), ParamValue::Number(1.0)),
            (
                "mrac.modification".to_owned(),
                ParamValue::Text("bogus".into()),
            ),
            ("mrac.gamma".to_owned(), ParamValue::Bool(true)),
        ];
        let errors = set.with_changes(&changes, false).unwrap_err();
        assert_eq!(errors.len(), 4);
        assert_eq!(set, ParamSet::defaults());
    }

    #[test]
    fn ground_only_parameter_is_refused_in_flight() {
        let set = ParamSet::defaults();
        let err = set
            .with_changes(
                &[("mrac.rbf_count".to_owned(), ParamValue::Number(20.0))],
                true,
            )
            .unwrap_err();
        assert!(err[0].reason.contains("in flight"));
        assert!(
            set.with_changes(
                &[("mrac.rbf_count".to_owned(), ParamValue::Number(20.0))],
                false
            )
            .is_ok()
        );
    }

    #[test]
    fn fractional_integer_is_rejected() {
        let err = ParamSet::defaults()
            .with("mrac.rbf_count", ParamValue::Number(10.5))
            .unwrap_err();
        assert!(err[0].reason.contains("integer"));
    }

    #[test]
    fn applied_changes_report_old_and_new_values() {
        let (_, changes) = ParamSet::defaults()
            .with_changes(&[("mrac.gamma".to_owned(), ParamValue::Number(1e-3))], true)
            .unwrap();
        assert_eq!(changes[0].old, ParamValue::Number(5e-4));
        assert_eq!(changes[0].new, ParamValue::Number(1e-3));
    }
}
