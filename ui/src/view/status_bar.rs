//! The status bar: KILL, the flight state as a large coloured chip, the flight timer, who this
//! page is (operator or viewer) and who else is connected, the loop's health as one dot, the
//! station's RMS, a real vehicle's links and the recorder — two lines that never wrap — and
//! under it, when something is wrong, the banner (see [`super::banner`]).

use protocol::api::LoopHealth;
use protocol::links::{DriveAckStatus, DriveFault, Links};
use protocol::recordings::{RecorderState, RecordingStatus};
use protocol::{FlightState, StateCommand};

use super::Actions;
use crate::event_text::state_words;
use crate::state::{Connection, DashState};

/// Green, amber and red, as the bar uses them.
pub const GREEN: egui::Color32 = egui::Color32::from_rgb(90, 220, 120);
/// Amber.
pub const AMBER: egui::Color32 = egui::Color32::from_rgb(255, 190, 60);
/// Red.
pub const RED: egui::Color32 = egui::Color32::from_rgb(255, 70, 70);

/// The state chip's background.
#[must_use]
pub fn state_color(s: FlightState) -> egui::Color32 {
    match s {
        FlightState::TakingOff | FlightState::Flying | FlightState::Landing => GREEN,
        FlightState::Armed => AMBER,
        FlightState::Failsafe => egui::Color32::from_rgb(255, 120, 40),
        FlightState::Killed => RED,
        FlightState::Landed => egui::Color32::from_rgb(120, 170, 230),
        FlightState::Disarmed => egui::Color32::from_gray(170),
    }
}

/// The state chip's words (`TAKING OFF`).
#[must_use]
pub fn state_chip_text(s: FlightState) -> String {
    match s {
        FlightState::Failsafe => "FAILSAFE".to_owned(),
        s => state_words(s).to_uppercase(),
    }
}

/// The KILL button — live to an operator, greyed with the reason for a read-only viewer (the
/// station would refuse it) —; on a replay, which flies nothing, a chip that says what is
/// shown instead.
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
            .size(16.0)
            .color(egui::Color32::WHITE),
    )
    .fill(if state.operator {
        egui::Color32::from_rgb(200, 30, 30)
    } else {
        egui::Color32::from_gray(70)
    });
    let response = ui.add_enabled(state.operator, kill);
    if response
        .on_hover_text("cuts the actuators at once; latched until reset (shortcut K or Esc)")
        .on_disabled_hover_text("read-only viewer: only an operator (with the token) can kill")
        .clicked()
    {
        actions.command(StateCommand::Kill);
    }
}

/// A filled dot of `color` the size of a line of text (painted: the fonts have no bullet).
pub fn paint_dot(ui: &mut egui::Ui, color: egui::Color32) -> egui::Response {
    let size = ui.text_style_height(&egui::TextStyle::Body);
    let (rect, response) = ui.allocate_exact_size(egui::vec2(size, size), egui::Sense::hover());
    ui.painter().circle_filled(rect.center(), size * 0.4, color);
    response
}

/// The loop's health as one dot's colour and its details: red when the loop does not tick,
/// amber when it overran in the last second, green otherwise.
#[must_use]
pub fn loop_dot(state: &DashState) -> (egui::Color32, String) {
    let Some(st) = &state.status else {
        return (egui::Color32::GRAY, "flight loop: no status yet".to_owned());
    };
    let t = &st.timing;
    let figures = format!(
        "step median {:.0} µs · lateness p99 {:.0} µs · overruns {}/s · telemetry drops {}",
        t.step_median_us, t.lateness_p99_us, t.overruns, t.telemetry_drops_total
    );
    match (loop_warning(state.loop_health), t.overruns) {
        (Some(w), _) => (RED, format!("{w}\n{figures}")),
        (None, 0) => (GREEN, format!("flight loop on time\n{figures}")),
        (None, _) => (
            AMBER,
            format!("flight loop ticks, some ticks late in the last second\n{figures}"),
        ),
    }
}

/// Who this page is, and who else is connected (operators hold the token).
#[must_use]
pub fn role_text(state: &DashState) -> (String, String) {
    let role = if state.operator { "OPERATOR" } else { "VIEWER" };
    let others = state.status.as_ref().map_or_else(String::new, |st| {
        let me_operator = usize::from(state.operator);
        let operators = st.operators.saturating_sub(me_operator);
        let viewers = st
            .clients
            .saturating_sub(st.operators)
            .saturating_sub(1 - me_operator);
        let count = |n: usize, one: &str, many: &str| match n {
            1 => format!("1 {one}"),
            n => format!("{n} {many}"),
        };
        if operators + viewers == 0 {
            "no one else connected".to_owned()
        } else {
            format!(
                "also connected: {}, {}",
                count(operators, "operator", "operators"),
                count(viewers, "viewer", "viewers")
            )
        }
    });
    (role.to_owned(), others)
}

