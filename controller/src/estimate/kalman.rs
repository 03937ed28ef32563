//! The pure filter equations of the MEKF (SPEC §4.2): one prediction step and one
//! multiplicative measurement update on a copy of the state; [`super::mekf::Mekf`] decides
//! what to commit.

use serde::{Deserialize, Serialize};

use super::history::Snapshot;
use super::model::{Mat6, PreparedModel, ProcessModel, Vec6};
use super::params::ValidParams;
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

impl Estimate {
    pub fn of<I>(s: &Snapshot<I>) -> Self {
        Self {
            attitude: s.attitude,
            rate_rad_s: s.rate_rad_s,
            covariance: s.covariance,
        }
    }

    pub fn store<I>(&self, s: &mut Snapshot<I>) {
        s.attitude = self.attitude;
        s.rate_rad_s = self.rate_rad_s;
        s.covariance = self.covariance;
    }

    fn nominal_is_finite(&self) -> bool {
        self.attitude
            .coords
            .iter()
            .chain(self.rate_rad_s.iter())
            .all(|x| x.is_finite())
    }
}

fn symmetrised(p: &Mat6) -> Mat6 {
    (p + p.transpose()) * 0.5
}

/// Finite with a positive diagonal: the cheap per-step sanity test of P.
pub(crate) fn covariance_is_sane(p: &Mat6) -> bool {
    p.iter().all(|x| x.is_finite()) && (0..6).all(|i| p[(i, i)] > 0.0)
}

/// One prediction step; `None` when the nominal state would become non-finite.
pub(crate) fn propagated<M: ProcessModel>(
    vp: &ValidParams<M>,
    est: &Estimate,
    input: &M::Input,
    dt_s: f64,
) -> Option<Estimate> {
    let model = vp.model();
    let w0 = est.rate_rad_s;
    let k1 = model.rate_derivative(&w0, input);
    let k2 = model.rate_derivative(&(w0 + k1 * dt_s), input);
    let w1 = w0 + (k1 + k2) * (0.5 * dt_s);
    let mut attitude = est.attitude * exp_map(&((w0 + w1) * (0.5 * dt_s)));
    attitude.renormalize();
    let fdt = model.jacobian(&w0, input) * dt_s;
    let phi = Mat6::identity() + fdt + fdt * fdt * 0.5;
    // Van Loan's Q_d = ∫Φ(s)GQ_cGᵀΦ(s)ᵀds to third order in dt. The first-order `GQ_cGᵀ dt`
    // drops the ½ q dt² attitude–rate cross term and leaves P_ωω ≈ 4 % too large (NEES 5.7).
    let qc_dt = vp.noise_density() * dt_s;
    let fq = fdt * qc_dt;
    let q_d = qc_dt + (fq + fq.transpose()) * 0.5 + fdt * qc_dt * fdt.transpose() / 3.0;
    let covariance = phi * est.covariance * phi.transpose() + q_d;
    let next = Estimate {
        attitude,
        rate_rad_s: w1,
        covariance: symmetrised(&covariance),
    };
    next.nominal_is_finite().then_some(next)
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
    let mut kh = Mat6::zeros();
    kh.fixed_columns_mut::<3>(0).copy_from(&k);
    let i_kh = Mat6::identity() - kh;
    let joseph = i_kh * p * i_kh.transpose() + k * meas_cov * k.transpose();
    let mut reset = Mat6::identity();
    reset
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(Mat3::identity() - skew(&dtheta) * 0.5));
    Correction::Accepted {
        nis,
        posterior: Estimate {
            attitude,
            rate_rad_s: prior.rate_rad_s + dx.fixed_rows::<3>(3),
            covariance: symmetrised(&(reset * joseph * reset.transpose())),
        },
    }
}
