//! The report's figures, in the spirit of the paper's Figs. 4–7, as PNG and SVG (plotters; the
//! PNG text is rasterised with a bundled font, so no system font is needed):
//!
//! * `<protocol>_3d` and `<protocol>_top`: run 0 of each configuration, true path and reference,
//!   in 3D and seen from above (cm);
//! * `<protocol>_fad`: the adaptive force f_ad over time (µN) for the MRAC configurations;
//! * `<protocol>_attitude`: roll, pitch, yaw over time (deg), actual and desired, MRAC+EKF;
//! * `rms_bars`: mean ± ESD RMS error per axis (cm), every configuration, both protocols;
//! * `robustness_cdf` (robustness study): the CDF of the lateral RMS error over the vehicles.

use std::error::Error;
use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::results::Results;
use crate::{Experiment, Outcomes, RunOutcome, TracePoint};

/// Font family name the figures use.
const FONT: &str = "sans-serif";
const SIZE_PX: (u32, u32) = (960, 640);
const COLOURS: [RGBColor; 4] = [
    RGBColor(0x1f, 0x77, 0xb4),
    RGBColor(0xd6, 0x27, 0x28),
    RGBColor(0x2c, 0xa0, 0x2c),
    RGBColor(0x94, 0x67, 0xbd),
];

type DrawResult = Result<(), Box<dyn Error>>;
/// Three values (one per axis) read off a trace point.
type Channel = dyn Fn(&TracePoint) -> [f64; 3];

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bundled font is valid; were registration ever to fail, the PNGs would lack text
        // rather than the experiment stopping.
        let _ = plotters::style::register_font(
            FONT,
            FontStyle::Normal,
            epaint_default_fonts::UBUNTU_LIGHT,
        );
    });
}

/// Draws one figure to `<dir>/<stem>.png` and `<dir>/<stem>.svg`.
macro_rules! both {
    ($dir:expr, $stem:expr, $draw:ident ( $($arg:expr),* )) => {{
        let png = $dir.join(format!("{}.png", $stem));
        let svg = $dir.join(format!("{}.svg", $stem));
        {
            let root = BitMapBackend::new(&png, SIZE_PX).into_drawing_area();
            $draw(&root, $($arg),*)?;
            root.present()?;
        }
        {
            let root = SVGBackend::new(&svg, SIZE_PX).into_drawing_area();
            $draw(&root, $($arg),*)?;
            root.present()?;
        }
    }};
}

/// The series legend every figure uses.
fn legend<'a, DB: DrawingBackend + 'a, CT: plotters::coord::CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    font_px: u32,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .label_font((FONT, font_px))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

fn cm(v: f64) -> f64 {
    100.0 * v
}

fn range(values: impl Iterator<Item = f64>, pad: f64) -> std::ops::Range<f64> {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
        (l.min(v), h.max(v))
    });
    if lo.is_finite() && hi.is_finite() {
        let margin = ((hi - lo) * 0.05).max(pad);
        (lo - margin)..(hi + margin)
    } else {
        -1.0..1.0
    }
}

fn traces<'a>(
    experiment: &Experiment,
    outcomes: &'a Outcomes,
    protocol: usize,
) -> Vec<&'a RunOutcome> {
    experiment
        .modes
        .iter()
        .filter_map(|m| {
            outcomes
                .runs
                .iter()
                .find(|o| o.protocol == protocol && o.run == 0 && o.mode == *m)
        })
        .collect()
}

fn in_window(o: &RunOutcome) -> impl Iterator<Item = &TracePoint> {
    let (a, b) = (o.times.window_start_s, o.times.window_end_s);
    o.trace.iter().filter(move |p| p.t_s >= a && p.t_s < b)
}

