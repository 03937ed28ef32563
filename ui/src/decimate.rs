//! Min/max decimation for plots: at most two points per screen column, the column's minimum and
//! maximum in time order, so that full-rate data never makes a frame slow yet no spike is lost.

/// Decimates `points` (sorted by x) inside `[x0, x1]` to at most `2 · columns` points, keeping
/// for each of `columns` equal x-bins its lowest and its highest point (in x order), plus the
/// first point before and after the window so that lines reach the edges.
#[must_use]
pub fn min_max(points: &[[f64; 2]], x0: f64, x1: f64, columns: usize) -> Vec<[f64; 2]> {
    let y = |p: &[f64; 2]| p[1];
    min_max_series(points, |p| p[0], &[&y], x0, x1, columns)
        .pop()
        .unwrap_or_default()
}

/// [`min_max`] for several series over the same items in one pass: `x` gives each item's time
/// (sorted), `ys` the series' values. Returns one decimated line per series.
#[expect(clippy::needless_range_loop, reason = "`point` takes the item's index")]
pub fn min_max_series<T>(
    items: &[T],
    x: impl Fn(&T) -> f64,
    ys: &[&dyn Fn(&T) -> f64],
    x0: f64,
    x1: f64,
    columns: usize,
) -> Vec<Vec<[f64; 2]>> {
    let columns = columns.max(1);
    let start = items.partition_point(|p| x(p) < x0);
    let end = items.partition_point(|p| x(p) <= x1);
    let mut out: Vec<Vec<[f64; 2]>> = ys
        .iter()
        .map(|_| Vec::with_capacity(2 * columns + 2))
        .collect();
    let point = |i: usize, k: usize| [x(&items[i]), ys[k](&items[i])];
    if start > 0 {
        for (k, line) in out.iter_mut().enumerate() {
            line.push(point(start - 1, k));
        }
    }
    if end - start <= 2 * columns {
        for i in start..end {
            for (k, line) in out.iter_mut().enumerate() {
                line.push(point(i, k));
            }
        }
    } else {
        let width = (x1 - x0) / columns as f64;
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "a bin index in [0, columns)"
        )]
        let bin_of = |t: f64| (((t - x0) / width).max(0.0) as usize).min(columns - 1);
        // Per series: (index of min, min, index of max, max) of the open bin.
        let mut acc: Vec<(usize, f64, usize, f64)> = vec![(0, 0.0, 0, 0.0); ys.len()];
        let mut bin = usize::MAX;
        let flush = |acc: &[(usize, f64, usize, f64)], out: &mut [Vec<[f64; 2]>]| {
            for (k, (lo, _, hi, _)) in acc.iter().enumerate() {
                let (a, b) = if lo <= hi { (*lo, *hi) } else { (*hi, *lo) };
                out[k].push(point(a, k));
                if b != a {
                    out[k].push(point(b, k));
                }
            }
        };
        for i in start..end {
            let b = bin_of(x(&items[i]));
            if b != bin {
                if bin != usize::MAX {
                    flush(&acc, &mut out);
                }
                bin = b;
                for (k, a) in acc.iter_mut().enumerate() {
                    let y = ys[k](&items[i]);
                    *a = (i, y, i, y);
                }
                continue;
            }
            for (k, a) in acc.iter_mut().enumerate() {
                let y = ys[k](&items[i]);
                if y < a.1 {
                    (a.0, a.1) = (i, y);
                }
                if y > a.3 {
                    (a.2, a.3) = (i, y);
                }
            }
        }
        if bin != usize::MAX {
            flush(&acc, &mut out);
        }
    }
    if end < items.len() {
        for (k, line) in out.iter_mut().enumerate() {
            line.push(point(end, k));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(n: usize) -> Vec<[f64; 2]> {
        (0..n)
            .map(|i| [i as f64 * 0.002, (i as f64 * 0.01).sin()])
            .collect()
    }

    #[test]
    fn output_is_bounded_by_two_points_per_column_plus_the_edges() {
        let s = series(30_000);
        let d = min_max(&s, 10.0, 40.0, 500);
        assert!(d.len() <= 1002, "{}", d.len());
        assert!(d.windows(2).all(|w| w[0][0] <= w[1][0]), "time order kept");
    }

    #[test]
    fn every_spike_survives_decimation() {
        let mut s = series(30_000);
        s[12_345][1] = 50.0;
        s[23_456][1] = -50.0;
        let d = min_max(&s, 0.0, 60.0, 300);
        assert!(d.contains(&s[12_345]) && d.contains(&s[23_456]));
    }

    #[test]
    fn several_series_decimated_in_one_pass_each_keep_their_own_extremes() {
        let mut s = series(20_000);
        s[7_000][1] = 9.0;
        let id = |p: &[f64; 2]| p[1];
        let neg = |p: &[f64; 2]| -p[1];
        let lines = min_max_series(&s, |p| p[0], &[&id, &neg], 5.0, 35.0, 300);
        assert!(lines[0].contains(&[s[7_000][0], 9.0]));
        assert!(
            lines[1].contains(&[s[7_000][0], -9.0]),
            "the negated series keeps its minimum"
        );
        assert_eq!(lines[0].len(), lines[1].len());
        assert!(lines[0].len() <= 602);
    }

    #[test]
    fn sparse_data_passes_through_unchanged() {
        let s = series(100);
        let d = min_max(&s, 0.05, 0.1, 400);
        let inside: Vec<_> = s
            .iter()
            .filter(|p| p[0] >= 0.05 && p[0] <= 0.1)
            .copied()
            .collect();
        assert_eq!(&d[1..d.len() - 1], inside.as_slice());
        assert!(min_max(&[], 0.0, 1.0, 10).is_empty());
    }
}
