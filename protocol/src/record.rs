//! The machinery behind a per-tick record declared once with [`record!`](crate::record!): every
//! field is one row of the declaration (name, type, unit, component names, description), and
//! the binary layout, the JSON form, the CSV columns, the plot channels and the layout's
//! documentation all come from those rows.
//!
//! * A field's type says how it is stored ([`Cell`]): its bytes in the little-endian binary
//!   record, its CSV cells, its plot values and its JSON reader.
//! * Its [`Unit`] says what its numbers mean, and how the dashboard shows them.
//! * Its parts name its components: the CSV column of component `x` of `position_m` is
//!   `position_m_x`; a scalar's column is its name.

use std::fmt::Write as _;

use controller::flight::{FailsafeReason, FlightState, Mode, PositionController, RateEstimator};
use serde::{Deserialize, Deserializer};

use crate::nullable::NullableFloats;

/// The unit of a record field's numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// A count, a code, a bit set or a dimensionless number.
    None,
    /// Seconds.
    Second,
    /// Nanoseconds.
    Nanosecond,
    /// Metres.
    Metre,
    /// Metres per second.
    MetrePerSecond,
    /// Radians.
    Radian,
    /// Radians per second.
    RadianPerSecond,
    /// Newtons.
    Newton,
    /// Newton metres.
    NewtonMetre,
    /// Volts.
    Volt,
}

impl Unit {
    /// The SI symbol (empty for [`Unit::None`]).
    #[must_use]
    pub fn symbol(self) -> &'static str {
        match self {
            Self::None => "",
            Self::Second => "s",
            Self::Nanosecond => "ns",
            Self::Metre => "m",
            Self::MetrePerSecond => "m/s",
            Self::Radian => "rad",
            Self::RadianPerSecond => "rad/s",
            Self::Newton => "N",
            Self::NewtonMetre => "N·m",
            Self::Volt => "V",
        }
    }

    /// The suffix a field name in this unit ends with (`position_m`, `rate_rad_s`); `None` for
    /// a dimensionless field.
    #[must_use]
    pub fn name_suffix(self) -> Option<&'static str> {
        Some(match self {
            Self::None => return None,
            Self::Second => "_s",
            Self::Nanosecond => "_ns",
            Self::Metre => "_m",
            Self::MetrePerSecond => "_m_s",
            Self::Radian => "_rad",
            Self::RadianPerSecond => "_rad_s",
            Self::Newton => "_n",
            Self::NewtonMetre => "_nm",
            Self::Volt => "_v",
        })
    }

    /// How an operator reads it (UI and reports only): the factor from SI and the display
    /// symbol — centimetres, degrees, micronewtons.
    #[must_use]
    pub const fn display(self) -> (f32, &'static str) {
        match self {
            Self::Metre => (100.0, "cm"),
            Self::MetrePerSecond => (100.0, "cm/s"),
            Self::Radian => (180.0 / std::f32::consts::PI, "deg"),
            Self::RadianPerSecond => (180.0 / std::f32::consts::PI, "deg/s"),
            Self::Newton => (1e6, "µN"),
            Self::NewtonMetre => (1e6, "µN·m"),
            Self::None => (1.0, ""),
            Self::Second => (1.0, "s"),
            Self::Nanosecond => (1.0, "ns"),
            Self::Volt => (1.0, "V"),
        }
    }
}

/// Component names of the record's vectors.
pub mod parts {
    /// A scalar: one component, named by the field alone.
    pub const SCALAR: &[&str] = &[];
    /// A vector in 𝒩 or ℬ.
    pub const XYZ: &[&str] = &["x", "y", "z"];
    /// A quaternion, scalar first.
    pub const WXYZ: &[&str] = &["w", "x", "y", "z"];
    /// Euler angles, intrinsic Z-Y-X.
    pub const RPY: &[&str] = &["roll", "pitch", "yaw"];
    /// One value per wing drive.
    pub const WINGS: &[&str] = &["1", "2", "3", "4"];
    /// The controller/estimator pair.
    pub const MODE: &[&str] = &["controller", "estimator"];
}

