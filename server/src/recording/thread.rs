//! The recorder's thread: it opens a file when a flight starts (the first tick out of
//! `disarmed`, or at once with `always`), writes every tick and event, closes the chunk and
//! syncs at least once a second, rotates at the size limit, finishes the file with its summary
//! when the vehicle is disarmed again, and stops a file that fails with an event, trying again
//! at the next flight.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use controller::flight::FlightState;
use protocol::recordings::{FlightSummary, RecorderState};
use protocol::{Event, EventKind, TelemetrySample};
use recorder::{FlightInfo, RecordError, Recording, SyncFile};

use super::files::{free_name, stamp, summary_path};
use super::tally::{Tally, summary_metadata};
use super::{Input, RecorderLink};
use crate::hub::Hub;

/// Events kept while no file is open, written at the start of the next one.
const IDLE_EVENTS: usize = 256;
/// Every this many ticks (a second of flight at 2 kHz) the chunk is closed, the file synced and
/// its size compared with the rotation limit.
const ROTATE_CHECK_TICKS: u64 = 2000;
/// Who the recorder's events are attributed to.
const WHO: &str = "recorder";
/// After the first disarmed tick a file stays open this long for the events of that tick (the
/// disarm itself, which the hub emits once the loop's reply is in), unless one of them comes
/// first.
const CLOSE_GRACE: Duration = Duration::from_millis(250);

struct Open {
    rec: Recording<SyncFile>,
    name: String,
    path: PathBuf,
    tally: Tally,
    /// The flight has ended at this tick: the file waits (until the instant) for that tick's
    /// events, and takes no more samples.
    closing: Option<(u64, Instant)>,
}

struct Writer {
    link: Arc<RecorderLink>,
    hub: Arc<Hub>,
    base: FlightInfo,
    open: Option<Open>,
    idle_events: VecDeque<Arc<Event>>,
    /// The file of this flight failed, and when: no new one until the vehicle is disarmed
    /// (with `always`, until it has been for [`RETRY_AFTER_FAILURE`]).
    failed_at: Option<Instant>,
}

/// With `[recording] always`, a recorder whose file failed tries again after this long on the
/// ground (a full disk is not retried every tick).
const RETRY_AFTER_FAILURE: Duration = Duration::from_secs(5);

/// Starts the recorder's thread over `rx`; `base` is what every file says about the station
/// (versions, vehicle, scenario, configuration).
///
/// # Errors
/// When the thread cannot start.
pub fn spawn(
    link: Arc<RecorderLink>,
    rx: Receiver<Input>,
    hub: Arc<Hub>,
    base: FlightInfo,
) -> std::io::Result<JoinHandle<()>> {
    let writer = Writer {
        link,
        hub,
        base,
        open: None,
        idle_events: VecDeque::new(),
        failed_at: None,
    };
    std::thread::Builder::new()
        .name("beeline-recorder".to_owned())
        .spawn(move || writer.run(&rx))
}

impl Writer {
    fn run(mut self, rx: &Receiver<Input>) {
        loop {
            if self.link.stopping() {
                self.finish("the station stopped");
                return;
            }
            match rx.recv_timeout(Duration::from_millis(100)) {
                Ok(Input::Samples(batch)) => {
                    for s in batch.iter() {
                        self.sample(s);
                    }
                }
                Ok(Input::Event(e)) => self.event(e),
                Ok(Input::Mocap(m)) => {
                    if let Some(o) = &mut self.open
                        && let Err(e) = o.rec.mocap(&m)
                    {
                        self.fail(&e);
                    }
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    self.finish("the station stopped");
                    return;
                }
            }
            if self
                .open
                .as_ref()
                .and_then(|o| o.closing)
                .is_some_and(|(_, until)| Instant::now() >= until)
            {
                self.finish("disarmed");
            }
            if let Some(o) = &mut self.open {
                let bytes = o.rec.bytes_written();
                let result = o.rec.keep_safe(false);
                self.link.set_status(|st| st.bytes = bytes);
                if let Err(e) = result {
                    self.fail(&e);
                }
            }
        }
    }

    fn wanted(&self, s: &TelemetrySample) -> bool {
        self.link.settings.always || s.state != FlightState::Disarmed
    }

    fn sample(&mut self, s: &TelemetrySample) {
        let wanted = self.wanted(s);
        if self.open.as_ref().is_some_and(|o| o.closing.is_some()) {
            if !wanted {
                return; // the ended flight's file waits for its last events only
            }
            self.finish("disarmed"); // armed again before they came
        }
        // A failure holds until the vehicle is back on the ground (every tick is wanted with
        // `always`: then until it has been failed for a while).
        if s.state == FlightState::Disarmed
            && self
                .failed_at
                .is_some_and(|at| !self.link.settings.always || at.elapsed() >= RETRY_AFTER_FAILURE)
        {
            self.failed_at = None;
        }
        if self.open.is_none() && wanted && self.failed_at.is_none() {
            self.start(s);
        }
        let Some(o) = &mut self.open else { return };
        if let Err(e) = o.rec.sample(s) {
            self.fail(&e);
            return;
        }
        o.tally.add(s);
        if !wanted {
            o.closing = Some((s.tick, Instant::now() + CLOSE_GRACE));
            return;
        }
        if !s.tick.is_multiple_of(ROTATE_CHECK_TICKS) {
            return;
        }
        // A second of flight: close the chunk (so the size on disk is the file's) and sync,
        // whatever the pace; then rotate if the file is full.
        if let Err(e) = o.rec.keep_safe(true) {
            self.fail(&e);
        } else if o.rec.bytes_written() > self.link.settings.rotate_bytes {
            self.finish("rotated at the size limit; the flight goes on in the next file");
        } else {
            // The summary so far beside the file: a file cut by a crash is listed with its
            // start, length and errors up to its last second. (A summary that cannot be
            // written fails nothing: the file itself is what matters.)
            let summary = o
                .tally
                .summary(self.link.dropped_samples(), self.hub.dt_s());
            let _ = write_summary(&o.path, &summary);
        }
    }

