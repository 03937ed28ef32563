//! The dashboard's own performance, measured inside the app: CPU time per frame and per section
//! (p95 over the last frames), frames per second, and the time from page load to the first
//! telemetry drawn.

use crate::ring::Ring;

/// Frames kept for the statistics.
const FRAMES: usize = 240;

/// Frame timing.
#[expect(clippy::struct_field_names, reason = "every figure is in milliseconds")]
pub struct Perf {
    cpu_ms: Ring<f64>,
    /// CPU time of the panels, the 3D viewer and the plots, per frame, ms.
    sections_ms: [Ring<f64>; 3],
    starts_ms: Ring<f64>,
    /// Page load → first telemetry drawn, ms.
    pub first_telemetry_ms: Option<f64>,
}

/// `performance.now()`, ms since the page loaded.
#[must_use]
pub fn now_ms() -> f64 {
    web_sys::window()
        .and_then(|w| w.performance())
        .map_or(0.0, |p| p.now())
}

fn p95(ring: &Ring<f64>) -> f64 {
    let mut v: Vec<f64> = ring.iter().copied().collect();
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "an index"
    )]
    let i = ((v.len() - 1) as f64 * 0.95).round() as usize;
    v[i]
}

impl Perf {
    /// Empty statistics.
    #[must_use]
    pub fn new() -> Self {
        Self {
            cpu_ms: Ring::new(FRAMES),
            sections_ms: [Ring::new(FRAMES), Ring::new(FRAMES), Ring::new(FRAMES)],
            starts_ms: Ring::new(FRAMES),
            first_telemetry_ms: None,
        }
    }

    /// Records one frame that started at `start_ms` and took `cpu_ms`.
    pub fn frame(&mut self, start_ms: f64, cpu_ms: f64) {
        self.cpu_ms.push(cpu_ms);
        self.starts_ms.push(start_ms);
    }

    /// Records the time of one section (0 panels, 1 viewer, 2 plots) of this frame.
    pub fn section(&mut self, i: usize, ms: f64) {
        self.sections_ms[i].push(ms);
    }

    /// 95th percentile of the CPU time per frame, ms.
    #[must_use]
    pub fn cpu_p95_ms(&self) -> f64 {
        p95(&self.cpu_ms)
    }

    /// 95th percentiles of the panels, viewer and plots, ms.
    #[must_use]
    pub fn sections_p95_ms(&self) -> [f64; 3] {
        [0, 1, 2].map(|i| p95(&self.sections_ms[i]))
    }

    /// Frames per second over the kept frames.
    #[must_use]
    pub fn fps(&self) -> f64 {
        match (self.starts_ms.iter().next(), self.starts_ms.last()) {
            (Some(a), Some(b)) if b > a => (self.starts_ms.len() - 1) as f64 * 1000.0 / (b - a),
            _ => 0.0,
        }
    }
}
