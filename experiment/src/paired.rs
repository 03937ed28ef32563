//! Paired statistics of the study (issue 16 §3). Run `i` of every configuration flies the same
//! seed, so two configurations are compared seed by seed: the per-seed differences and per-seed
//! reductions in percent, their means, 95 % intervals and a paired test.
//!
//! * Differences `a − b`: Student's t interval, mean ± t₀.₉₇₅,ₙ₋₁ · s/√n, and the two-sided
//!   paired t-test of a zero mean difference.
//! * Reductions `100 (b − a)/b` per seed (positive: `a` is smaller): their mean with its t
//!   interval (the per-seed reductions are paired values too), and beside it a percentile
//!   bootstrap interval of the mean (resampling seeds, a fixed generator seed, so the same study
//!   gives the same interval). The bootstrap makes no normality assumption but is too narrow
//!   for a few seeds (at n = 3 it has ten distinct resamples); the t interval is the one the
//!   report quotes.
//! * Failure rates: Wilson's score interval, which stays inside [0, 1] and is sound at 0 of n.
//!
//! Student's t distribution is computed here (the regularised incomplete beta function by its
//! continued fraction, Lentz's method, and ln Γ by Lanczos' approximation), to about 1e-10.

use controller::math::rng::Rng;
use serde::{Deserialize, Serialize};

/// A mean and its 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// The mean.
    pub mean: f64,
    /// The interval's lower end.
    pub low: f64,
    /// The interval's upper end.
    pub high: f64,
}

/// The paired t-test of `a − b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairedT {
    /// Pairs.
    pub n: usize,
    /// The mean difference and its t interval.
    pub difference: Interval,
    /// Two-sided p-value of a zero mean difference (1 when every difference is 0; 0 when they
    /// are all equal and not 0).
    pub p_value: f64,
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7, nine coefficients).
fn ln_gamma(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection.
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut sum = C[0];
    for (i, c) in C.iter().enumerate().skip(1) {
        #[expect(clippy::cast_precision_loss, reason = "i < 9")]
        let k = i as f64;
        sum += c / (x + k);
    }
    let t = x + G + 0.5;
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// The continued fraction of the incomplete beta function (Lentz's method).
fn beta_fraction(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let away_from_zero = |v: f64| if v.abs() < TINY { TINY } else { v };
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 / away_from_zero(1.0 - qab * x / qap);
    let mut h = d;
    // One step of the fraction with numerator `aa`: the factor it multiplies `h` by.
    let step = |aa: f64, c: &mut f64, d: &mut f64| {
        *d = 1.0 / away_from_zero(1.0 + aa * *d);
        *c = away_from_zero(1.0 + aa / *c);
        *d * *c
    };
    for m in 1..=300 {
        let m = f64::from(m);
        let m2 = 2.0 * m;
        h *= step(m * (b - m) * x / ((qam + m2) * (a + m2)), &mut c, &mut d);
        let last = step(
            -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)),
            &mut c,
            &mut d,
        );
        h *= last;
        if (last - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// The regularised incomplete beta function I_x(a, b), 0 ≤ x ≤ 1.
fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let front =
        (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_fraction(a, b, x) / a
    } else {
        1.0 - front * beta_fraction(b, a, 1.0 - x) / b
    }
}

/// P(T ≤ t) for Student's t with `df` degrees of freedom.
#[must_use]
pub fn student_t_cdf(t: f64, df: f64) -> f64 {
    let tail = 0.5 * incomplete_beta(df / 2.0, 0.5, df / (df + t * t));
    if t >= 0.0 { 1.0 - tail } else { tail }
}

/// The `p` quantile of Student's t with `df` degrees of freedom (0 < p < 1), by bisection.
#[must_use]
pub fn student_t_quantile(p: f64, df: f64) -> f64 {
    let (mut lo, mut hi) = (-1e4, 1e4);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if student_t_cdf(mid, df) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

fn mean(v: &[f64]) -> f64 {
    #[expect(clippy::cast_precision_loss, reason = "counts of runs")]
    let n = v.len() as f64;
    v.iter().sum::<f64>() / n
}

/// The paired t-test and interval of `a − b` (`None` for fewer than two pairs or different
/// lengths).
#[must_use]
pub fn paired_t(a: &[f64], b: &[f64]) -> Option<PairedT> {
    if a.len() != b.len() || a.len() < 2 {
        return None;
    }
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let m = mean(&d);
    #[expect(clippy::cast_precision_loss, reason = "counts of runs")]
    let n = d.len() as f64;
    let sd = (d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let se = sd / n.sqrt();
    let t975 = student_t_quantile(0.975, n - 1.0);
    let p_value = if se > 0.0 {
        2.0 * (1.0 - student_t_cdf((m / se).abs(), n - 1.0))
    } else if m == 0.0 {
        1.0
    } else {
        0.0
    };
    Some(PairedT {
        n: d.len(),
        difference: Interval {
            mean: m,
            low: m - t975 * se,
            high: m + t975 * se,
        },
        p_value,
    })
}

/// Uniform in 0..n from `rng` (n small: the modulo bias is below 1e-17).
fn below(rng: &mut Rng, n: usize) -> usize {
    #[expect(clippy::cast_possible_truncation, reason = "the remainder is below n")]
    let i = (rng.next_u64() % n as u64) as usize;
    i
}

/// Resamples of the bootstrap.
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;

/// The mean of `values` with its 95 % percentile-bootstrap interval ([`BOOTSTRAP_RESAMPLES`]
/// resamples drawn with generator seed `seed`); `None` when empty.
#[must_use]
pub fn bootstrap_mean(values: &[f64], seed: u64) -> Option<Interval> {
    if values.is_empty() {
        return None;
    }
    let mut rng = Rng::new(seed);
    let n = values.len();
    let mut means: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| {
            let s: f64 = (0..n).map(|_| values[below(&mut rng, n)]).sum();
            #[expect(clippy::cast_precision_loss, reason = "counts of runs")]
            let m = s / n as f64;
            m
        })
        .collect();
    means.sort_by(f64::total_cmp);
    let at = |q: f64| {
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            clippy::cast_precision_loss,
            reason = "an index into the resamples"
        )]
        let i =
            ((q * (BOOTSTRAP_RESAMPLES - 1) as f64).round() as usize).min(BOOTSTRAP_RESAMPLES - 1);
        means[i]
    };
    Some(Interval {
        mean: mean(values),
        low: at(0.025),
        high: at(0.975),
    })
}

