//! The plots (egui_plot): linked time axes, a window of 5–60 s, pause and scroll back, min/max
//! decimation per screen column. Units at this edge: cm, degrees, µN, µN·m, µs; each plot shows
//! record channels in the display unit of the record's declared unit.

use egui_plot::{Legend, Line, Plot, PlotPoints};
use protocol::api::LoopTiming;

use protocol::telemetry::TelemetryField;

use crate::plot_buckets::{ColumnCache, channel};
use crate::ring::Ring;
use crate::state::{DashState, MAX_WINDOW_S};

/// Height of one plot, px.
const PLOT_HEIGHT: f32 = 110.0;

const COLORS: [egui::Color32; 6] = [
    egui::Color32::from_rgb(240, 90, 90),
    egui::Color32::from_rgb(90, 210, 90),
    egui::Color32::from_rgb(100, 150, 255),
    egui::Color32::from_rgb(255, 170, 170),
    egui::Color32::from_rgb(170, 240, 170),
    egui::Color32::from_rgb(170, 200, 255),
];

/// Plot settings and the loop-timing history.
pub struct Plots {
    /// Window length, s.
    pub window_s: f64,
    /// Frozen at `end_s`.
    pub paused: bool,
    /// End of the window while paused, s.
    pub end_s: f64,
    /// Loop timing over time (flight time, figures).
    pub timing: Ring<(f64, LoopTiming)>,
    /// The decimated telemetry channels.
    pub columns: ColumnCache,
    /// The state's restarts the caches were built for.
    restarts: u64,
}

impl Default for Plots {
    fn default() -> Self {
        Self::new()
    }
}

impl Plots {
    /// 30-s window, live.
    #[must_use]
    pub fn new() -> Self {
        Self {
            window_s: 30.0,
            paused: false,
            end_s: 0.0,
            timing: Ring::new(600),
            columns: ColumnCache::new(),
            restarts: 0,
        }
    }
}

/// The plots, each a title and its named channels (see [`channel`]); the title's unit is the
/// channels' display unit.
const PLOTS: [(&str, &[(&str, usize)]); 12] = {
    use TelemetryField as F;
    const fn c(field: F, part: usize) -> usize {
        channel::of(field, part)
    }
    [
        (
            "position x",
            &[
                ("measured", c(F::position_m, 0)),
                ("reference", c(F::reference_m, 0)),
            ],
        ),
        (
            "position y",
            &[
                ("measured", c(F::position_m, 1)),
                ("reference", c(F::reference_m, 1)),
            ],
        ),
        (
            "position z",
            &[
                ("measured", c(F::position_m, 2)),
                ("reference", c(F::reference_m, 2)),
            ],
        ),
        (
            "position error r_d − r",
            &[
                ("x", c(F::position_error_m, 0)),
                ("y", c(F::position_error_m, 1)),
                ("z", c(F::position_error_m, 2)),
            ],
        ),
        (
            "adaptive force f_ad",
            &[
                ("x", c(F::adaptive_force_n, 0)),
                ("y", c(F::adaptive_force_n, 1)),
                ("z", c(F::adaptive_force_n, 2)),
            ],
        ),
        (
            "roll",
            &[
                ("actual", c(F::attitude_rpy_rad, 0)),
                ("desired", c(F::desired_rpy_rad, 0)),
            ],
        ),
        (
            "pitch",
            &[
                ("actual", c(F::attitude_rpy_rad, 1)),
                ("desired", c(F::desired_rpy_rad, 1)),
            ],
        ),
        (
            "yaw",
            &[
                ("actual", c(F::attitude_rpy_rad, 2)),
                ("desired", c(F::desired_rpy_rad, 2)),
            ],
        ),
        (
            "body rate, estimated and desired",
            &[
                ("roll", c(F::rate_rad_s, 0)),
                ("roll desired", c(F::desired_rate_rad_s, 0)),
                ("pitch", c(F::rate_rad_s, 1)),
                ("pitch desired", c(F::desired_rate_rad_s, 1)),
                ("yaw", c(F::rate_rad_s, 2)),
                ("yaw desired", c(F::desired_rate_rad_s, 2)),
            ],
        ),
        ("thrust", &[("thrust", c(F::thrust_n, 0))]),
        (
            "torque",
            &[
                ("x", c(F::torque_nm, 0)),
                ("y", c(F::torque_nm, 1)),
                ("z", c(F::torque_nm, 2)),
            ],
        ),
        ("loop timing", &[]),
    ]
};

/// The title of a plot of `series`, with the channels' display unit.
fn titled(title: &str, series: &[(&str, usize)]) -> String {
    match series.first() {
        Some((_, c)) => format!("{title} ({})", channel::UNITS[*c].display().1),
        None => title.to_owned(),
    }
}

