//! Replaying a recording without loading it: [`ReplayFile::open`] reads only the file's summary
//! (chunk index, channels, metadata and attachments), and the per-tick records are decoded one
//! chunk at a time, from any flight time on ([`ReplayFile::seek`], [`ReplayFile::next`]). A
//! seek is a binary search over the chunks by the flight time of their first record, so a
//! one-hour file is found in a dozen chunk reads; the memory in use is the summary and one
//! decoded chunk (about six seconds of flight).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use mcap::Summary;
use mcap::records::Record;
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};
use protocol::record::ros2;
use protocol::{Event, TelemetrySample};

use crate::channels::{EVENTS_TOPIC, RECORD_TOPIC, log_from_cdr};
use crate::writer::EVENTS_ATTACHMENT;

/// Largest summary record, chunk or attachment a replay reads, bytes (a recording's chunks are
/// 4 MiB before compression; anything far larger is not one of Beeline's).
const RECORD_LIMIT_BYTES: usize = 256 << 20;
/// Largest uncompressed chunk replayed, bytes (the recorder writes 4-MiB chunks).
const CHUNK_LIMIT_BYTES: u64 = 256 << 20;

/// Why a recording cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The file cannot be read.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// Not an MCAP file, or a broken one.
    #[error("not a readable MCAP file: {0}")]
    Mcap(#[from] mcap::McapError),
    /// The file has no summary and chunk index: it was cut short (a crash, a kill, a recording
    /// still being written).
    #[error(
        "the file has no index (it was cut short by a crash or a kill, or it is still being \
         recorded); `beeline recordings recover FILE` writes an indexed copy"
    )]
    NoIndex,
    /// The record channel is not Beeline's record (another schema or encoding).
    #[error("{0}")]
    NotTheRecord(String),
    /// The file holds no per-tick record.
    #[error("the file holds no flight record (channel {RECORD_TOPIC})")]
    Empty,
    /// A record message that is not the record.
    #[error("a record message in the chunk at byte {offset}: {why}")]
    Record {
        /// The chunk's offset in the file.
        offset: u64,
        /// What is wrong.
        why: String,
    },
}

/// Where one chunk is in the file.
#[derive(Debug, Clone, Copy)]
struct ChunkSpan {
    offset: u64,
    length: u64,
}

/// A recording open for replay.
#[derive(Debug)]
pub struct ReplayFile {
    file: File,
    record_channel: u16,
    /// The chunks that hold records, in file order (which is tick order).
    chunks: Vec<ChunkSpan>,
    /// Each chunk's first record time, once read.
    firsts: Vec<Option<f64>>,
    /// The first record.
    first: TelemetrySample,
    /// The last record.
    last: TelemetrySample,
    events: Vec<Event>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    attachments: BTreeMap<String, Vec<u8>>,
}

/// A position in a [`ReplayFile`]: the decoded chunk and the next record in it.
#[derive(Debug, Default)]
pub struct Cursor {
    chunk: usize,
    samples: Vec<TelemetrySample>,
    next: usize,
}

fn summary(file: &mut File) -> Result<Summary, ReplayError> {
    let size = file.seek(SeekFrom::End(0))?;
    let mut reader = SummaryReader::new_with_options(
        SummaryReaderOptions::default()
            .with_file_size(size)
            .with_record_length_limit(RECORD_LIMIT_BYTES),
    );
    while let Some(event) = reader.next_event() {
        match event.map_err(|_| ReplayError::NoIndex)? {
            SummaryReadEvent::ReadRequest(need) => {
                let n = file.read(reader.insert(need))?;
                reader.notify_read(n);
            }
            SummaryReadEvent::SeekRequest(to) => reader.notify_seeked(file.seek(to)?),
        }
    }
    reader.finish().ok_or(ReplayError::NoIndex)
}

/// The chunks that hold messages of `channel`, in file order.
fn chunks_holding(summary: &Summary, channel: Option<u16>) -> Vec<ChunkSpan> {
    let mut spans: Vec<ChunkSpan> = summary
        .chunk_indexes
        .iter()
        .filter(|c| channel.is_some_and(|id| c.message_index_offsets.contains_key(&id)))
        .map(|c| ChunkSpan {
            offset: c.chunk_start_offset,
            length: c.chunk_length,
        })
        .collect();
    spans.sort_by_key(|c| c.offset);
    spans
}

