//! One recording being written: an MCAP file with zstd-compressed chunks, its channels
//! ([`crate::channels`]) and metadata, whose chunk is closed and whose file is synced to disk
//! at least once a second ([`Recording::keep_safe`]), so that a station killed or unpowered
//! leaves a file the official readers open up to its last second. [`Recording::finish`] writes
//! the summary and the indexes that let viewers seek.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Seek, SeekFrom, Write};
use std::path::Path;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use mcap::records::{MessageHeader, Metadata};
use protocol::{Event, TelemetrySample};

use crate::channels::{self, MESSAGE_ENCODING, SCHEMA_ENCODING};
use crate::scene::{self, Scene, SceneCursor, SceneWorld};

/// How often the open chunk is closed and the file synced, at most.
pub const SAFE_EVERY: Duration = Duration::from_secs(1);

/// The attachment a finished recording lists its events in (one JSON object per line, in
/// order), so that a replay marks them on its timeline without reading the whole file.
pub const EVENTS_ATTACHMENT: &str = "events.jsonl";
/// Most events [`EVENTS_ATTACHMENT`] lists (the file's event channel has every one).
pub const EVENTS_ATTACHMENT_MAX: usize = 50_000;

/// Where a recording's bytes go: a file, or (in tests) anything that can also fail.
pub trait Storage: Write + Seek + Send {
    /// Makes what was written durable (`fsync`-like).
    ///
    /// # Errors
    /// The storage's.
    fn sync(&mut self) -> std::io::Result<()>;
}

/// A file on disk, synced with `sync_data`.
#[derive(Debug)]
pub struct SyncFile(File);

impl SyncFile {
    /// Creates (or truncates) `path`.
    ///
    /// # Errors
    /// When the file cannot be created.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        File::create(path).map(Self)
    }
}

impl Write for SyncFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.flush()
    }
}

impl Seek for SyncFile {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.0.seek(pos)
    }
}

impl Storage for SyncFile {
    fn sync(&mut self) -> std::io::Result<()> {
        self.0.sync_data()
    }
}

/// Why a recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The MCAP writer (or the storage under it) failed.
    #[error("writing the recording: {}", with_cause(.0))]
    Mcap(#[from] mcap::McapError),
    /// The storage failed to sync or to open.
    #[error("storage: {0}")]
    Io(#[from] std::io::Error),
}

/// An error with the error under it, if any (the MCAP writer's I/O errors say only that they
/// are I/O errors).
fn with_cause(e: &mcap::McapError) -> String {
    match std::error::Error::source(e) {
        Some(cause) => format!("{e}: {cause}"),
        None => e.to_string(),
    }
}

/// What a recording says about itself at its start (MCAP metadata `beeline.flight`).
#[derive(Debug, Clone, Default)]
pub struct FlightInfo {
    /// Key → value, e.g. `software_version`, `git_commit`, `vehicle`, `scenario`, `seed`,
    /// `controller`, `estimator`, `trajectory` (JSON), `started_unix_ns`.
    pub fields: BTreeMap<String, String>,
    /// The parameter values in force (key → JSON value), metadata `beeline.params`.
    pub params: BTreeMap<String, String>,
    /// Attachments: name → (media type, bytes), e.g. the resolved configuration and the
    /// parameter schema.
    pub attachments: Vec<(String, String, Vec<u8>)>,
    /// The 3D scene's geofence, path and drive limit (default: the vehicle alone).
    pub scene: Scene,
}

struct ChannelIds {
    mocap: u16,
    record: u16,
    pose: u16,
    reference: u16,
    tf: u16,
    events: u16,
    scene: u16,
}

/// An MCAP recording being written.
pub struct Recording<S: Storage> {
    writer: mcap::Writer<Syncing<S>>,
    /// The storage under the writer, to sync it.
    shared: Arc<Mutex<S>>,
    ids: ChannelIds,
    scene: Scene,
    scene_cursor: SceneCursor,
    sequence: u32,
    last_safe: Instant,
    /// The events so far as JSON lines, for [`EVENTS_ATTACHMENT`].
    event_lines: Vec<u8>,
    events: usize,
    /// When the recording started, ns since the Unix epoch (the attachments' time).
    created_unix_ns: u64,
}

/// The storage as the MCAP writer sees it; the recording keeps another handle to sync it.
struct Syncing<S>(Arc<Mutex<S>>);

impl<S: Storage> Write for Syncing<S> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.lock()?.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.lock()?.flush()
    }
}

