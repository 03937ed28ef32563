//! The panels: status bar with KILL, operator controls (token, flight commands, mode, trajectory,
//! gains generated from the schema) and the event log. They read the [`DashState`] and put what
//! the operator asked for into [`Actions`]; they never talk to the station themselves.

use controller::flight::{PositionController, RateEstimator};
use protocol::api::LoopHealth;
use protocol::links::{DriveFault, Links};
use protocol::recordings::{RecorderState, RecordingEntry, RecordingFileState, RecordingStatus};
use protocol::{ClientRequest, FlightState, Mode, ParamValue, StateCommand};

use super::Actions;
use crate::commands;
use crate::forms::{TrajectoryKind, display};
use crate::state::{Connection, DashState};

fn state_color(s: FlightState) -> egui::Color32 {
    match s {
        FlightState::Flying | FlightState::TakingOff | FlightState::Landing => {
            egui::Color32::from_rgb(90, 220, 120)
        }
        FlightState::Failsafe | FlightState::Killed => egui::Color32::from_rgb(255, 80, 80),
        FlightState::Armed => egui::Color32::from_rgb(255, 200, 80),
        _ => egui::Color32::LIGHT_GRAY,
    }
}

/// The failsafe's box in force (from the station's status), m; `None` before the hello.
#[must_use]
#[expect(clippy::cast_possible_truncation, reason = "drawing precision")]
pub fn geofence(state: &DashState) -> Option<([f32; 3], [f32; 3])> {
    let fence = state.status.as_ref()?.geofence;
    Some((fence.min_m.map(|x| x as f32), fence.max_m.map(|x| x as f32)))
}

/// The KILL button; on a replay, which flies nothing, a chip that says what is shown instead.
fn kill_or_replay(ui: &mut egui::Ui, state: &DashState, actions: &mut Actions) {
    if let Some(replay) = &state.replay {
        ui.label(
            egui::RichText::new(format!("  REPLAY {}  ", replay.info.name))
                .strong()
                .color(egui::Color32::BLACK)
                .background_color(egui::Color32::from_rgb(120, 200, 255)),
        );
        return;
    }
    let kill = egui::Button::new(
        egui::RichText::new("  KILL (K)  ")
            .strong()
            .color(egui::Color32::WHITE),
    )
    .fill(egui::Color32::from_rgb(200, 30, 30));
    if ui
        .add(kill)
        .on_hover_text("cuts the actuators at once; latched until reset (shortcut K or Esc)")
        .clicked()
    {
        actions.command(StateCommand::Kill);
    }
}

