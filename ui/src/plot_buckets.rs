//! The plots' decimated lines, kept between frames. Every plotted value of a sample (a *channel*,
//! in display units) is folded once, when the sample arrives, into a bucket of a fixed width in
//! absolute time that keeps the channel's minimum and maximum. A frame then only reads the
//! buckets in its window: at most two points per bucket and channel, whatever the telemetry rate
//! and the window length, and no spike is lost.
//!
//! Buckets are aligned to multiples of their width, so they stay valid while the window slides;
//! the width is chosen from a ladder of powers of √2 (at least as many buckets as screen
//! columns, at most √2 times as many) so that dragging the window slider or resizing the page
//! rebuilds the cache only when the width moves to another rung.

use std::collections::VecDeque;

use protocol::TelemetrySample;

use crate::ring::Ring;

/// The plot channels: every component of the telemetry record's plotted fields, in record
/// order (`TelemetrySample::FIELDS`), in display units.
pub mod channel {
    use protocol::TelemetrySample;
    use protocol::record::Unit;
    use protocol::telemetry::TelemetryField;

    /// Number of channels.
    pub const COUNT: usize = TelemetrySample::PLOT_CHANNELS;

    /// The channel of component `part` of `field` (a compile error in a `const` when the field
    /// is not plotted or has no such part).
    #[must_use]
    pub const fn of(field: TelemetryField, part: usize) -> usize {
        TelemetrySample::plot_channel(field, part)
    }

    /// Each channel's unit, as the record declares it.
    pub const UNITS: [Unit; COUNT] = {
        let mut out = [Unit::None; COUNT];
        let fields = TelemetrySample::FIELDS;
        let (mut i, mut c) = (0, 0);
        while i < fields.len() {
            if fields[i].plotted {
                let mut k = 0;
                while k < fields[i].width {
                    out[c] = fields[i].unit;
                    c += 1;
                    k += 1;
                }
            }
            i += 1;
        }
        out
    };

    /// The channels that are angles (shown unwrapped, in degrees).
    pub const ANGLES: [bool; COUNT] = {
        let mut out = [false; COUNT];
        let mut c = 0;
        while c < COUNT {
            out[c] = matches!(UNITS[c], Unit::Radian);
            c += 1;
        }
        out
    };

    /// Each channel's factor from SI to its display unit.
    pub(crate) const SCALES: [f32; COUNT] = {
        let mut out = [1.0; COUNT];
        let mut c = 0;
        while c < COUNT {
            out[c] = UNITS[c].display().0;
            c += 1;
        }
        out
    };
}

/// The plotted values of one sample, in display units (see [`channel`]).
#[must_use]
pub fn channels(s: &TelemetrySample) -> [f32; channel::COUNT] {
    let mut c = s.plot_values();
    for (x, scale) in c.iter_mut().zip(channel::SCALES) {
        *x *= scale;
    }
    c
}

/// A channel's extremes inside one bucket: times as offsets from the bucket's start, s.
#[derive(Debug, Clone, Copy)]
struct Extremes {
    lo_dt: f32,
    lo: f32,
    hi_dt: f32,
    hi: f32,
}

/// One bucket: `[index · width, (index + 1) · width)`.
#[derive(Debug, Clone)]
struct Bucket {
    index: i64,
    channels: [Extremes; channel::COUNT],
}

/// The decimated channels of a ring of samples.
#[derive(Debug, Clone, Default)]
pub struct ColumnCache {
    width_s: f64,
    buckets: VecDeque<Bucket>,
    /// Samples pushed into the ring so far that have been folded in.
    folded: u64,
    /// Buckets rebuilt from scratch so far (for tests and the debug overlay).
    rebuilds: u64,
    /// The newest sample folded in: its time, s, and channels. Lines end on it, so a live plot
    /// reaches the present rather than its last bucket's extremes.
    newest: Option<(f64, [f32; channel::COUNT])>,
    /// The angle channels' previous values as recorded (wrapped to ±180°), and the whole turns
    /// added to them so far: an angle is followed through ±180° instead of jumping by a turn.
    unwrap: Option<([f32; channel::COUNT], [f32; channel::COUNT])>,
}

/// One turn in the angles' display unit, degrees.
const TURN_DEG: f32 = 360.0;

/// The ladder rung for `window_s` over `columns` columns: the largest power of √2 (in seconds)
/// not above `window_s / columns`.
#[must_use]
pub fn bucket_width_s(window_s: f64, columns: usize) -> f64 {
    let target = window_s / columns.max(1) as f64;
    let rung = (target.log2() * 2.0).floor();
    (rung / 2.0).exp2()
}

