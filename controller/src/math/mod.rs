//! Numerical building blocks: quaternion maps (SPEC §0, §2, §4), the continuous Lyapunov and
//! algebraic Riccati solvers used to certify and design the position law (SPEC §3.4, paper eq. 12),
//! and a small seeded random-number generator for the simulator.

pub mod lyapunov;
pub mod memo;
pub mod quat;
pub mod riccati;
pub mod rng;
pub mod sums;

/// A 3-vector of `f64` (frame and unit given by the name of the binding holding it).
pub type Vec3 = nalgebra::Vector3<f64>;
/// The OpenAPI schema of a [`Vec3`] on the wire: `[x, y, z]`, three numbers (the station's
/// document names it `Vec3`; frame and unit are in the field's name).
#[cfg(feature = "openapi")]
pub struct Vec3Schema;

#[cfg(feature = "openapi")]
impl utoipa::PartialSchema for Vec3Schema {
    fn schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
        use utoipa::openapi::schema::{ArrayBuilder, ObjectBuilder, Type};
        ArrayBuilder::new()
            .items(ObjectBuilder::new().schema_type(Type::Number))
            .min_items(Some(3))
            .max_items(Some(3))
            .description(Some("A 3-vector [x, y, z]"))
            .into()
    }
}

#[cfg(feature = "openapi")]
impl utoipa::ToSchema for Vec3Schema {
    fn name() -> std::borrow::Cow<'static, str> {
        "Vec3".into()
    }
}

/// A 3×3 matrix of `f64`.
pub type Mat3 = nalgebra::Matrix3<f64>;
/// A unit quaternion, Hamilton convention, scalar first; `q_nb` maps body vectors to 𝒩.
pub type Quat = nalgebra::UnitQuaternion<f64>;

/// Standard gravity, m/s² (SPEC §0).
pub const GRAVITY_M_S2: f64 = 9.81;

/// The skew-symmetric cross-product matrix `[v×]`, so that `skew(a) * b == a.cross(&b)`.
#[must_use]
pub fn skew(v: &Vec3) -> Mat3 {
    Mat3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// True when every component of the vector is finite.
#[must_use]
pub fn is_finite3(v: &Vec3) -> bool {
    v.iter().all(|x| x.is_finite())
}
