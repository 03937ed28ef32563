//! The plots (egui_plot): a top-down x–y view of the flight against its reference, then
//! linked time plots with a window of 5–60 s, pause and scroll back, min/max decimation per
//! screen column. Units at this edge: cm, degrees, µN, µN·m, µs; each plot shows record
//! channels in the display unit of the record's declared unit, over at least that unit's
//! minimum span (so that sub-millimetre noise is not drawn full height) with at least three
//! ticks, the time axis labelled, angles unwrapped. Series are told apart by colour-blind-safe
//! colours (Okabe–Ito) *and* line styles, with the legend above the data; the measured position
//! is greyed while motion capture is lost, and a reference the vehicle does not follow (on the
//! ground, in a blind descent) is not drawn. The operator chooses the plots shown.

use egui_plot::{Legend, Line, LineStyle, Plot, PlotPoints, Polygon};
use protocol::api::LoopTiming;
use protocol::record::Unit;
use protocol::telemetry::TelemetryField;

use crate::plot_buckets::{ColumnCache, channel};
use crate::ring::Ring;
use crate::state::{DashState, MAX_WINDOW_S, reference_followed};

/// Height of one plot, px.
const PLOT_HEIGHT: f32 = 120.0;
/// Most points of each top-down line.
const TOP_DOWN_POINTS: usize = 1500;

/// Okabe–Ito's colour-blind-safe palette: vermillion, sky blue, bluish green, blue, orange,
/// reddish purple.
const COLORS: [egui::Color32; 6] = [
    egui::Color32::from_rgb(213, 94, 0),
    egui::Color32::from_rgb(86, 180, 233),
    egui::Color32::from_rgb(0, 158, 115),
    egui::Color32::from_rgb(0, 114, 178),
    egui::Color32::from_rgb(230, 159, 0),
    egui::Color32::from_rgb(204, 121, 167),
];
/// Stale data: motion capture lost.
const STALE: egui::Color32 = egui::Color32::from_rgba_premultiplied(90, 90, 90, 90);

/// How the `k`th of `n` series of a plot is drawn: colour, style, width, and the style's word
/// for the legend. Pairs (measured and reference, actual and desired) are solid and dashed;
/// three components are solid, dashed and dotted; six are three solid-dashed pairs.
fn series_style(k: usize, n: usize) -> (egui::Color32, LineStyle, f32, &'static str) {
    let solid = (LineStyle::Solid, 2.0, "");
    let dashed = (LineStyle::dashed_dense(), 1.6, " (dashed)");
    let dotted = (LineStyle::dotted_dense(), 1.6, " (dotted)");
    let (color, (style, width, word)) = match n {
        2 => [(COLORS[0], solid), (COLORS[1], dashed)][k],
        3 => [(COLORS[0], solid), (COLORS[2], dashed), (COLORS[3], dotted)][k],
        6 => {
            let pair = [COLORS[0], COLORS[2], COLORS[3]][k / 2];
            (pair, if k.is_multiple_of(2) { solid } else { dashed })
        }
        _ => (COLORS[k % COLORS.len()], solid),
    };
    (color, style, width, word)
}

/// The smallest span a plot of `unit` shows, in its display unit: noise below it is drawn as
/// noise, not stretched to the plot's height.
fn min_span(unit: Unit) -> f64 {
    match unit {
        // 1 cm, and 1 of a count, a time or a code.
        Unit::Metre | Unit::None | Unit::Second | Unit::Nanosecond => 1.0,
        // 2 cm/s, 2°.
        Unit::MetrePerSecond | Unit::Radian => 2.0,
        // 20 °/s, 20 µN.
        Unit::RadianPerSecond | Unit::Newton => 20.0,
        // 0.5 µN·m.
        Unit::NewtonMetre => 0.5,
        // 10 V.
        Unit::Volt => 10.0,
    }
}

/// The largest round step (1, 2, 2.5 or 5 times a power of ten) that cuts `span` into at
/// least three parts (so, into fewer than six).
#[must_use]
pub fn tick_step(span: f64) -> f64 {
    let decade = 10_f64.powf((span / 3.0).log10().floor());
    [5.0, 2.5, 2.0, 1.0]
        .into_iter()
        .map(|m| m * decade)
        .find(|s| span / s >= 3.0)
        .unwrap_or(decade)
}

