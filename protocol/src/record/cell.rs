//! How each type of record field is stored ([`Cell`]): its little-endian bytes, its CSV cells,
//! its plot values and its JSON reader.

use std::fmt::Write as _;

use controller::flight::{FailsafeReason, FlightState, Mode, PositionController, RateEstimator};
use serde::{Deserialize, Deserializer};

use super::{Code, Element};
use crate::nullable::NullableFloats;

/// A byte that names nothing, found while reading a field (offset within the field).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("byte {offset} is {value}, which names no {what}")]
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
    /// The primitive each of its [`Cell::WIDTH`] components is stored as (the binary record
    /// holds them back to back).
    const ELEMENT: Element;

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
    ($ty:ty, $wire:literal, $element:expr) => {
        impl Cell for $ty {
            const BYTES: usize = size_of::<$ty>();
            const WIDTH: usize = 1;
            const PLOTTED: bool = false;
            const WIRE: &'static str = $wire;
            const ELEMENT: Element = $element;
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

integer_cell!(u16, "u16", Element::U16);
integer_cell!(u64, "u64", Element::U64);

impl Cell for f64 {
    const BYTES: usize = 8;
    const WIDTH: usize = 1;
    const PLOTTED: bool = false;
    const WIRE: &'static str = "f64";
    const ELEMENT: Element = Element::F64;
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
    const ELEMENT: Element = Element::F32;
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
    const ELEMENT: Element = Element::F32;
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
    const ELEMENT: Element = Element::F32;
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
    const ELEMENT: Element = Element::F32;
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

impl Cell for FlightState {
    const BYTES: usize = 1;
    const WIDTH: usize = 1;
    const PLOTTED: bool = false;
    const WIRE: &'static str = "u8 code";
    const ELEMENT: Element = Element::U8;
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
    const ELEMENT: Element = Element::U8;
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
    const ELEMENT: Element = Element::U8;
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

#[cfg(test)]
mod tests {
    use super::*;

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
