//! The pure filter equations of the MEKF (SPEC §4.2): one prediction step (nominal state and
//! covariance, separately or together) and one multiplicative measurement update on a copy of
//! the state; [`super::mekf::Mekf`] decides what to commit.

use serde::{Deserialize, Serialize};

use super::model::{Mat6, PreparedModel, ProcessModel, Vec6};
use super::params::ValidParams;
use nalgebra::Quaternion;

use crate::math::quat::{exp_map, log_map, same_hemisphere};
use crate::math::{Mat3, Quat, Vec3, skew};

/// Nominal state and error covariance at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct Estimate {
    /// Nominal attitude `q̂ = q_NB`.
    pub attitude: Quat,
    /// Nominal body rate `ω̂`, rad/s.
    pub rate_rad_s: Vec3,
    /// Error-state covariance over `[δθ; δω]`.
    pub covariance: Mat6,
}

#[cfg(test)]
fn symmetrised(p: &Mat6) -> Mat6 {
    (p + p.transpose()) * 0.5
}

/// Finite with a positive diagonal: the cheap per-step sanity test of P.
pub(crate) fn covariance_is_sane(p: &Mat6) -> bool {
    p.iter().all(|x| x.is_finite()) && (0..6).all(|i| p[(i, i)] > 0.0)
}

/// The linearised step of one prediction, `Φ` and `Q_d` in 3×3 blocks (`Φ₂₁ = 0`, `Q_d`
/// symmetric).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Transition {
    phi11: Mat3,
    phi12: Mat3,
    phi22: Mat3,
    /// `Φ₂₂ = I` (the constant-rate model, `A₂₂ = 0`): its products are skipped.
    phi22_is_identity: bool,
    q11: Mat3,
    q12: Mat3,
    q22: Mat3,
}

/// Rotations of one step up to this angle, rad, use the series in [`step_rotation`]
/// (≈ 200 rad/s at the 2 kHz tick).
const STEP_SERIES_MAX_RAD: f64 = 0.1;
/// `1/(2k)!` and `1/(2k+1)!` for k = 1…4: the series of [`step_rotation`].
const SERIES_COS: [f64; 4] = [1.0 / 2.0, 1.0 / 24.0, 1.0 / 720.0, 1.0 / 40_320.0];
const SERIES_SINC: [f64; 4] = [1.0 / 6.0, 1.0 / 120.0, 1.0 / 5_040.0, 1.0 / 362_880.0];

/// `exp(θ)` as a quaternion whose norm is 1 to rounding: for ‖θ‖ ≤ [`STEP_SERIES_MAX_RAD`]
/// the Taylor series of `cos(‖θ‖/2)` and `sin(‖θ‖/2)/‖θ‖` in `x = ‖θ‖²/4` to `x⁴`
/// (truncation error < 3e-20, below an ulp), with neither trigonometry nor a square root — the
/// nominal step runs once per tick and ≈ L/dt more times per frame with `Replay`; beyond it
/// the exact [`exp_map`].
fn step_rotation(theta_rad: &Vec3) -> Quaternion<f64> {
    let angle_sq = theta_rad.norm_squared();
    if angle_sq > STEP_SERIES_MAX_RAD * STEP_SERIES_MAX_RAD {
        return exp_map(theta_rad).into_inner();
    }
    // cos(√x) = Σ (−x)ᵏ/(2k)!,  sin(√x)/(2√x) = ½ Σ (−x)ᵏ/(2k+1)!  (Horner, constant factors).
    let (c, s) = (&SERIES_COS, &SERIES_SINC);
    let x = 0.25 * angle_sq;
    let cos_half = 1.0 + x * (-c[0] + x * (c[1] + x * (-c[2] + x * c[3])));
    let sinc_half = 0.5 * (1.0 + x * (-s[0] + x * (s[1] + x * (-s[2] + x * s[3]))));
    Quaternion::from_parts(cos_half, theta_rad * sinc_half)
}

