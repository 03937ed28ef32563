//! The flight recorder in the station (issue 14): every flight from arming to disarming into
//! its own MCAP file in `[recording] dir` (the `recorder` crate's format), written by a thread
//! of its own. The hub's pump hands it every telemetry batch and the hub every event through a
//! bounded queue ([`RecorderLink`]); a full queue drops and counts, and nothing the recorder
//! does — a slow disk, a full one, a write error — reaches the flight loop, which never sees
//! the recorder at all.

pub mod config;
pub mod files;
mod thread;

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};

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
