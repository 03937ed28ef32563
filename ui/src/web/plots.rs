//! The plots (egui_plot): linked time axes, a window of 5–60 s, pause and scroll back, min/max
//! decimation per screen column. Units at this edge: cm, degrees, µN, µN·m, µs.

use eframe::egui;
use egui_plot::{Legend, Line, Plot, PlotPoints};
use protocol::TelemetrySample;
use protocol::api::LoopTiming;

use crate::decimate::min_max_series;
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
        }
    }
}

fn quat_rpy_deg(q: [f32; 4]) -> [f64; 3] {
    let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        f64::from(q[0]),
        f64::from(q[1]),
        f64::from(q[2]),
        f64::from(q[3]),
    ));
    controller::math::quat::euler_zyx(&q)
        .map(f64::to_degrees)
        .into()
}

/// One plotted value of a sample.
type F<'a> = Box<dyn Fn(&TelemetrySample) -> f64 + 'a>;
/// The same, over the window's references.
type Y<'a> = Box<dyn Fn(&&TelemetrySample) -> f64 + 'a>;
/// A named line.
type Series<'a> = (&'a str, F<'a>);

impl Plots {
    /// Controls and every plot.
    #[expect(clippy::too_many_lines, reason = "the plot list reads as a table")]
    pub fn show(&mut self, ui: &mut egui::Ui, state: &DashState) {
        let now = state.latest().map_or(0.0, |s| s.time_s);
        ui.horizontal(|ui| {
            ui.label("window");
            ui.add(egui::Slider::new(&mut self.window_s, 5.0..=MAX_WINDOW_S).suffix(" s"));
            if ui
                .button(if self.paused { "▶ live" } else { "⏸ pause" })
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
        let window: Vec<&TelemetrySample> = state
            .samples
            .since(|s| s.time_s >= start - 0.1)
            .take_while(|s| s.time_s <= end + 0.1)
            .collect();
        let cm = |i: usize| move |s: &TelemetrySample| f64::from(s.position_m[i]) * 100.0;
        let ref_cm = |i: usize| move |s: &TelemetrySample| f64::from(s.reference_m[i]) * 100.0;
        let err_cm = |i: usize| {
            move |s: &TelemetrySample| f64::from(s.reference_m[i] - s.position_m[i]) * 100.0
        };
        let fad_un = |i: usize| move |s: &TelemetrySample| f64::from(s.adaptive_force_n[i]) * 1e6;
        let rpy =
            |i: usize| move |s: &TelemetrySample| f64::from(s.attitude_rpy_rad[i]).to_degrees();
        let rpy_d = |i: usize| move |s: &TelemetrySample| quat_rpy_deg(s.desired_attitude_wxyz)[i];
        let rate = |i: usize| move |s: &TelemetrySample| f64::from(s.rate_rad_s[i]).to_degrees();
        let rate_d =
            |i: usize| move |s: &TelemetrySample| f64::from(s.desired_rate_rad_s[i]).to_degrees();
        let torque = |i: usize| move |s: &TelemetrySample| f64::from(s.torque_nm[i]) * 1e6;
        let axes = ["x", "y", "z"];
        let angles = ["roll", "pitch", "yaw"];
        let mut plots: Vec<(String, Vec<Series>)> = Vec::new();
        for (i, axis) in axes.iter().enumerate() {
            plots.push((
                format!("position {axis} (cm)"),
                vec![
                    ("measured", Box::new(cm(i)) as F),
                    ("reference", Box::new(ref_cm(i))),
                ],
            ));
        }
        plots.push((
            "position error r_d − r (cm)".to_owned(),
            (0..3)
                .map(|i| (axes[i], Box::new(err_cm(i)) as F))
                .collect(),
        ));
        plots.push((
            "adaptive force f_ad (µN)".to_owned(),
            (0..3)
                .map(|i| (axes[i], Box::new(fad_un(i)) as F))
                .collect(),
        ));
        for (i, angle) in angles.iter().enumerate() {
            plots.push((
                format!("{angle} (deg)"),
                vec![
                    ("actual", Box::new(rpy(i)) as F),
                    ("desired", Box::new(rpy_d(i))),
                ],
            ));
        }
        plots.push((
            "body rate, estimated and desired (deg/s)".to_owned(),
            (0..3)
                .flat_map(|i| {
                    [
                        (angles[i], Box::new(rate(i)) as F),
                        (
                            ["roll desired", "pitch desired", "yaw desired"][i],
                            Box::new(rate_d(i)) as F,
                        ),
                    ]
                })
                .collect(),
        ));
        plots.push((
            "thrust (µN)".to_owned(),
            vec![(
                "thrust",
                Box::new(|s: &TelemetrySample| f64::from(s.thrust_n) * 1e6) as F,
            )],
        ));
        plots.push((
            "torque (µN·m)".to_owned(),
            (0..3)
                .map(|i| (axes[i], Box::new(torque(i)) as F))
                .collect(),
        ));
        // Only the plots in view are built: one scrolled out of sight costs nothing.
        let row = PLOT_HEIGHT + 24.0;
        let rows = plots.len() + 1;
        #[expect(clippy::cast_precision_loss, reason = "a dozen rows")]
        let total = row * rows as f32;
        egui::ScrollArea::vertical().show_viewport(ui, |ui, viewport| {
            ui.set_height(total);
            let top = ui.min_rect().top();
            for i in 0..rows {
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
                    if let Some((title, series)) = plots.get(i) {
                        plot(ui, title, &window, series, (start, end));
                    } else {
                        self.timing_plot(ui, (start, end));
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
    window: &[&TelemetrySample],
    series: &[Series],
    (start, end): (f64, f64),
) {
    // One min/max pair per two pixels is as much as a line can show.
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "pixel columns"
    )]
    let columns = (ui.available_width() / 2.0).max(50.0) as usize;
    ui.label(egui::RichText::new(title).small().strong());
    Plot::new(title)
        .height(PLOT_HEIGHT)
        .link_axis(egui::Id::unique("time"), [true, false])
        .link_cursor(egui::Id::unique("time"), [true, false])
        .legend(Legend::default())
        .show(ui, |p| {
            p.set_plot_bounds_x(start..=end);
            let wrapped: Vec<Y> = series
                .iter()
                .map(|(_, f)| Box::new(move |s: &&TelemetrySample| f(s)) as Y)
                .collect();
            let ys: Vec<&dyn Fn(&&TelemetrySample) -> f64> =
                wrapped.iter().map(AsRef::as_ref).collect();
            let lines = min_max_series(window, |s| s.time_s, &ys, start, end, columns);
            for (k, ((name, _), points)) in series.iter().zip(lines).enumerate() {
                p.line(
                    Line::new(*name, PlotPoints::from(points))
                        .color(COLORS[k % COLORS.len()])
                        .width(1.5),
                );
            }
        });
}