/// The nominal state one step ahead (Heun on ω, exponential map on q), or `None` when it would
/// become non-finite. It does not depend on the covariance: the replay of
/// [`super::mekf::Mekf`] re-propagates the current-time state with this alone.
pub(crate) fn propagated_nominal<M: ProcessModel>(
    vp: &ValidParams<M>,
    attitude: &Quat,
    rate_rad_s: &Vec3,
    input: &M::Input,
    dt_s: f64,
) -> Option<(Quat, Vec3)> {
    let model = vp.model();
    let w0 = *rate_rad_s;
    let k1 = model.rate_derivative(&w0, input);
    let k2 = model.rate_derivative(&(w0 + k1 * dt_s), input);
    let w1 = w0 + (k1 + k2) * (0.5 * dt_s);
    let q = attitude.quaternion() * step_rotation(&((w0 + w1) * (0.5 * dt_s)));
    let finite = q.coords.iter().chain(w1.iter()).all(|x| x.is_finite());
    finite.then(|| (Quat::new_normalize(q), w1))
}

/// The covariance one step ahead, `Φ P Φᵀ + Q_d`, linearised at the step's start rate
/// `rate_rad_s` (the nominal rate at the start of the step) with the step's input.
pub(crate) fn propagated_covariance<M: ProcessModel>(
    vp: &ValidParams<M>,
    rate_rad_s: &Vec3,
    input: &M::Input,
    dt_s: f64,
    covariance: &Mat6,
) -> Mat6 {
    let fdt = vp.model().jacobian(rate_rad_s, input) * dt_s;
    Transition::new(&fdt, &(vp.noise_density() * dt_s)).apply(covariance)
}

/// One prediction step of nominal state and covariance; `None` when the nominal state would
/// become non-finite. The filter calls the two halves separately; this is the reference the
/// replay tests re-propagate with.
#[cfg(test)]
pub(crate) fn propagated<M: ProcessModel>(
    vp: &ValidParams<M>,
    est: &Estimate,
    input: &M::Input,
    dt_s: f64,
) -> Option<Estimate> {
    let (attitude, rate_rad_s) =
        propagated_nominal(vp, &est.attitude, &est.rate_rad_s, input, dt_s)?;
    Some(Estimate {
        attitude,
        rate_rad_s,
        covariance: propagated_covariance(vp, &est.rate_rad_s, input, dt_s, &est.covariance),
    })
}

fn block(m: &Mat6, row: usize, col: usize) -> Mat3 {
    m.fixed_view::<3, 3>(row, col).into_owned()
}

impl Transition {
    /// `Φ = I + A + ½A²` (`A = F·dt`) and Van Loan's `Q_d = S + ½(AS + (AS)ᵀ) + ASAᵀ/3`
    /// (`S = GQ_cGᵀ·dt`), to third order in dt. The first-order `Q_d = S` drops the ½ q dt²
    /// attitude–rate cross term and leaves P_ωω ≈ 4 % too large (NEES 5.7). Computed on 3×3
    /// blocks using the structure both process models share — `A = [[A₁₁, dt·I], [0, A₂₂]]` and
    /// block-diagonal `S` — which is 2–3× cheaper than 6×6 products on the 2 kHz path;
    /// [`propagated_covariance_dense`] is the reference it is tested against.
    fn new(a: &Mat6, s: &Mat6) -> Self {
        let dt = a[(0, 3)];
        debug_assert!(block(a, 3, 0).iter().all(|x| *x == 0.0), "F₂₁ must be zero");
        debug_assert!(
            (block(a, 0, 3) - Mat3::identity() * dt)
                .iter()
                .all(|x| *x == 0.0),
            "A₁₂ must be dt·I"
        );
        debug_assert!(
            block(s, 0, 3).iter().all(|x| *x == 0.0),
            "S must be block-diagonal"
        );
        let (a11, a22) = (block(a, 0, 0), block(a, 3, 3));
        let (s11, s22) = (block(s, 0, 0), block(s, 3, 3));
        let i3 = Mat3::identity();
        let a12_s22 = s22 * dt;
        let phi11 = i3 + a11 + a11 * a11 * 0.5;
        let phi12 = i3 * dt + (a11 + a22) * (0.5 * dt);
        // The models' noise drives the rate only (S₁₁ = 0), and the constant-rate model has
        // A₂₂ = 0: the terms they zero are skipped, which gives the same numbers (what is
        // left out adds exact zeros) for half the 3×3 products.
        let q11 = if is_zero(&s11) {
            a12_s22 * dt / 3.0
        } else {
            let m11 = a11 * s11;
            s11 + (m11 + m11.transpose()) * 0.5 + (m11 * a11.transpose() + a12_s22 * dt) / 3.0
        };
        if is_zero(&a22) {
            return Self {
                phi11,
                phi12,
                phi22: i3,
                phi22_is_identity: true,
                q11,
                q12: a12_s22 * 0.5,
                q22: s22,
            };
        }
        let a22_s22 = a22 * s22;
        Self {
            phi11,
            phi12,
            phi22: i3 + a22 + a22 * a22 * 0.5,
            phi22_is_identity: false,
            q11,
            q12: a12_s22 * 0.5 + a12_s22 * a22.transpose() / 3.0,
            q22: s22 + (a22_s22 + a22_s22.transpose()) * 0.5 + a22_s22 * a22.transpose() / 3.0,
        }
    }