/// Connection, state, mode, flight time, RMS, loop health, notices — and KILL.
pub fn top_bar(ui: &mut egui::Ui, state: &DashState, actions: &mut Actions) {
    egui::Panel::top("status").show(ui, |ui| {
        ui.horizontal_wrapped(|ui| {
            kill_or_replay(ui, state, actions);
            let s = state;
            let (text, color) = match s.connection {
                Connection::Open => ("connected", egui::Color32::from_rgb(90, 220, 120)),
                Connection::Connecting => ("connecting…", egui::Color32::YELLOW),
                Connection::Closed => (
                    "disconnected — retrying",
                    egui::Color32::from_rgb(255, 80, 80),
                ),
            };
            ui.colored_label(color, text);
            ui.separator();
            let fs = s.flight_state();
            ui.colored_label(
                state_color(fs),
                egui::RichText::new(fs.name().to_uppercase()).strong(),
            );
            if let Some(l) = s.latest() {
                ui.label(format!("{} t = {:.1} s", l.mode.key(), l.time_s));
            }
            // A replay shows the recorded flight; the station's own loop and recorder are not
            // part of it.
            let live = !s.replaying();
            if let Some(st) = &s.status {
                ui.label(format!("flight {:.1} s", st.flight_time_s));
            }
            if let Some(st) = s.status.as_ref().filter(|_| live) {
                ui.separator();
                let t = &st.timing;
                let health = if t.overruns == 0 {
                    egui::Color32::from_rgb(90, 220, 120)
                } else {
                    egui::Color32::YELLOW
                };
                ui.colored_label(
                    health,
                    format!(
                        "loop: step {:.0} µs · lateness p99 {:.0} µs · overruns {}/s · drops {}",
                        t.step_median_us, t.lateness_p99_us, t.overruns, t.telemetry_drops_total
                    ),
                );
            }
            if let Some(links) = s.status.as_ref().and_then(|st| st.links.as_ref()) {
                // The telemetry's frame age is newer than the status's (refreshed once a second).
                let age_s = s.latest().and_then(|l| l.mocap_age_s).map(f64::from);
                for (text, ok) in link_lines(links, age_s) {
                    ui.separator();
                    let color = if ok {
                        egui::Color32::from_rgb(90, 220, 120)
                    } else {
                        egui::Color32::from_rgb(255, 60, 60)
                    };
                    ui.colored_label(color, text);
                }
            }
            if let Some((text, ok)) = s
                .status
                .as_ref()
                .filter(|_| live)
                .and_then(|st| recording_line(&st.recording))
            {
                ui.separator();
                let color = if ok {
                    egui::Color32::LIGHT_GRAY
                } else {
                    egui::Color32::from_rgb(255, 60, 60)
                };
                ui.colored_label(color, text);
            }
            let rms = s.rms.rms_m();
            ui.separator();
            ui.label(format!(
                "RMS since take-off {:.2} / {:.2} / {:.2} cm",
                rms[0] * 100.0,
                rms[1] * 100.0,
                rms[2] * 100.0
            ));
            if s.skipped > 0 {
                ui.label(format!("skipped {}", s.skipped));
            }
            if let Some(warning) = loop_warning(s.loop_health).filter(|_| live) {
                ui.colored_label(
                    egui::Color32::from_rgb(255, 60, 60),
                    egui::RichText::new(warning).strong(),
                );
            }
            if let Some(n) = &s.notice {
                ui.colored_label(egui::Color32::from_rgb(255, 140, 80), n);
            }
        });
    });
}

/// A frame older than this makes the motion-capture line red, s (the loop's stale-mocap
/// failsafe default is 50 ms).
const MOCAP_LATE_S: f64 = 0.02;

/// The top bar's lines about a real vehicle's links, each with whether it is healthy; the
/// newest frame's age is `age_s` when the telemetry gives it, else the status's.
#[must_use]
pub fn link_lines(links: &Links, age_s: Option<f64>) -> [(String, bool); 2] {
    let m = &links.mocap;
    let age_s = age_s.or(m.newest_age_s);
    let ms = |s: Option<f64>| s.map_or_else(|| "–".to_owned(), |s| format!("{:.1} ms", s * 1e3));
    let mocap = if m.connected {
        let fresh = age_s.is_some_and(|a| a <= MOCAP_LATE_S);
        (
            format!(
                "mocap {:.0} Hz · age {} · latency {} · rejected {} · reconnects {}",
                m.frame_rate_hz,
                ms(age_s),
                ms(m.latency_s),
                m.rejected.total(),
                m.reconnects
            ),
            fresh,
        )
    } else {
        (
            format!(
                "MOTION CAPTURE LOST: no connection to {} (reconnects {})",
                m.address, m.reconnects
            ),
            false,
        )
    };
    let d = &links.drive;
    let ack = d.ack.as_ref().map_or_else(
        || "no acks".to_owned(),
        |a| {
            let faults = if a.faults.is_empty() {
                "ok".to_owned()
            } else {
                let names: Vec<&str> = a
                    .faults
                    .iter()
                    .map(|f| match f {
                        DriveFault::Amplifier => "AMPLIFIER",
                        DriveFault::Undervoltage => "UNDERVOLTAGE",
                        DriveFault::TimedOut => "TIMED OUT (outputs zeroed)",
                    })
                    .collect();
                format!("FAULT {}", names.join(", "))
            };
            format!(
                "ack {} ago, {faults}, supply {:.0} V",
                ms(Some(a.age_s)),
                a.supply_v
            )
        },
    );
    let drive_ok = d.ack.as_ref().is_none_or(|a| a.faults.is_empty());
    let drive = (
        format!(
            "drive sent {} · failed {} · {}{ack}",
            d.packets_sent,
            d.send_failures,
            d.pose_to_drive.map_or_else(String::new, |l| format!(
                "pose→drive p50 {:.0} µs p99 {:.0} µs · ",
                l.p50_us, l.p99_us
            ))
        ),
        drive_ok,
    );
    [mocap, drive]
}