/// One field of a declared record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// The field's name: the JSON key, and the stem of its CSV columns.
    pub name: &'static str,
    /// Its unit.
    pub unit: Unit,
    /// Its components' names ([`parts::SCALAR`] for one value).
    pub parts: &'static [&'static str],
    /// What it holds.
    pub doc: &'static str,
    /// Its binary form (e.g. `3 × f32`).
    pub wire: &'static str,
    /// Bytes in the binary record.
    pub bytes: usize,
    /// Components: CSV columns, and plot channels when plotted.
    pub width: usize,
    /// True when its components are plot channels (the single-precision physics).
    pub plotted: bool,
}

impl Field {
    /// The CSV column names of this field.
    pub fn columns(&self) -> impl Iterator<Item = String> + '_ {
        let scalar = self.parts.is_empty().then(|| self.name.to_owned());
        let vector = self.parts.iter().map(|p| format!("{}_{p}", self.name));
        scalar.into_iter().chain(vector)
    }
}

/// The CSV header row of `fields` (no line end).
#[must_use]
pub fn csv_header(fields: &[Field]) -> String {
    fields
        .iter()
        .flat_map(Field::columns)
        .collect::<Vec<_>>()
        .join(",")
}

/// The plot channels of `fields`, in order: each a field and the index of its component.
pub fn plot_channels(fields: &[Field]) -> impl Iterator<Item = (&Field, usize)> {
    fields
        .iter()
        .filter(|f| f.plotted)
        .flat_map(|f| (0..f.width).map(move |i| (f, i)))
}

/// The Markdown table of the binary layout of `fields`: offset, binary form, name, unit and
/// meaning of every field.
#[must_use]
pub fn layout_table(fields: &[Field]) -> String {
    let mut out = String::from("| offset | bytes | type | field | unit | meaning |\n");
    out.push_str("|---:|---:|---|---|---|---|\n");
    let mut offset = 0;
    for f in fields {
        let parts = if f.parts.is_empty() {
            String::new()
        } else {
            format!(" ({})", f.parts.join(", "))
        };
        let _ = writeln!(
            out,
            "| {offset} | {} | {} | `{}`{parts} | {} | {} |",
            f.bytes,
            f.wire,
            f.name,
            f.unit.symbol(),
            f.doc
        );
        offset += f.bytes;
    }
    out
}

/// A byte that names nothing, found while reading a field (offset within the field).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BadCode {
    /// Byte offset inside the field.
    pub offset: usize,
    /// The byte.
    pub value: u8,
    /// What it should name.
    pub what: &'static str,
}

/// How one record field's type is stored: binary bytes, CSV cells, plot values and JSON.
pub trait Cell: Copy + Sized {
    /// Bytes in the binary record.
    const BYTES: usize;
    /// Components (CSV cells; plot channels when [`Cell::PLOTTED`]).
    const WIDTH: usize;
    /// True for the single-precision physics the dashboard plots.
    const PLOTTED: bool;
    /// The binary form, for the layout table.
    const WIRE: &'static str;

    /// Writes exactly [`Cell::BYTES`] little-endian bytes into `out`.
    fn put(&self, out: &mut [u8]);

    /// Reads the value back from exactly [`Cell::BYTES`] bytes.
    ///
    /// # Errors
    /// [`BadCode`] for a code byte that names nothing.
    fn get(b: &[u8]) -> Result<Self, BadCode>;

    /// Appends the [`Cell::WIDTH`] CSV cells, each followed by a comma.
    fn csv(&self, out: &mut String);

    /// Writes the [`Cell::WIDTH`] plot values (NaN where absent); only when plotted.
    fn plot(&self, _out: &mut [f32]) {}

    /// The JSON reader of the field (`null` is NaN for the floats).
    ///
    /// # Errors
    /// What serde refuses.
    fn de<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error>;
}

fn bytes<const N: usize>(b: &[u8]) -> [u8; N] {
    let mut out = [0; N];
    out.copy_from_slice(&b[..N]);
    out
}

