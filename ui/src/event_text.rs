//! Events as a person reads them: `armed → taking off, by ws#1 127.0.0.1`, with the whole event
//! (its JSON) kept for the hover. Formatted once, when the event arrives.

use protocol::events::{EstimatorIssue, Event, EventKind};
use protocol::links::LinkName;
use protocol::{FailsafeReason, FlightState};

/// One row of the event log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EventLine {
    /// `#seq t=…s`.
    pub head: String,
    /// The event as a sentence.
    pub sentence: String,
    /// The whole event as JSON.
    pub detail: String,
}

impl EventLine {
    /// The row of `e`.
    #[must_use]
    pub fn of(e: &Event) -> Self {
        Self {
            head: format!("#{} t={:.2}s", e.seq, e.time_s),
            sentence: sentence(e),
            detail: serde_json::to_string(e).unwrap_or_default(),
        }
    }
}

/// A flight state in words.
#[must_use]
pub fn state_words(s: FlightState) -> &'static str {
    match s {
        FlightState::Disarmed => "disarmed",
        FlightState::Armed => "armed",
        FlightState::TakingOff => "taking off",
        FlightState::Flying => "flying",
        FlightState::Landing => "landing",
        FlightState::Landed => "landed",
        FlightState::Failsafe => "failsafe descent",
        FlightState::Killed => "killed",
    }
}

fn reason_words(r: FailsafeReason) -> &'static str {
    match r {
        FailsafeReason::MocapStale => "motion capture lost",
        FailsafeReason::Geofence => "left the geofence",
        FailsafeReason::Tilt => "tilted past the limit",
        FailsafeReason::NonFinite => "an estimate or command was not finite",
        FailsafeReason::YawLost => "lost its yaw (spinning)",
    }
}

fn issue_words(i: EstimatorIssue) -> &'static str {
    match i {
        EstimatorIssue::CovarianceReset => "reset its covariance",
        EstimatorIssue::Reinitialised => "re-initialised after repeated rejected measurements",
        EstimatorIssue::WarmupRestarted => "restarted its warm-up",
        EstimatorIssue::InputRejected => "refused a non-finite input",
    }
}

/// `by ws#1 …`, or `by the flight loop` for the loop's own decisions.
fn by(who: &str) -> String {
    if who == "loop" {
        "by the flight loop".to_owned()
    } else {
        format!("by {who}")
    }
}

/// The event as a sentence.
#[must_use]
pub fn sentence(e: &Event) -> String {
    let by = by(&e.who);
    match &e.kind {
        EventKind::StateChanged { from, to } => {
            format!("{} → {}, {by}", state_words(*from), state_words(*to))
        }
        EventKind::Failsafe { reason, state } => {
            let then = if *state == FlightState::Killed {
                "killed"
            } else {
                "descending"
            };
            format!("FAILSAFE: {}; {then}", reason_words(*reason))
        }
        EventKind::ParamsChanged { changes } => {
            let first = changes
                .first()
                .map(|c| format!("{} {} → {}", c.key, c.old, c.new))
                .unwrap_or_default();
            let more = match changes.len() {
                0 | 1 => String::new(),
                n => format!(" and {} more", n - 1),
            };
            format!("{first}{more}, {by}")
        }
        EventKind::TrajectoryChanged { old, new } => {
            format!("trajectory {} → {}, {by}", old.kind(), new.kind())
        }
        EventKind::ModeChanged { old, new } => format!("mode {} → {}, {by}", old.key(), new.key()),
        EventKind::MocapBlocked { blocked } => {
            let what = if *blocked {
                "motion capture blocked (dropout drill)"
            } else {
                "motion capture restored"
            };
            format!("{what}, {by}")
        }
        EventKind::Estimator { issue, count } => {
            format!(
                "the rate estimator {} ({count} since start)",
                issue_words(*issue)
            )
        }
        EventKind::EventsLost { count } => {
            format!("{count} flight-loop events were lost (their queue was full)")
        }
        EventKind::LoopStalled { silent_s } => {
            format!("FLIGHT LOOP STALLED: no tick for {:.0} ms", silent_s * 1e3)
        }
        EventKind::LoopResumed { silent_s } => {
            format!("the flight loop ticks again after {:.0} ms", silent_s * 1e3)
        }
        EventKind::LoopEnded { panicked } => {
            let how = if *panicked { "crashed" } else { "stopped" };
            format!("FLIGHT LOOP {how}: nothing is flown")
        }
        EventKind::LinkChanged { link, up, detail } => {
            let name = match link {
                LinkName::Mocap => "motion capture",
                LinkName::Drive => "drive link",
            };
            if *up {
                format!("{name}: {detail}")
            } else {
                format!("{} DOWN: {detail}", name.to_uppercase())
            }
        }
        EventKind::RecordingChanged {
            file,
            recording,
            detail,
        } => {
            if *recording {
                format!("recording {file}: {detail}")
            } else {
                format!("recording {file} ended: {detail}")
            }
        }
        EventKind::Warning { message } => message.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn event(who: &str, kind: EventKind) -> Event {
        Event {
            seq: 4,
            tick: 100,
            time_s: 0.05,
            unix_ms: 0,
            who: who.to_owned(),
            kind,
        }
    }

    #[test]
    fn a_state_change_reads_as_a_sentence_naming_who_made_it() {
        let e = event(
            "ws#1 127.0.0.1:5000",
            EventKind::StateChanged {
                from: FlightState::Armed,
                to: FlightState::TakingOff,
            },
        );
        let line = EventLine::of(&e);
        assert_eq!(line.sentence, "armed → taking off, by ws#1 127.0.0.1:5000");
        assert_eq!(line.head, "#4 t=0.05s");
        assert!(
            line.detail.contains("\"type\":\"state_changed\""),
            "{}",
            line.detail
        );
        let e = event(
            "loop",
            EventKind::Failsafe {
                reason: FailsafeReason::MocapStale,
                state: FlightState::Failsafe,
            },
        );
        assert_eq!(sentence(&e), "FAILSAFE: motion capture lost; descending");
    }

    #[test]
    fn a_parameter_batch_names_its_first_change_and_counts_the_rest() {
        let change = |key: &str, old: f64, new: f64| protocol::ParamChange {
            key: key.to_owned(),
            old: protocol::ParamValue::Number(old),
            new: protocol::ParamValue::Number(new),
        };
        let e = event(
            "rest 127.0.0.1:1",
            EventKind::ParamsChanged {
                changes: vec![
                    change("position.kp_xy", 0.018, 0.02),
                    change("mrac.gamma", 5e-4, 1e-3),
                ],
            },
        );
        assert_eq!(
            sentence(&e),
            "position.kp_xy 0.018 → 0.02 and 1 more, by rest 127.0.0.1:1"
        );
    }
}