/// Nearest two labelled ticks may be on the y axis, px (a small font's height and a gap): with
/// [`tick_step`]'s three to six parts, every tick of a plot's height is labelled.
const Y_LABEL_SPACING_PX: f32 = 14.0;

/// The y range a plot shows for data from `lo` to `hi`: at least `min` wide, centred on the
/// data, with a margin.
#[must_use]
pub fn y_range(lo: f64, hi: f64, min: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (-0.5 * min, 0.5 * min);
    }
    let span = ((hi - lo) * 1.1).max(min);
    let mid = 0.5 * (lo + hi);
    (mid - 0.5 * span, mid + 0.5 * span)
}

/// The spans of `[start, end]` in which `pick` holds for the samples, as `(from, to)` times.
fn spans(
    samples: &Ring<protocol::TelemetrySample>,
    (start, end): (f64, f64),
    pick: impl Fn(&protocol::TelemetrySample) -> bool,
) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut open: Option<f64> = None;
    let mut last_t = start;
    for s in samples.since(|s| s.time_s >= start) {
        if s.time_s > end {
            break;
        }
        match (pick(s), open) {
            (true, None) => open = Some(s.time_s),
            (false, Some(from)) => {
                out.push((from, s.time_s));
                open = None;
            }
            _ => {}
        }
        last_t = s.time_s;
    }
    if let Some(from) = open {
        out.push((from, last_t));
    }
    out
}

/// `points` cut into the runs that lie outside every span of `hide`.
fn outside(points: &[[f64; 2]], hide: &[(f64, f64)]) -> Vec<Vec<[f64; 2]>> {
    let hidden = |t: f64| hide.iter().any(|&(a, b)| t >= a && t <= b);
    let mut runs: Vec<Vec<[f64; 2]>> = Vec::new();
    let mut run = Vec::new();
    for p in points {
        if hidden(p[0]) {
            if !run.is_empty() {
                runs.push(std::mem::take(&mut run));
            }
        } else {
            run.push(*p);
        }
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs
}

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
    /// Which plots are shown (by their place in [`PLOTS`]).
    pub shown: [bool; PLOTS.len()],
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
            // The body rates and the loop timing are for looking into something.
            shown: PLOTS.map(|(title, _)| {
                title != "body rate, estimated and desired" && title != "loop timing"
            }),
        }
    }
}

/// What one time plot draws.
#[derive(Debug, Clone, Copy)]
pub enum PlotKind {
    /// Named channels (see [`channel`]) over time.
    Series(&'static [(&'static str, usize)]),
    /// The station's loop timing over time.
    Timing,
}

