//! The loop's own timing figures over one window (DESIGN §3): step time, wake-up lateness,
//! overruns. Fixed-size buffers allocated at start-up; percentiles by in-place selection.

use std::time::Duration;

use protocol::api::LoopTiming;

/// Timing samples of the current window.
#[derive(Debug)]
pub struct TimingWindow {
    lateness_ns: Vec<u32>,
    step_ns: Vec<u32>,
    capacity: usize,
    overruns: u32,
    overruns_total: u64,
    paced: bool,
    speed: f64,
}

fn nanos(d: Duration) -> u32 {
    u32::try_from(d.as_nanos()).unwrap_or(u32::MAX)
}

/// The nearest-rank quantile `q` of nanosecond samples, reordering `v`; µs (0 when empty).
fn quantile_us(v: &mut [u32], q: f64) -> f64 {
    controller::metrics::nearest_rank(v, q, u32::cmp).map_or(0.0, |x| f64::from(x) * 1e-3)
}

impl TimingWindow {
    /// A window of `ticks` ticks.
    #[must_use]
    pub fn new(ticks: usize, paced: bool, speed: f64) -> Self {
        Self {
            lateness_ns: Vec::with_capacity(ticks),
            step_ns: Vec::with_capacity(ticks),
            capacity: ticks,
            overruns: 0,
            overruns_total: 0,
            paced,
            speed,
        }
    }

    /// Records one tick (never beyond the capacity: no reallocation).
    pub fn record(&mut self, lateness: Duration, step: Duration, overrun: bool) {
        if self.step_ns.len() < self.capacity {
            self.lateness_ns.push(nanos(lateness));
            self.step_ns.push(nanos(step));
        }
        if overrun {
            self.overruns += 1;
            self.overruns_total += 1;
        }
    }

    /// True when the window holds its ticks.
    #[must_use]
    pub fn is_full(&self) -> bool {
        self.step_ns.len() >= self.capacity
    }

    /// The window's figures; starts the next window.
    pub fn finish(&mut self, telemetry_drops_total: u64) -> LoopTiming {
        let ticks = u32::try_from(self.step_ns.len()).unwrap_or(u32::MAX);
        let max_us = |v: &[u32]| f64::from(v.iter().copied().max().unwrap_or(0)) * 1e-3;
        let figures = LoopTiming {
            ticks,
            step_median_us: quantile_us(&mut self.step_ns, 0.5),
            step_max_us: max_us(&self.step_ns),
            lateness_p50_us: quantile_us(&mut self.lateness_ns, 0.5),
            lateness_p99_us: quantile_us(&mut self.lateness_ns, 0.99),
            lateness_max_us: max_us(&self.lateness_ns),
            overruns: self.overruns,
            overruns_total: self.overruns_total,
            telemetry_drops_total,
            paced: self.paced,
            speed: self.speed,
        };
        self.lateness_ns.clear();
        self.step_ns.clear();
        self.overruns = 0;
        figures
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_reports_median_p99_and_max_of_what_it_recorded() {
        let mut w = TimingWindow::new(100, true, 1.0);
        for i in 1..=100_u64 {
            w.record(
                Duration::from_micros(i),
                Duration::from_micros(200 - i),
                i > 97,
            );
        }
        assert!(w.is_full());
        let t = w.finish(5);
        assert_eq!(t.ticks, 100);
        assert!(
            (t.lateness_p50_us - 51.0).abs() < 1e-9,
            "{}",
            t.lateness_p50_us
        );
        assert!(
            (t.lateness_p99_us - 99.0).abs() < 1e-9,
            "{}",
            t.lateness_p99_us
        );
        assert!((t.lateness_max_us - 100.0).abs() < 1e-9);
        assert!((t.step_max_us - 199.0).abs() < 1e-9);
        assert_eq!(
            (t.overruns, t.overruns_total, t.telemetry_drops_total),
            (3, 3, 5)
        );
        w.record(Duration::ZERO, Duration::ZERO, true);
        let t = w.finish(5);
        assert_eq!((t.ticks, t.overruns, t.overruns_total), (1, 1, 4));
    }
}