/// The per-seed reductions of `a` against `b` in percent, 100 (b − a)/b (`None` where `b` is
/// not positive and finite).
#[must_use]
pub fn reductions_pct(a: &[f64], b: &[f64]) -> Option<Vec<f64>> {
    a.iter()
        .zip(b)
        .map(|(a, b)| (b.is_finite() && *b > 0.0).then(|| 100.0 * (b - a) / b))
        .collect()
}

/// A published mean ± experimental standard deviation over `n` runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Published {
    /// The mean.
    pub mean: f64,
    /// The experimental standard deviation (N − 1).
    pub esd: f64,
    /// The number of runs.
    pub n: usize,
}

/// The 95 % interval of the reduction `100 (1 − c/b)` % of a candidate `c` against a benchmark
/// `b` from their published means ± ESD (independent samples): the delta method's standard
/// error `100 √(s_c²/n_c / b² + c² s_b²/n_b / b⁴)` with Welch–Satterthwaite's degrees of
/// freedom over its two terms. `None` for fewer than two runs on a side or a zero benchmark.
#[must_use]
pub fn reduction_interval_from_published(
    candidate: Published,
    benchmark: Published,
) -> Option<Interval> {
    if candidate.n < 2 || benchmark.n < 2 || benchmark.mean == 0.0 {
        return None;
    }
    let (c, b) = (candidate.mean, benchmark.mean);
    let nc = candidate.n as f64;
    let nb = benchmark.n as f64;
    let term_c = candidate.esd * candidate.esd / nc / (b * b);
    let term_b = c * c * benchmark.esd * benchmark.esd / nb / (b * b * b * b);
    let variance = term_c + term_b;
    let df = variance * variance / (term_c * term_c / (nc - 1.0) + term_b * term_b / (nb - 1.0));
    let half = student_t_quantile(0.975, df) * 100.0 * variance.sqrt();
    let mean = 100.0 * (1.0 - c / b);
    Some(Interval {
        mean,
        low: mean - half,
        high: mean + half,
    })
}

