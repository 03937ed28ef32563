//! The flight recorder in the station (issue 14): every flight from arming to disarming into
//! its own MCAP file in `[recording] dir` (the `recorder` crate's format), written by a thread
//! of its own. The hub's pump hands it every telemetry batch and the hub every event through a
//! bounded queue ([`RecorderLink`]); a full queue drops and counts, and nothing the recorder
//! does — a slow disk, a full one, a write error — reaches the flight loop, which never sees
//! the recorder at all.

pub mod config;
pub mod files;
pub mod tally;
mod thread;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use protocol::Event;
use protocol::recordings::{RecorderState, RecordingStatus};

use crate::hub::TelemetryBatch;
use crate::lock::lock;
pub use config::{RecordingSection, RecordingSettings};
pub use thread::spawn;

/// What the recorder is fed.
#[derive(Debug)]
pub enum Input {
    /// Consecutive ticks, as the pump publishes them.
    Samples(TelemetryBatch),
    /// One event, as the hub numbered it.
    Event(Arc<Event>),
    /// One motion-capture report as a real vehicle's VRPN client received it.
    Mocap(Box<recorder::MocapReport>),
}

/// The queue to the recorder and what it shows.
#[derive(Debug)]
pub struct RecorderLink {
    tx: SyncSender<Input>,
    dropped_samples: AtomicU64,
    dropped_events: AtomicU64,
    status: Mutex<RecordingStatus>,
    stop: AtomicBool,
    /// The settings.
    pub settings: RecordingSettings,
}

impl RecorderLink {
    /// A link with a queue of `settings.queue` inputs, and its receiving end.
    #[must_use]
    pub fn new(settings: RecordingSettings) -> (Arc<Self>, Receiver<Input>) {
        let (tx, rx) = std::sync::mpsc::sync_channel(settings.queue);
        let link = Self {
            tx,
            dropped_samples: AtomicU64::new(0),
            dropped_events: AtomicU64::new(0),
            status: Mutex::new(RecordingStatus {
                state: RecorderState::Idle,
                file: None,
                bytes: 0,
                dropped_samples: 0,
                error: None,
            }),
            stop: AtomicBool::new(false),
            settings,
        };
        (Arc::new(link), rx)
    }