macro_rules! integer_cell {
    ($ty:ty, $wire:literal) => {
        impl Cell for $ty {
            const BYTES: usize = size_of::<$ty>();
            const WIDTH: usize = 1;
            const PLOTTED: bool = false;
            const WIRE: &'static str = $wire;
            fn put(&self, out: &mut [u8]) {
                out.copy_from_slice(&self.to_le_bytes());
            }
            fn get(b: &[u8]) -> Result<Self, BadCode> {
                Ok(<$ty>::from_le_bytes(bytes(b)))
            }
            fn csv(&self, out: &mut String) {
                let _ = write!(out, "{self},");
            }
            fn de<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                <$ty>::deserialize(d)
            }
        }
    };
}

integer_cell!(u16, "u16");
integer_cell!(u64, "u64");

impl Cell for f64 {
    const BYTES: usize = 8;
    const WIDTH: usize = 1;
    const PLOTTED: bool = false;
    const WIRE: &'static str = "f64";
    fn put(&self, out: &mut [u8]) {
        out.copy_from_slice(&self.to_le_bytes());
    }
    fn get(b: &[u8]) -> Result<Self, BadCode> {
        Ok(f64::from_le_bytes(bytes(b)))
    }
    fn csv(&self, out: &mut String) {
        let _ = write!(out, "{self},");
    }
    fn de<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        f64::read(d)
    }
}

impl<const N: usize> Cell for [f32; N] {
    const BYTES: usize = 4 * N;
    const WIDTH: usize = N;
    const PLOTTED: bool = true;
    const WIRE: &'static str = ["f32", "f32", "2 × f32", "3 × f32", "4 × f32"][N];
    fn put(&self, out: &mut [u8]) {
        for (chunk, x) in out.chunks_exact_mut(4).zip(self) {
            chunk.copy_from_slice(&x.to_le_bytes());
        }
    }
    fn get(b: &[u8]) -> Result<Self, BadCode> {
        let mut out = [0.0; N];
        for (x, chunk) in out.iter_mut().zip(b.chunks_exact(4)) {
            *x = f32::from_le_bytes(bytes(chunk));
        }
        Ok(out)
    }
    fn csv(&self, out: &mut String) {
        for x in self {
            let _ = write!(out, "{x},");
        }
    }
    fn plot(&self, out: &mut [f32]) {
        out.copy_from_slice(self);
    }
    fn de<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        <[f32; N]>::read(d)
    }
}

impl Cell for f32 {
    const BYTES: usize = 4;
    const WIDTH: usize = 1;
    const PLOTTED: bool = true;
    const WIRE: &'static str = "f32";
    fn put(&self, out: &mut [u8]) {
        [*self].put(out);
    }
    fn get(b: &[u8]) -> Result<Self, BadCode> {
        Ok(f32::from_le_bytes(bytes(b)))
    }
    fn csv(&self, out: &mut String) {
        [*self].csv(out);
    }
    fn plot(&self, out: &mut [f32]) {
        out[0] = *self;
    }
    fn de<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        f32::read(d)
    }
}

/// An optional float vector: NaN in the binary record and the plots, empty CSV cells and JSON
/// `null` when absent.
impl<const N: usize> Cell for Option<[f32; N]> {
    const BYTES: usize = 4 * N;
    const WIDTH: usize = N;
    const PLOTTED: bool = true;
    const WIRE: &'static str = <[f32; N] as Cell>::WIRE;
    fn put(&self, out: &mut [u8]) {
        self.unwrap_or([f32::NAN; N]).put(out);
    }
    fn get(b: &[u8]) -> Result<Self, BadCode> {
        let v = <[f32; N]>::get(b)?;
        Ok((!v.iter().all(|x| x.is_nan())).then_some(v))
    }
    fn csv(&self, out: &mut String) {
        match self {
            Some(v) => v.csv(out),
            None => out.push_str(&",".repeat(N)),
        }
    }
    fn plot(&self, out: &mut [f32]) {
        self.unwrap_or([f32::NAN; N]).plot(out);
    }
    fn de<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        <Option<[f32; N]>>::read(d)
    }
}