fn top_view<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    runs: &[&RunOutcome],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let pts = || runs.iter().flat_map(|o| in_window(o));
    let xr = range(
        pts().flat_map(|p| [cm(p.position_m.x), cm(p.reference_m.x)]),
        1.0,
    );
    let yr = range(
        pts().flat_map(|p| [cm(p.position_m.y), cm(p.reference_m.y)]),
        1.0,
    );
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 24))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(xr, yr)?;
    chart
        .configure_mesh()
        .x_desc("n1 (cm)")
        .y_desc("n2 (cm)")
        .draw()?;
    if let Some(first) = runs.first() {
        chart
            .draw_series(LineSeries::new(
                in_window(first).map(|p| (cm(p.reference_m.x), cm(p.reference_m.y))),
                BLACK.stroke_width(2),
            ))?
            .label("reference")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK));
    }
    for (i, o) in runs.iter().enumerate() {
        let c = COLOURS[i % COLOURS.len()];
        chart
            .draw_series(LineSeries::new(
                in_window(o).map(|p| (cm(p.position_m.x), cm(p.position_m.y))),
                c,
            ))?
            .label(o.mode.key())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c));
    }
    legend(&mut chart, 16)?;
    Ok(())
}

fn view_3d<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    runs: &[&RunOutcome],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let pts = || runs.iter().flat_map(|o| in_window(o));
    let xr = range(pts().map(|p| cm(p.position_m.x)), 1.0);
    let yr = range(pts().map(|p| cm(p.position_m.y)), 1.0);
    let zr = range(pts().map(|p| cm(p.position_m.z)), 1.0);
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 24))
        .margin(12)
        .build_cartesian_3d(xr, zr, yr)?;
    chart.with_projection(|mut p| {
        p.pitch = 0.35;
        p.yaw = 0.6;
        p.scale = 0.85;
        p.into_matrix()
    });
    chart.configure_axes().draw()?;
    if let Some(first) = runs.first() {
        chart.draw_series(LineSeries::new(
            in_window(first).map(|p| {
                (
                    cm(p.reference_m.x),
                    cm(p.reference_m.z),
                    cm(p.reference_m.y),
                )
            }),
            BLACK.stroke_width(2),
        ))?;
    }
    for (i, o) in runs.iter().enumerate() {
        let c = COLOURS[i % COLOURS.len()];
        chart
            .draw_series(LineSeries::new(
                in_window(o).map(|p| (cm(p.position_m.x), cm(p.position_m.z), cm(p.position_m.y))),
                c,
            ))?
            .label(o.mode.key())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c));
    }
    legend(&mut chart, 16)?;
    Ok(())
}

/// Three stacked time plots (one per axis) of `value(point)[axis]` for each run.
fn time_plots<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    unit: &str,
    labels: [&str; 3],
    runs: &[&RunOutcome],
    value: &Channel,
    desired: Option<&Channel>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (title_area, body) = root.split_vertically(40);
    title_area.titled(title, (FONT, 24))?;
    let panels = body.split_evenly((3, 1));
    for (axis, panel) in panels.iter().enumerate() {
        let tr = range(runs.iter().flat_map(|o| o.trace.iter().map(|p| p.t_s)), 0.0);
        let vr = range(
            runs.iter().flat_map(|o| {
                o.trace.iter().flat_map(|p| {
                    let d = desired.map_or(f64::NAN, |d| d(p)[axis]);
                    [value(p)[axis], d].into_iter().filter(|v| v.is_finite())
                })
            }),
            1e-3,
        );
        let mut chart = ChartBuilder::on(panel)
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(tr, vr)?;
        chart
            .configure_mesh()
            .x_desc(if axis == 2 { "t (s)" } else { "" })
            .y_desc(format!("{} ({unit})", labels[axis]))
            .draw()?;
        for (i, o) in runs.iter().enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            let s = chart.draw_series(LineSeries::new(
                o.trace.iter().map(|p| (p.t_s, value(p)[axis])),
                c,
            ))?;
            if axis == 0 {
                s.label(o.mode.key())
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], c));
            }
            if let Some(d) = desired {
                let s = chart.draw_series(LineSeries::new(
                    o.trace.iter().map(|p| (p.t_s, d(p)[axis])),
                    BLACK.mix(0.6),
                ))?;
                if axis == 0 && i == 0 {
                    s.label("desired")
                        .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.mix(0.6)));
                }
            }
        }
        if axis == 0 {
            legend(&mut chart, 14)?;
        }
    }
    Ok(())
}