    /// `Φ P Φᵀ + Q_d`, exactly symmetric.
    fn apply(&self, p: &Mat6) -> Mat6 {
        let (p11, p12, p22) = (block(p, 0, 0), block(p, 0, 3), block(p, 3, 3));
        let top_left = self.phi11 * p11 + self.phi12 * p12.transpose();
        let top_right = self.phi11 * p12 + self.phi12 * p22;
        let c11 = top_left * self.phi11.transpose() + top_right * self.phi12.transpose() + self.q11;
        let (c12, c22) = if self.phi22_is_identity {
            (top_right + self.q12, p22 + self.q22)
        } else {
            (
                top_right * self.phi22.transpose() + self.q12,
                self.phi22 * p22 * self.phi22.transpose() + self.q22,
            )
        };
        symmetric_from_blocks(&c11, &c12, &c22)
    }
}

/// `[[C₁₁, C₁₂], [C₁₂ᵀ, C₂₂]]` with the diagonal blocks symmetrised: a covariance computed on
/// blocks, exactly symmetric.
fn symmetric_from_blocks(c11: &Mat3, c12: &Mat3, c22: &Mat3) -> Mat6 {
    let mut out = Mat6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&((c11 + c11.transpose()) * 0.5));
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(c12);
    out.fixed_view_mut::<3, 3>(3, 0).copy_from(&c12.transpose());
    out.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&((c22 + c22.transpose()) * 0.5));
    out
}

/// Every entry exactly zero.
fn is_zero(m: &Mat3) -> bool {
    m.iter().all(|x| *x == 0.0)
}

/// The dense 6×6 form of [`Transition::apply`] (tests only).
#[cfg(test)]
fn propagated_covariance_dense(a: &Mat6, p: &Mat6, s: &Mat6) -> Mat6 {
    let phi = Mat6::identity() + a + a * a * 0.5;
    let fq = a * s;
    let q_d = s + (fq + fq.transpose()) * 0.5 + a * s * a.transpose() / 3.0;
    symmetrised(&(phi * p * phi.transpose() + q_d))
}

#[expect(
    clippy::large_enum_variant,
    reason = "a short-lived return value on the stack; boxing would allocate on the hot path"
)]
pub(crate) enum Correction {
    Accepted { nis: f64, posterior: Estimate },
    Rejected { nis: f64 },
    SingularInnovation,
}

/// The multiplicative measurement update of SPEC §4.2 (pure; the caller commits the result).
pub(crate) fn corrected(
    prior: &Estimate,
    measured: &Quat,
    meas_cov: &Mat3,
    gate_chi2: f64,
) -> Correction {
    let q_m = same_hemisphere(measured, &prior.attitude);
    let y = log_map(&(prior.attitude.inverse() * q_m));
    let p = &prior.covariance;
    let s = p.fixed_view::<3, 3>(0, 0) + meas_cov;
    let Some(chol) = s.cholesky() else {
        return Correction::SingularInnovation;
    };
    let s_inv = chol.inverse();
    let nis = y.dot(&(s_inv * y));
    if nis.is_nan() || nis > gate_chi2 {
        return Correction::Rejected { nis };
    }
    let k = p.fixed_columns::<3>(0) * s_inv;
    let dx: Vec6 = k * y;
    let dtheta: Vec3 = dx.fixed_rows::<3>(0).into_owned();
    let mut attitude = prior.attitude * exp_map(&dtheta);
    attitude.renormalize();
    let gain = [gain_rows(&k, 0), gain_rows(&k, 3)];
    Correction::Accepted {
        nis,
        posterior: Estimate {
            attitude,
            rate_rad_s: prior.rate_rad_s + dx.fixed_rows::<3>(3),
            covariance: joseph_with_reset(p, &gain, meas_cov, &dtheta),
        },
    }
}