/// Wilson's 95 % score interval of a proportion `k` of `n` (`None` for n = 0).
#[must_use]
pub fn wilson(k: usize, n: usize) -> Option<Interval> {
    /// The standard normal's 97.5 % quantile.
    const Z: f64 = 1.959_963_984_540_054;
    if n == 0 || k > n {
        return None;
    }
    #[expect(clippy::cast_precision_loss, reason = "counts of runs")]
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let centre = (p + Z * Z / (2.0 * n)) / (1.0 + Z * Z / n);
    let half = Z / (1.0 + Z * Z / n) * (p * (1.0 - p) / n + Z * Z / (4.0 * n * n)).sqrt();
    Some(Interval {
        mean: p,
        low: (centre - half).max(0.0),
        high: (centre + half).min(1.0),
    })
}

/// Per-axis means with their 95 % intervals (n1, n2, n3 or roll, pitch, yaw).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisIntervals {
    /// The means.
    pub mean: [f64; 3],
    /// The intervals' lower ends.
    pub ci95_low: [f64; 3],
    /// The intervals' upper ends.
    pub ci95_high: [f64; 3],
    /// The percentile bootstrap's 95 % interval of the mean, beside the t interval (the
    /// reductions only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bootstrap_ci95: Option<[[f64; 2]; 3]>,
}

impl AxisIntervals {
    pub(crate) fn of(axes: [Interval; 3]) -> Self {
        Self {
            mean: axes.map(|i| i.mean),
            ci95_low: axes.map(|i| i.low),
            ci95_high: axes.map(|i| i.high),
            bootstrap_ci95: None,
        }
    }
}

/// One paired comparison `a/b` of a protocol, over the seeds that completed in every
/// configuration (complete cases). For `mrac+ekf/benchmark+ekf` the metric is the RMS error
/// (cm), for `benchmark+ekf/benchmark+lpf` the vibration ν (degrees).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairedComparison {
    /// Pairs (complete cases).
    pub n: usize,
    /// Their seeds.
    pub seeds: Vec<u64>,
    /// Per-seed reduction of the RMS error, 100 (b − a)/b, % (t intervals, bootstrap beside).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rms_reduction_pct: Option<AxisIntervals>,
    /// Per-seed difference of the RMS error a − b, cm (t intervals).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rms_difference_cm: Option<AxisIntervals>,
    /// Per-seed reduction of ν, % (t intervals, bootstrap beside).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nu_reduction_pct: Option<AxisIntervals>,
    /// Per-seed difference of ν a − b, degrees (t intervals).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nu_difference_deg: Option<AxisIntervals>,
    /// Two-sided paired t-test of a zero mean difference, per axis.
    pub p_value: [f64; 3],
    /// Two-sided t-test of a zero mean per-seed reduction, per axis: the test of the interval
    /// the report quotes (the differences in cm weigh the seeds by their error, the reductions
    /// equally, so the two can disagree when one seed's error is far larger).
    pub reduction_p_value: [f64; 3],
}

/// A failure rate with its Wilson interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FailureRate {
    /// Runs that did not complete.
    pub failed: usize,
    /// Runs flown.
    pub flown: usize,
    /// failed / flown.
    pub rate: f64,
    /// Wilson's 95 % interval.
    pub ci95_low: f64,
    /// Wilson's 95 % interval.
    pub ci95_high: f64,
}

impl FailureRate {
    /// `failed` of `flown` (`None` for no run).
    #[must_use]
    pub fn new(failed: usize, flown: usize) -> Option<Self> {
        let w = wilson(failed, flown)?;
        Some(Self {
            failed,
            flown,
            rate: w.mean,
            ci95_low: w.low,
            ci95_high: w.high,
        })
    }
}

/// The comparisons of the study (issue 16): the MRAC against the benchmark on the RMS error
/// (same EKF rates), and the EKF against D(s) on ν (same benchmark controller).
pub const COMPARISONS: [(&str, &str, Metric); 2] = [
    ("mrac+ekf", "benchmark+ekf", Metric::Rms),
    ("benchmark+ekf", "benchmark+lpf", Metric::Nu),
];

/// What a comparison compares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// The per-axis RMS position error.
    Rms,
    /// The per-axis attitude standard deviation ν.
    Nu,
}

/// One run's numbers, by seed: RMS (cm) and ν (degrees) per axis.
pub type RunsBySeed = std::collections::BTreeMap<u64, ([f64; 3], [f64; 3])>;