fn rms_bars<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    experiment: &Experiment,
    results: &Results,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (title_area, body) = root.split_vertically(40);
    title_area.titled("RMS position error, mean ± ESD", (FONT, 24))?;
    let panels = body.split_evenly((1, experiment.protocols.len().max(1)));
    let n_modes = experiment.modes.len();
    for (panel, protocol) in panels.iter().zip(&experiment.protocols) {
        let Some(table) = results.protocols.get(protocol.name) else {
            continue;
        };
        let top = table
            .values()
            .flat_map(|r| {
                (0..3).map(move |a| r.rms_cm.mean[a] + r.rms_cm.esd.map_or(0.0, |e| e[a]))
            })
            .filter(|v| v.is_finite())
            .fold(0.0f64, f64::max)
            .max(1e-3)
            * 1.15;
        let mut chart = ChartBuilder::on(panel)
            .caption(protocol.name, (FONT, 20))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..3.0, 0.0..top)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(7)
            .x_label_formatter(&|x: &f64| {
                // Ticks at 0, 0.5, …, 3: name the axis at each group's centre.
                let names = ["n1", "n2", "n3"];
                let centre = (x - 0.5).round();
                let on_centre = (x - 0.5 - centre).abs() < 1e-9;
                [0.0, 1.0, 2.0]
                    .iter()
                    .position(|c| on_centre && (centre - c).abs() < 0.5)
                    .map_or_else(String::new, |i| names[i].to_owned())
            })
            .y_desc("cm")
            .draw()?;
        let width = 0.8 / n_modes as f64;
        for (m, mode) in experiment.modes.iter().enumerate() {
            let Some(r) = table.get(mode.key()) else {
                continue;
            };
            let c = COLOURS[m % COLOURS.len()];
            let x0 = |a: usize| a as f64 + 0.1 + width * m as f64;
            let s =
                chart.draw_series((0..3).filter(|a| r.rms_cm.mean[*a].is_finite()).map(|a| {
                    Rectangle::new(
                        [(x0(a), 0.0), (x0(a) + width * 0.9, r.rms_cm.mean[a])],
                        c.filled(),
                    )
                }))?;
            s.label(mode.key())
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], c.filled()));
            if let Some(esd) = r.rms_cm.esd {
                chart.draw_series((0..3).map(|a| {
                    let x = x0(a) + width * 0.45;
                    PathElement::new(
                        [
                            (x, r.rms_cm.mean[a] - esd[a]),
                            (x, r.rms_cm.mean[a] + esd[a]),
                        ],
                        BLACK.stroke_width(2),
                    )
                }))?;
            }
        }
        legend(&mut chart, 14)?;
    }
    Ok(())
}

