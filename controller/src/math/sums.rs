//! Sums over slices with four running partial sums. The additions of one running sum wait on
//! each other; four independent ones do not, so the MRAC's 40-term dot products take about a
//! quarter of the time of a plain `.sum()`. The result differs from the sequential sum in the
//! last bits only (a different order of the same additions).

/// `Σ aᵢ bᵢ` over the shorter slice's length.
#[must_use]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (a[..n].chunks_exact(4), b[..n].chunks_exact(4));
    let tail: f64 = a
        .remainder()
        .iter()
        .zip(b.remainder())
        .map(|(x, y)| x * y)
        .sum();
    let mut acc = [0.0; 4];
    for (x, y) in a.zip(b) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// `Σ aᵢ²`.
#[must_use]
pub fn sum_of_squares(a: &[f64]) -> f64 {
    dot(a, a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[expect(clippy::float_cmp, reason = "small integers, exact in binary")]
    fn the_dot_product_of_every_length_matches_the_plain_sum() {
        let a: Vec<f64> = (0..41).map(|i| f64::from(i) * 0.37 - 3.0).collect();
        let b: Vec<f64> = (0..41).map(|i| 1.0 / (1.0 + f64::from(i))).collect();
        for n in 0..=41 {
            let plain: f64 = a[..n].iter().zip(&b[..n]).map(|(x, y)| x * y).sum();
            let fast = dot(&a[..n], &b[..n]);
            assert!(
                (fast - plain).abs() <= 1e-13 * (1.0 + plain.abs()),
                "n {n}: {fast} against {plain}"
            );
        }
        // The shorter slice's length.
        assert_eq!(dot(&[1.0, 2.0, 3.0], &[4.0, 5.0]), 14.0);
        assert_eq!(sum_of_squares(&[3.0, 4.0]), 25.0);
    }
}