/// The plots, each a title and what it draws; a time plot's title gets its channels' display
/// unit.
pub const PLOTS: [(&str, PlotKind); 12] = {
    use TelemetryField as F;
    const fn c(field: F, part: usize) -> usize {
        channel::of(field, part)
    }
    [
        (
            "position x",
            PlotKind::Series(&[
                ("measured", c(F::position_m, 0)),
                ("reference", c(F::reference_m, 0)),
            ]),
        ),
        (
            "position y",
            PlotKind::Series(&[
                ("measured", c(F::position_m, 1)),
                ("reference", c(F::reference_m, 1)),
            ]),
        ),
        (
            "position z",
            PlotKind::Series(&[
                ("measured", c(F::position_m, 2)),
                ("reference", c(F::reference_m, 2)),
            ]),
        ),
        (
            "position error r_d - r",
            PlotKind::Series(&[
                ("x", c(F::position_error_m, 0)),
                ("y", c(F::position_error_m, 1)),
                ("z", c(F::position_error_m, 2)),
            ]),
        ),
        (
            "adaptive force f_ad",
            PlotKind::Series(&[
                ("x", c(F::adaptive_force_n, 0)),
                ("y", c(F::adaptive_force_n, 1)),
                ("z", c(F::adaptive_force_n, 2)),
            ]),
        ),
        (
            "roll",
            PlotKind::Series(&[
                ("actual", c(F::attitude_rpy_rad, 0)),
                ("desired", c(F::desired_rpy_rad, 0)),
            ]),
        ),
        (
            "pitch",
            PlotKind::Series(&[
                ("actual", c(F::attitude_rpy_rad, 1)),
                ("desired", c(F::desired_rpy_rad, 1)),
            ]),
        ),
        (
            "yaw",
            PlotKind::Series(&[
                ("actual", c(F::attitude_rpy_rad, 2)),
                ("desired", c(F::desired_rpy_rad, 2)),
            ]),
        ),
        (
            "body rate, estimated and desired",
            PlotKind::Series(&[
                ("roll", c(F::rate_rad_s, 0)),
                ("roll desired", c(F::desired_rate_rad_s, 0)),
                ("pitch", c(F::rate_rad_s, 1)),
                ("pitch desired", c(F::desired_rate_rad_s, 1)),
                ("yaw", c(F::rate_rad_s, 2)),
                ("yaw desired", c(F::desired_rate_rad_s, 2)),
            ]),
        ),
        ("thrust", PlotKind::Series(&[("thrust", c(F::thrust_n, 0))])),
        (
            "torque",
            PlotKind::Series(&[
                ("x", c(F::torque_nm, 0)),
                ("y", c(F::torque_nm, 1)),
                ("z", c(F::torque_nm, 2)),
            ]),
        ),
        ("loop timing", PlotKind::Timing),
    ]
};

/// The title of a time plot of `series`, with the channels' display unit.
fn titled(title: &str, series: &[(&str, usize)]) -> String {
    match series.first() {
        Some((_, c)) => format!("{title} ({})", channel::UNITS[*c].display().1),
        None => title.to_owned(),
    }
}

/// What every time plot of one frame shares: the window, the spans in which motion capture was
/// lost and in which the reference was not followed.
struct Frame {
    window: (f64, f64),
    lost: Vec<(f64, f64)>,
    unfollowed: Vec<(f64, f64)>,
}

impl Frame {
    fn of(state: &DashState, window: (f64, f64)) -> Self {
        let stale_s = state.mocap_stale_s();
        Self {
            window,
            // Before the first frame nothing is lost yet.
            lost: spans(&state.samples, window, |s| {
                s.mocap_age_s.is_some_and(|a| f64::from(a) > stale_s)
            }),
            unfollowed: spans(&state.samples, window, |s| {
                !reference_followed(s.state, s.failsafe)
            }),
        }
    }
}

impl Plots {
    /// Controls and every plot chosen.
    pub fn show(&mut self, ui: &mut egui::Ui, state: &DashState) {
        let now = state.latest().map_or(0.0, |s| s.time_s);
        self.controls(ui, state, now);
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
        let frame = Frame::of(state, (start, end));
        // Only the plots in view are built: one scrolled out of sight costs nothing.
        let rows: Vec<(usize, f32)> = PLOTS
            .iter()
            .enumerate()
            .filter(|(i, _)| self.shown[*i])
            .map(|(i, _)| (i, PLOT_HEIGHT + 44.0))
            .collect();
        let total: f32 = rows.iter().map(|(_, h)| h).sum();
        egui::ScrollArea::vertical().show_viewport(ui, |ui, viewport| {
            ui.set_height(total);
            let top = ui.min_rect().top();
            let mut y = 0.0;
            for (i, row) in rows {
                let (title, kind) = PLOTS[i];
                let visible = y + row >= viewport.min.y && y <= viewport.max.y;
                let rect = egui::Rect::from_min_size(
                    egui::pos2(ui.min_rect().left(), top + y),
                    egui::vec2(ui.available_width(), row),
                );
                y += row;
                if !visible {
                    continue;
                }
                ui.scope_builder(egui::UiBuilder::new().max_rect(rect), |ui| match kind {
                    PlotKind::Timing => self.timing_plot(ui, (start, end)),
                    PlotKind::Series(series) => {
                        plot(ui, &titled(title, series), &self.columns, series, &frame);
                    }
                });
            }
        });
    }