impl ColumnCache {
    /// An empty cache.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Bucket width in force, s.
    #[must_use]
    pub fn width_s(&self) -> f64 {
        self.width_s
    }

    /// Times the cache was rebuilt from the whole ring.
    #[must_use]
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }

    /// Folds in what `samples` received since the last call, for a window of `window_s` shown
    /// over `columns` screen columns. Rebuilds from the whole ring when the bucket width changes
    /// or the ring lost samples the cache has not seen.
    pub fn update(&mut self, samples: &Ring<TelemetrySample>, window_s: f64, columns: usize) {
        let width = bucket_width_s(window_s, columns);
        let total = samples.dropped() + samples.len() as u64;
        let fresh = total.saturating_sub(self.folded);
        let rebuild = width.to_bits() != self.width_s.to_bits()
            || total < self.folded
            || fresh > samples.len() as u64;
        if rebuild {
            self.width_s = width;
            self.buckets.clear();
            self.unwrap = None;
            self.rebuilds += 1;
            for s in samples.iter() {
                self.fold(s);
            }
        } else {
            #[expect(clippy::cast_possible_truncation, reason = "fresh ≤ the ring's length")]
            for s in samples.iter().skip(samples.len() - fresh as usize) {
                self.fold(s);
            }
        }
        self.folded = total;
        if let Some(oldest) = samples.iter().next() {
            let first = self.index_of(oldest.time_s);
            while self.buckets.front().is_some_and(|b| b.index < first) {
                self.buckets.pop_front();
            }
        }
    }

    #[expect(clippy::cast_possible_truncation, reason = "a bucket index")]
    fn index_of(&self, t_s: f64) -> i64 {
        (t_s / self.width_s).floor() as i64
    }

    fn fold(&mut self, s: &TelemetrySample) {
        let index = self.index_of(s.time_s);
        #[expect(
            clippy::cast_possible_truncation,
            reason = "an offset inside one bucket"
        )]
        let dt = (s.time_s - index as f64 * self.width_s) as f32;
        let values = self.unwrapped(channels(s));
        self.newest = Some((s.time_s, values));
        match self.buckets.back_mut() {
            Some(b) if b.index == index => {
                for (e, &y) in b.channels.iter_mut().zip(&values) {
                    if y < e.lo {
                        (e.lo_dt, e.lo) = (dt, y);
                    }
                    if y > e.hi {
                        (e.hi_dt, e.hi) = (dt, y);
                    }
                }
            }
            back => {
                if back.is_some_and(|b| b.index > index) {
                    // Time went backwards (a new station): the old buckets no longer line up.
                    self.buckets.clear();
                }
                self.buckets.push_back(Bucket {
                    index,
                    channels: values.map(|y| Extremes {
                        lo_dt: dt,
                        lo: y,
                        hi_dt: dt,
                        hi: y,
                    }),
                });
            }
        }
    }

    /// `values` with each angle moved by whole turns to within half a turn of its previous
    /// value.
    fn unwrapped(&mut self, mut values: [f32; channel::COUNT]) -> [f32; channel::COUNT] {
        let (previous, turns) = self.unwrap.get_or_insert((values, [0.0; channel::COUNT]));
        for c in (0..channel::COUNT).filter(|&c| channel::ANGLES[c]) {
            let step = values[c] - previous[c];
            if step > 0.5 * TURN_DEG {
                turns[c] -= TURN_DEG;
            } else if step < -0.5 * TURN_DEG {
                turns[c] += TURN_DEG;
            }
            previous[c] = values[c];
            values[c] += turns[c];
        }
        values
    }

    /// The decimated line of `channel` over `[start_s, end_s]`, in time order, including the
    /// bucket on either side so that the line reaches the plot's edges, and ending on the newest
    /// sample when it is in the window.
    #[must_use]
    pub fn line(&self, channel: usize, start_s: f64, end_s: f64) -> Vec<[f64; 2]> {
        if self.buckets.is_empty() || channel >= channel::COUNT {
            return Vec::new();
        }
        let (first, last) = (self.index_of(start_s) - 1, self.index_of(end_s) + 1);
        let from = self.buckets.partition_point(|b| b.index < first);
        let to = self.buckets.partition_point(|b| b.index <= last);
        let mut out = Vec::with_capacity(2 * (to - from));
        for b in self.buckets.range(from..to) {
            let t0 = b.index as f64 * self.width_s;
            let e = b.channels[channel];
            let lo = [t0 + f64::from(e.lo_dt), f64::from(e.lo)];
            let hi = [t0 + f64::from(e.hi_dt), f64::from(e.hi)];
            match e.lo_dt.partial_cmp(&e.hi_dt) {
                Some(std::cmp::Ordering::Less) => out.extend([lo, hi]),
                Some(std::cmp::Ordering::Greater) => out.extend([hi, lo]),
                _ => out.push(lo),
            }
        }
        if let Some((t, values)) = self.newest
            && t <= end_s + self.width_s
            && out.last().is_some_and(|p| p[0] < t)
        {
            out.push([t, f64::from(values[channel])]);
        }
        out
    }
}

