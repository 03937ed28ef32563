//! The pre-arm checklist: on the ground, every check the station makes before it lets the
//! vehicle arm or take off, each with a tick or a cross, from the newest telemetry (the station
//! refuses with the same reasons).

use std::fmt::Write as _;

use controller::flight::{PreArm, PreArmCheck};
use protocol::FlightState;

use super::status_bar::{GREEN, RED};
use crate::state::DashState;

/// The checks that fail now: from the newest sample, else from the status, else all of them
/// (nothing is known yet).
#[must_use]
pub fn failing(state: &DashState) -> PreArm {
    state.latest().map_or_else(
        || {
            state.status.as_ref().map_or_else(
                || PreArm::failing(&PreArmCheck::ALL),
                |s| PreArm::failing(&s.pre_arm),
            )
        },
        protocol::TelemetrySample::pre_arm,
    )
}

/// True in the states from which the vehicle can be armed or take off.
#[must_use]
pub fn on_the_ground(state: FlightState) -> bool {
    matches!(
        state,
        FlightState::Disarmed | FlightState::Armed | FlightState::Landed
    )
}

/// One checklist line: the check, whether it passes, and its words (the tilt for `level`).
#[must_use]
pub fn lines(state: &DashState) -> Vec<(PreArmCheck, bool, String)> {
    let failing = failing(state);
    PreArmCheck::ALL
        .iter()
        .map(|&c| {
            let mut text = c.label().to_owned();
            if c == PreArmCheck::Level
                && let Some(s) = state.latest()
            {
                let [roll, pitch, _] = s.attitude_rpy_rad.map(|a| f64::from(a).to_degrees());
                let _ = write!(text, " (roll {roll:.0}°, pitch {pitch:.0}°)");
            }
            (c, !failing.fails(c), text)
        })
        .collect()
}

/// Draws the checklist while the vehicle is on the ground.
pub fn show(ui: &mut egui::Ui, state: &DashState) {
    if !on_the_ground(state.flight_state()) {
        return;
    }
    let ready = failing(state).is_ready();
    ui.label(
        egui::RichText::new(if ready {
            "Pre-arm checks: ready to arm"
        } else {
            "Pre-arm checks: not ready"
        })
        .strong()
        .color(if ready { GREEN } else { RED }),
    );
    for (_, ok, text) in lines(state) {
        let (mark, color) = if ok { ("ok", GREEN) } else { ("FAIL", RED) };
        ui.horizontal(|ui| {
            ui.colored_label(color, egui::RichText::new(mark).small().strong());
            ui.label(egui::RichText::new(text).small());
        });
    }
}