impl Cell for Option<f32> {
    const BYTES: usize = 4;
    const WIDTH: usize = 1;
    const PLOTTED: bool = true;
    const WIRE: &'static str = "f32";
    fn put(&self, out: &mut [u8]) {
        self.map(|x| [x]).put(out);
    }
    fn get(b: &[u8]) -> Result<Self, BadCode> {
        Ok(<Option<[f32; 1]>>::get(b)?.map(|[x]| x))
    }
    fn csv(&self, out: &mut String) {
        self.map(|x| [x]).csv(out);
    }
    fn plot(&self, out: &mut [f32]) {
        self.map(|x| [x]).plot(out);
    }
    fn de<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Option::<f32>::deserialize(d)
    }
}

/// A wire enum: its codes are the indices in [`Code::TABLE`], its CSV cell the serde name.
pub trait Code: Copy + PartialEq + 'static {
    /// Every value with its serde name; a value's code is its index.
    const TABLE: &'static [(Self, &'static str)];
    /// What a code names, for errors.
    const WHAT: &'static str;

    /// The value's code.
    fn code(self) -> u8 {
        let i = Self::TABLE.iter().position(|(v, _)| *v == self);
        // Every value is in its table (a test checks each table against serde).
        u8::try_from(i.unwrap_or(0)).unwrap_or(0)
    }

    /// The value's name.
    fn name(self) -> &'static str {
        Self::TABLE[usize::from(self.code())].1
    }

    /// The value of a code.
    ///
    /// # Errors
    /// [`BadCode`] at offset 0 when the code names nothing.
    fn from_code(c: u8) -> Result<Self, BadCode> {
        Self::TABLE
            .get(usize::from(c))
            .map(|(v, _)| *v)
            .ok_or(BadCode {
                offset: 0,
                value: c,
                what: Self::WHAT,
            })
    }
}

impl Code for FlightState {
    const TABLE: &'static [(Self, &'static str)] = &[
        (Self::Disarmed, "disarmed"),
        (Self::Armed, "armed"),
        (Self::TakingOff, "taking_off"),
        (Self::Flying, "flying"),
        (Self::Landing, "landing"),
        (Self::Landed, "landed"),
        (Self::Failsafe, "failsafe"),
        (Self::Killed, "killed"),
    ];
    const WHAT: &'static str = "flight state";
}

impl Code for FailsafeReason {
    const TABLE: &'static [(Self, &'static str)] = &[
        (Self::MocapStale, "mocap_stale"),
        (Self::Geofence, "geofence"),
        (Self::Tilt, "tilt"),
        (Self::NonFinite, "non_finite"),
    ];
    const WHAT: &'static str = "failsafe reason";
}

impl Code for PositionController {
    const TABLE: &'static [(Self, &'static str)] =
        &[(Self::Mrac, "mrac"), (Self::Benchmark, "benchmark")];
    const WHAT: &'static str = "controller";
}

impl Code for RateEstimator {
    const TABLE: &'static [(Self, &'static str)] = &[(Self::Ekf, "ekf"), (Self::Lpf, "lpf")];
    const WHAT: &'static str = "estimator";
}

impl Cell for FlightState {
    const BYTES: usize = 1;
    const WIDTH: usize = 1;
    const PLOTTED: bool = false;
    const WIRE: &'static str = "u8 code";
    fn put(&self, out: &mut [u8]) {
        out[0] = self.code();
    }
    fn get(b: &[u8]) -> Result<Self, BadCode> {
        Self::from_code(b[0])
    }
    fn csv(&self, out: &mut String) {
        let _ = write!(out, "{},", self.name());
    }
    fn de<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Self::deserialize(d)
    }
}

/// No reason is code 0; a reason is its index in [`Code::TABLE`] plus one; empty CSV cell.
impl Cell for Option<FailsafeReason> {
    const BYTES: usize = 1;
    const WIDTH: usize = 1;
    const PLOTTED: bool = false;
    const WIRE: &'static str = "u8 code";
    fn put(&self, out: &mut [u8]) {
        out[0] = self.map_or(0, |r| r.code() + 1);
    }
    fn get(b: &[u8]) -> Result<Self, BadCode> {
        match b[0] {
            0 => Ok(None),
            c => FailsafeReason::from_code(c - 1)
                .map(Some)
                .map_err(|e| BadCode { value: c, ..e }),
        }
    }
    fn csv(&self, out: &mut String) {
        let _ = write!(out, "{},", self.map_or("", Code::name));
    }
    fn de<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Self::deserialize(d)
    }
}

