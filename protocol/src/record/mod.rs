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

mod cell;
mod code;
pub mod ros2;

pub use cell::{BadCode, Cell};
pub use code::Code;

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
    pub const fn symbol(self) -> &'static str {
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
            Self::None | Self::Second | Self::Nanosecond | Self::Volt => (1.0, self.symbol()),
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

/// The primitive a record field's components are stored as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Element {
    /// An unsigned byte (codes).
    U8,
    /// A little-endian u16 (bit sets).
    U16,
    /// A little-endian u64.
    U64,
    /// A little-endian IEEE single.
    F32,
    /// A little-endian IEEE double.
    F64,
}

impl Element {
    /// Bytes of one component.
    #[must_use]
    pub const fn size(self) -> usize {
        match self {
            Self::U8 => 1,
            Self::U16 => 2,
            Self::F32 => 4,
            Self::U64 | Self::F64 => 8,
        }
    }

    /// The ROS 2 interface type of one component.
    #[must_use]
    pub const fn ros2(self) -> &'static str {
        match self {
            Self::U8 => "uint8",
            Self::U16 => "uint16",
            Self::U64 => "uint64",
            Self::F32 => "float32",
            Self::F64 => "float64",
        }
    }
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
    /// What each component is stored as.
    pub element: Element,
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
                assert!(
                    <$ty as $crate::record::Cell>::BYTES
                        == <$ty as $crate::record::Cell>::WIDTH
                            * <$ty as $crate::record::Cell>::ELEMENT.size(),
                    concat!("`", stringify!($field), "` is not its components back to back"),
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
                        element: <$ty as $crate::record::Cell>::ELEMENT,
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
