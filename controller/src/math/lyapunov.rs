//! Continuous Lyapunov equation `AᵀP + PA = −Q` (paper eq. 12, SPEC §3.4).
//!
//! Solved through the Kronecker form `(I ⊗ Aᵀ + Aᵀ ⊗ I) vec P = −vec Q` with an LU factorisation
//! and iterative refinement on the residual, which brings ‖AᵀP + PA + Q‖∞ to a few ulps of
//! ‖A‖·‖P‖ even for the badly scaled 9×9 error dynamics of the position law. This runs off the
//! flight loop (gain certification), so the n² × n² system is affordable.

use nalgebra::{DMatrix, DVector, SMatrix};

/// Why a Lyapunov equation has no usable solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LyapunovError {
    /// `A` has eigenvalues λ_i, λ_j with λ_i + λ_j = 0, so the equation is singular.
    #[error("the Lyapunov operator is singular (A has eigenvalues summing to zero)")]
    Singular,
    /// A non-finite entry in `A` or `Q`.
    #[error("non-finite entry in A or Q")]
    NonFinite,
}

/// Refinement passes after the first solve; two are enough in practice, three are cheap.
const REFINEMENT_PASSES: usize = 3;

/// Solves `AᵀP + PA = −Q` for `P`; the result is exactly symmetric when `Q` is symmetric.
///
/// # Errors
/// [`LyapunovError::Singular`] when the operator is singular, [`LyapunovError::NonFinite`] for
/// non-finite input.
pub fn solve_continuous<const N: usize>(
    a: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
) -> Result<SMatrix<f64, N, N>, LyapunovError> {
    if !a.iter().chain(q.iter()).all(|x| x.is_finite()) {
        return Err(LyapunovError::NonFinite);
    }
    let n2 = N * N;
    // Column-major vec: vec(AᵀP) = (I ⊗ Aᵀ) vec P, vec(PA) = (Aᵀ ⊗ I) vec P.
    let mut op = DMatrix::<f64>::zeros(n2, n2);
    for j in 0..N {
        for i in 0..N {
            let row = i + N * j; // entry (i, j) of the result
            for k in 0..N {
                // (AᵀP)_{ij} = Σ_k A_{ki} P_{kj}
                op[(row, k + N * j)] += a[(k, i)];
                // (PA)_{ij} = Σ_k P_{ik} A_{kj}
                op[(row, i + N * k)] += a[(k, j)];
            }
        }
    }
    let lu = op.lu();
    let rhs = DVector::from_iterator(n2, q.iter().map(|x| -x));
    let mut x = lu.solve(&rhs).ok_or(LyapunovError::Singular)?;
    for _ in 0..REFINEMENT_PASSES {
        let p = symmetrise(&to_matrix::<N>(&x));
        let r = residual(a, &p, q);
        let correction = lu
            .solve(&DVector::from_iterator(n2, r.iter().map(|v| -v)))
            .ok_or(LyapunovError::Singular)?;
        x = DVector::from_iterator(n2, p.iter().copied()) + correction;
    }
    let p = symmetrise(&to_matrix::<N>(&x));
    if p.iter().all(|v| v.is_finite()) {
        Ok(p)
    } else {
        Err(LyapunovError::Singular)
    }
}

/// The residual `AᵀP + PA + Q`.
#[must_use]
pub fn residual<const N: usize>(
    a: &SMatrix<f64, N, N>,
    p: &SMatrix<f64, N, N>,
    q: &SMatrix<f64, N, N>,
) -> SMatrix<f64, N, N> {
    a.transpose() * p + p * a + q
}

fn to_matrix<const N: usize>(x: &DVector<f64>) -> SMatrix<f64, N, N> {
    SMatrix::<f64, N, N>::from_iterator(x.iter().copied())
}

fn symmetrise<const N: usize>(p: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    (p + p.transpose()) * 0.5
}

/// Infinity norm (largest absolute row sum) of a matrix.
#[must_use]
pub fn norm_inf<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> f64 {
    m.row_iter()
        .map(|row| row.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;

    #[test]
    fn scalar_case_matches_closed_form() {
        // 2·a·p = −q  ⇒  p = −q/(2a)
        let a = SMatrix::<f64, 1, 1>::new(-3.0);
        let q = SMatrix::<f64, 1, 1>::new(2.0);
        let p = solve_continuous(&a, &q).unwrap();
        assert!((p[(0, 0)] - 1.0 / 3.0).abs() < 1e-15);
    }

    #[test]
    fn nonsymmetric_a_gives_small_residual() {
        let a = Matrix2::new(0.0, 1.0, -2.0, -3.0);
        let q = Matrix2::identity();
        let p = solve_continuous(&a, &q).unwrap();
        assert!(norm_inf(&residual(&a, &p, &q)) < 1e-14);
        assert!(p.symmetric_eigenvalues().iter().all(|&e| e > 0.0));
    }

    #[test]
    fn marginal_a_is_reported_singular() {
        let a = Matrix2::new(0.0, 1.0, 0.0, 0.0);
        assert_eq!(
            solve_continuous(&a, &Matrix2::identity()),
            Err(LyapunovError::Singular)
        );
    }
}
