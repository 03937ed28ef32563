//! How a parameter is declared once: the [`parameters!`](crate::parameters!) macro turns each
//! row of the registry into its schema entry ([`ParamSpec`]), a typed key (a unit struct
//! implementing [`Param`], so that a misspelt key fails to compile) and its typed default; a
//! choice parameter's values are a Rust enum implementing [`Choice`] (declared with
//! [`choice!`](crate::choice!), whose exhaustive match makes an unmapped variant a compile
//! error).

use super::{ParamKind, ParamSpec};

/// A parameter's Rust type: how it is kept in a [`super::ParamSet`] (one `f64` per parameter).
pub trait Stored: Copy {
    /// The value of a stored number that passed the parameter's validation.
    fn from_stored(x: f64) -> Self;
    /// The stored number of this value.
    fn to_stored(self) -> f64;
}

impl Stored for f64 {
    fn from_stored(x: f64) -> Self {
        x
    }
    fn to_stored(self) -> f64 {
        self
    }
}

impl Stored for bool {
    fn from_stored(x: f64) -> Self {
        x != 0.0
    }
    fn to_stored(self) -> f64 {
        if self { 1.0 } else { 0.0 }
    }
}

impl Stored for u32 {
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "an integer parameter is validated to lie in its declared u32 range"
    )]
    fn from_stored(x: f64) -> Self {
        x as u32
    }
    fn to_stored(self) -> f64 {
        f64::from(self)
    }
}

/// The values of a choice parameter: a fieldless enum and the name of each variant.
pub trait Choice: Copy + 'static {
    /// Every variant, in the order of [`Choice::NAMES`]; a stored choice is an index here.
    const ALL: &'static [Self];
    /// The API name of each variant.
    const NAMES: &'static [&'static str];

    /// The API name of this variant.
    fn name(self) -> &'static str;
}

impl<C: Choice> Stored for C {
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "a choice is validated to be an index of its names"
    )]
    fn from_stored(x: f64) -> Self {
        C::ALL[x as usize]
    }
    fn to_stored(self) -> f64 {
        let name = self.name();
        choice_index(C::NAMES, name)
    }
}

/// A typed key seen through its stored numbers, for checks over every parameter.
#[derive(Debug, Clone, Copy)]
pub struct TypedKey {
    /// [`Param::KEY`].
    pub key: &'static str,
    /// [`Param::INDEX`].
    pub index: usize,
    /// [`Param::DEFAULT`], stored.
    pub default: fn() -> f64,
    /// [`super::ParamSet::value`], stored.
    pub read: fn(&super::ParamSet) -> f64,
}

impl TypedKey {
    /// The view of `P`.
    #[must_use]
    pub const fn of<P: Param>() -> Self {
        Self {
            key: P::KEY,
            index: P::INDEX,
            default: || P::DEFAULT.to_stored(),
            read: |set| set.value_of::<P>().to_stored(),
        }
    }
}

/// A typed parameter key.
pub trait Param: Copy {
    /// The Rust type of its value.
    type Value: Stored;
    /// The dotted key of the API and the configuration file.
    const KEY: &'static str;
    /// Its index in [`super::REGISTRY`].
    const INDEX: usize;
    /// Its default.
    const DEFAULT: Self::Value;

    /// Its declaration.
    #[must_use]
    fn spec() -> &'static ParamSpec {
        &super::REGISTRY[Self::INDEX]
    }
}

/// True when two strings are equal (usable in constants).
#[must_use]
pub const fn same(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// The index of `key` in `registry` (a compile error in a constant when it is absent).
///
/// # Panics
/// When `key` is not declared.
#[must_use]
pub const fn index_of(registry: &[ParamSpec], key: &str) -> usize {
    let mut i = 0;
    while i < registry.len() {
        if same(registry[i].key, key) {
            return i;
        }
        i += 1;
    }
    panic!("parameter not declared")
}

/// The stored index of the choice named `name` among `names`.
///
/// # Panics
/// When no choice has that name.
#[must_use]
pub const fn choice_index(names: &[&str], name: &str) -> f64 {
    let mut i = 0;
    while i < names.len() {
        if same(names[i], name) {
            #[expect(clippy::cast_precision_loss, reason = "a handful of choices")]
            return i as f64;
        }
        i += 1;
    }
    panic!("no such choice")
}

/// The schema entry of a declared row (used by [`parameters!`](crate::parameters!)).
#[must_use]
pub const fn spec(
    key: &'static str,
    unit: &'static str,
    kind: ParamKind,
    default: f64,
    range: (f64, f64, f64),
    in_flight: bool,
    doc: &'static str,
) -> ParamSpec {
    ParamSpec {
        key,
        unit,
        kind,
        default,
        min: range.0,
        max: range.1,
        step: range.2,
        in_flight,
        doc: doc.trim_ascii(),
    }
}

/// Declares the values of a choice parameter on a fieldless enum: `choice!(Enum { Variant =
/// "name", … })`. Every variant must be named (the match is exhaustive).
#[macro_export]
macro_rules! choice {
    ($ty:ident { $( $variant:ident = $name:literal ),+ $(,)? }) => {
        impl $crate::params::Choice for $ty {
            const ALL: &'static [Self] = &[$($ty::$variant),+];
            const NAMES: &'static [&'static str] = &[$($name),+];
            fn name(self) -> &'static str {
                match self {
                    $( $ty::$variant => $name, )+
                }
            }
        }
    };
}

