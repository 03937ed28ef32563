//! The banner under the status bar: when something is wrong — a failsafe, a kill, motion
//! capture lost, the flight loop stopped, the station gone — it says across the whole page, in
//! plain words, what happened, what the vehicle is doing now and what to do next.

use protocol::api::LoopHealth;
use protocol::{FailsafeReason, FlightState};

use super::status_bar::{AMBER, RED, loop_warning};
use crate::state::{Connection, DashState};

/// Tilt beyond which a vehicle on the ground is upside down, rad.
const INVERTED_RAD: f64 = std::f64::consts::FRAC_PI_2;

/// What the banner says.
#[derive(Debug, Clone, PartialEq)]
pub struct Banner {
    /// What happened.
    pub title: String,
    /// What the vehicle is doing now.
    pub now: String,
    /// What to do next.
    pub next: String,
    /// Red (the flight is in danger or over) rather than amber.
    pub critical: bool,
}

/// A duration for a person: `350 ms`, `1.2 s`, `3 min 5 s`.
#[must_use]
pub fn ago(seconds: f64) -> String {
    if !seconds.is_finite() {
        "long ago (no frame yet)".to_owned()
    } else if seconds < 1.0 {
        format!("{:.0} ms ago", seconds * 1e3)
    } else if seconds < 60.0 {
        format!("{seconds:.1} s ago")
    } else {
        #[expect(clippy::cast_possible_truncation, reason = "minutes on a page")]
        let whole = seconds as i64;
        format!("{} min {} s ago", whole / 60, whole % 60)
    }
}

fn reason_title(r: FailsafeReason, mocap_lost: Option<f64>) -> String {
    match r {
        FailsafeReason::MocapStale => format!(
            "FAILSAFE: motion capture lost {}",
            mocap_lost.map_or_else(String::new, ago)
        ),
        FailsafeReason::Geofence => "FAILSAFE: the vehicle left the geofence".to_owned(),
        FailsafeReason::Tilt => "FAILSAFE: the vehicle tilted past the limit".to_owned(),
        FailsafeReason::YawLost => "FAILSAFE: the vehicle lost its yaw (it spins)".to_owned(),
        FailsafeReason::LoopStalled => {
            "FAILSAFE: the control loop stalled (the station's computer held it)".to_owned()
        }
        FailsafeReason::NonFinite => "FAILSAFE: an estimate or command was not a number".to_owned(),
    }
}

/// The failsafe's banner: the descent in progress, or over.
fn failsafe(state: &DashState, reason: Option<FailsafeReason>) -> Banner {
    let mocap_lost = state.mocap_lost_for_s();
    let powered = state
        .latest()
        .is_some_and(|s| s.voltages_v.iter().any(|v| *v != 0.0));
    let title = reason.map_or_else(|| "FAILSAFE".to_owned(), |r| reason_title(r, mocap_lost));
    let (now, next) = if !powered {
        (
            "The descent is over: the actuators are off.".to_owned(),
            "Reset (R) to disarm, then check the vehicle before arming again.".to_owned(),
        )
    } else if reason == Some(FailsafeReason::MocapStale) || mocap_lost.is_some() {
        (
            "Descending blind: level, the thrust ramping down to zero over 3 s.".to_owned(),
            "Keep clear; Reset (R) when it has landed. KILL (K) cuts the actuators now.".to_owned(),
        )
    } else {
        let rate = state.number("failsafe.descent_rate_m_s").unwrap_or(0.05);
        (
            format!(
                "Descending at {:.1} cm/s under position control.",
                rate * 100.0
            ),
            "Reset (R) when it has landed. KILL (K) cuts the actuators now.".to_owned(),
        )
    };
    Banner {
        title,
        now,
        next,
        critical: true,
    }
}

fn killed(state: &DashState) -> Banner {
    let by_failsafe = state
        .latest()
        .and_then(|s| s.failsafe)
        .or_else(|| state.status.as_ref().and_then(|s| s.failsafe));
    let title = by_failsafe.map_or_else(
        || "KILLED: the actuators were cut".to_owned(),
        |r| format!("KILLED by the failsafe: {}", reason_title(r, None)),
    );
    Banner {
        title,
        now: "The actuators are off and stay off (latched).".to_owned(),
        next: "Reset (R) to disarm, then check the vehicle before arming again.".to_owned(),
        critical: true,
    }
}

/// Tilt of the measured (else estimated) attitude from level, rad.
fn tilt_rad(state: &DashState) -> Option<f64> {
    let s = state.latest()?;
    let [_, x, y, _] = s
        .mocap_attitude_wxyz
        .unwrap_or(s.attitude_wxyz)
        .map(f64::from);
    // The n3 component of the body's third axis: 1 − 2(x² + y²).
    let up = 1.0 - 2.0 * (x * x + y * y);
    Some(up.clamp(-1.0, 1.0).acos())
}

/// What the banner says now, if anything is wrong (the worst first).
#[must_use]
pub fn banner(state: &DashState) -> Option<Banner> {
    if state.connection == Connection::Closed && state.status.is_some() {
        return Some(Banner {
            title: "DISCONNECTED from the station".to_owned(),
            now: "What this page shows is not live; the station goes on flying on its own."
                .to_owned(),
            next: "Retrying; check the network or the station if this lasts.".to_owned(),
            critical: true,
        });
    }
    if state.replaying() {
        return None;
    }
    if let Some(w) = loop_warning(state.loop_health) {
        return Some(Banner {
            title: w.to_owned(),
            now: "Nothing drives the actuators on time.".to_owned(),
            next: if state.loop_health == LoopHealth::Stalled {
                "KILL (K) if the vehicle is in the air; watch the event log.".to_owned()
            } else {
                "Restart the station (beeline serve).".to_owned()
            },
            critical: true,
        });
    }
    match state.flight_state() {
        FlightState::Failsafe => {
            let reason = state.latest().and_then(|s| s.failsafe);
            return Some(failsafe(state, reason));
        }
        FlightState::Killed => return Some(killed(state)),
        _ => {}
    }
    if let Some(age) = state.mocap_lost_for_s() {
        return Some(Banner {
            title: format!("MOTION CAPTURE LOST {}", ago(age)),
            now: "The position and attitude shown are the last ones measured.".to_owned(),
            next: "Check the tracker and the markers; the vehicle cannot be armed until frames return."
                .to_owned(),
            critical: false,
        });
    }
    if tilt_rad(state).is_some_and(|t| t > INVERTED_RAD) {
        return Some(Banner {
            title: "VEHICLE INVERTED".to_owned(),
            now: "It lies upside down; it cannot be armed.".to_owned(),
            next: "Set it upright on its legs in the arena.".to_owned(),
            critical: false,
        });
    }
    None
}

/// Draws the banner, when there is one, as a full-width panel.
pub fn show(ui: &mut egui::Ui, state: &DashState) {
    let Some(b) = banner(state) else {
        return;
    };
    let fill = if b.critical { RED } else { AMBER };
    egui::Panel::top("banner")
        .frame(egui::Frame::new().fill(fill).inner_margin(8.0))
        .show(ui, |ui| {
            ui.label(
                egui::RichText::new(&b.title)
                    .size(20.0)
                    .strong()
                    .color(egui::Color32::BLACK),
            );
            ui.label(
                egui::RichText::new(format!("Now: {}   Next: {}", b.now, b.next))
                    .size(15.0)
                    .color(egui::Color32::BLACK),
            );
        });
}
