//! Non-finite numbers in JSON. JSON has no NaN or infinity, so serde_json writes a non-finite
//! float as `null`; during a `non_finite` failsafe, telemetry and status carry such values.
//! Clients get `null` where the number is not finite, and the readers here take `null` back as
//! NaN (`#[serde(deserialize_with = "crate::nullable::deserialize")]` on the float fields).

use serde::de::Error as _;
use serde::{Deserialize, Deserializer};

/// A float field whose JSON may be `null` for a non-finite value.
pub trait NullableFloats: Sized {
    /// Reads the value, `null` as NaN.
    ///
    /// # Errors
    /// What serde refuses, or an array of the wrong length.
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error>;
}

impl NullableFloats for f32 {
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Ok(Option::<f32>::deserialize(d)?.unwrap_or(f32::NAN))
    }
}

impl NullableFloats for f64 {
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

fn array<T: Copy, const N: usize, E: serde::de::Error>(
    v: &[Option<T>],
    nan: T,
) -> Result<[T; N], E> {
    if v.len() != N {
        return Err(E::invalid_length(v.len(), &format!("{N} numbers").as_str()));
    }
    let mut out = [nan; N];
    for (o, x) in out.iter_mut().zip(v) {
        *o = x.unwrap_or(nan);
    }
    Ok(out)
}

impl<const N: usize> NullableFloats for [f32; N] {
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        array(&Vec::<Option<f32>>::deserialize(d)?, f32::NAN)
    }
}

impl<const N: usize> NullableFloats for [f64; N] {
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        array(&Vec::<Option<f64>>::deserialize(d)?, f64::NAN)
    }
}

impl<const N: usize> NullableFloats for Option<[f32; N]> {
    fn read<'de, D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Option::<Vec<Option<f32>>>::deserialize(d)?
            .map(|v| array(&v, f32::NAN))
            .transpose()
    }
}

/// `deserialize_with` for any [`NullableFloats`] field.
///
/// # Errors
/// As [`NullableFloats::read`].
pub fn deserialize<'de, D: Deserializer<'de>, T: NullableFloats>(d: D) -> Result<T, D::Error> {
    T::read(d).map_err(D::Error::custom)
}

/// The OpenAPI schema of a measured 3-vector `[x, y, z]`: `null` stands where a value is not finite (JSON has no NaN;
/// during a `non_finite` failsafe).
#[cfg(feature = "openapi")]
pub struct MeasuredVec3;

#[cfg(feature = "openapi")]
impl utoipa::PartialSchema for MeasuredVec3 {
    fn schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
        use utoipa::openapi::schema::{ArrayBuilder, ObjectBuilder, SchemaType, Type};
        ArrayBuilder::new()
            .items(
                ObjectBuilder::new().schema_type(SchemaType::from_iter([Type::Number, Type::Null])),
            )
            .min_items(Some(3))
            .max_items(Some(3))
            .description(Some(
                "A measured 3-vector [x, y, z]; null where the value is not finite (during a \
                 non_finite failsafe)",
            ))
            .into()
    }
}

#[cfg(feature = "openapi")]
impl utoipa::ToSchema for MeasuredVec3 {
    fn name() -> std::borrow::Cow<'static, str> {
        "MeasuredVec3".into()
    }
}