impl<S: Storage> Seek for Syncing<S> {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.lock()?.seek(pos)
    }
}

fn lock<S>(storage: &Mutex<S>) -> std::io::Result<MutexGuard<'_, S>> {
    storage
        .lock()
        .map_err(|_| std::io::Error::other("the storage's lock is poisoned"))
}

impl<S> Syncing<S> {
    fn lock(&self) -> std::io::Result<MutexGuard<'_, S>> {
        lock(&self.0)
    }
}

impl<S: Storage> Recording<S> {
    /// Starts a recording on `storage`: the header, the schemas and channels, `info`.
    ///
    /// # Errors
    /// When the storage fails.
    pub fn start(storage: S, info: &FlightInfo) -> Result<Self, RecordError> {
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(4 << 20))
            .library(concat!("beeline ", env!("CARGO_PKG_VERSION")));
        let shared = Arc::new(Mutex::new(storage));
        let mut writer = options.create(Syncing(Arc::clone(&shared)))?;
        let no_metadata = BTreeMap::new();
        let mut channel = |schema: &str, definition: String, topic: &str| {
            let schema = writer.add_schema(schema, SCHEMA_ENCODING, definition.as_bytes())?;
            writer.add_channel(schema, topic, MESSAGE_ENCODING, &no_metadata)
        };
        let ids = ChannelIds {
            record: channel(
                channels::RECORD_SCHEMA,
                channels::record_definition(),
                channels::RECORD_TOPIC,
            )?,
            pose: channel(
                channels::POSE_SCHEMA,
                channels::pose_definition(),
                channels::POSE_TOPIC,
            )?,
            reference: channel(
                channels::POSE_SCHEMA,
                channels::pose_definition(),
                channels::REFERENCE_TOPIC,
            )?,
            tf: channel(
                channels::TF_SCHEMA,
                channels::tf_definition(),
                channels::TF_TOPIC,
            )?,
            events: channel(
                channels::LOG_SCHEMA,
                channels::log_definition(),
                channels::EVENTS_TOPIC,
            )?,
            mocap: channel(
                channels::MOCAP_SCHEMA,
                channels::mocap_definition(),
                channels::MOCAP_TOPIC,
            )?,
            scene: channel(
                scene::SCENE_SCHEMA,
                scene::scene_definition(),
                scene::SCENE_TOPIC,
            )?,
        };
        writer.write_metadata(&Metadata {
            name: "beeline.flight".to_owned(),
            metadata: info.fields.clone(),
        })?;
        writer.write_metadata(&Metadata {
            name: "beeline.params".to_owned(),
            metadata: info.params.clone(),
        })?;
        let created = info
            .fields
            .get("started_unix_ns")
            .and_then(|t| t.parse().ok())
            .unwrap_or(0);
        for (name, media_type, data) in &info.attachments {
            writer.attach(&mcap::Attachment {
                log_time: created,
                create_time: created,
                name: name.clone(),
                media_type: media_type.clone(),
                data: std::borrow::Cow::Borrowed(data),
            })?;
        }
        Ok(Self {
            writer,
            shared,
            ids,
            scene: info.scene.clone(),
            scene_cursor: SceneCursor::default(),
            sequence: 0,
            last_safe: Instant::now(),
            event_lines: Vec::new(),
            events: 0,
            created_unix_ns: created,
        })
    }

    fn put(&mut self, channel_id: u16, unix_ns: u64, data: &[u8]) -> Result<(), RecordError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = MessageHeader {
            channel_id,
            sequence: self.sequence,
            log_time: unix_ns,
            publish_time: unix_ns,
        };
        self.writer.write_to_known_channel(&header, data)?;
        Ok(())
    }

    /// Records one tick: the record, every [`channels::VIEWER_EVERY_TICKS`] ticks the viewer
    /// channels, every [`scene::SCENE_EVERY_TICKS`] the scene.
    ///
    /// # Errors
    /// When the storage fails.
    pub fn sample(&mut self, s: &TelemetrySample) -> Result<(), RecordError> {
        self.sample_at(s, s.unix_time_ns)
    }

    /// As [`Recording::sample`], logged at `log_time_ns` instead of the record's wall clock (a
    /// headless flight, which has none, logs its flight time).
    ///
    /// # Errors
    /// When the storage fails.
    pub fn sample_at(&mut self, s: &TelemetrySample, log_time_ns: u64) -> Result<(), RecordError> {
        let t = log_time_ns;
        self.put(self.ids.record, t, &channels::record_message(s))?;
        if s.tick.is_multiple_of(channels::VIEWER_EVERY_TICKS) {
            self.put(self.ids.pose, t, &channels::pose_message(s, t))?;
            self.put(self.ids.reference, t, &channels::reference_message(s, t))?;
            self.put(self.ids.tf, t, &channels::tf_message(s, t))?;
        }
        if s.tick.is_multiple_of(scene::SCENE_EVERY_TICKS) {
            let message = self.scene.message(s, t, &mut self.scene_cursor);
            self.put(self.ids.scene, t, &message)?;
        }
        Ok(())
    }

    /// The geofence or the mission changed: the scene's next message carries the new ones.
    pub fn set_scene_world(&mut self, world: SceneWorld) {
        self.scene.set_world(world);
    }

    /// Records one event, stamped with its wall-clock time.
    ///
    /// # Errors
    /// When the storage fails.
    pub fn event(&mut self, e: &Event) -> Result<(), RecordError> {
        let unix_ns = e.unix_ms.saturating_mul(1_000_000);
        let message = channels::log_message(e, unix_ns);
        if self.events < EVENTS_ATTACHMENT_MAX
            && serde_json::to_writer(&mut self.event_lines, e).is_ok()
        {
            self.event_lines.push(b'\n');
            self.events += 1;
        }
        self.put(self.ids.events, unix_ns, &message)
    }

    /// Records one motion-capture report, logged at its receipt.
    ///
    /// # Errors
    /// When the storage fails.
    pub fn mocap(&mut self, m: &channels::MocapReport) -> Result<(), RecordError> {
        self.put(
            self.ids.mocap,
            m.received_unix_ns,
            &channels::mocap_message(m),
        )
    }

    /// Closes the open chunk and syncs the file when the last time was a second ago or more
    /// (or at once with `now = true`).
    ///
    /// # Errors
    /// When the storage fails.
    pub fn keep_safe(&mut self, now: bool) -> Result<(), RecordError> {
        if now || self.last_safe.elapsed() >= SAFE_EVERY {
            self.writer.flush()?;
            lock(&self.shared)?.sync()?;
            self.last_safe = Instant::now();
        }
        Ok(())
    }

    /// Bytes handed to the storage so far. The open chunk goes to the storage as the compressor
    /// emits it, under a placeholder header that is filled in when the chunk closes.
    #[must_use]
    pub fn bytes_written(&self) -> u64 {
        lock(&self.shared)
            .ok()
            .and_then(|mut s| s.stream_position().ok())
            .unwrap_or(0)
    }

    /// Ends the recording: the events as attachment [`EVENTS_ATTACHMENT`], `summary` as
    /// metadata `beeline.summary`, then MCAP's summary section and indexes, then a sync.
    ///
    /// # Errors
    /// When the storage fails.
    pub fn finish(mut self, summary: &BTreeMap<String, String>) -> Result<(), RecordError> {
        self.writer.attach(&mcap::Attachment {
            log_time: self.created_unix_ns,
            create_time: self.created_unix_ns,
            name: EVENTS_ATTACHMENT.to_owned(),
            media_type: "application/jsonl".to_owned(),
            data: std::borrow::Cow::Borrowed(&self.event_lines),
        })?;
        self.writer.write_metadata(&Metadata {
            name: "beeline.summary".to_owned(),
            metadata: summary.clone(),
        })?;
        self.writer.finish()?;
        lock(&self.shared)?.sync()?;
        Ok(())
    }
}