/// The comparison of `a` against `b` on `metric` over `seeds` (complete cases, in order);
/// `None` for fewer than two or a seed missing from either. `bootstrap_seed` fixes the
/// resampling.
#[must_use]
pub fn compare(
    a: &RunsBySeed,
    b: &RunsBySeed,
    seeds: &[u64],
    metric: Metric,
    bootstrap_seed: u64,
) -> Option<PairedComparison> {
    if seeds.len() < 2 {
        return None;
    }
    let pick = |runs: &RunsBySeed, axis: usize| -> Option<Vec<f64>> {
        seeds
            .iter()
            .map(|s| {
                runs.get(s).map(|(rms, nu)| match metric {
                    Metric::Rms => rms[axis],
                    Metric::Nu => nu[axis],
                })
            })
            .collect()
    };
    let mut reductions = Vec::new();
    let mut bootstrap = [[f64::NAN; 2]; 3];
    let mut differences = Vec::new();
    let mut p_value = [f64::NAN; 3];
    let mut reduction_p_value = [f64::NAN; 3];
    for axis in 0..3 {
        let (va, vb) = (pick(a, axis)?, pick(b, axis)?);
        let t = paired_t(&va, &vb)?;
        p_value[axis] = t.p_value;
        differences.push(t.difference);
        let nan = Interval {
            mean: f64::NAN,
            low: f64::NAN,
            high: f64::NAN,
        };
        let per_seed = reductions_pct(&va, &vb);
        let b = per_seed
            .as_deref()
            .and_then(|r| bootstrap_mean(r, bootstrap_seed.wrapping_add(axis as u64)))
            .unwrap_or(nan);
        bootstrap[axis] = [b.low, b.high];
        let zeros = vec![0.0; seeds.len()];
        let t = per_seed.as_deref().and_then(|r| paired_t(r, &zeros));
        reduction_p_value[axis] = t.map_or(f64::NAN, |t| t.p_value);
        reductions.push(t.map_or(nan, |t| t.difference));
    }
    let three = |v: Vec<Interval>| -> Option<[Interval; 3]> { v.try_into().ok() };
    let mut reduction = AxisIntervals::of(three(reductions)?);
    reduction.bootstrap_ci95 = Some(bootstrap);
    let difference = AxisIntervals::of(three(differences)?);
    let (rms, nu) = match metric {
        Metric::Rms => ((Some(reduction), Some(difference)), (None, None)),
        Metric::Nu => ((None, None), (Some(reduction), Some(difference))),
    };
    Some(PairedComparison {
        n: seeds.len(),
        seeds: seeds.to_vec(),
        rms_reduction_pct: rms.0,
        rms_difference_cm: rms.1,
        nu_reduction_pct: nu.0,
        nu_difference_deg: nu.1,
        p_value,
        reduction_p_value,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn student_t_quantiles_match_the_tables() {
        // Two-sided 95 % critical values from the standard tables.
        for (df, t) in [
            (1.0, 12.706_204_736),
            (2.0, 4.302_652_730),
            (4.0, 2.776_445_105),
            (9.0, 2.262_157_163),
            (29.0, 2.045_229_642),
            (1000.0, 1.962_339_081),
        ] {
            let q = student_t_quantile(0.975, df);
            assert!(close(q, t, 1e-6), "df {df}: {q} against {t}");
        }
        assert!(close(student_t_cdf(0.0, 7.0), 0.5, 1e-12));
        // df = 1 is the Cauchy distribution: P(T ≤ 1) = 3/4.
        assert!(close(student_t_cdf(1.0, 1.0), 0.75, 1e-10));
        assert!(close(student_t_cdf(-1.0, 1.0), 0.25, 1e-10));
    }

    #[test]
    fn the_paired_t_test_of_hand_computed_pairs() {
        // d = a − b = [1, 2, 3, 4, 5]: mean 3, s = √2.5, se = √0.5, t = 3/√0.5 = 4.2426 on 4
        // degrees of freedom: two-sided p = 0.013 24 (tables); interval 3 ± 2.7764·0.7071.
        let b = [10.0, 10.0, 10.0, 10.0, 10.0];
        let a = [11.0, 12.0, 13.0, 14.0, 15.0];
        let t = paired_t(&a, &b).expect("five pairs");
        assert_eq!(t.n, 5);
        assert!(close(t.difference.mean, 3.0, 1e-12));
        let half = 2.776_445_105 * 0.5_f64.sqrt();
        assert!(close(t.difference.low, 3.0 - half, 1e-6), "{t:?}");
        assert!(close(t.difference.high, 3.0 + half, 1e-6), "{t:?}");
        assert!(close(t.p_value, 0.013_236, 2e-6), "{t:?}");
        // The order matters only for the sign.
        let back = paired_t(&b, &a).expect("five pairs");
        assert!(close(back.difference.mean, -3.0, 1e-12) && close(back.p_value, t.p_value, 1e-12));
        assert!(
            paired_t(&a[..1], &b[..1]).is_none(),
            "one pair has no spread"
        );
        assert!(paired_t(&a, &b[..4]).is_none());
        let same = paired_t(&a, &a).expect("pairs");
        assert!(close(same.p_value, 1.0, 0.0));
    }

    #[test]
    fn the_bootstrap_interval_is_reproducible_and_brackets_the_mean() {
        let r = reductions_pct(&[1.0, 2.0, 1.5, 0.5, 1.2], &[2.0, 2.0, 2.0, 1.0, 1.0])
            .expect("positive baselines");
        for (got, want) in r.iter().zip([50.0, 0.0, 25.0, 50.0, -20.0]) {
            assert!(close(*got, want, 1e-12), "{r:?}");
        }
        let i = bootstrap_mean(&r, 7).expect("values");
        assert!(close(i.mean, 21.0, 1e-12));
        assert!(i.low < i.mean && i.mean < i.high, "{i:?}");
        // Within the sample's range, and about mean ± 1.96 s/√n (s = 30.5: ± 26.7).
        assert!(i.low >= -20.0 && i.high <= 50.0, "{i:?}");
        assert!(
            close(i.high - i.low, 2.0 * 1.96 * 30.5 / 5_f64.sqrt(), 15.0),
            "{i:?}"
        );
        assert_eq!(
            bootstrap_mean(&r, 7),
            Some(i),
            "the same seed, the same interval"
        );
        assert!(
            reductions_pct(&[1.0], &[0.0]).is_none(),
            "no reduction of a zero baseline"
        );
    }

    #[test]
    fn the_papers_reduction_intervals_follow_from_its_means_and_esds() {
        // The paper's hover (n = 5) and circle (n = 3) rows, MRAC+EKF against benchmark+EKF;
        // expected values computed independently (Simpson-integrated t density, bisection).
        let p = |mean, esd, n| Published { mean, esd, n };
        let cases = [
            (p(2.32, 0.60, 5), p(2.74, 0.63, 5), [-15.0, 15.3, 45.6]),
            (p(0.87, 0.39, 5), p(1.54, 0.26, 5), [12.6, 43.5, 74.4]),
            (p(0.13, 0.03, 5), p(0.20, 0.02, 5), [16.7, 35.0, 53.3]),
            (p(3.36, 0.07, 3), p(3.54, 0.26, 3), [-10.7, 5.1, 20.9]),
            (p(1.32, 0.17, 3), p(2.09, 0.19, 3), [20.2, 36.8, 53.5]),
            (p(0.25, 0.04, 3), p(0.35, 0.07, 3), [-1.3, 28.6, 58.5]),
        ];
        for (c, b, [low, mean, high]) in cases {
            let i = reduction_interval_from_published(c, b).expect("two runs or more");
            assert!(
                close(i.low, low, 0.06) && close(i.mean, mean, 0.06) && close(i.high, high, 0.06),
                "{c:?} vs {b:?}: {i:?}"
            );
        }
        assert!(reduction_interval_from_published(p(1.0, 0.1, 1), p(2.0, 0.1, 5)).is_none());
    }

    #[test]
    fn wilson_intervals_of_hand_computed_proportions() {
        // 0 of 30: [0, 0.1135]; 5 of 60: [0.0361, 0.1807] (the score interval's formula).
        let none = wilson(0, 30).expect("n > 0");
        assert!(
            none.low == 0.0 && close(none.high, 0.113_513, 1e-5),
            "{none:?}"
        );
        let five = wilson(5, 60).expect("n > 0");
        assert!(close(five.mean, 5.0 / 60.0, 1e-12));
        assert!(
            close(five.low, 0.036_09, 1e-4) && close(five.high, 0.180_68, 1e-4),
            "{five:?}"
        );
        assert!(wilson(0, 0).is_none() && wilson(3, 2).is_none());
    }
}
