//! The side panels: operator controls (token, the pre-arm checklist, flight commands, mode,
//! trajectory, gains generated from the schema), the recordings and the event log. They read
//! the [`DashState`] and put what the operator asked for into [`Actions`]; they never talk to
//! the station themselves. The status bar is [`super::status_bar`].

use controller::flight::{PositionController, RateEstimator};
use protocol::recordings::{RecordingEntry, RecordingFileState};
use protocol::{ClientRequest, Mode, ParamValue, StateCommand};

use super::status_bar::{AMBER, GREEN, RED};
use super::{Actions, checklist};
use crate::commands;
use crate::event_text::Severity;
use crate::forms::{TrajectoryKind, display};
use crate::state::{DashState, VIEWER_SENTENCE, reference_followed};

pub use super::status_bar::{geofence, link_lines, loop_warning, recording_line, top_bar};

/// Token, flight commands, mode, trajectory and gains.
pub fn operator_panel(
    ui: &mut egui::Ui,
    state: &mut DashState,
    token: &mut String,
    actions: &mut Actions,
) {
    egui::Panel::left("operator")
        .default_size(330.0)
        .show(ui, |ui| {
            egui::ScrollArea::vertical().show(ui, |ui| {
                if let Some(replay) = &state.replay {
                    replay_description(ui, &replay.info);
                    ui.separator();
                    recordings_list(ui, state, actions);
                    return;
                }
                ui.heading("Operator");
                ui.horizontal(|ui| {
                    let label = ui.label("token");
                    let field = ui
                        .add(
                            egui::TextEdit::singleline(token)
                                .password(true)
                                .desired_width(150.0),
                        )
                        .labelled_by(label.id);
                    if ui.button("use").clicked()
                        || (field.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter)))
                    {
                        actions.authenticate = true;
                    }
                });
                if state.operator {
                    ui.colored_label(GREEN, "operator: controls enabled");
                } else {
                    ui.colored_label(egui::Color32::GRAY, VIEWER_SENTENCE);
                }
                checklist::show(ui, state);
                let enabled = state.operator;
                ui.add_enabled_ui(enabled, |ui| {
                    flight_buttons(ui, state, actions);
                    ui.separator();
                    mode_controls(ui, state, actions);
                    ui.separator();
                    trajectory_editor(ui, state, actions);
                    ui.separator();
                    gains_editor(ui, state, actions);
                });
                ui.separator();
                recordings_list(ui, state, actions);
            });
        });
}

/// What a replay plays: the recording's own description (software, commit, vehicle, scenario,
/// mode, trajectory), in place of the operator's controls.
fn replay_description(ui: &mut egui::Ui, info: &protocol::replay::ReplayInfo) {
    ui.heading("Replay");
    ui.label(format!(
        "{} — {:.1} s of flight, {} events; flight controls are off",
        info.name,
        info.end_time_s - info.start_time_s,
        info.events.len()
    ));
    egui::Grid::new("replay_flight")
        .striped(true)
        .show(ui, |ui| {
            for (k, v) in &info.flight {
                if k == "trajectory" {
                    continue; // its kind is listed; the JSON is long
                }
                ui.label(egui::RichText::new(k).small());
                ui.label(egui::RichText::new(v).small().monospace());
                ui.end_row();
            }
        });
}

/// The station's flight recordings: each with its state and summary, a download link (the
/// MCAP file opens in Foxglove, Lichtblick or `beeline export`) and, for a complete one, a
/// link that replays it in a new tab.
pub fn recordings_list(ui: &mut egui::Ui, state: &DashState, actions: &mut Actions) {
    ui.horizontal(|ui| {
        ui.label(egui::RichText::new("Recordings").strong());
        if ui.button("Refresh").clicked() {
            actions.requests.push(ClientRequest::ListRecordings {});
        }
    });
    if state.recordings.is_empty() {
        ui.label(egui::RichText::new("none yet (every flight is recorded from arming)").weak());
    }
    for r in &state.recordings {
        ui.horizontal_wrapped(|ui| {
            ui.label(egui::RichText::new(&r.name).monospace().small());
            ui.label(recording_summary(r));
            ui.hyperlink_to("download", format!("/api/recordings/{}", r.name));
            if r.state == RecordingFileState::Complete {
                ui.add(
                    egui::Hyperlink::from_label_and_url("replay", replay_url(&r.name))
                        .open_in_new_tab(true),
                );
            }
        });
    }
}