/// Who has control, in words, and whether it is this page.
#[must_use]
pub fn control_text(state: &DashState) -> (String, bool) {
    match state.status.as_ref().and_then(|s| s.control.as_ref()) {
        Some(c) if c.who == state.client => ("control: this page".to_owned(), true),
        Some(c) => (format!("control: {}", c.who), false),
        None => (
            "control: free (the first change takes it)".to_owned(),
            false,
        ),
    }
}

/// The status bar and, under it, the banner.
pub fn top_bar(ui: &mut egui::Ui, state: &DashState, actions: &mut Actions) {
    egui::Panel::top("status").show(ui, |ui| {
        ui.horizontal(|ui| {
            kill_or_replay(ui, state, actions);
            let fs = state.flight_state();
            ui.label(
                egui::RichText::new(format!("  {}  ", state_chip_text(fs)))
                    .size(20.0)
                    .strong()
                    .color(egui::Color32::BLACK)
                    .background_color(state_color(fs)),
            );
            if let Some(st) = &state.status {
                ui.label(egui::RichText::new(format!("flight {:.1} s", st.flight_time_s)).size(16.0));
            }
            let (role, others) = role_text(state);
            let role_color = if state.operator { GREEN } else { egui::Color32::from_rgb(120, 200, 255) };
            ui.label(
                egui::RichText::new(format!(" {role} "))
                    .strong()
                    .color(egui::Color32::BLACK)
                    .background_color(role_color),
            );
            ui.label(egui::RichText::new(others).small());
            ui.separator();
            let (control, mine) = control_text(state);
            ui.colored_label(if mine { GREEN } else { AMBER }, egui::RichText::new(control).small());
            if state.operator
                && !state.replaying()
                && state.controlled_elsewhere().is_some()
                && ui.button("Take control").clicked()
            {
                actions.requests.push(protocol::ClientRequest::TakeControl {});
            }
            ui.separator();
            let (dot, details) = loop_dot(state);
            if !state.replaying() {
                paint_dot(ui, dot).on_hover_text(details);
            }
            let (text, color) = match state.connection {
                Connection::Open => ("connected", GREEN),
                Connection::Connecting => ("connecting…", AMBER),
                Connection::Closed => ("disconnected — retrying", RED),
            };
            ui.colored_label(color, text);
            ui.separator();
            let rms = state.flight_rms_m();
            ui.label(format!(
                "RMS {:.2} / {:.2} / {:.2} cm",
                rms[0] * 100.0,
                rms[1] * 100.0,
                rms[2] * 100.0
            ))
            .on_hover_text("RMS position error x / y / z over the flight's flying ticks, computed by the station");
            if let Some(l) = state.latest() {
                ui.label(egui::RichText::new(format!("{} · t = {:.1} s", l.mode.key(), l.time_s)).small().weak());
            }
        });
        second_line(ui, state);
    });
    super::banner::show(ui, state);
}

/// Links, recorder, skipped samples and the newest notice, on one line that never wraps.
fn second_line(ui: &mut egui::Ui, s: &DashState) {
    let live = !s.replaying();
    ui.horizontal(|ui| {
        if let Some(links) = s.status.as_ref().and_then(|st| st.links.as_ref()) {
            // The telemetry's frame age is newer than the status's (refreshed once a second).
            let age_s = s.latest().and_then(|l| l.mocap_age_s).map(f64::from);
            // The station sends the drive a packet every tick from arming on.
            let driving = s
                .latest()
                .is_some_and(|l| l.state == FlightState::Armed || l.state.is_powered());
            for (text, colour) in link_lines(links, age_s, driving) {
                ui.colored_label(colour, egui::RichText::new(text).small());
                ui.separator();
            }
        }
        if let Some((text, ok)) = s
            .status
            .as_ref()
            .filter(|_| live)
            .and_then(|st| recording_line(&st.recording))
        {
            let color = if ok { egui::Color32::LIGHT_GRAY } else { RED };
            ui.colored_label(color, egui::RichText::new(text).small());
            ui.separator();
        }
        if s.skipped > 0 {
            ui.label(egui::RichText::new(format!("skipped {}", s.skipped)).small());
        }
        if let Some(n) = &s.notice {
            ui.add(
                egui::Label::new(
                    egui::RichText::new(n).color(egui::Color32::from_rgb(255, 140, 80)),
                )
                .truncate(),
            )
            .on_hover_text(n);
        }
    });
}