/// The record at `offset`, `length` bytes long (opcode and length prefix included), parsed.
fn record_at(file: &mut File, offset: u64, length: u64) -> Result<Record<'static>, ReplayError> {
    let length = usize::try_from(length)
        .ok()
        .filter(|l| (9..=RECORD_LIMIT_BYTES).contains(l))
        .ok_or(mcap::McapError::RecordTooLarge {
            opcode: 0,
            len: length,
        })?;
    let mut buf = vec![0; length];
    file.seek(SeekFrom::Start(offset))?;
    file.read_exact(&mut buf)?;
    let body_len = u64::from_le_bytes(buf[1..9].try_into().unwrap_or_default());
    let body = buf
        .get(9..)
        .filter(|b| b.len() as u64 >= body_len)
        .ok_or(mcap::McapError::UnexpectedEof)?;
    #[expect(
        clippy::cast_possible_truncation,
        reason = "body_len is at most the buffer's length, a usize"
    )]
    let body = &body[..body_len as usize];
    Ok(crate::read::parse_record(buf[0], body)?.into_owned())
}

impl ReplayFile {
    /// Opens `path`: its summary, metadata, attachments and event list, and its first and last
    /// records.
    ///
    /// # Errors
    /// [`ReplayError`]: unreadable, not MCAP, without an index, or without records.
    pub fn open(path: &Path) -> Result<Self, ReplayError> {
        let mut file = File::open(path)?;
        let summary = summary(&mut file)?;
        let channel_of = |topic: &str| {
            summary
                .channels
                .values()
                .find(|c| c.topic == topic)
                .map(|c| c.id)
        };
        let record_channel = channel_of(RECORD_TOPIC).ok_or(ReplayError::Empty)?;
        if let Some(c) = summary.channels.get(&record_channel) {
            let schema = c.schema.as_ref().map(|s| s.name.as_str());
            crate::read::record_channel_is_ours(schema, &c.message_encoding)
                .map_err(ReplayError::NotTheRecord)?;
        }
        let chunks = chunks_holding(&summary, Some(record_channel));
        let mut metadata = BTreeMap::new();
        for m in &summary.metadata_indexes {
            if let Record::Metadata(m) = record_at(&mut file, m.offset, m.length)? {
                metadata.insert(m.name, m.metadata);
            }
        }
        let mut attachments = BTreeMap::new();
        for a in &summary.attachment_indexes {
            if let Record::Attachment { header, data, .. } =
                record_at(&mut file, a.offset, a.length)?
            {
                attachments.insert(header.name, data.into_owned());
            }
        }
        let (Some(&head), Some(&tail)) = (chunks.first(), chunks.last()) else {
            return Err(ReplayError::Empty);
        };
        let first_chunk = load_chunk(&mut file, head, record_channel, Pick::First)?;
        let last_chunk = load_chunk(&mut file, tail, record_channel, Pick::All)?;
        let (Some(&first), Some(&last)) = (first_chunk.first(), last_chunk.last()) else {
            return Err(ReplayError::Empty);
        };
        let mut firsts = vec![None; chunks.len()];
        firsts[0] = Some(first.time_s);
        let mut replay = Self {
            file,
            record_channel,
            firsts,
            chunks,
            first,
            last,
            events: Vec::new(),
            metadata,
            attachments,
        };
        replay.events = if let Some(lines) = replay.attachments.remove(EVENTS_ATTACHMENT) {
            parse_event_lines(&lines)
        } else {
            // A file without the list (recovered by an older version): its event chunks.
            let channel = channel_of(EVENTS_TOPIC);
            let spans = chunks_holding(&summary, channel);
            replay.scan_events(&spans, channel.unwrap_or(u16::MAX))?
        };
        replay.events.sort_by_key(|e| (e.tick, e.seq));
        Ok(replay)
    }

    /// The first record.
    #[must_use]
    pub fn first(&self) -> &TelemetrySample {
        &self.first
    }

    /// The last record.
    #[must_use]
    pub fn last(&self) -> &TelemetrySample {
        &self.last
    }