    /// The window, pause and scroll back, and which plots are shown.
    fn controls(&mut self, ui: &mut egui::Ui, state: &DashState, now: f64) {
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
            ui.menu_button("plots shown", |ui| {
                for (i, (title, _)) in PLOTS.iter().enumerate() {
                    ui.checkbox(&mut self.shown[i], *title);
                }
            });
        });
    }

    fn timing_plot(&self, ui: &mut egui::Ui, (start, end): (f64, f64)) {
        let pts = |f: fn(&LoopTiming) -> f64| -> Vec<[f64; 2]> {
            self.timing.iter().map(|(t, l)| [*t, f(l)]).collect()
        };
        ui.label(egui::RichText::new("loop timing").small().strong());
        Plot::new("loop timing")
            .height(PLOT_HEIGHT)
            .link_axis(egui::Id::unique("time"), [true, false])
            .x_axis_label("flight time (s)")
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
                        .color(COLORS[1])
                        .style(LineStyle::dashed_dense()),
                );
                p.line(
                    Line::new(
                        "overruns / s",
                        PlotPoints::from(pts(|l| f64::from(l.overruns))),
                    )
                    .color(COLORS[2])
                    .style(LineStyle::dotted_dense()),
                );
            });
    }
}

/// The plot's title and its legend, above the data: each series in its colour, with its line
/// style in words.
fn legend_row(
    ui: &mut egui::Ui,
    title: &str,
    names: &[&str],
    extra: Option<(&str, egui::Color32)>,
) {
    ui.horizontal(|ui| {
        ui.label(egui::RichText::new(title).small().strong());
        for (k, name) in names.iter().enumerate() {
            let (color, _, _, word) = series_style(k, names.len());
            ui.label(
                egui::RichText::new(format!("{name}{word}"))
                    .small()
                    .color(color),
            );
        }
        if let Some((text, color)) = extra {
            ui.label(egui::RichText::new(text).small().color(color));
        }
    });
}

fn plot(
    ui: &mut egui::Ui,
    title: &str,
    columns: &ColumnCache,
    series: &[(&str, usize)],
    frame: &Frame,
) {
    let (start, end) = frame.window;
    let unit = series
        .first()
        .map_or(Unit::None, |(_, c)| channel::UNITS[*c]);
    // A measured position is stale while motion capture is lost.
    let measured = series.iter().any(|(name, _)| *name == "measured");
    let lost = if measured { frame.lost.as_slice() } else { &[] };
    let lines: Vec<Vec<Vec<[f64; 2]>>> = series
        .iter()
        .map(|(name, c)| {
            let points = columns.line(*c, start, end);
            if *name == "reference" {
                outside(&points, &frame.unfollowed)
            } else {
                vec![points]
            }
        })
        .collect();
    let (lo, hi) = lines
        .iter()
        .flatten()
        .flatten()
        .filter(|p| p[0] >= start && p[0] <= end && p[1].is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p[1]), hi.max(p[1]))
        });
    let (y_lo, y_hi) = y_range(lo, hi, min_span(unit));
    let names: Vec<&str> = series.iter().map(|(n, _)| *n).collect();
    let extra = (!lost.is_empty()).then_some(("grey: motion capture lost", egui::Color32::GRAY));
    legend_row(ui, title, &names, extra);
    Plot::new(title)
        .height(PLOT_HEIGHT)
        .link_axis(egui::Id::unique("time"), [true, false])
        .link_cursor(egui::Id::unique("time"), [true, false])
        .x_axis_label("flight time (s)")
        .custom_y_axes(vec![
            egui_plot::AxisHints::new_y()
                .label_spacing(Y_LABEL_SPACING_PX..=Y_LABEL_SPACING_PX + 2.0),
        ])
        .y_grid_spacer(egui_plot::uniform_grid_spacer(move |_| {
            let step = tick_step(y_hi - y_lo);
            [step / 5.0, step, step * 5.0]
        }))
        .show(ui, |p| {
            p.set_plot_bounds_x(start..=end);
            p.set_plot_bounds_y(y_lo..=y_hi);
            for &(a, b) in lost {
                p.polygon(
                    Polygon::new(
                        "motion capture lost",
                        vec![[a, y_lo], [b, y_lo], [b, y_hi], [a, y_hi]],
                    )
                    .fill_color(STALE)
                    .stroke(egui::Stroke::NONE)
                    .allow_hover(false),
                );
            }
            for (k, (runs, name)) in lines.into_iter().zip(&names).enumerate() {
                let (color, style, width, _) = series_style(k, names.len());
                for run in runs {
                    p.line(
                        Line::new(*name, PlotPoints::from(run))
                            .color(color)
                            .style(style)
                            .width(width),
                    );
                }
            }
        });
}

