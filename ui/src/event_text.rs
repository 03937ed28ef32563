//! Events as a person reads them: `taking off, was armed, by ws#1 127.0.0.1`, with the whole event
//! (its JSON) kept for the hover. Formatted once, when the event arrives.

use protocol::events::{EstimatorIssue, Event, EventKind};
use protocol::links::LinkName;
use protocol::{FailsafeReason, FlightState};

/// How much an event matters to the operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    /// Something changed as asked.
    Info,
    /// Something to look at.
    Warning,
    /// The flight is in danger or over.
    Critical,
}

impl Severity {
    /// The log's word for it.
    #[must_use]
    pub fn word(self) -> &'static str {
        match self {
            Self::Info => "info",
            Self::Warning => "WARNING",
            Self::Critical => "CRITICAL",
        }
    }
}

/// One row of the event log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EventLine {
    /// Wall-clock time (`10:58:12`) and flight time.
    pub head: String,
    /// The event as a sentence.
    pub sentence: String,
    /// The whole event as JSON.
    pub detail: String,
    /// How much it matters.
    pub severity: Severity,
    /// Events folded into this line (1: itself alone).
    pub count: u32,
    /// Repeats of a warning fold: the warning's sentence without its numbers.
    fold_key: Option<String>,
}

impl EventLine {
    /// The row of `e` as this page (`me`, its connection's name) reads it, its wall-clock time
    /// `utc_offset_min` minutes from UTC.
    #[must_use]
    pub fn of(e: &Event, utc_offset_min: i32, me: &str) -> Self {
        let sentence = sentence_for(e, me);
        let severity = severity(&e.kind);
        let fold_key = (severity == Severity::Warning).then(|| {
            sentence
                .chars()
                .filter(|c| !c.is_ascii_digit() && *c != '.')
                .collect()
        });
        Self {
            head: format!(
                "{} · t={:.2}s",
                wall_clock(e.unix_ms, utc_offset_min),
                e.time_s
            ),
            sentence,
            detail: serde_json::to_string(e).unwrap_or_default(),
            severity,
            count: 1,
            fold_key,
        }
    }

    /// True when `newer` repeats this line's warning (and folds into it).
    #[must_use]
    pub fn folds(&self, newer: &Self) -> bool {
        self.fold_key.is_some() && self.fold_key == newer.fold_key
    }

    /// Folds `newer`, a repeat, into this line: the newest's time and numbers, one more count.
    pub fn fold(&mut self, newer: Self) {
        let count = self.count + newer.count;
        *self = Self { count, ..newer };
    }
}

/// `HH:MM:SS` of a Unix time in ms, `utc_offset_min` from UTC (`--:--:--` for 0: no clock).
#[must_use]
pub fn wall_clock(unix_ms: u64, utc_offset_min: i32) -> String {
    if unix_ms == 0 {
        return "--:--:--".to_owned();
    }
    let local_s = i64::try_from(unix_ms / 1000).unwrap_or(0) + i64::from(utc_offset_min) * 60;
    let day_s = local_s.rem_euclid(86_400);
    format!(
        "{:02}:{:02}:{:02}",
        day_s / 3600,
        (day_s / 60) % 60,
        day_s % 60
    )
}