/// The dashboard's address that replays recording `name` (names are letters, digits and
/// `-_.`, as the station lists them).
#[must_use]
pub fn replay_url(name: &str) -> String {
    format!("/?replay={name}")
}

/// One recording's state and summary, in words.
#[must_use]
pub fn recording_summary(r: &RecordingEntry) -> String {
    #[expect(clippy::cast_precision_loss, reason = "megabytes for display")]
    let mb = r.size_bytes as f64 / 1e6;
    match (&r.state, &r.summary) {
        (RecordingFileState::Recording, _) => format!("recording · {mb:.1} MB"),
        (RecordingFileState::Cut, _) => format!("cut short ({mb:.1} MB): recover it"),
        (RecordingFileState::Complete, Some(s)) => {
            let [x, y, z] = s.rms_m.map(|v| v * 100.0);
            let failsafes = if s.failsafes.is_empty() {
                String::new()
            } else {
                format!(" · {} failsafe(s)", s.failsafes.len())
            };
            format!(
                "{:.1} s · RMS {x:.2}/{y:.2}/{z:.2} cm{failsafes} · {mb:.1} MB",
                s.duration_s
            )
        }
        (RecordingFileState::Complete, None) => format!("{mb:.1} MB"),
    }
}

/// The flight commands; arming and take-off are offered only while every pre-arm check
/// passes (the station would refuse them, for the reasons the checklist shows).
fn flight_buttons(ui: &mut egui::Ui, state: &DashState, actions: &mut Actions) {
    let failing = checklist::failing(state);
    let elsewhere = state.controlled_elsewhere();
    ui.horizontal_wrapped(|ui| {
        for (label, c) in [
            ("Arm (hold A)", StateCommand::Arm),
            ("Take off (hold T)", StateCommand::Takeoff),
            ("Land (L)", StateCommand::Land),
            ("Reset (R)", StateCommand::Reset),
            ("Disarm (D)", StateCommand::Disarm),
        ] {
            let gated = matches!(c, StateCommand::Arm | StateCommand::Takeoff);
            let enabled = elsewhere.is_none() && (!gated || failing.is_ready());
            let response = ui.add_enabled(enabled, egui::Button::new(label));
            let response = if let Some(holder) = elsewhere {
                response.on_disabled_hover_text(format!(
                    "{holder} has control: Take control (top bar) first"
                ))
            } else if gated {
                response.on_disabled_hover_text(format!("not ready: {failing}"))
            } else {
                response
            };
            if response.clicked() {
                actions.command(c);
            }
        }
    });
}

fn mode_controls(ui: &mut egui::Ui, state: &DashState, actions: &mut Actions) {
    let current = state.latest().map_or(Mode::PAPER, |s| s.mode);
    let mut mode = current;
    ui.horizontal(|ui| {
        ui.label("controller");
        ui.selectable_value(&mut mode.controller, PositionController::Mrac, "MRAC");
        ui.selectable_value(
            &mut mode.controller,
            PositionController::Benchmark,
            "benchmark",
        );
    });
    ui.horizontal(|ui| {
        ui.label("rates");
        ui.selectable_value(&mut mode.estimator, RateEstimator::Ekf, "EKF");
        ui.selectable_value(&mut mode.estimator, RateEstimator::Lpf, "LPF");
    });
    if mode != current {
        actions.requests.push(commands::set_mode(mode));
    }
}