impl Plots {
    /// The flight seen from above: the measured position and the reference over the plots'
    /// window, on equal axes, with the geofence (beside the 3D view).
    pub fn top_down(&self, ui: &mut egui::Ui, state: &DashState) {
        let now = state.latest().map_or(0.0, |s| s.time_s);
        let end = if self.paused { self.end_s } else { now };
        top_down(
            ui,
            state,
            (end - self.window_s, end),
            ui.available_height() - 40.0,
        );
    }
}

fn top_down(ui: &mut egui::Ui, state: &DashState, (start, end): (f64, f64), height: f32) {
    let in_window: Vec<&protocol::TelemetrySample> = state
        .samples
        .since(|s| s.time_s >= start)
        .filter(|s| s.time_s <= end)
        .collect();
    let every = in_window.len().div_ceil(TOP_DOWN_POINTS).max(1);
    let cm = |v: [f32; 3]| [f64::from(v[0]) * 100.0, f64::from(v[1]) * 100.0];
    let measured: Vec<[f64; 2]> = in_window
        .iter()
        .step_by(every)
        .map(|s| cm(s.position_m))
        .collect();
    // The reference only where the vehicle follows it, in runs.
    let mut reference: Vec<Vec<[f64; 2]>> = vec![Vec::new()];
    for s in in_window.iter().step_by(every) {
        if reference_followed(s.state, s.failsafe) {
            if let Some(run) = reference.last_mut() {
                run.push(cm(s.reference_m));
            }
        } else if reference.last().is_some_and(|r| !r.is_empty()) {
            reference.push(Vec::new());
        }
    }
    let lost = state.mocap_lost_for_s().is_some();
    legend_row(
        ui,
        "top-down x-y (cm)",
        &["measured", "reference"],
        lost.then_some((
            "motion capture lost: the position is the last measured",
            egui::Color32::GRAY,
        )),
    );
    Plot::new("top-down")
        .height(height.max(80.0))
        .data_aspect(1.0)
        .x_axis_label("x (cm)")
        .y_axis_label("y (cm)")
        .show(ui, |p| {
            if let Some((lo, hi)) = super::status_bar::geofence(state) {
                let (x0, y0) = (f64::from(lo[0]) * 100.0, f64::from(lo[1]) * 100.0);
                let (x1, y1) = (f64::from(hi[0]) * 100.0, f64::from(hi[1]) * 100.0);
                p.line(
                    Line::new(
                        "geofence",
                        PlotPoints::from(vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]]),
                    )
                    .color(egui::Color32::from_rgb(150, 70, 50))
                    .style(LineStyle::dashed_loose())
                    .allow_hover(false),
                );
            }
            let (mc, ms, mw, _) = series_style(0, 2);
            let measured_color = if lost { egui::Color32::GRAY } else { mc };
            p.line(
                Line::new("measured", PlotPoints::from(measured))
                    .color(measured_color)
                    .style(ms)
                    .width(mw),
            );
            let (rc, rs, rw, _) = series_style(1, 2);
            for run in reference.into_iter().filter(|r| !r.is_empty()) {
                p.line(
                    Line::new("reference", PlotPoints::from(run))
                        .color(rc)
                        .style(rs)
                        .width(rw),
                );
            }
            if let Some(s) = state.latest() {
                p.points(
                    egui_plot::Points::new("now", vec![cm(s.position_m)])
                        .radius(4.0)
                        .color(measured_color),
                );
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::FlightState;

    fn series(i: usize) -> &'static [(&'static str, usize)] {
        match PLOTS[i].1 {
            PlotKind::Series(s) => s,
            PlotKind::Timing => &[],
        }
    }

    #[test]
    fn every_plot_shows_channels_of_one_unit_and_names_it() {
        for (i, (title, _)) in PLOTS.iter().enumerate() {
            let units: Vec<_> = series(i).iter().map(|(_, c)| channel::UNITS[*c]).collect();
            assert!(
                units.windows(2).all(|w| w[0] == w[1]),
                "{title} mixes units"
            );
        }
        assert_eq!(titled(PLOTS[0].0, series(0)), "position x (cm)");
        assert_eq!(titled(PLOTS[4].0, series(4)), "adaptive force f_ad (µN)");
        assert_eq!(titled(PLOTS[5].0, series(5)), "roll (deg)");
        assert_eq!(titled(PLOTS[10].0, series(10)), "torque (µN·m)");
    }

    #[test]
    fn sub_millimetre_noise_is_drawn_inside_a_centimetre_with_at_least_three_ticks() {
        // z hovering at 10 cm with 0.02 cm of noise.
        let (lo, hi) = y_range(9.99, 10.01, min_span(Unit::Metre));
        assert!((hi - lo - 1.0).abs() < 1e-12, "{lo}..{hi}");
        assert!((0.5 * (lo + hi) - 10.0).abs() < 1e-12);
        // A large swing is shown whole, with a margin.
        let (lo, hi) = y_range(-20.0, 20.0, 1.0);
        assert!(lo < -20.0 && hi > 20.0);
        for span in [0.013, 1.0, 1.1, 2.0, 7.3, 44.0, 360.0, 1e4] {
            let step = tick_step(span);
            assert!(span / step >= 3.0, "{span}: step {step}");
            assert!(span / step < 6.0, "{span}: step {step} is too fine");
            let mantissa = step / 10_f64.powf(step.log10().floor());
            assert!(
                [1.0, 2.0, 2.5, 5.0]
                    .iter()
                    .any(|m| (mantissa - m).abs() < 1e-9),
                "{step}"
            );
        }
    }

    #[test]
    fn series_are_told_apart_by_line_style_as_well_as_colour() {
        for n in [2, 3, 6] {
            let styles: Vec<_> = (0..n).map(|k| series_style(k, n)).collect();
            for a in 0..n {
                for b in a + 1..n {
                    let (ca, sa, ..) = styles[a];
                    let (cb, sb, ..) = styles[b];
                    assert!(ca != cb || sa != sb, "{n} series: {a} and {b} look alike");
                }
            }
            if n == 2 {
                assert_ne!(
                    styles[0].1, styles[1].1,
                    "measured and reference differ in style"
                );
            }
        }
    }

    #[test]
    fn stale_spans_are_found_and_a_reference_not_followed_is_cut_out() {
        let mut r = Ring::new(100);
        for k in 0..10_u64 {
            let state = if k < 6 {
                FlightState::Flying
            } else {
                FlightState::Failsafe
            };
            let mut s = crate::testing::sample(k, k as f64, state, 0.0, 0.0);
            if k >= 6 {
                s.failsafe = Some(protocol::FailsafeReason::MocapStale);
                s.mocap_age_s = Some(1.0);
            }
            r.push(s);
        }
        let lost = spans(&r, (0.0, 20.0), |s| s.mocap_age_s.is_some_and(|a| a > 0.05));
        assert_eq!(lost, [(6.0, 9.0)]);
        let unfollowed = spans(&r, (0.0, 20.0), |s| {
            !reference_followed(s.state, s.failsafe)
        });
        assert_eq!(unfollowed, [(6.0, 9.0)]);
        let points: Vec<[f64; 2]> = (0..10).map(|k| [f64::from(k), 1.0]).collect();
        let runs = outside(&points, &unfollowed);
        assert_eq!(runs.len(), 1);
        assert_eq!(runs[0].last(), Some(&[5.0, 1.0]));
    }
}
