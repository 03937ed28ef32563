//! The replay bar (a page that replays a recording): play and pause, the speed, steps, where
//! the playback is, and a timeline over the whole flight with its events marked, which seeks
//! by flight time where it is clicked (or where a drag ends).

use egui::{Color32, Pos2, Sense, Stroke, vec2};
use protocol::replay::ReplayInfo;
use protocol::{ClientRequest, Event, EventKind, FlightState};

use super::Actions;
use crate::event_text::sentence;
use crate::state::DashState;

/// The speeds offered, × real time (the station accepts 0.1–10×).
pub const SPEEDS: [f64; 7] = [0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0];
/// One step, ticks (10 ms at 2 kHz: one sample of the plots' history).
pub const STEP_TICKS: i64 = 20;
/// The timeline's height, points.
const TIMELINE_HEIGHT: f32 = 26.0;
/// A mark within this many points of the pointer shows its event.
const MARK_HOVER_PX: f32 = 4.0;

/// Flight time at horizontal position `x` of a timeline spanning `[left, right]`, within the
/// recording's span.
#[must_use]
pub fn time_at(info: &ReplayInfo, (left, right): (f32, f32), x: f32) -> f64 {
    let f = if right > left {
        f64::from(((x - left) / (right - left)).clamp(0.0, 1.0))
    } else {
        0.0
    };
    info.start_time_s + f * (info.end_time_s - info.start_time_s)
}

/// Horizontal position of flight time `t_s` on a timeline spanning `[left, right]`.
#[must_use]
pub fn x_of(info: &ReplayInfo, (left, right): (f32, f32), t_s: f64) -> f32 {
    let span = info.end_time_s - info.start_time_s;
    let f = if span > 0.0 {
        ((t_s - info.start_time_s) / span).clamp(0.0, 1.0)
    } else {
        0.0
    };
    #[expect(clippy::cast_possible_truncation, reason = "screen precision")]
    let f = f as f32;
    left + f * (right - left)
}

/// The colour of an event's mark: red for what ended or endangered the flight, amber for
/// warnings, blue for the flight's phases, green for the operator's changes, grey otherwise.
#[must_use]
pub fn mark_color(e: &Event) -> Color32 {
    match &e.kind {
        EventKind::Failsafe { .. }
        | EventKind::LoopEnded { .. }
        | EventKind::StateChanged {
            to: FlightState::Killed,
            ..
        } => Color32::from_rgb(255, 60, 60),
        EventKind::LoopStalled { .. }
        | EventKind::EventsLost { .. }
        | EventKind::MocapBlocked { .. }
        | EventKind::Warning { .. }
        | EventKind::Estimator { .. }
        | EventKind::LinkChanged { .. }
        | EventKind::RecordingChanged { .. } => Color32::from_rgb(255, 180, 60),
        EventKind::StateChanged { .. } => Color32::from_rgb(90, 160, 255),
        EventKind::ParamsChanged { .. }
        | EventKind::TrajectoryChanged { .. }
        | EventKind::ModeChanged { .. }
        | EventKind::ControlChanged { .. } => Color32::from_rgb(90, 220, 120),
        EventKind::LoopResumed { .. } | EventKind::RecordingDeleted { .. } => Color32::GRAY,
    }
}

/// Where the playback is: the newest sample played (the state is sent only when the playback
/// changes, not as it plays), else the state's position, else the recording's start.
#[must_use]
pub fn position_s(state: &DashState) -> f64 {
    state.latest().map_or_else(
        || {
            state.replay.as_ref().map_or(0.0, |r| {
                r.state.map_or(r.info.start_time_s, |s| s.position_s)
            })
        },
        |s| s.time_s,
    )
}

