//! The dashboard's own performance, measured inside the app: time per frame and per section
//! (p95 over the frames of the last [`WINDOW_MS`]), frames per second, and the time from page
//! load to the first telemetry drawn.

use crate::ring::Ring;

/// Frames older than this leave the statistics, ms.
const WINDOW_MS: f64 = 10_000.0;
/// At most this many frames are kept (60 fps over the window, with room).
const FRAMES: usize = 1200;

/// One frame's figures, ms.
#[expect(clippy::struct_field_names, reason = "every figure is in milliseconds")]
#[derive(Debug, Clone, Copy, Default)]
struct FrameRecord {
    start_ms: f64,
    /// The app's code: panels, viewer and plots.
    app_ms: f64,
    /// Panels, 3D viewer, plots.
    sections_ms: [f64; 3],
    /// eframe's figure for the whole previous frame (logic, layout, tessellation, paint).
    whole_ms: Option<f64>,
}

/// Frame timing.
pub struct Perf {
    frames: Ring<FrameRecord>,
    open: FrameRecord,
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

fn p95(mut v: Vec<f64>) -> f64 {
    controller::metrics::quantile(&mut v, 0.95).unwrap_or(0.0)
}

impl Perf {
    /// Empty statistics.
    #[must_use]
    pub fn new() -> Self {
        Self {
            frames: Ring::new(FRAMES),
            open: FrameRecord::default(),
            first_telemetry_ms: None,
        }
    }

    /// Records the time of one section (0 panels, 1 viewer, 2 plots) of the open frame.
    pub fn section(&mut self, i: usize, ms: f64) {
        self.open.sections_ms[i] = ms;
    }

    /// Closes the frame whose app code started at `start_ms` and took `app_ms`, with eframe's
    /// figure for the whole previous frame (`whole_s`, s) when it has one.
    pub fn frame(&mut self, start_ms: f64, app_ms: f64, whole_s: Option<f64>) {
        self.open.start_ms = start_ms;
        self.open.app_ms = app_ms;
        self.open.whole_ms = whole_s.map(|s| s * 1e3);
        self.frames.push(self.open);
        self.open = FrameRecord::default();
    }

    fn recent(&self) -> impl Iterator<Item = &FrameRecord> {
        let newest = self.frames.last().map_or(0.0, |f| f.start_ms);
        self.frames.since(move |f| f.start_ms >= newest - WINDOW_MS)
    }

    /// 95th percentile of the app's time per frame, ms.
    #[must_use]
    pub fn cpu_p95_ms(&self) -> f64 {
        p95(self.recent().map(|f| f.app_ms).collect())
    }

    /// 95th percentile of eframe's whole frame (app code, tessellation, paint submission), ms.
    #[must_use]
    pub fn whole_p95_ms(&self) -> f64 {
        p95(self.recent().filter_map(|f| f.whole_ms).collect())
    }

    /// 95th percentiles of the panels, viewer and plots, ms.
    #[must_use]
    pub fn sections_p95_ms(&self) -> [f64; 3] {
        [0, 1, 2].map(|i| p95(self.recent().map(|f| f.sections_ms[i]).collect()))
    }

    /// Frames per second over the window.
    #[must_use]
    pub fn fps(&self) -> f64 {
        let starts: Vec<f64> = self.recent().map(|f| f.start_ms).collect();
        match (starts.first(), starts.last()) {
            (Some(a), Some(b)) if b > a => (starts.len() - 1) as f64 * 1000.0 / (b - a),
            _ => 0.0,
        }
    }
}
