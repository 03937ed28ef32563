//! A synthetic truth for the estimator tests, written independently of the filter: a rigid body
//! `J ω̇ = τ − ω × Jω`, `q̇ = ½ q ⊗ [0, ω]` integrated by RK4, driven by a known commanded torque
//! plus white torque noise, observed by a 500 Hz mocap with body-frame attitude noise.

use controller::math::quat::exp_map;
use controller::math::rng::Rng;
use controller::math::{Mat3, Quat, Vec3};
use nalgebra::{Quaternion, UnitQuaternion};

/// Control tick, s (2 kHz).
pub const DT_S: f64 = 5e-4;
/// Control ticks per mocap frame (500 Hz).
pub const TICKS_PER_FRAME: usize = 4;

/// `q̇ = ½ q ⊗ [0, ω]` as a raw quaternion.
fn q_dot(q: &Quaternion<f64>, w: &Vec3) -> Quaternion<f64> {
    q * Quaternion::from_imag(*w) * 0.5
}

/// Euler's equation `ω̇ = J⁻¹(τ − ω × Jω)`.
pub fn euler_rate(j: &Mat3, j_inv: &Mat3, w: &Vec3, torque_nm: &Vec3) -> Vec3 {
    j_inv * (torque_nm - w.cross(&(j * w)))
}

/// One RK4 step of the coupled attitude/rate equations over `h` seconds (h may be negative),
/// with `rate_dot` giving ω̇ from ω.
pub fn rk4(q: &Quat, w: &Vec3, h: f64, rate_dot: &dyn Fn(&Vec3) -> Vec3) -> (Quat, Vec3) {
    let q0 = q.into_inner();
    let (k1q, k1w) = (q_dot(&q0, w), rate_dot(w));
    let (q1, w1) = (q0 + k1q * (0.5 * h), w + k1w * (0.5 * h));
    let (k2q, k2w) = (q_dot(&q1, &w1), rate_dot(&w1));
    let (q2, w2) = (q0 + k2q * (0.5 * h), w + k2w * (0.5 * h));
    let (k3q, k3w) = (q_dot(&q2, &w2), rate_dot(&w2));
    let (q3, w3) = (q0 + k3q * h, w + k3w * h);
    let (k4q, k4w) = (q_dot(&q3, &w3), rate_dot(&w3));
    let qn = q0 + (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
    let wn = w + (k1w + k2w * 2.0 + k3w * 2.0 + k4w) * (h / 6.0);
    (UnitQuaternion::new_normalize(qn), wn)
}

/// The simulated robot and its mocap.
#[derive(Clone)]
pub struct Truth {
    /// True attitude `q_NB`.
    pub q: Quat,
    /// True body rate, rad/s.
    pub w: Vec3,
    j: Mat3,
    j_inv: Mat3,
    /// Unknown torque noise density, N·m·√s.
    sigma_torque_nm_sqrt_s: f64,
    /// Attitude random walk, rad/√s.
    sigma_theta_w: f64,
    /// Commanded angular-acceleration amplitude, rad/s², and its phases.
    accel_amp_rad_s2: f64,
    phase: Vec3,
    rng: Rng,
}

impl Truth {
    /// A body with inertia `j`, random initial attitude and rate ~ N(0, `sigma_w0`²).
    pub fn new(
        seed: u64,
        j: Mat3,
        sigma_torque_nm_sqrt_s: f64,
        sigma_theta_w: f64,
        sigma_w0: f64,
        accel_amp_rad_s2: f64,
    ) -> Self {
        let mut rng = Rng::new(seed);
        let q = exp_map(&Vec3::new(
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-3.0, 3.0),
        ));
        let w = rng.normal3(sigma_w0);
        let phase = Vec3::new(
            rng.uniform(0.0, 6.3),
            rng.uniform(0.0, 6.3),
            rng.uniform(0.0, 6.3),
        );
        let j_inv = j.try_inverse().expect("the inertia is invertible");
        Self {
            q,
            w,
            j,
            j_inv,
            sigma_torque_nm_sqrt_s,
            sigma_theta_w,
            accel_amp_rad_s2,
            phase,
            rng,
        }
    }

    /// The known commanded torque at time `t_s`, N·m: J times a sum of 2–5 Hz sinusoids.
    pub fn commanded_torque(&self, t_s: f64) -> Vec3 {
        let tau = std::f64::consts::TAU;
        let a = Vec3::new(
            (tau * 2.0 * t_s + self.phase.x).sin(),
            (tau * 3.0 * t_s + self.phase.y).sin(),
            (tau * 5.0 * t_s + self.phase.z).sin(),
        ) * self.accel_amp_rad_s2;
        self.j * a
    }

    /// Advances one control tick with `torque_nm` plus the unknown white torque noise.
    pub fn step(&mut self, torque_nm: &Vec3) {
        let noise = self.rng.normal3(self.sigma_torque_nm_sqrt_s / DT_S.sqrt());
        let torque = torque_nm + noise;
        let (j, j_inv) = (self.j, self.j_inv);
        let f = move |w: &Vec3| euler_rate(&j, &j_inv, w, &torque);
        for _ in 0..2 {
            (self.q, self.w) = rk4(&self.q, &self.w, 0.5 * DT_S, &f);
        }
        let walk = self.rng.normal3(self.sigma_theta_w * DT_S.sqrt());
        self.q *= exp_map(&walk);
    }

    /// A mocap sample of the current attitude with body-frame noise σ_m (rad).
    pub fn measure(&mut self, sigma_meas_rad: f64) -> Quat {
        self.q * exp_map(&self.rng.normal3(sigma_meas_rad))
    }
}