#[cfg(test)]
#[expect(clippy::float_cmp, reason = "exact values carried through unchanged")]
mod tests {
    use super::*;
    use protocol::FlightState;
    use protocol::telemetry::TelemetryField;

    const POSITION_X: usize = channel::of(TelemetryField::position_m, 0);

    fn sample(tick: u64, x_m: f32) -> TelemetrySample {
        let mut s = crate::testing::sample(tick, tick as f64 * 2e-3, FlightState::Flying, x_m, 0.0);
        s.desired_rpy_rad = [0.0, 0.0, 10_f32.to_radians()];
        s.thrust_n = 0.000_93;
        s
    }

    /// 500 Hz samples of x = sin(t) m.
    fn ring(n: u64, capacity: usize) -> Ring<TelemetrySample> {
        let mut r = Ring::new(capacity);
        for i in 0..n {
            #[expect(clippy::cast_possible_truncation)]
            r.push(sample(i, (i as f64 * 2e-3).sin() as f32));
        }
        r
    }

    #[test]
    fn the_plot_channels_are_the_records_float_fields_in_order_and_units() {
        let mut s = sample(3, 0.25);
        // A distinct value in every float of the record, set through its JSON key.
        let mut json = serde_json::to_value(s).unwrap();
        let mut marker = 1.0_f32;
        for f in TelemetrySample::FIELDS.iter().filter(|f| f.plotted) {
            let values: Vec<f32> = (0..f.width).map(|k| marker + k as f32).collect();
            marker += 10.0;
            json[f.name] = if f.width == 1 {
                serde_json::json!(values[0])
            } else {
                serde_json::json!(values)
            };
        }
        s = serde_json::from_value(json.clone()).unwrap();
        let c = channels(&s);
        let mut expected = Vec::new();
        for (field, k) in protocol::record::plot_channels(TelemetrySample::FIELDS) {
            let v = &json[field.name];
            let si = v.get(k).unwrap_or(v).as_f64().unwrap();
            #[expect(clippy::cast_possible_truncation)]
            expected.push((si as f32 * field.unit.display().0, field.unit));
        }
        assert_eq!(expected.len(), channel::COUNT);
        for (i, (value, unit)) in expected.into_iter().enumerate() {
            assert_eq!(channel::UNITS[i], unit, "channel {i}");
            assert!(
                (c[i] - value).abs() <= 1e-3 * value.abs(),
                "channel {i}: {} vs {value}",
                c[i]
            );
        }
    }

    #[test]
    fn channels_are_in_display_units() {
        let c = channels(&sample(0, 0.25));
        assert!((c[POSITION_X] - 25.0).abs() < 1e-5);
        assert!((c[channel::of(TelemetryField::position_error_m, 0)] + 25.0).abs() < 1e-5);
        assert!((c[channel::of(TelemetryField::thrust_n, 0)] - 930.0).abs() < 1e-2);
        let yaw = c[channel::of(TelemetryField::desired_rpy_rad, 2)];
        assert!((yaw - 10.0).abs() < 1e-3, "a 10° yaw reads 10°: {yaw}");
    }

    #[test]
    fn bucket_width_is_a_power_of_root_two_giving_one_to_root_two_buckets_per_column() {
        for (window, columns) in [(30.0, 450), (5.0, 300), (60.0, 1000), (12.5, 77)] {
            let w = bucket_width_s(window, columns);
            let buckets = window / w;
            assert!(
                buckets >= columns as f64 && buckets < columns as f64 * 2.0_f64.sqrt() + 1e-9,
                "{window} s over {columns}: {buckets}"
            );
            let rung = w.log2() * 2.0;
            assert!((rung - rung.round()).abs() < 1e-9);
        }
        assert_eq!(bucket_width_s(30.0, 450), bucket_width_s(30.2, 452));
    }

