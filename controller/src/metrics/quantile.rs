//! Nearest-rank quantiles of a sample, without allocating: the loop's timing window, the load
//! generator and the dashboard's frame statistics all read them this one way.

use std::cmp::Ordering;

/// The value of rank `round(q·(n−1))` of `v` under `order`, reordering `v` in place (no
/// allocation); `None` for an empty `v` or a `q` outside [0, 1].
pub fn nearest_rank<T: Copy>(
    v: &mut [T],
    q: f64,
    order: impl FnMut(&T, &T) -> Ordering,
) -> Option<T> {
    if v.is_empty() || !(0.0..=1.0).contains(&q) {
        return None;
    }
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "a rank in 0..len"
    )]
    let rank = ((v.len() - 1) as f64 * q).round() as usize;
    let (_, x, _) = v.select_nth_unstable_by(rank, order);
    Some(*x)
}

/// [`nearest_rank`] of floats in their total order (NaN above every number).
pub fn quantile(v: &mut [f64], q: f64) -> Option<f64> {
    nearest_rank(v, q, f64::total_cmp)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearest_rank_is_taken_whatever_the_order_of_the_sample() {
        let mut v: Vec<f64> = (1..=101).rev().map(f64::from).collect();
        assert_eq!(quantile(&mut v, 0.5), Some(51.0));
        assert_eq!(quantile(&mut v, 0.99), Some(100.0));
        assert_eq!(quantile(&mut v, 0.0), Some(1.0));
        assert_eq!(quantile(&mut v, 1.0), Some(101.0));
        let mut u = [5_u32, 1, 4, 2, 3];
        assert_eq!(nearest_rank(&mut u, 0.5, u32::cmp), Some(3));
    }

    #[test]
    fn an_empty_sample_or_a_rank_outside_zero_to_one_has_no_quantile() {
        assert_eq!(quantile(&mut [], 0.5), None);
        assert_eq!(quantile(&mut [1.0], 1.5), None);
        assert_eq!(quantile(&mut [1.0], f64::NAN), None);
    }
}
