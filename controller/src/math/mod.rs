//! Numerical building blocks: quaternion maps (SPEC §0, §2, §4), the continuous Lyapunov and
//! algebraic Riccati solvers used to certify and design the position law (SPEC §3.4, paper eq. 12),
//! and a small seeded random-number generator for the simulator.

pub mod lyapunov;
pub mod quat;
pub mod riccati;
pub mod rng;

/// A 3-vector of `f64` (frame and unit given by the name of the binding holding it).
pub type Vec3 = nalgebra::Vector3<f64>;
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