    #[test]
    fn a_window_yields_at_most_two_points_per_bucket_in_time_order_and_keeps_spikes() {
        let mut r = ring(15_000, 30_000);
        let mut spiked = sample(15_000, 0.0);
        spiked.position_m[0] = 3.0;
        r.push(spiked);
        for i in 15_001..15_500 {
            r.push(sample(i, 0.0));
        }
        let mut cache = ColumnCache::new();
        cache.update(&r, 30.0, 450);
        let line = cache.line(POSITION_X, 1.0, 31.0);
        let buckets = 30.0 / cache.width_s();
        assert!(
            line.len() as f64 <= 2.0 * (buckets + 3.0) + 1.0,
            "{}",
            line.len()
        );
        assert!(line.windows(2).all(|w| w[0][0] < w[1][0]), "time order");
        assert!(
            line.contains(&[30.0, 300.0]),
            "the 3-m spike at t = 30 s survives"
        );
        let (lo, hi) = line.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
            (lo.min(p[1]), hi.max(p[1]))
        });
        assert!(
            (lo + 100.0).abs() < 0.01 && (hi - 300.0).abs() < 1e-3,
            "{lo} {hi}"
        );
        assert!(line.first().unwrap()[0] < 1.0, "reaches the left edge");
        assert_eq!(
            line.last().unwrap()[0],
            r.last().unwrap().time_s,
            "ends on the newest sample"
        );
    }

    #[test]
    fn incremental_folding_equals_a_rebuild_and_old_buckets_leave_with_the_ring() {
        let mut r = ring(100, 5_000);
        let mut cache = ColumnCache::new();
        cache.update(&r, 10.0, 400);
        for i in 100..9_000 {
            #[expect(clippy::cast_possible_truncation)]
            r.push(sample(i, (i as f64 * 2e-3).sin() as f32));
            if i % 37 == 0 {
                cache.update(&r, 10.0, 400);
            }
        }
        cache.update(&r, 10.0, 400);
        assert_eq!(cache.rebuilds(), 1, "sliding never rebuilds");
        let mut fresh = ColumnCache::new();
        fresh.update(&r, 10.0, 400);
        for c in [
            POSITION_X,
            channel::of(TelemetryField::position_error_m, 0),
            channel::of(TelemetryField::thrust_n, 0),
        ] {
            assert_eq!(cache.line(c, 0.0, 20.0), fresh.line(c, 0.0, 20.0));
        }
        let oldest = r.iter().next().unwrap().time_s;
        let first = cache.line(POSITION_X, 0.0, 20.0)[0][0];
        assert!(
            first >= oldest - cache.width_s(),
            "{first} vs ring start {oldest}"
        );
        cache.update(&r, 20.0, 400);
        assert_eq!(cache.rebuilds(), 2, "a new width rebuilds");
    }

    #[test]
    fn time_going_backwards_starts_the_buckets_afresh() {
        let mut r = ring(2_000, 10_000);
        let mut cache = ColumnCache::new();
        cache.update(&r, 10.0, 400);
        for i in 0..500 {
            r.push(sample(i, 0.5));
        }
        cache.update(&r, 10.0, 400);
        let line = cache.line(POSITION_X, 0.0, 10.0);
        assert!(
            line.iter().all(|p| p[1] == 50.0),
            "only the new station's data"
        );
    }

    #[test]
    fn a_roll_through_plus_minus_180_degrees_is_followed_not_drawn_as_spikes() {
        const ROLL: usize = channel::of(TelemetryField::attitude_rpy_rad, 0);
        let mut r = Ring::new(100);
        for (k, roll_deg) in [170.0_f32, 178.0, -178.0, -170.0, 178.0]
            .into_iter()
            .enumerate()
        {
            let mut s = sample(k as u64, 0.0);
            s.attitude_rpy_rad = [roll_deg.to_radians(), 0.0, 0.0];
            r.push(s);
        }
        let mut cache = ColumnCache::new();
        // One sample per bucket: the line is the samples themselves.
        cache.update(&r, 0.01, 1000);
        let line: Vec<f64> = cache.line(ROLL, 0.0, 1.0).iter().map(|p| p[1]).collect();
        let expected = [170.0, 178.0, 182.0, 190.0, 178.0];
        // (The line ends on the newest sample again.)
        assert!(line.len() >= expected.len(), "{line:?}");
        for (got, want) in line.iter().zip(expected) {
            assert!((got - want).abs() < 1e-3, "{line:?}");
        }
    }
}
