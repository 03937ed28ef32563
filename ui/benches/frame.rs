//! Criterion benchmark of one dashboard frame on the host, without the browser: the panels and
//! every plot laid out by egui and tessellated, with a 30-s window full of 500-Hz telemetry from
//! a simulated circle flight (the paper scenario) and a full event log. Eight new samples arrive
//! before each frame, as at 60 fps. The 3D viewer (wgpu) is not in it.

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
    for s in history {
        state.samples.push(*s);
    }
    for seq in 0..500 {
        let ev = serde_json::json!({"type": "event", "event": {"seq": seq, "tick": 10,
            "time_s": 0.005, "unix_ms": 0, "who": "rest 127.0.0.1:1", "type": "params_changed",
            "changes": [{"key": "position.kp_xy", "old": 0.018, "new": 0.02}]}});
        state.apply_text(&ev.to_string()).expect("an event");
    }
    let ctx = egui::Context::default();
    ctx.set_theme(egui::Theme::Dark);
    let mut plots = Plots::new();
    let mut token = String::new();
    let mut next = live.iter().cycle();
    let input = || egui::RawInput {
        screen_rect: Some(egui::Rect::from_min_size(
            egui::Pos2::ZERO,
            egui::vec2(1400.0, 900.0),
        )),
        ..Default::default()
    };
    let mut frame = |state: &mut DashState| {
        for s in next.by_ref().take(8) {
            state.samples.push(*s);
        }
        let out = ctx.run_ui(input(), |ui| {
            let mut actions = Actions::default();
            panels::top_bar(ui, state, &mut actions);
            panels::operator_panel(ui, state, &mut token, &mut actions);
            panels::event_panel(ui, state);
            egui::CentralPanel::default().show(ui, |ui| {
                ui.allocate_space(egui::vec2(
                    ui.available_width(),
                    ui.available_height() * 0.5,
                ));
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
