//! [`Memo`]: a value computed from a few `f64` arguments, kept for the next call with the same
//! arguments (bit for bit), so that a per-tick factor of a constant period — an `exp(−dt/τ)` —
//! costs a comparison instead of a call into libm, and is exactly the value the computation gives.

/// The last arguments and the value computed from them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Memo<const N: usize, T> {
    last: Option<([u64; N], T)>,
}

impl<const N: usize, T> Default for Memo<N, T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, T> Memo<N, T> {
    /// Nothing computed yet.
    #[must_use]
    pub const fn new() -> Self {
        Self { last: None }
    }
}

impl<const N: usize, T: Copy> Memo<N, T> {
    /// `compute(args)`, computed again only when `args` differ from the last call's in any bit.
    pub fn get(&mut self, args: [f64; N], compute: impl FnOnce([f64; N]) -> T) -> T {
        let key = args.map(f64::to_bits);
        if let Some((last, value)) = self.last
            && last == key
        {
            return value;
        }
        let value = compute(args);
        self.last = Some((key, value));
        value
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn computes_once_per_distinct_argument_and_returns_the_computed_bits() {
        let mut memo = Memo::<2, f64>::new();
        let mut calls = 0;
        let mut decay = |dt: f64, tau: f64| {
            memo.get([dt, tau], |[dt, tau]| {
                calls += 1;
                (-dt / tau).exp()
            })
        };
        let first = decay(5e-4, 0.02);
        assert_eq!(first.to_bits(), (-5e-4f64 / 0.02).exp().to_bits());
        assert_eq!(decay(5e-4, 0.02).to_bits(), first.to_bits());
        // A new period or a new time constant is computed afresh, and so is the old one after.
        assert_eq!(
            decay(1e-3, 0.02).to_bits(),
            (-1e-3f64 / 0.02).exp().to_bits()
        );
        assert_eq!(
            decay(1e-3, 0.04).to_bits(),
            (-1e-3f64 / 0.04).exp().to_bits()
        );
        assert_eq!(decay(5e-4, 0.02).to_bits(), first.to_bits());
        assert_eq!(calls, 4);
    }

    #[test]
    fn zero_and_negative_zero_are_different_arguments() {
        let mut memo = Memo::<1, f64>::new();
        assert!(memo.get([0.0], |[x]| 1.0 / x).is_sign_positive());
        assert!(memo.get([-0.0], |[x]| 1.0 / x).is_sign_negative());
    }
}