/// The replay bar, at the bottom of the page; nothing when the page is live.
pub fn replay_bar(ui: &mut egui::Ui, state: &DashState, actions: &mut Actions) {
    let Some(replay) = &state.replay else {
        return;
    };
    egui::Panel::bottom("replay").show(ui, |ui| {
        let st = replay.state;
        let playing = st.is_some_and(|s| s.playing);
        ui.horizontal_wrapped(|ui| {
            ui.label(
                egui::RichText::new(format!("REPLAY {}", replay.info.name))
                    .strong()
                    .color(Color32::from_rgb(120, 200, 255)),
            );
            let label = if playing {
                "Pause (space)"
            } else {
                "Play (space)"
            };
            if ui.button(label).clicked() {
                actions.requests.push(if playing {
                    ClientRequest::ReplayPause {}
                } else {
                    ClientRequest::ReplayPlay {}
                });
            }
            if ui
                .button("<< 10 ms")
                .on_hover_text("back 20 ticks, paused (key Left)")
                .clicked()
            {
                actions
                    .requests
                    .push(ClientRequest::ReplayStep { ticks: -STEP_TICKS });
            }
            if ui
                .button("10 ms >>")
                .on_hover_text("on 20 ticks, paused (key Right)")
                .clicked()
            {
                actions
                    .requests
                    .push(ClientRequest::ReplayStep { ticks: STEP_TICKS });
            }
            let speed = st.map_or(1.0, |s| s.speed);
            egui::ComboBox::from_label("speed")
                .selected_text(format!("{speed}×"))
                .show_ui(ui, |ui| {
                    for v in SPEEDS {
                        if ui
                            .selectable_label((v - speed).abs() < 1e-9, format!("{v}×"))
                            .clicked()
                        {
                            actions
                                .requests
                                .push(ClientRequest::ReplaySpeed { speed: v });
                        }
                    }
                });
            let position = position_s(state);
            ui.label(
                egui::RichText::new(format!(
                    "t = {position:.2} s of {:.2}–{:.2} s",
                    replay.info.start_time_s, replay.info.end_time_s
                ))
                .monospace(),
            );
            if st.is_some_and(|s| s.ended) {
                ui.label("· end of the recording (play starts it again)");
            }
            ui.label(
                egui::RichText::new("flight controls are off in a replay")
                    .weak()
                    .small(),
            );
        });
        timeline(ui, &replay.info, Some(position_s(state)), actions);
    });
}

/// The whole flight as a bar: events as coloured marks, the playback's position as a white
/// line; a click (or the end of a drag) seeks there.
fn timeline(ui: &mut egui::Ui, info: &ReplayInfo, position_s: Option<f64>, actions: &mut Actions) {
    let (rect, response) = ui.allocate_exact_size(
        vec2(ui.available_width(), TIMELINE_HEIGHT),
        Sense::click_and_drag(),
    );
    let span = (rect.left(), rect.right());
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 3.0, Color32::from_gray(40));
    for e in &info.events {
        let x = x_of(info, span, e.time_s);
        painter.line_segment(
            [Pos2::new(x, rect.top()), Pos2::new(x, rect.bottom())],
            Stroke::new(2.0, mark_color(e)),
        );
    }
    if let Some(p) = position_s {
        let x = x_of(info, span, p);
        painter.line_segment(
            [Pos2::new(x, rect.top()), Pos2::new(x, rect.bottom())],
            Stroke::new(3.0, Color32::WHITE),
        );
    }
    if response.dragged()
        && let Some(pointer) = response.interact_pointer_pos()
    {
        let x = pointer.x.clamp(rect.left(), rect.right());
        painter.line_segment(
            [Pos2::new(x, rect.top()), Pos2::new(x, rect.bottom())],
            Stroke::new(1.0, Color32::LIGHT_GRAY),
        );
    }
    if (response.clicked() || response.drag_stopped())
        && let Some(pointer) = response.interact_pointer_pos()
    {
        actions.requests.push(ClientRequest::ReplaySeek {
            time_s: time_at(info, span, pointer.x),
        });
    }
    if let Some(pointer) = response.hover_pos() {
        let t = time_at(info, span, pointer.x);
        let near: Vec<String> = info
            .events
            .iter()
            .filter(|e| (x_of(info, span, e.time_s) - pointer.x).abs() <= MARK_HOVER_PX)
            .take(6)
            .map(|e| format!("t={:.2}s {}", e.time_s, sentence(e)))
            .collect();
        let text = if near.is_empty() {
            format!("seek to t = {t:.2} s")
        } else {
            near.join("\n")
        };
        response.on_hover_text_at_pointer(text);
    }
}