fn trajectory_editor(ui: &mut egui::Ui, state: &mut DashState, actions: &mut Actions) {
    ui.label(egui::RichText::new("Trajectory").strong());
    if let Some(t) = &state.trajectory {
        let followed = state
            .latest()
            .is_none_or(|s| reference_followed(s.state, s.failsafe));
        ui.horizontal(|ui| {
            ui.label(format!("in force: {}", t.kind()));
            if !followed {
                ui.colored_label(AMBER, "(not being flown now)");
            }
        });
    }
    let before = state.trajectory_form.clone();
    let f = &mut state.trajectory_form;
    ui.horizontal(|ui| {
        ui.selectable_value(&mut f.kind, TrajectoryKind::Hover, "hover");
        ui.selectable_value(&mut f.kind, TrajectoryKind::Circle, "circle");
        ui.selectable_value(&mut f.kind, TrajectoryKind::FigureEight, "figure-8");
        ui.selectable_value(&mut f.kind, TrajectoryKind::Waypoints, "waypoints");
    });
    let drag = |ui: &mut egui::Ui, v: &mut f64, label: &str| {
        ui.add(egui::DragValue::new(v).speed(0.1).prefix(label));
    };
    if f.kind != TrajectoryKind::Waypoints {
        ui.horizontal(|ui| {
            ui.label(if f.kind == TrajectoryKind::Hover {
                "point cm"
            } else {
                "centre cm"
            });
            drag(ui, &mut f.center_cm[0], "x ");
            drag(ui, &mut f.center_cm[1], "y ");
            drag(ui, &mut f.center_cm[2], "z ");
        });
    }
    match f.kind {
        TrajectoryKind::Circle => {
            ui.horizontal(|ui| {
                drag(ui, &mut f.radius_cm, "radius cm ");
                drag(ui, &mut f.rate_rad_s, "rate rad/s ");
            });
        }
        TrajectoryKind::FigureEight => {
            ui.horizontal(|ui| {
                drag(ui, &mut f.amplitude_cm[0], "a cm ");
                drag(ui, &mut f.amplitude_cm[1], "b cm ");
                drag(ui, &mut f.rate_rad_s, "rate rad/s ");
            });
        }
        TrajectoryKind::Waypoints => {
            let label = ui.label("one per line: t_s x_cm y_cm z_cm [yaw_deg]");
            ui.add(
                egui::TextEdit::multiline(&mut f.waypoints)
                    .desired_rows(4)
                    .code_editor(),
            )
            .labelled_by(label.id);
        }
        TrajectoryKind::Hover => {}
    }
    let (apply, show_in_force) = ui
        .horizontal(|ui| {
            drag(ui, &mut f.yaw_deg, "yaw deg ");
            let apply = ui.button("Apply trajectory").clicked();
            let back = ui
                .add_enabled(f.edited, egui::Button::new("Show what is in force"))
                .clicked();
            (apply, back)
        })
        .inner;
    if *f != before {
        f.edited = true;
    }
    if f.edited {
        ui.colored_label(AMBER, "edited: not applied yet");
    }
    if show_in_force && let Some(t) = &state.trajectory {
        state.trajectory_form.edited = false;
        state.trajectory_form.follow(t);
        state.trajectory_error = None;
    }
    if apply {
        match state.trajectory_form.to_trajectory() {
            Ok(t) => {
                state.trajectory_error = None;
                actions.requests.push(commands::set_trajectory(t));
            }
            Err(e) => state.trajectory_error = Some(e),
        }
    }
    if let Some(e) = &state.trajectory_error {
        ui.colored_label(egui::Color32::from_rgb(255, 120, 80), e);
    }
}