/// How much an event of `kind` matters.
#[must_use]
pub fn severity(kind: &EventKind) -> Severity {
    match kind {
        EventKind::Failsafe { .. }
        | EventKind::LoopStalled { .. }
        | EventKind::LoopEnded { .. }
        | EventKind::EventsLost { .. }
        | EventKind::LinkChanged { up: false, .. }
        | EventKind::StateChanged {
            to: FlightState::Killed | FlightState::Failsafe,
            ..
        } => Severity::Critical,
        EventKind::ControlChanged {
            from: Some(_),
            to: Some(_),
        }
        | EventKind::Warning { .. }
        | EventKind::Estimator { .. }
        | EventKind::MocapBlocked { blocked: true } => Severity::Warning,
        _ => Severity::Info,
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
        FailsafeReason::LoopStalled => "was left unattended by a stalled control loop",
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

/// `by ws#1 …`, `by this page` for the reader's own, or `by the flight loop` for the loop's
/// own decisions.
fn by(who: &str, me: &str) -> String {
    if who == "loop" {
        "by the flight loop".to_owned()
    } else if !me.is_empty() && who == me {
        "by this page".to_owned()
    } else {
        format!("by {who}")
    }
}

/// The event as a sentence (as a page that is none of its authors reads it).
#[must_use]
pub fn sentence(e: &Event) -> String {
    sentence_for(e, "")
}

/// The event as a sentence, as the page `me` reads it.
#[must_use]
pub fn sentence_for(e: &Event, me: &str) -> String {
    let by = by(&e.who, me);
    match &e.kind {
        EventKind::StateChanged { from, to } => {
            format!("{}, was {}, {by}", state_words(*to), state_words(*from))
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
                .map(|c| format!("{} {} to {}", c.key, c.old, c.new))
                .unwrap_or_default();
            let more = match changes.len() {
                0 | 1 => String::new(),
                n => format!(" and {} more", n - 1),
            };
            format!("{first}{more}, {by}")
        }
        EventKind::TrajectoryChanged { old, new } => {
            format!("trajectory {} to {}, {by}", old.kind(), new.kind())
        }
        EventKind::ModeChanged { old, new } => format!("mode {} to {}, {by}", old.key(), new.key()),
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
        EventKind::RecordingDeleted { file } => format!("recording {file} deleted {by}"),
        EventKind::ControlChanged { from, to } => {
            let name = |w: &str| {
                if !me.is_empty() && w == me {
                    "this page".to_owned()
                } else {
                    w.to_owned()
                }
            };
            match (from, to) {
                (None, Some(to)) => format!("control taken by {}", name(to)),
                (Some(from), Some(to)) => {
                    format!("control taken over by {} from {}", name(to), name(from))
                }
                (Some(from), None) => format!("control given up by {}", name(from)),
                (None, None) => "control: nobody has it".to_owned(),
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
            unix_ms: 1_797_591_492_000,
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
        let line = EventLine::of(&e, 60, "ws#2 127.0.0.1:5001");
        assert_eq!(
            line.sentence,
            "taking off, was armed, by ws#1 127.0.0.1:5000"
        );
        assert_eq!(
            line.head, "11:58:12 · t=0.05s",
            "10:58:12 UTC, an hour east"
        );
        assert_eq!(line.severity, Severity::Info);
        let mine = EventLine::of(&e, 0, "ws#1 127.0.0.1:5000");
        assert_eq!(mine.sentence, "taking off, was armed, by this page");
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
            "position.kp_xy 0.018 to 0.02 and 1 more, by rest 127.0.0.1:1"
        );
    }

    #[test]
    fn repeated_warnings_fold_into_one_line_with_a_count_and_other_events_do_not() {
        let warning = |n: u32| {
            EventLine::of(
                &event(
                    "loop",
                    EventKind::Warning {
                        message: format!("the flight loop overran {n} ticks in 10.0 s"),
                    },
                ),
                0,
                "",
            )
        };
        let mut line = warning(3);
        assert_eq!(line.severity, Severity::Warning);
        assert!(line.folds(&warning(7)));
        line.fold(warning(7));
        line.fold(warning(9));
        assert_eq!(line.count, 3);
        assert!(
            line.sentence.contains("overran 9 ticks"),
            "the newest numbers"
        );
        let state = |to| {
            EventLine::of(
                &event(
                    "loop",
                    EventKind::StateChanged {
                        from: FlightState::Flying,
                        to,
                    },
                ),
                0,
                "ws#1",
            )
        };
        assert!(!state(FlightState::Landing).folds(&state(FlightState::Landing)));
        assert_eq!(state(FlightState::Failsafe).severity, Severity::Critical);
        assert!(!line.folds(&state(FlightState::Landing)));
    }

    #[test]
    fn wall_clock_times_are_read_in_the_given_time_zone() {
        assert_eq!(wall_clock(1_797_591_492_000, 0), "10:58:12");
        assert_eq!(wall_clock(1_797_591_492_000, -11 * 60), "23:58:12");
        assert_eq!(wall_clock(0, 0), "--:--:--");
    }
}