/// The 3×3 block of rows `row..row + 3` of the 6×3 gain.
fn gain_rows(k: &nalgebra::SMatrix<f64, 6, 3>, row: usize) -> Mat3 {
    k.fixed_rows::<3>(row).into_owned()
}

/// The Joseph form `(I − KH) P (I − KH)ᵀ + K R Kᵀ` with `H = [I 0]`, then the multiplicative
/// reset `G = blkdiag(I − ½[δθ×], I)` as `G P Gᵀ`, exactly symmetric. Computed on 3×3 blocks:
/// with `K = [K₁; K₂]` the step matrix is `[[I − K₁, 0], [−K₂, I]]`, whose zero and identity
/// blocks leave 15 block products where the dense 6×6 form takes the equivalent of 38
/// ([`joseph_with_reset_dense`], which the tests hold it to).
fn joseph_with_reset(p: &Mat6, [k1, k2]: &[Mat3; 2], r: &Mat3, dtheta: &Vec3) -> Mat6 {
    let (p11, p12, p21, p22) = (
        block(p, 0, 0),
        block(p, 0, 3),
        block(p, 3, 0),
        block(p, 3, 3),
    );
    let i_k1 = Mat3::identity() - k1;
    // M = (I − KH) P.
    let (m11, m12) = (i_k1 * p11, i_k1 * p12);
    let (m21, m22) = (p21 - k2 * p11, p22 - k2 * p12);
    let (k1_r, k2_r) = (k1 * r, k2 * r);
    // J = M (I − KH)ᵀ + K R Kᵀ.
    let j11 = m11 * i_k1.transpose() + k1_r * k1.transpose();
    let j12 = m12 - m11 * k2.transpose() + k1_r * k2.transpose();
    let j22 = m22 - m21 * k2.transpose() + k2_r * k2.transpose();
    let gamma = Mat3::identity() - skew(dtheta) * 0.5;
    let c11 = gamma * j11 * gamma.transpose();
    symmetric_from_blocks(&c11, &(gamma * j12), &j22)
}

/// The dense 6×6 form of [`joseph_with_reset`] (tests only).
#[cfg(test)]
fn joseph_with_reset_dense(
    p: &Mat6,
    k: &nalgebra::SMatrix<f64, 6, 3>,
    r: &Mat3,
    dtheta: &Vec3,
) -> Mat6 {
    let mut kh = Mat6::zeros();
    kh.fixed_columns_mut::<3>(0).copy_from(k);
    let i_kh = Mat6::identity() - kh;
    let joseph = i_kh * p * i_kh.transpose() + k * r * k.transpose();
    let mut reset = Mat6::identity();
    reset
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(Mat3::identity() - skew(dtheta) * 0.5));
    symmetrised(&(reset * joseph * reset.transpose()))
}

#[cfg(test)]
mod block_tests {
    use super::*;

    #[test]
    fn step_rotation_series_equals_the_exponential_map_to_rounding() {
        let mut worst = 0.0_f64;
        for k in 0..=2000 {
            let angle = STEP_SERIES_MAX_RAD * f64::from(k) / 2000.0;
            let axis = Vec3::new(0.3, -0.8, 0.5 + 1e-3 * f64::from(k)).normalize();
            let theta = axis * angle;
            let series = step_rotation(&theta);
            let exact = exp_map(&theta).into_inner();
            worst = worst.max((series.coords - exact.coords).amax());
            assert!((series.norm() - 1.0).abs() < 4e-16, "{angle}");
        }
        assert!(worst < 4e-16, "{worst}");
        let big = Vec3::new(0.2, 0.0, 0.0);
        assert_eq!(step_rotation(&big), exp_map(&big).into_inner());
    }