impl Plots {
    /// Controls and every plot.
    pub fn show(&mut self, ui: &mut egui::Ui, state: &DashState) {
        let now = state.latest().map_or(0.0, |s| s.time_s);
        ui.horizontal(|ui| {
            ui.add(
                egui::Slider::new(&mut self.window_s, 5.0..=MAX_WINDOW_S)
                    .suffix(" s")
                    .text("window"),
            );
            if ui
                .button(if self.paused { "resume live" } else { "pause" })
                .clicked()
            {
                self.paused = !self.paused;
                self.end_s = now;
            }
            if self.paused {
                let oldest = state.samples.iter().next().map_or(now, |s| s.time_s);
                ui.add(
                    egui::Slider::new(&mut self.end_s, (oldest + self.window_s).min(now)..=now)
                        .text("scroll back"),
                );
            }
        });
        let end = if self.paused { self.end_s } else { now };
        let start = end - self.window_s;
        // One min/max pair per two pixels is as much as a line can show.
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "pixel columns"
        )]
        let columns = (ui.available_width() / 2.0).max(50.0) as usize;
        if state.restarts != self.restarts {
            // The telemetry started afresh (a replay's seek): so do the caches.
            self.restarts = state.restarts;
            self.columns = ColumnCache::new();
            self.timing.clear();
        }
        self.columns.update(&state.samples, self.window_s, columns);
        // Only the plots in view are built: one scrolled out of sight costs nothing.
        let row = PLOT_HEIGHT + 24.0;
        let rows = PLOTS.len();
        #[expect(clippy::cast_precision_loss, reason = "a dozen rows")]
        let total = row * rows as f32;
        egui::ScrollArea::vertical().show_viewport(ui, |ui, viewport| {
            ui.set_height(total);
            let top = ui.min_rect().top();
            for (i, (title, series)) in PLOTS.iter().enumerate() {
                #[expect(clippy::cast_precision_loss, reason = "a dozen rows")]
                let y = row * i as f32;
                if y + row < viewport.min.y || y > viewport.max.y {
                    continue;
                }
                let rect = egui::Rect::from_min_size(
                    egui::pos2(ui.min_rect().left(), top + y),
                    egui::vec2(ui.available_width(), row),
                );
                ui.scope_builder(egui::UiBuilder::new().max_rect(rect), |ui| {
                    if series.is_empty() {
                        self.timing_plot(ui, (start, end));
                    } else {
                        plot(
                            ui,
                            &titled(title, series),
                            &self.columns,
                            series,
                            (start, end),
                        );
                    }
                });
            }
        });
    }

    fn timing_plot(&self, ui: &mut egui::Ui, (start, end): (f64, f64)) {
        let pts = |f: fn(&LoopTiming) -> f64| -> Vec<[f64; 2]> {
            self.timing.iter().map(|(t, l)| [*t, f(l)]).collect()
        };
        Plot::new("loop timing")
            .height(PLOT_HEIGHT)
            .link_axis(egui::Id::unique("time"), [true, false])
            .legend(Legend::default())
            .show(ui, |p| {
                p.set_plot_bounds_x(start..=end);
                p.line(
                    Line::new(
                        "lateness p99 (µs)",
                        PlotPoints::from(pts(|l| l.lateness_p99_us)),
                    )
                    .color(COLORS[0]),
                );
                p.line(
                    Line::new("step max (µs)", PlotPoints::from(pts(|l| l.step_max_us)))
                        .color(COLORS[2]),
                );
                p.line(
                    Line::new(
                        "overruns / s",
                        PlotPoints::from(pts(|l| f64::from(l.overruns))),
                    )
                    .color(COLORS[1]),
                );
            });
        ui.label(egui::RichText::new("loop timing").small().weak());
    }
}

fn plot(
    ui: &mut egui::Ui,
    title: &str,
    columns: &ColumnCache,
    series: &[(&str, usize)],
    (start, end): (f64, f64),
) {
    ui.label(egui::RichText::new(title).small().strong());
    Plot::new(title)
        .height(PLOT_HEIGHT)
        .link_axis(egui::Id::unique("time"), [true, false])
        .link_cursor(egui::Id::unique("time"), [true, false])
        .legend(Legend::default())
        .show(ui, |p| {
            p.set_plot_bounds_x(start..=end);
            for (k, (name, c)) in series.iter().enumerate() {
                p.line(
                    Line::new(*name, PlotPoints::from(columns.line(*c, start, end)))
                        .color(COLORS[k % COLORS.len()])
                        .width(1.5),
                );
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_plot_shows_channels_of_one_unit_and_names_it() {
        for (title, series) in PLOTS {
            let units: Vec<_> = series.iter().map(|(_, c)| channel::UNITS[*c]).collect();
            assert!(
                units.windows(2).all(|w| w[0] == w[1]),
                "{title} mixes units"
            );
        }
        assert_eq!(titled(PLOTS[0].0, PLOTS[0].1), "position x (cm)");
        assert_eq!(titled(PLOTS[4].0, PLOTS[4].1), "adaptive force f_ad (µN)");
        assert_eq!(titled(PLOTS[5].0, PLOTS[5].1), "roll (deg)");
        assert_eq!(titled(PLOTS[10].0, PLOTS[10].1), "torque (µN·m)");
    }
}