    /// Offers a telemetry batch; never waits (a full queue drops it, counted).
    pub fn offer_samples(&self, batch: &TelemetryBatch) {
        if let Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) =
            self.tx.try_send(Input::Samples(Arc::clone(batch)))
        {
            self.dropped_samples
                .fetch_add(batch.len() as u64, Ordering::Relaxed);
        }
    }

    /// Offers an event; never waits (a full queue drops it, counted).
    pub fn offer_event(&self, event: &Arc<Event>) {
        if self.tx.try_send(Input::Event(Arc::clone(event))).is_err() {
            self.dropped_events.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Offers a motion-capture report; never waits (a full queue drops it, counted with the
    /// events).
    pub fn offer_mocap(&self, report: recorder::MocapReport) {
        if self.tx.try_send(Input::Mocap(Box::new(report))).is_err() {
            self.dropped_events.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Ticks dropped so far.
    #[must_use]
    pub fn dropped_samples(&self) -> u64 {
        self.dropped_samples.load(Ordering::Relaxed)
    }

    /// Events dropped so far.
    #[must_use]
    pub fn dropped_events(&self) -> u64 {
        self.dropped_events.load(Ordering::Relaxed)
    }

    /// The recorder's state for the status document.
    #[must_use]
    pub fn status(&self) -> RecordingStatus {
        RecordingStatus {
            dropped_samples: self.dropped_samples(),
            ..lock(&self.status).clone()
        }
    }

    fn set_status(&self, f: impl FnOnce(&mut RecordingStatus)) {
        f(&mut lock(&self.status));
    }

    /// Asks the recorder thread to finish its file and end.
    pub fn stop(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }

    fn stopping(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// What every recording says about itself first: the software that wrote it (`beeline`,
/// `beeline fly`, …), its version and the git commit it was built from, then `fields`.
#[must_use]
pub fn flight_info<const N: usize>(
    software: &str,
    fields: [(&str, String); N],
) -> recorder::FlightInfo {
    let mut info = recorder::FlightInfo::default();
    let built = [
        ("software", software.to_owned()),
        ("software_version", env!("CARGO_PKG_VERSION").to_owned()),
        ("git_commit", env!("BEELINE_GIT_COMMIT").to_owned()),
    ];
    for (k, v) in built.into_iter().chain(fields) {
        info.fields.insert(k.to_owned(), v);
    }
    info
}

/// The recorder's drops are reported at most this often while they go on.
const DROP_REPORT_EVERY: Duration = Duration::from_secs(1);

/// Turns the recorder's drop counts into warnings for the event log: the first drop at once,
/// then at most one warning a second while the queue stays full, each with what was lost
/// since the one before.
#[derive(Debug, Default)]
pub struct DropReporter {
    /// Ticks and events dropped as of the last warning.
    reported: (u64, u64),
    last: Option<Instant>,
}

impl DropReporter {
    /// The warning due at `now`, if any, for the link's totals `samples` (ticks) and `events`
    /// (events and motion-capture reports).
    pub fn due(&mut self, samples: u64, events: u64, now: Instant) -> Option<String> {
        let (samples_before, events_before) = self.reported;
        if (samples, events) == self.reported
            || self
                .last
                .is_some_and(|at| now.duration_since(at) < DROP_REPORT_EVERY)
        {
            return None;
        }
        self.reported = (samples, events);
        self.last = Some(now);
        Some(format!(
            "the recorder cannot keep up (its queue is full): {} ticks and {} events or \
             motion-capture reports were not recorded ({samples} ticks since the station \
             started); the recording has gaps, the flight goes on",
            samples - samples_before,
            events - events_before
        ))
    }
}

/// The status of a station that does not record.
#[must_use]
pub fn off_status() -> RecordingStatus {
    RecordingStatus {
        state: RecorderState::Off,
        file: None,
        bytes: 0,
        dropped_samples: 0,
        error: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn link(queue: usize) -> (Arc<RecorderLink>, Receiver<Input>) {
        RecorderLink::new(RecordingSettings {
            dir: std::path::PathBuf::from("unused"),
            always: false,
            rotate_bytes: 1 << 20,
            queue,
        })
    }

    #[test]
    fn a_full_queue_drops_and_counts_every_tick_and_event_it_could_not_take() {
        let (link, rx) = link(16);
        let batch: TelemetryBatch = (0..3)
            .map(|tick| {
                protocol::TelemetrySample::resting(
                    tick,
                    0.0,
                    controller::flight::FlightState::Flying,
                )
            })
            .collect();
        // Nobody reads: 16 batches fit, the next 4 are dropped whole.
        for _ in 0..20 {
            link.offer_samples(&batch);
        }
        assert_eq!(link.dropped_samples(), 4 * 3);
        assert_eq!(link.status().dropped_samples, 12, "the status shows it");
        let event = Arc::new(protocol::Event {
            seq: 1,
            tick: 0,
            time_s: 0.0,
            unix_ms: 0,
            who: "test".to_owned(),
            kind: protocol::EventKind::Warning {
                message: "x".to_owned(),
            },
        });
        link.offer_event(&event);
        assert_eq!(link.dropped_events(), 1);
        // Once the writer takes from the queue, offers go through again.
        let _ = rx.recv();
        link.offer_samples(&batch);
        assert_eq!(link.dropped_samples(), 12);
    }

    #[test]
    fn drops_are_reported_at_once_then_at_most_once_a_second_with_what_was_lost_since() {
        let mut r = DropReporter::default();
        let t0 = Instant::now();
        assert_eq!(r.due(0, 0, t0), None, "nothing dropped");
        let first = r.due(12, 1, t0).expect("the first drop at once");
        assert!(first.contains("12 ticks and 1 events"), "{first}");
        assert_eq!(r.due(40, 1, t0 + Duration::from_millis(500)), None);
        let next = r
            .due(40, 1, t0 + Duration::from_secs(1))
            .expect("a second later");
        assert!(
            next.contains("28 ticks and 0 events") && next.contains("(40 ticks"),
            "{next}"
        );
        assert_eq!(
            r.due(40, 1, t0 + Duration::from_secs(5)),
            None,
            "no new drop"
        );
    }
}