/// The top bar's line about the flight recorder, with whether all is well; `None` when
/// recording is off.
#[must_use]
pub fn recording_line(r: &RecordingStatus) -> Option<(String, bool)> {
    #[expect(clippy::cast_precision_loss, reason = "megabytes for display")]
    let mb = r.bytes as f64 / 1e6;
    let dropped = if r.dropped_samples > 0 {
        format!(" · {} ticks dropped", r.dropped_samples)
    } else {
        String::new()
    };
    let file = r.file.as_deref().unwrap_or("");
    match r.state {
        RecorderState::Off => None,
        RecorderState::Idle => Some((format!("rec: idle{dropped}"), r.dropped_samples == 0)),
        RecorderState::Recording => Some((
            format!("● REC {file} {mb:.1} MB{dropped}"),
            r.dropped_samples == 0,
        )),
        RecorderState::Failed => Some((
            format!(
                "RECORDING FAILED ({file}): {}; the flight is not recorded",
                r.error.as_deref().unwrap_or("unknown error")
            ),
            false,
        )),
    }
}

/// The top bar's warning about the flight loop, when it is not ticking.
#[must_use]
pub fn loop_warning(health: LoopHealth) -> Option<&'static str> {
    match health {
        LoopHealth::Running => None,
        LoopHealth::Stalled => Some("FLIGHT LOOP STALLED: no tick for over 50 ms"),
        LoopHealth::Stopped => Some("FLIGHT LOOP STOPPED: nothing is flown; restart the station"),
        LoopHealth::Panicked => Some("FLIGHT LOOP CRASHED: nothing is flown; restart the station"),
    }
}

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
                    ui.colored_label(
                        egui::Color32::from_rgb(90, 220, 120),
                        "operator: controls enabled",
                    );
                } else {
                    ui.colored_label(
                        egui::Color32::GRAY,
                        "read-only viewer: enter the operator token to fly",
                    );
                }
                let enabled = state.operator;
                ui.add_enabled_ui(enabled, |ui| {
                    ui.horizontal(|ui| {
                        for (label, c) in [
                            ("Arm (A)", StateCommand::Arm),
                            ("Take off (T)", StateCommand::Takeoff),
                            ("Land (L)", StateCommand::Land),
                            ("Reset (R)", StateCommand::Reset),
                            ("Disarm (D)", StateCommand::Disarm),
                        ] {
                            if ui.button(label).clicked() {
                                actions.command(c);
                            }
                        }
                    });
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
        ui.label(format!("in force: {}", t.kind()));
    }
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
    let apply = ui
        .horizontal(|ui| {
            drag(ui, &mut f.yaw_deg, "yaw deg ");
            ui.button("Apply trajectory").clicked()
        })
        .inner;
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

/// Every change by anyone, newest first.
pub fn event_panel(ui: &mut egui::Ui, state: &DashState) {
    egui::Panel::right("events")
        .default_size(280.0)
        .show(ui, |ui| {
            ui.heading("Events");
            // Formatted once on arrival (`DashState::event_lines`), newest first; only the rows
            // in view are laid out, however full the log. Sentences are cut to one line; the
            // hover shows the sentence whole and the event as it came.
            let lines = &state.event_lines;
            let row = 2.0 * ui.text_style_height(&egui::TextStyle::Small)
                + ui.spacing().item_spacing.y * 2.0;
            egui::ScrollArea::vertical().show_rows(ui, row, lines.len(), |ui, range| {
                for line in lines.iter().rev().skip(range.start).take(range.len()) {
                    ui.label(egui::RichText::new(&line.head).small().weak());
                    ui.add(
                        egui::Label::new(egui::RichText::new(&line.sentence).small()).truncate(),
                    )
                    .on_hover_text(format!("{}\n\n{}", line.sentence, line.detail));
                }
            });
        });
}