/// The failsafe's box in force (from the station's status), m; `None` before the hello.
#[must_use]
#[expect(clippy::cast_possible_truncation, reason = "drawing precision")]
pub fn geofence(state: &DashState) -> Option<([f32; 3], [f32; 3])> {
    let fence = state.status.as_ref()?.geofence;
    Some((fence.min_m.map(|x| x as f32), fence.max_m.map(|x| x as f32)))
}

/// A frame older than this makes the motion-capture line red, s (the loop's stale-mocap
/// failsafe default is 50 ms).
const MOCAP_LATE_S: f64 = 0.02;

/// While the station sends packets the drive side's newest acknowledgement is late past this, s
/// (the simulated arena acknowledges every 10 ms).
const DRIVE_ACK_LATE_S: f64 = 0.1;

/// The top bar's lines about a real vehicle's links, each in its colour: green healthy, amber
/// not verified, red failing. The newest frame's age is `age_s` when the telemetry gives it,
/// else the status's; `driving` says whether the station sends the drive packets now (armed
/// or flying).
#[must_use]
pub fn link_lines(
    links: &Links,
    age_s: Option<f64>,
    driving: bool,
) -> [(String, egui::Color32); 2] {
    let m = &links.mocap;
    let age_s = age_s.or(m.newest_age_s);
    let mocap = if m.connected {
        let fresh = age_s.is_some_and(|a| a <= MOCAP_LATE_S);
        let foreign = if m.foreign_datagrams > 0 {
            format!(
                " · {} datagrams from other hosts dropped",
                m.foreign_datagrams
            )
        } else {
            String::new()
        };
        (
            format!(
                "mocap {:.0} Hz · age {} · latency {} · rejected {} · reconnects {}{foreign}",
                m.frame_rate_hz,
                ms(age_s),
                ms(m.latency_s),
                m.rejected.total(),
                m.reconnects
            ),
            if fresh { GREEN } else { RED },
        )
    } else {
        (
            format!(
                "MOTION CAPTURE LOST: no connection to {} (reconnects {})",
                m.address, m.reconnects
            ),
            RED,
        )
    };
    let d = &links.drive;
    let (ack, colour) = d.ack.as_ref().map_or_else(
        || {
            (
                "no acknowledgement from the drive side yet (it may send none)".to_owned(),
                AMBER,
            )
        },
        |a| drive_ack_words(a, driving),
    );
    let drive = (
        format!(
            "drive sent {} · failed {} · {}{ack}",
            d.packets_sent,
            d.send_failures,
            d.pose_to_drive.map_or_else(String::new, |l| format!(
                "pose-to-drive p50 {:.0} µs p99 {:.0} µs · ",
                l.p50_us, l.p99_us
            ))
        ),
        colour,
    );
    [mocap, drive]
}

/// A time in milliseconds to a tenth, `–` when there is none.
fn ms(s: Option<f64>) -> String {
    s.map_or_else(|| "–".to_owned(), |s| format!("{:.1} ms", s * 1e3))
}

/// The drive side's newest acknowledgement in words, and its colour: red with a fault, amber
/// when late while the station sends packets (disarmed it sends none to acknowledge).
fn drive_ack_words(a: &DriveAckStatus, driving: bool) -> (String, egui::Color32) {
    let ms = ms(Some(a.age_s));
    if !a.faults.is_empty() {
        let names: Vec<&str> = a
            .faults
            .iter()
            .map(|f| match f {
                DriveFault::Amplifier => "AMPLIFIER",
                DriveFault::Undervoltage => "UNDERVOLTAGE",
                DriveFault::TimedOut => "TIMED OUT (outputs zeroed)",
            })
            .collect();
        let text = format!(
            "ack {ms} ago, FAULT {}, supply {:.0} V",
            names.join(", "),
            a.supply_v
        );
        (text, RED)
    } else if driving && a.age_s > DRIVE_ACK_LATE_S {
        let text = format!("ack {ms} ago (LATE), ok, supply {:.0} V", a.supply_v);
        (text, AMBER)
    } else {
        (
            format!("ack {ms} ago, ok, supply {:.0} V", a.supply_v),
            GREEN,
        )
    }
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
            format!("REC {file} {mb:.1} MB{dropped}"),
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
