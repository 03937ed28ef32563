//! Criterion benchmark of one dashboard frame on the host, without the browser: the panels, the
//! top-down view and every plot laid out by egui and tessellated, after ten minutes of 500-Hz
//! telemetry from a simulated circle flight (the paper scenario) and ten minutes of events (a
//! loop-overrun warning every 10 s, parameter changes), so that anything that grows with flight
//! time shows. Eight new samples arrive before each frame, as at 60 fps. The 3D viewer (wgpu)
//! is not in it.

use std::hint::black_box;

use controller::flight::{FlightConfig, Mode};
use controller::trajectory::Trajectory;
use criterion::{Criterion, criterion_group, criterion_main};
use protocol::TelemetrySample;
use sim::scenario::Scenario;
use sim::simulation::Simulation;
use ui::state::DashState;
use ui::view::plots::Plots;
use ui::view::{Actions, panels};

/// 60 s of telemetry at 500 Hz (every fourth 2-kHz tick) of the paper's circle.
fn flight() -> Vec<TelemetrySample> {
    let mut sim = Simulation::new(
        FlightConfig::paper(),
        Mode::PAPER,
        Trajectory::paper_circle(),
        &Scenario::paper(),
        7,
    )
    .expect("the paper scenario");
    sim.arm_and_take_off().expect("take off");
    (0..120_000)
        .map(|_| sim.step())
        .step_by(4)
        .map(|s| TelemetrySample::from_flight(&s.flight, 0, Some(&s.truth)))
        .collect()
}

fn dashboard_frame(c: &mut Criterion) {
    let samples = flight();
    let (history, live) = samples.split_at(samples.len() / 2);
    let mut state = DashState {
        schema: protocol::ParamSchemaEntry::all(),
        params: controller::params::ParamSet::defaults()
            .iter()
            .map(|(k, v)| (k.to_owned(), v))
            .collect(),
        operator: true,
        ..DashState::default()
    };
    // Ten minutes: the minute of flight ten times over, later each time.
    let minute_s = samples.last().map_or(60.0, |s| s.time_s) - samples[0].time_s;
    let mut seq = 0;
    for lap in 0..10 {
        let offset_s = f64::from(lap) * minute_s;
        for s in history.iter().chain(live) {
            let mut s = *s;
            s.time_s += offset_s;
            state.samples.push(s);
        }
        for k in 0..6 {
            seq += 1;
            let ev = serde_json::json!({"type": "event", "event": {"seq": seq, "tick": 10,
                "time_s": offset_s + 10.0 * f64::from(k), "unix_ms": 1_797_591_492_000_u64 + seq * 10_000,
                "who": "loop", "type": "warning",
                "message": format!("{} loop overruns in the last 10 s", 100 + seq)}});
            state.apply_text(&ev.to_string()).expect("an event");
            seq += 1;
            let ev = serde_json::json!({"type": "event", "event": {"seq": seq, "tick": 10,
                "time_s": offset_s + 10.0 * f64::from(k) + 1.0, "unix_ms": 1_797_591_492_000_u64 + seq * 10_000,
                "who": "rest 127.0.0.1:1", "type": "params_changed",
                "changes": [{"key": "position.kp_xy", "old": 0.018, "new": 0.02}]}});
            state.apply_text(&ev.to_string()).expect("an event");
        }
    }
    let live: Vec<TelemetrySample> = live
        .iter()
        .map(|s| {
            let mut s = *s;
            s.time_s += 10.0 * minute_s;
            s
        })
        .collect();
    let ctx = egui::Context::default();
    ctx.set_theme(egui::Theme::Dark);
    let mut plots = Plots::new();
    let mut token = String::new();
    // Then on and on, later each lap, so that time never runs backwards.
    let mut k = 0_usize;
    let mut next = move || {
        let mut s = live[k % live.len()];
        #[expect(clippy::cast_precision_loss, reason = "laps")]
        let lap = (k / live.len()) as f64;
        s.time_s += lap * minute_s;
        k += 1;
        s
    };
    let input = || egui::RawInput {
        screen_rect: Some(egui::Rect::from_min_size(
            egui::Pos2::ZERO,
            egui::vec2(1400.0, 900.0),
        )),
        ..Default::default()
    };
    let mut frame = |state: &mut DashState| {
        for _ in 0..8 {
            state.samples.push(next());
        }
        let out = ctx.run_ui(input(), |ui| {
            let mut actions = Actions::default();
            panels::top_bar(ui, state, &mut actions);
            panels::operator_panel(ui, state, &mut token, &mut actions);
            panels::event_panel(ui, state);
            egui::CentralPanel::default().show(ui, |ui| {
                let (width, height) = (ui.available_width(), ui.available_height());
                ui.horizontal(|ui| {
                    ui.allocate_space(egui::vec2(width * 0.6, height * 0.45));
                    ui.allocate_ui(egui::vec2(ui.available_width(), height * 0.45), |ui| {
                        ui.vertical(|ui| plots.top_down(ui, state));
                    });
                });
                plots.show(ui, state);
            });
            black_box(actions);
        });
        black_box(ctx.tessellate(out.shapes, out.pixels_per_point));
    };
    for _ in 0..10 {
        frame(&mut state);
    }
    c.bench_function("dashboard_frame", |b| b.iter(|| frame(&mut state)));
}

criterion_group!(benches, dashboard_frame);
criterion_main!(benches);