fn gains_editor(ui: &mut egui::Ui, state: &mut DashState, actions: &mut Actions) {
    ui.label(egui::RichText::new("Parameters").strong());
    let flying = state.flight_state().is_in_flight();
    let pending = state.param_form.edits.len();
    ui.horizontal(|ui| {
        if ui
            .add_enabled(pending > 0, egui::Button::new(format!("Apply ({pending})")))
            .clicked()
            && let Some(batch) = state.param_form.batch(&state.schema, &state.params)
        {
            actions.requests.push(commands::set_params(batch));
        }
        if ui
            .add_enabled(pending > 0, egui::Button::new("Revert"))
            .clicked()
        {
            state.param_form.revert();
        }
    });
    if let Some(e) = state.param_form.errors.get("") {
        ui.colored_label(egui::Color32::from_rgb(255, 120, 80), e);
    }
    let st = state;
    let mut groups: Vec<&str> = Vec::new();
    for e in &st.schema {
        let g = e.key.split('.').next().unwrap_or("");
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    for group in groups {
        let pending_here = st
            .param_form
            .edits
            .keys()
            .filter(|k| k.starts_with(group))
            .count();
        let title = if pending_here > 0 {
            format!("{group} ({pending_here} pending)")
        } else {
            group.to_owned()
        };
        egui::CollapsingHeader::new(title)
            .id_salt(group)
            .default_open(group == "position")
            .show(ui, |ui| {
                for entry in st
                    .schema
                    .iter()
                    .filter(|e| e.key.split('.').next() == Some(group))
                {
                    param_row(ui, entry, &st.params, &mut st.param_form, flying);
                }
            });
    }
}

fn param_row(
    ui: &mut egui::Ui,
    entry: &protocol::ParamSchemaEntry,
    params: &std::collections::BTreeMap<String, ParamValue>,
    form: &mut crate::forms::ParamForm,
    flying: bool,
) {
    {
        let current = params.get(&entry.key);
        let locked = flying && !entry.in_flight;
        let is_pending = form.is_pending(&entry.key, current);
        ui.horizontal(|ui| {
            let name = entry
                .key
                .split_once('.')
                .map_or(entry.key.as_str(), |(_, n)| n);
            let label = egui::RichText::new(name).monospace();
            let label = if is_pending {
                label.color(egui::Color32::from_rgb(255, 200, 80))
            } else {
                label
            };
            let label = ui.label(label).on_hover_text(format!(
                "{}\n{} · [{}, {}] step {} · {}",
                entry.doc,
                entry.unit,
                entry.min,
                entry.max,
                entry.step,
                if entry.in_flight {
                    "editable in flight"
                } else {
                    "ground only"
                }
            ));
            let mut text = form
                .edits
                .get(&entry.key)
                .cloned()
                .unwrap_or_else(|| current.map(display).unwrap_or_default());
            let edit = ui
                .add_enabled(
                    !locked,
                    egui::TextEdit::singleline(&mut text).desired_width(90.0),
                )
                .labelled_by(label.id);
            if edit.changed() {
                form.edits.insert(entry.key.clone(), text);
            }
            ui.label(egui::RichText::new(&entry.unit).small().weak());
        });
        if let Some(e) = form.errors.get(&entry.key) {
            ui.colored_label(egui::Color32::from_rgb(255, 120, 80), e);
        }
    }
}

fn severity_color(s: Severity) -> egui::Color32 {
    match s {
        Severity::Info => egui::Color32::GRAY,
        Severity::Warning => AMBER,
        Severity::Critical => RED,
    }
}

/// Every change by anyone, newest first: wall-clock time, an icon for how much it matters, the
/// sentence (a repeated warning once, with its count); the hover shows the event as it came.
pub fn event_panel(ui: &mut egui::Ui, state: &DashState) {
    egui::Panel::right("events")
        .default_size(360.0)
        .show(ui, |ui| {
            ui.heading("Events");
            // Formatted once on arrival (`DashState::event_lines`), newest first; only the rows
            // in view are laid out, however full the log.
            let lines = &state.event_lines;
            let row = ui.text_style_height(&egui::TextStyle::Small)
                + 2.0 * ui.text_style_height(&egui::TextStyle::Body)
                + ui.spacing().item_spacing.y * 3.0;
            egui::ScrollArea::vertical().show_rows(ui, row, lines.len(), |ui, range| {
                for line in lines.iter().rev().skip(range.start).take(range.len()) {
                    ui.horizontal(|ui| {
                        super::status_bar::paint_dot(ui, severity_color(line.severity));
                        if line.severity != Severity::Info {
                            ui.colored_label(
                                severity_color(line.severity),
                                egui::RichText::new(line.severity.word()).small().strong(),
                            );
                        }
                        ui.label(egui::RichText::new(&line.head).small().weak());
                        if line.count > 1 {
                            ui.label(
                                egui::RichText::new(format!("×{}", line.count))
                                    .small()
                                    .strong(),
                            );
                        }
                    });
                    let text = egui::RichText::new(&line.sentence);
                    let text = if line.severity == Severity::Critical {
                        text.color(RED).strong()
                    } else {
                        text
                    };
                    ui.add(egui::Label::new(text).wrap())
                        .on_hover_text(&line.detail);
                }
            });
        });
}