    fn event(&mut self, e: Arc<Event>) {
        if let Some(o) = &mut self.open {
            if recorder::scene::changes_world(&e) {
                o.rec.set_scene_world(self.hub.scene_world());
            }
            if let Err(err) = o.rec.event(&e) {
                self.fail(&err);
            } else {
                o.tally.events += 1;
                if o.closing.is_some_and(|(end, _)| e.tick >= end) {
                    self.finish("disarmed");
                }
            }
        } else {
            if self.idle_events.len() == IDLE_EVENTS {
                self.idle_events.pop_front();
            }
            self.idle_events.push_back(e);
        }
    }

    fn info(&self, s: &TelemetrySample) -> FlightInfo {
        let mut info = self.base.clone();
        let f = &mut info.fields;
        f.insert("started_unix_ns".to_owned(), s.unix_time_ns.to_string());
        f.insert("start_tick".to_owned(), s.tick.to_string());
        let mode = self.hub.mode();
        f.insert("mode".to_owned(), mode.key().to_owned());
        let trajectory = self.hub.trajectory();
        f.insert("trajectory_kind".to_owned(), trajectory.kind().to_owned());
        f.insert(
            "trajectory".to_owned(),
            serde_json::to_string(&trajectory).unwrap_or_default(),
        );
        info.scene = self.hub.scene();
        info.params = self
            .hub
            .params()
            .into_iter()
            .map(|(k, v)| (k, serde_json::to_string(&v).unwrap_or_default()))
            .collect();
        info
    }

    fn start(&mut self, s: &TelemetrySample) {
        let dir = self.link.settings.dir.clone();
        let name = free_name(&dir, &stamp(s.unix_time_ns));
        let path = dir.join(&name);
        let info = self.info(s);
        let opened = std::fs::create_dir_all(&dir)
            .and_then(|()| SyncFile::create(&path))
            .map_err(RecordError::from)
            .and_then(|file| Recording::start(file, &info));
        let mut rec = match opened {
            Ok(rec) => rec,
            Err(e) => {
                self.failed(&name, &e);
                return;
            }
        };
        for e in std::mem::take(&mut self.idle_events) {
            if let Err(err) = rec.event(&e) {
                self.failed(&name, &err);
                return;
            }
        }
        let tally = Tally::dropped_before(self.link.dropped_samples());
        tracing::info!("recording the flight into {}", path.display());
        self.link.set_status(|st| {
            st.state = RecorderState::Recording;
            st.file = Some(name.clone());
            st.bytes = 0;
            st.error = None;
        });
        self.notify(&name, true, format!("started at tick {}", s.tick));
        self.open = Some(Open {
            rec,
            name,
            path,
            tally,
            closing: None,
        });
    }

    fn finish(&mut self, why: &str) {
        let Some(o) = self.open.take() else { return };
        let summary = o
            .tally
            .summary(self.link.dropped_samples(), self.hub.dt_s());
        let mut meta = summary_metadata(&summary);
        meta.insert(
            "dropped_events_since_start".to_owned(),
            self.link.dropped_events().to_string(),
        );
        let bytes = o.rec.bytes_written();
        let written = o
            .rec
            .finish(&meta)
            .and_then(|()| write_summary(&o.path, &summary).map_err(RecordError::from));
        if let Err(e) = written {
            self.failed(&o.name, &e);
            return;
        }
        tracing::info!(
            "recording {} finished ({why}): {} ticks, {:.1} s",
            o.path.display(),
            summary.ticks,
            summary.duration_s
        );
        self.link.set_status(|st| {
            st.state = RecorderState::Idle;
            st.bytes = bytes;
        });
        self.notify(
            &o.name,
            false,
            format!(
                "{why}: {} ticks, {:.1} s of flight, {} dropped",
                summary.ticks, summary.duration_s, summary.dropped_samples
            ),
        );
    }

    /// The open file failed: it is dropped (what reached the disk stays readable).
    fn fail(&mut self, e: &RecordError) {
        if let Some(o) = self.open.take() {
            self.failed(&o.name, e);
        }
    }

    fn failed(&mut self, name: &str, e: &RecordError) {
        tracing::error!("recording {name} failed: {e}; the flight goes on unrecorded");
        self.failed_at = Some(Instant::now());
        self.link.set_status(|st| {
            st.state = RecorderState::Failed;
            st.file = Some(name.to_owned());
            st.error = Some(e.to_string());
        });
        self.notify(
            name,
            false,
            format!("FAILED: {e}; the flight goes on unrecorded"),
        );
    }

    fn notify(&self, file: &str, recording: bool, detail: String) {
        self.hub.emit_now(
            WHO,
            EventKind::RecordingChanged {
                file: file.to_owned(),
                recording,
                detail,
            },
        );
    }
}

/// Writes `summary` beside the recording at `path` (`NAME.mcap.json`), whole or not at all: a
/// crash while it is written leaves the one before.
fn write_summary(path: &std::path::Path, summary: &FlightSummary) -> std::io::Result<()> {
    let target = summary_path(path);
    let mut partial = target.clone().into_os_string();
    partial.push(".partial");
    let json = serde_json::to_vec_pretty(summary).unwrap_or_default();
    std::fs::write(&partial, json)?;
    std::fs::rename(&partial, &target)
}
