//! Continuous algebraic Riccati equation `AᵀP + PA − P B R⁻¹ Bᵀ P + Q = 0` and the LQR gain
//! `K = R⁻¹ Bᵀ P` (the paper selects `K_lqr = [K_i K_p K_d]` by LQR, eq. 4).
//!
//! Method: the matrix sign function of the Hamiltonian (Roberts; Newton iteration with
//! determinant scaling) gives the stabilising solution; two Newton–Kleinman steps, each a
//! Lyapunov solve, then polish it to machine precision.

use nalgebra::{DMatrix, SMatrix};

use super::lyapunov::{self, LyapunovError};

/// Why no stabilising Riccati solution was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RiccatiError {
    /// A non-finite entry in the input matrices.
    #[error("non-finite entry in A, B, Q or R")]
    NonFinite,
    /// `R` is not positive definite.
    #[error("R is not positive definite")]
    RNotPositiveDefinite,
    /// The Hamiltonian has eigenvalues on the imaginary axis ((A, B) not stabilisable or
    /// (A, Q) not detectable), so the sign iteration did not converge.
    #[error("no stabilising solution: (A, B) not stabilisable or (Q, A) not detectable")]
    NoStabilisingSolution,
    /// A Lyapunov sub-problem failed during refinement.
    #[error("refinement failed: {0}")]
    Refinement(#[from] LyapunovError),
}

const SIGN_ITERATIONS_MAX: usize = 100;
const SIGN_TOLERANCE: f64 = 1e-13;
const KLEINMAN_STEPS: usize = 2;

/// Solves the CARE for the stabilising `P` (symmetric, positive semi-definite).
///
/// # Errors
/// See [`RiccatiError`].
pub fn solve_care<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
) -> Result<SMatrix<f64, N, N>, RiccatiError> {
    let finite = a.iter().chain(b.iter()).chain(q.iter()).chain(r.iter());
    if !finite.into_iter().all(|x| x.is_finite()) {
        return Err(RiccatiError::NonFinite);
    }
    let r_inv = r
        .cholesky()
        .ok_or(RiccatiError::RNotPositiveDefinite)?
        .inverse();
    let g = b * r_inv * b.transpose();
    let n2 = 2 * N;
    let mut h = DMatrix::<f64>::zeros(n2, n2);
    for i in 0..N {
        for j in 0..N {
            h[(i, j)] = a[(i, j)];
            h[(i, j + N)] = -g[(i, j)];
            h[(i + N, j)] = -q[(i, j)];
            h[(i + N, j + N)] = -a[(j, i)];
        }
    }
    let w = matrix_sign(h)?;
    // sign(H)·[I; P] = −[I; P]  ⇒  [W12; W22 + I]·P = −[W11 + I; W21]
    let mut lhs = DMatrix::<f64>::zeros(n2, N);
    let mut rhs = DMatrix::<f64>::zeros(n2, N);
    for i in 0..N {
        for j in 0..N {
            lhs[(i, j)] = w[(i, j + N)];
            lhs[(i + N, j)] = w[(i + N, j + N)] + if i == j { 1.0 } else { 0.0 };
            rhs[(i, j)] = -(w[(i, j)] + if i == j { 1.0 } else { 0.0 });
            rhs[(i + N, j)] = -w[(i + N, j)];
        }
    }
    let normal = lhs.transpose() * &lhs;
    let p_dyn = normal
        .lu()
        .solve(&(lhs.transpose() * rhs))
        .ok_or(RiccatiError::NoStabilisingSolution)?;
    let mut p = SMatrix::<f64, N, N>::from_iterator(p_dyn.iter().copied());
    p = (p + p.transpose()) * 0.5;
    // Newton–Kleinman polish: (A − BK)ᵀP + P(A − BK) = −(Q + KᵀRK), K = R⁻¹BᵀP.
    for _ in 0..KLEINMAN_STEPS {
        let k = r_inv * b.transpose() * p;
        let a_cl = a - b * k;
        let q_cl = q + k.transpose() * r * k;
        p = lyapunov::solve_continuous(&a_cl, &q_cl)?;
    }
    if p.iter().all(|x| x.is_finite()) {
        Ok(p)
    } else {
        Err(RiccatiError::NoStabilisingSolution)
    }
}

/// The LQR state-feedback gain `K = R⁻¹ Bᵀ P` for `u = −K x`.
///
/// # Errors
/// See [`RiccatiError`].
pub fn lqr<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
) -> Result<SMatrix<f64, M, N>, RiccatiError> {
    let p = solve_care(a, b, q, r)?;
    let r_inv = r
        .cholesky()
        .ok_or(RiccatiError::RNotPositiveDefinite)?
        .inverse();
    Ok(r_inv * b.transpose() * p)
}

/// The residual `AᵀP + PA − P B R⁻¹ Bᵀ P + Q` (for tests and certification reports).
#[must_use]
pub fn care_residual<const N: usize, const M: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    q: &SMatrix<f64, N, N>,
    r: &SMatrix<f64, M, M>,
    p: &SMatrix<f64, N, N>,
) -> Option<SMatrix<f64, N, N>> {
    let r_inv = r.try_inverse()?;
    Some(a.transpose() * p + p * a - p * b * r_inv * b.transpose() * p + q)
}

/// Matrix sign function by the scaled Newton iteration `Z ← ½(cZ + (cZ)⁻¹)`,
/// `c = |det Z|^(−1/n)`.
fn matrix_sign(mut z: DMatrix<f64>) -> Result<DMatrix<f64>, RiccatiError> {
    #[expect(clippy::cast_precision_loss, reason = "matrix dimension, tiny")]
    let n = z.nrows() as f64;
    for _ in 0..SIGN_ITERATIONS_MAX {
        let lu = z.clone().lu();
        let det = lu.determinant();
        let inv = lu
            .try_inverse()
            .ok_or(RiccatiError::NoStabilisingSolution)?;
        let c = if det.is_finite() && det != 0.0 {
            det.abs().powf(-1.0 / n)
        } else {
            1.0
        };
        let next = (&z * c + inv / c) * 0.5;
        let change = (&next - &z).norm() / next.norm().max(1e-300);
        z = next;
        if !change.is_finite() {
            return Err(RiccatiError::NoStabilisingSolution);
        }
        if change < SIGN_TOLERANCE {
            return Ok(z);
        }
    }
    // The scaled iteration converges quadratically; a slow tail means eigenvalues near the
    // imaginary axis, so accept only a nearly involutory result (Z² ≈ I).
    let sq = &z * &z;
    let err = (sq - DMatrix::<f64>::identity(z.nrows(), z.ncols())).norm();
    if err < 1e-6 {
        Ok(z)
    } else {
        Err(RiccatiError::NoStabilisingSolution)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix1, Matrix2, Matrix2x1};

    #[test]
    fn double_integrator_lqr_matches_closed_form() {
        // Q = I, R = 1 ⇒ K = [1, √3].
        let a = Matrix2::new(0.0, 1.0, 0.0, 0.0);
        let b = Matrix2x1::new(0.0, 1.0);
        let k = lqr(&a, &b, &Matrix2::identity(), &Matrix1::new(1.0)).unwrap();
        assert!((k[(0, 0)] - 1.0).abs() < 1e-12);
        assert!((k[(0, 1)] - 3f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn uncontrollable_unstable_mode_has_no_solution() {
        let a = Matrix2::new(1.0, 0.0, 0.0, -1.0);
        let b = Matrix2x1::new(0.0, 1.0);
        assert!(solve_care(&a, &b, &Matrix2::identity(), &Matrix1::new(1.0)).is_err());
    }
}