    /// `A = F·dt` of the attitude–rate models at rate `w` with rate block `f_ww`, dt = 0.5 ms.
    fn scaled_jacobian(w: &Vec3, f_ww: &Mat3) -> Mat6 {
        let mut a = Mat6::zeros();
        a.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-skew(w)));
        a.fixed_view_mut::<3, 3>(0, 3).copy_from(&Mat3::identity());
        a.fixed_view_mut::<3, 3>(3, 3).copy_from(f_ww);
        a * 5e-4
    }

    /// `S = GQ_cGᵀ·dt`, block-diagonal, with attitude noise `s11_density` and a fixed rate block.
    fn scaled_noise(s11_density: &Mat3) -> Mat6 {
        let mut s = Mat6::zeros();
        s.fixed_view_mut::<3, 3>(0, 0).copy_from(s11_density);
        s.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&Mat3::new(100.0, 3.0, 0.0, 3.0, 90.0, 1.0, 0.0, 1.0, 80.0));
        s * 5e-4
    }

    /// A full, positive-definite covariance.
    fn covariance() -> Mat6 {
        let l = Mat6::from_fn(|r, c| {
            if c <= r {
                0.1 + 0.01 * (r + 2 * c) as f64
            } else {
                0.0
            }
        });
        l * l.transpose()
    }

    fn assert_equals_the_dense_products(t: &Transition, a: &Mat6, s: &Mat6) {
        let p = covariance();
        let (fast, dense) = (t.apply(&p), propagated_covariance_dense(a, &p, s));
        assert!(
            (fast - dense).norm() < 1e-14 * dense.norm(),
            "{}",
            (fast - dense).norm()
        );
    }

    #[test]
    fn the_structured_steps_without_attitude_noise_or_rate_dynamics_equal_the_dense_products() {
        // The filters' own structure: noise on the rate only (S₁₁ = 0), and the constant-rate
        // model's A₂₂ = 0 (the body-rate model's A₂₂ is not zero).
        let w = Vec3::new(0.7, -1.3, 2.1);
        for f_ww in [
            Mat3::zeros(),
            Mat3::new(-2.0, 0.1, 0.0, 0.1, -3.0, 0.2, 0.0, 0.2, -1.0),
        ] {
            let (a, s) = (scaled_jacobian(&w, &f_ww), scaled_noise(&Mat3::zeros()));
            let t = Transition::new(&a, &s);
            assert_eq!(t.phi22_is_identity, f_ww == Mat3::zeros());
            assert_equals_the_dense_products(&t, &a, &s);
        }
    }

    #[test]
    fn block_joseph_update_with_reset_equals_the_dense_products() {
        let p = covariance();
        let r = Mat3::new(4e-4, 1e-5, 0.0, 1e-5, 3e-4, 2e-5, 0.0, 2e-5, 5e-4);
        let s_inv = (p.fixed_view::<3, 3>(0, 0) + r)
            .try_inverse()
            .expect("S is positive definite");
        let k = p.fixed_columns::<3>(0) * s_inv;
        let gain = [gain_rows(&k, 0), gain_rows(&k, 3)];
        for dtheta in [Vec3::zeros(), Vec3::new(0.02, -0.05, 0.01)] {
            let (fast, dense) = (
                joseph_with_reset(&p, &gain, &r, &dtheta),
                joseph_with_reset_dense(&p, &k, &r, &dtheta),
            );
            assert!(
                (fast - dense).norm() < 1e-14 * dense.norm(),
                "{}",
                (fast - dense).norm()
            );
            assert_eq!(fast, fast.transpose());
        }
    }

    #[test]
    fn block_propagation_equals_the_dense_products() {
        let w = Vec3::new(3.0, -7.0, 11.0);
        let j = Mat3::new(2.2e-9, 1e-11, 0.0, 1e-11, 2.3e-9, 0.0, 0.0, 0.0, 1.6e-9);
        let h = j * w;
        let f_ww = j.try_inverse().unwrap() * (skew(&h) - skew(&w) * j);
        let a = scaled_jacobian(&w, &f_ww);
        let s = scaled_noise(&(Mat3::identity() * 1e-8));
        assert_equals_the_dense_products(&Transition::new(&a, &s), &a, &s);
    }
}