    /// Every event, by tick.
    #[must_use]
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// The metadata records (name → map): `beeline.flight`, `beeline.params`,
    /// `beeline.summary`.
    #[must_use]
    pub fn metadata(&self) -> &BTreeMap<String, BTreeMap<String, String>> {
        &self.metadata
    }

    /// An attachment's bytes (`configuration.json`, `parameter_schema.json`).
    #[must_use]
    pub fn attachment(&self, name: &str) -> Option<&[u8]> {
        self.attachments.get(name).map(Vec::as_slice)
    }

    /// The chunks that hold records.
    #[must_use]
    pub fn chunk_count(&self) -> usize {
        self.chunks.len()
    }

    /// The records of chunk `i` that `pick` asks for, in order.
    fn load(&mut self, i: usize, pick: Pick) -> Result<Vec<TelemetrySample>, ReplayError> {
        let out = load_chunk(&mut self.file, self.chunks[i], self.record_channel, pick)?;
        if let (Some(s), Pick::All | Pick::First) = (out.first(), pick) {
            self.firsts[i] = Some(s.time_s);
        }
        Ok(out)
    }

    fn scan_events(
        &mut self,
        spans: &[ChunkSpan],
        channel: u16,
    ) -> Result<Vec<Event>, ReplayError> {
        let mut events = Vec::new();
        for span in spans {
            let Record::Chunk { header, data } =
                record_at(&mut self.file, span.offset, span.length)?
            else {
                continue;
            };
            each_message(header, &data, channel, |data| {
                if let Some((_, json, _)) = log_from_cdr(data)
                    && let Ok(e) = serde_json::from_str(&json)
                {
                    events.push(e);
                }
                Ok(true)
            })?;
        }
        Ok(events)
    }

    /// The flight time of chunk `i`'s first record.
    fn first_time(&mut self, i: usize) -> Result<f64, ReplayError> {
        if let Some(t) = self.firsts[i] {
            return Ok(t);
        }
        let samples = self.load(i, Pick::First)?;
        Ok(samples.first().map_or(f64::INFINITY, |s| s.time_s))
    }

    /// A cursor at the first record at or after flight time `time_s` (at the first record for a
    /// time before it; past the last record for a time after it).
    ///
    /// # Errors
    /// When a chunk cannot be read or decoded.
    pub fn seek(&mut self, time_s: f64) -> Result<Cursor, ReplayError> {
        let chunk = self.chunk_of(time_s)?;
        let samples = self.load(chunk, Pick::All)?;
        let next = samples.partition_point(|s| s.time_s < time_s);
        let mut cursor = Cursor {
            chunk,
            samples,
            next,
        };
        if cursor.next == cursor.samples.len() {
            self.advance(&mut cursor)?;
        }
        Ok(cursor)
    }