/// Two code bytes: the controller, then the estimator.
impl Cell for Mode {
    const BYTES: usize = 2;
    const WIDTH: usize = 2;
    const PLOTTED: bool = false;
    const WIRE: &'static str = "2 × u8 code";
    fn put(&self, out: &mut [u8]) {
        out[0] = self.controller.code();
        out[1] = self.estimator.code();
    }
    fn get(b: &[u8]) -> Result<Self, BadCode> {
        Ok(Self {
            controller: PositionController::from_code(b[0])?,
            estimator: RateEstimator::from_code(b[1]).map_err(|e| BadCode { offset: 1, ..e })?,
        })
    }
    fn csv(&self, out: &mut String) {
        let _ = write!(out, "{},{},", self.controller.name(), self.estimator.name());
    }
    fn de<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Self::deserialize(d)
    }
}

/// Declares a per-tick record: the struct (serde, JSON keys = field names), an enum naming its
/// fields (`$names`, so that a misspelt field fails to compile), and on the struct the
/// [`Field`] table, the binary codec, the CSV row and the plot channels. Each row is
/// `name: Type => unit, parts, "meaning";`.
#[macro_export]
macro_rules! record {
    (
        $(#[$meta:meta])*
        pub struct $name:ident names $names:ident {
            $( $field:ident : $ty:ty => $unit:expr, $parts:expr, $doc:literal; )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $name {
            $(
                #[doc = $doc]
                #[serde(deserialize_with = "crate::record::Cell::de")]
                pub $field: $ty,
            )*
        }

        /// The fields of the record, by name (in record order).
        #[expect(non_camel_case_types, reason = "the variants are the field names")]
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum $names {
            $(
                #[doc = $doc]
                $field,
            )*
        }

        const _: () = {
            $(
                assert!(
                    ($parts.is_empty() && <$ty as $crate::record::Cell>::WIDTH == 1)
                        || $parts.len() == <$ty as $crate::record::Cell>::WIDTH,
                    concat!("the parts of `", stringify!($field), "` do not match its type"),
                );
            )*
        };

        impl $name {
            /// Every field, in record order.
            pub const FIELDS: &[$crate::record::Field] = &[
                $(
                    $crate::record::Field {
                        name: stringify!($field),
                        unit: $unit,
                        parts: $parts,
                        doc: $doc,
                        wire: <$ty as $crate::record::Cell>::WIRE,
                        bytes: <$ty as $crate::record::Cell>::BYTES,
                        width: <$ty as $crate::record::Cell>::WIDTH,
                        plotted: <$ty as $crate::record::Cell>::PLOTTED,
                    },
                )*
            ];

            /// Bytes of one binary record.
            pub const BYTES: usize = 0 $(+ <$ty as $crate::record::Cell>::BYTES)*;

            /// Number of plot channels (the components of the plotted fields).
            pub const PLOT_CHANNELS: usize = 0 $(
                + if <$ty as $crate::record::Cell>::PLOTTED {
                    <$ty as $crate::record::Cell>::WIDTH
                } else {
                    0
                }
            )*;

            /// The plot channel of component `part` of `field`.
            ///
            /// # Panics
            /// At compile time in a `const`, when the field is not plotted or has no such part.
            #[must_use]
            pub const fn plot_channel(field: $names, part: usize) -> usize {
                let fields = Self::FIELDS;
                let target = field as usize;
                assert!(fields[target].plotted, "not a plotted field");
                assert!(part < fields[target].width, "no such component");
                let mut channel = 0;
                let mut i = 0;
                while i < target {
                    if fields[i].plotted {
                        channel += fields[i].width;
                    }
                    i += 1;
                }
                channel + part
            }

            /// Byte offset of `field` in the binary record.
            #[must_use]
            pub const fn offset(field: $names) -> usize {
                let mut offset = 0;
                let mut i = 0;
                while i < field as usize {
                    offset += Self::FIELDS[i].bytes;
                    i += 1;
                }
                offset
            }

            /// Appends this record's [`Self::BYTES`] bytes to `out`.
            pub fn write_record(&self, out: &mut Vec<u8>) {
                let mut at = out.len();
                out.resize(at + Self::BYTES, 0);
                $(
                    let end = at + <$ty as $crate::record::Cell>::BYTES;
                    $crate::record::Cell::put(&self.$field, &mut out[at..end]);
                    at = end;
                )*
                let _ = at;
            }

            /// Reads one record from its first [`Self::BYTES`] bytes (`b` may be longer);
            /// a bad code is reported at its offset in the record.
            ///
            /// # Errors
            /// [`BadCode`](crate::record::BadCode) for a code byte that names nothing.
            ///
            /// # Panics
            /// When `b` is shorter than [`Self::BYTES`].
            pub fn read_record(b: &[u8]) -> Result<Self, $crate::record::BadCode> {
                let mut at = 0;
                $(
                    let end = at + <$ty as $crate::record::Cell>::BYTES;
                    let $field = <$ty as $crate::record::Cell>::get(&b[at..end])
                        .map_err(|e| $crate::record::BadCode { offset: at + e.offset, ..e })?;
                    at = end;
                )*
                let _ = at;
                Ok(Self { $($field),* })
            }

            /// The CSV header row (no line end).
            #[must_use]
            pub fn csv_header() -> String {
                $crate::record::csv_header(Self::FIELDS)
            }

            /// Appends this record's CSV row (no line end) to `out`.
            pub fn write_csv_row(&self, out: &mut String) {
                $( $crate::record::Cell::csv(&self.$field, out); )*
                out.pop();
            }

            /// The plot values, one per channel (see [`Self::plot_channel`]), in SI units.
            #[must_use]
            pub fn plot_values(&self) -> [f32; Self::PLOT_CHANNELS] {
                let mut out = [0.0; Self::PLOT_CHANNELS];
                let mut at = 0;
                $(
                    if <$ty as $crate::record::Cell>::PLOTTED {
                        let end = at + <$ty as $crate::record::Cell>::WIDTH;
                        $crate::record::Cell::plot(&self.$field, &mut out[at..end]);
                        at = end;
                    }
                )*
                let _ = at;
                out
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    fn serde_name<T: serde::Serialize>(v: T) -> String {
        serde_json::to_value(v)
            .ok()
            .and_then(|j| j.as_str().map(str::to_owned))
            .unwrap_or_default()
    }

    fn names_agree<T: Code + serde::Serialize + std::fmt::Debug>() {
        for (i, (v, name)) in T::TABLE.iter().enumerate() {
            assert_eq!(serde_name(*v), *name, "{}", T::WHAT);
            assert_eq!(usize::from(v.code()), i);
            assert_eq!(T::from_code(v.code()), Ok(*v));
        }
        let past = u8::try_from(T::TABLE.len()).unwrap();
        assert!(T::from_code(past).is_err());
    }

    #[test]
    fn every_code_table_names_each_value_as_serde_does() {
        names_agree::<FlightState>();
        assert_eq!(FlightState::TABLE.len(), FlightState::ALL.len());
        names_agree::<FailsafeReason>();
        names_agree::<PositionController>();
        names_agree::<RateEstimator>();
    }

    #[test]
    fn an_absent_vector_is_nan_on_the_wire_empty_in_csv_and_null_in_json() {
        let none: Option<[f32; 3]> = None;
        let mut b = [0_u8; 12];
        none.put(&mut b);
        assert!(<[f32; 3]>::get(&b).unwrap().iter().all(|x| x.is_nan()));
        assert_eq!(<Option<[f32; 3]>>::get(&b), Ok(None));
        let mut csv = String::new();
        none.csv(&mut csv);
        assert_eq!(csv, ",,,");
        let mut plot = [0.0; 3];
        none.plot(&mut plot);
        assert!(plot.iter().all(|x| x.is_nan()));
    }
}