/// Declares every parameter. Rows are grouped by the key's first part:
///
/// ```text
/// group position {
///     /// Proportional gain K_p on x and y [PAPER]
///     kp_xy: real = 1.8e-2, "N/m" in [1e-5, 1.0] step 1e-3; flight;
///     /// Freeze ξ while saturated
///     anti_windup: flag = false; flight;
/// }
/// ```
///
/// Kinds: `real` (f64) and `integer` (u32), with unit, bounds and UI step; `flag` (bool);
/// `choice(Enum)` with the default's API name. `flight` or `ground`: whether it may change
/// while the vehicle flies.
#[macro_export]
macro_rules! parameters {
    (
        $(
            group $group:ident {
                $(
                    $(#[doc = $doc:literal])+
                    $name:ident : $kind:ident $(($choice:ty))? = $default:expr
                        $(, $unit:literal in [$min:expr, $max:expr] step $step:expr)? ;
                        $when:ident ;
                )*
            }
        )*
    ) => {
        /// Every parameter, in declaration order (the schema).
        pub const REGISTRY: &[$crate::params::ParamSpec] = &[
            $($(
                $crate::params::declare::spec(
                    concat!(stringify!($group), ".", stringify!($name)),
                    $crate::param_unit!($kind $($unit)?),
                    $crate::param_kind!($kind $(($choice))?),
                    $crate::param_stored!($kind $(($choice))?, $default),
                    $crate::param_range!($kind $(($choice))? $(, $min, $max, $step)?),
                    $crate::param_when!($when),
                    concat!($($doc),+),
                ),
            )*)*
        ];

        /// Every typed key, in declaration order.
        pub const TYPED_KEYS: &[$crate::params::declare::TypedKey] = &[
            $($( $crate::params::declare::TypedKey::of::<key::$group::$name>(), )*)*
        ];

        /// The typed keys: `key::position::kp_xy` names `position.kp_xy`.
        pub mod key {
            $(
                #[doc = concat!("The `", stringify!($group), ".*` parameters.")]
                pub mod $group {
                    #[allow(unused_imports, reason = "the choice enums, for the rows that use them")]
                    use super::super::*;
                    $(
                        $(#[doc = $doc])+
                        #[expect(non_camel_case_types, reason = "named as its key")]
                        #[derive(Debug, Clone, Copy)]
                        pub struct $name;

                        impl $crate::params::Param for $name {
                            type Value = $crate::param_type!($kind $(($choice))?);
                            const KEY: &'static str =
                                concat!(stringify!($group), ".", stringify!($name));
                            const INDEX: usize =
                                $crate::params::declare::index_of(super::super::REGISTRY, Self::KEY);
                            const DEFAULT: Self::Value =
                                $crate::param_default!($kind $(($choice))?, $default);
                        }
                    )*
                }
            )*
        }
    };
}

/// The Rust type of a parameter kind (used by [`parameters!`](crate::parameters!)).
#[doc(hidden)]
#[macro_export]
macro_rules! param_type {
    (real) => {
        f64
    };
    (integer) => {
        u32
    };
    (flag) => {
        bool
    };
    (choice($c:ty)) => {
        $c
    };
}

/// The schema kind (used by [`parameters!`](crate::parameters!)).
#[doc(hidden)]
#[macro_export]
macro_rules! param_kind {
    (real) => {
        $crate::params::ParamKind::Real
    };
    (integer) => {
        $crate::params::ParamKind::Integer
    };
    (flag) => {
        $crate::params::ParamKind::Bool
    };
    (choice($c:ty)) => {
        $crate::params::ParamKind::Choice(<$c as $crate::params::Choice>::NAMES)
    };
}

/// The schema unit (used by [`parameters!`](crate::parameters!)).
#[doc(hidden)]
#[macro_export]
macro_rules! param_unit {
    (real $unit:literal) => {
        $unit
    };
    (integer $unit:literal) => {
        $unit
    };
    (flag) => {
        "bool"
    };
    (choice) => {
        "choice"
    };
}

/// The stored default (used by [`parameters!`](crate::parameters!)).
#[doc(hidden)]
#[macro_export]
macro_rules! param_stored {
    (real, $d:expr) => {
        $d
    };
    (integer, $d:expr) => {
        $d as f64
    };
    (flag, $d:expr) => {
        if $d { 1.0 } else { 0.0 }
    };
    (choice($c:ty), $d:expr) => {
        $crate::params::declare::choice_index(<$c as $crate::params::Choice>::NAMES, $d)
    };
}

/// The typed default (used by [`parameters!`](crate::parameters!)).
#[doc(hidden)]
#[macro_export]
macro_rules! param_default {
    (real, $d:expr) => {
        $d
    };
    (integer, $d:expr) => {
        $d
    };
    (flag, $d:expr) => {
        $d
    };
    (choice($c:ty), $d:expr) => {{
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "an index"
        )]
        let i = $crate::params::declare::choice_index(<$c as $crate::params::Choice>::NAMES, $d)
            as usize;
        <$c as $crate::params::Choice>::ALL[i]
    }};
}

/// The bounds and step (used by [`parameters!`](crate::parameters!)).
#[doc(hidden)]
#[macro_export]
macro_rules! param_range {
    (real, $min:expr, $max:expr, $step:expr) => {
        ($min, $max, $step)
    };
    (integer, $min:expr, $max:expr, $step:expr) => {
        ($min as f64, $max as f64, $step as f64)
    };
    (flag) => {
        (0.0, 1.0, 1.0)
    };
    (choice($c:ty)) => {
        (
            0.0,
            (<$c as $crate::params::Choice>::NAMES.len() - 1) as f64,
            1.0,
        )
    };
}

/// Whether the parameter may change in flight (used by [`parameters!`](crate::parameters!)).
#[doc(hidden)]
#[macro_export]
macro_rules! param_when {
    (flight) => {
        true
    };
    (ground) => {
        false
    };
}