/// The robustness study's CDF of the lateral RMS error over the vehicles, one panel per
/// protocol, one line per controller: the fraction of the vehicles that completed with at most
/// that error (failed vehicles are not in it; their count is in the legend).
fn robustness_cdf<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    experiment: &Experiment,
    summary: &crate::robustness::Summary,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (title_area, body) = root.split_vertically(40);
    title_area.titled(
        &format!("Lateral RMS error over {} vehicles (CDF)", summary.vehicles),
        (FONT, 24),
    )?;
    let panels = body.split_evenly((1, summary.protocols.len().max(1)));
    for (panel, (protocol, table)) in panels.iter().zip(&summary.protocols) {
        let right = table
            .values()
            .filter_map(|c| c.lateral_rms_sorted_cm.last().copied())
            .fold(0.0f64, f64::max)
            .max(1e-3)
            * 1.05;
        let mut chart = ChartBuilder::on(panel)
            .caption(protocol, (FONT, 20))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..right, 0.0..1.0)?;
        chart
            .configure_mesh()
            .x_desc("lateral RMS, cm")
            .y_desc("fraction of vehicles")
            .draw()?;
        for (m, mode) in experiment.modes.iter().enumerate() {
            let Some(c) = table.get(mode.key()) else {
                continue;
            };
            let colour = COLOURS[m % COLOURS.len()];
            let n = c
                .failure_rate
                .map_or(c.lateral_rms_sorted_cm.len(), |f| f.flown);
            let failed = c.failure_rate.map_or(0, |f| f.failed);
            // A step up of 1/n at each vehicle's error.
            let steps = c
                .lateral_rms_sorted_cm
                .iter()
                .enumerate()
                .flat_map(|(i, x)| {
                    let below = i as f64 / n as f64;
                    [(*x, below), (*x, below + 1.0 / n as f64)]
                });
            chart
                .draw_series(LineSeries::new(steps, colour.stroke_width(2)))?
                .label(format!("{} ({failed} failed)", mode.key()))
                .legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 16, y)], colour.stroke_width(2))
                });
        }
        legend(&mut chart, 14)?;
    }
    Ok(())
}

fn euler_deg(p: &TracePoint) -> [f64; 3] {
    [
        p.euler_rad.x.to_degrees(),
        p.euler_rad.y.to_degrees(),
        p.euler_rad.z.to_degrees(),
    ]
}

fn desired_euler_deg(p: &TracePoint) -> [f64; 3] {
    [
        p.desired_euler_rad.x.to_degrees(),
        p.desired_euler_rad.y.to_degrees(),
        p.desired_euler_rad.z.to_degrees(),
    ]
}

fn fad_micro_n(p: &TracePoint) -> [f64; 3] {
    [
        p.adaptive_force_n.x * 1e6,
        p.adaptive_force_n.y * 1e6,
        p.adaptive_force_n.z * 1e6,
    ]
}

/// Writes every figure into `dir`.
///
/// # Errors
/// When a file cannot be written or the backend fails.
pub fn write_all(
    dir: &Path,
    experiment: &Experiment,
    outcomes: &Outcomes,
    results: &Results,
) -> DrawResult {
    register_font();
    for (p, protocol) in experiment.protocols.iter().enumerate() {
        let runs = traces(experiment, outcomes, p);
        if runs.is_empty() {
            continue;
        }
        let name = protocol.name;
        both!(
            dir,
            format!("{name}_top"),
            top_view(&format!("{name}: top view (run 0)"), &runs)
        );
        both!(
            dir,
            format!("{name}_3d"),
            view_3d(&format!("{name}: 3D path (run 0)"), &runs)
        );
        let mrac: Vec<&RunOutcome> = runs
            .iter()
            .copied()
            .filter(|o| o.mode.controller == controller::flight::PositionController::Mrac)
            .collect();
        both!(
            dir,
            format!("{name}_fad"),
            time_plots(
                &format!("{name}: adaptive force f_ad (run 0)"),
                "µN",
                ["n1", "n2", "n3"],
                &mrac,
                &fad_micro_n,
                None
            )
        );
        let paper: Vec<&RunOutcome> = runs
            .iter()
            .copied()
            .filter(|o| o.mode == controller::flight::Mode::PAPER)
            .collect();
        both!(
            dir,
            format!("{name}_attitude"),
            time_plots(
                &format!("{name}: attitude, MRAC+EKF (run 0)"),
                "deg",
                ["roll", "pitch", "yaw"],
                &paper,
                &euler_deg,
                Some(&desired_euler_deg)
            )
        );
    }
    both!(dir, "rms_bars", rms_bars(experiment, results));
    if let Some(summary) = &results.robustness {
        both!(dir, "robustness_cdf", robustness_cdf(experiment, summary));
    }
    Ok(())
}