    /// The last chunk whose first record is at or before `time_s` (the first chunk for a time
    /// before it), by binary search over the chunks' first records.
    fn chunk_of(&mut self, time_s: f64) -> Result<usize, ReplayError> {
        let (mut lo, mut hi) = (0, self.chunks.len());
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if self.first_time(mid)? <= time_s {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Ok(lo)
    }

    /// The records from flight time `from_s` until before `to_s` whose tick is a multiple of
    /// `every` (the others are not decoded): the history before a position, cheaply.
    ///
    /// # Errors
    /// When a chunk cannot be read or decoded.
    pub fn every(
        &mut self,
        from_s: f64,
        to_s: f64,
        every: u64,
    ) -> Result<Vec<TelemetrySample>, ReplayError> {
        let mut out = Vec::new();
        let mut chunk = self.chunk_of(from_s)?;
        while chunk < self.chunks.len() {
            let samples = self.load(chunk, Pick::Every(every.max(1)))?;
            let done = samples.last().is_some_and(|s| s.time_s >= to_s);
            out.extend(
                samples
                    .into_iter()
                    .filter(|s| (from_s..to_s).contains(&s.time_s)),
            );
            // A chunk's first record may not be a multiple: the next chunk's first time says
            // whether this one reached `to_s`.
            if done || chunk + 1 >= self.chunks.len() || self.first_time(chunk + 1)? >= to_s {
                break;
            }
            chunk += 1;
        }
        Ok(out)
    }

    /// Loads the chunk after the cursor's when its own is used up.
    fn advance(&mut self, cursor: &mut Cursor) -> Result<(), ReplayError> {
        while cursor.next >= cursor.samples.len() && cursor.chunk + 1 < self.chunks.len() {
            cursor.chunk += 1;
            cursor.samples = self.load(cursor.chunk, Pick::All)?;
            cursor.next = 0;
        }
        Ok(())
    }

    /// The record at the cursor, without moving it on (loading the next chunk when the
    /// cursor's is used up); `None` after the last.
    ///
    /// # Errors
    /// When a chunk cannot be read or decoded.
    pub fn peek(&mut self, cursor: &mut Cursor) -> Result<Option<TelemetrySample>, ReplayError> {
        self.advance(cursor)?;
        Ok(cursor.samples.get(cursor.next).copied())
    }

    /// The record at the cursor, moving it on; `None` after the last.
    ///
    /// # Errors
    /// When a chunk cannot be read or decoded.
    pub fn next(&mut self, cursor: &mut Cursor) -> Result<Option<TelemetrySample>, ReplayError> {
        self.advance(cursor)?;
        let s = cursor.samples.get(cursor.next).copied();
        if s.is_some() {
            cursor.next += 1;
        }
        Ok(s)
    }
}

/// Which records of a chunk to decode.
#[derive(Debug, Clone, Copy)]
enum Pick {
    /// Every one.
    All,
    /// The first only.
    First,
    /// Those whose tick is a multiple of this (the others are skipped undecoded).
    Every(u64),
}

/// The tick of a record message, read from its CDR bytes without decoding the rest (the tick
/// is the record's first field, right after the 4-byte CDR header).
fn cdr_tick(data: &[u8]) -> Option<u64> {
    Some(u64::from_le_bytes(data.get(4..12)?.try_into().ok()?))
}

/// The records of the chunk at `span` (messages of `channel`) that `pick` asks for, in order.
fn load_chunk(
    file: &mut File,
    span: ChunkSpan,
    channel: u16,
    pick: Pick,
) -> Result<Vec<TelemetrySample>, ReplayError> {
    let bad = |why: String| ReplayError::Record {
        offset: span.offset,
        why,
    };
    let Record::Chunk { header, data } = record_at(file, span.offset, span.length)? else {
        return Err(bad("not a chunk".to_owned()));
    };
    let mut out = Vec::new();
    each_message(header, &data, channel, |data| {
        if let Pick::Every(n) = pick
            && !cdr_tick(data).is_some_and(|t| t.is_multiple_of(n))
        {
            return Ok(true);
        }
        let bytes =
            ros2::record_from_cdr(TelemetrySample::FIELDS, data).map_err(|e| bad(e.to_string()))?;
        out.push(TelemetrySample::read_record(&bytes).map_err(|e| bad(e.to_string()))?);
        Ok(!matches!(pick, Pick::First))
    })?;
    Ok(out)
}

/// Hands the payload of every message of `channel` in a chunk to `each`, in order, until it
/// answers `false`.
fn each_message(
    header: mcap::records::ChunkHeader,
    data: &[u8],
    channel: u16,
    mut each: impl FnMut(&[u8]) -> Result<bool, ReplayError>,
) -> Result<(), ReplayError> {
    // A chunk that claims more than the file's own 4-MiB chunks by far (a decompression
    // bomb) is refused before it is inflated.
    if header.uncompressed_size > CHUNK_LIMIT_BYTES {
        return Err(mcap::McapError::RecordTooLarge {
            opcode: mcap::records::op::CHUNK,
            len: header.uncompressed_size,
        }
        .into());
    }
    for record in mcap::read::ChunkReader::new(header, data)? {
        if let Record::Message { header, data } = record?
            && header.channel_id == channel
            && !each(&data)?
        {
            break;
        }
    }
    Ok(())
}

fn parse_event_lines(lines: &[u8]) -> Vec<Event> {
    lines
        .split(|b| *b == b'\n')
        .filter_map(|line| serde_json::from_slice(line).ok())
        .collect()
}
