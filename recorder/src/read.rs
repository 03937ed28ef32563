//! Reading recordings back: the per-tick records of a file (complete, or cut short by a crash),
//! and [`recover`], which writes a complete, indexed copy of a cut file.

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::io::Read;

use mcap::read::Options;
use mcap::records::{MessageHeader, Record};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use protocol::TelemetrySample;
use protocol::record::ros2;

use crate::channels::{EVENTS_TOPIC, MOCAP_TOPIC, RECORD_TOPIC};
use crate::writer::{EVENTS_ATTACHMENT, Storage};

/// Why a recording cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// Not an MCAP file, or broken before its first message.
    #[error("not a readable MCAP file: {0}")]
    Mcap(#[from] mcap::McapError),
    /// The file cannot be read.
    #[error("reading: {0}")]
    Io(#[from] std::io::Error),
    /// The record channel is not Beeline's record (another schema or encoding).
    #[error("{0}")]
    NotTheRecord(String),
    /// A record message that is not the record.
    #[error("record message {index}: {why}")]
    Record {
        /// Its index among the record messages.
        index: usize,
        /// What is wrong.
        why: String,
    },
}

/// What a file held, read front to back.
#[derive(Debug, Default)]
pub struct Contents {
    /// Every complete per-tick record, in file order.
    pub samples: Vec<TelemetrySample>,
    /// Every event, as its JSON, in file order.
    pub events: Vec<String>,
    /// Motion-capture reports (a real vehicle's).
    pub mocap_reports: usize,
    /// Messages of every channel, in file order.
    pub messages: usize,
    /// True when the file ended before its end (a cut file: the reader stopped at the first
    /// incomplete record).
    pub cut: bool,
}

fn sample(index: usize, data: &[u8]) -> Result<TelemetrySample, ReadError> {
    let bad = |why: String| ReadError::Record { index, why };
    let bytes =
        ros2::record_from_cdr(TelemetrySample::FIELDS, data).map_err(|e| bad(e.to_string()))?;
    TelemetrySample::read_record(&bytes).map_err(|e| bad(e.to_string()))
}

/// Reads every message of `file` in order, stopping (with `cut`) where a cut file ends.
///
/// # Errors
/// [`ReadError`] when the file is not MCAP, or a record message does not decode.
pub fn read(file: &[u8]) -> Result<Contents, ReadError> {
    let mut out = Contents::default();
    let (messages, cut) = scan(file, |item| match item {
        Item::Sample(s) => out.samples.push(s),
        Item::Event(json) => out.events.push(json),
        Item::Mocap => out.mocap_reports += 1,
    })?;
    out.messages = messages;
    out.cut = cut;
    Ok(out)
}

/// One thing [`scan`] found (handed over at once, never stored in bulk).
#[derive(Debug)]
#[expect(
    clippy::large_enum_variant,
    reason = "passed by value to a callback one at a time; boxing would allocate per tick"
)]
pub enum Item {
    /// A per-tick record.
    Sample(TelemetrySample),
    /// An event, as its JSON.
    Event(String),
    /// A motion-capture report.
    Mocap,
}

/// Goes through `file` front to back, handing each record and event to `each` as it is
/// decoded (nothing is kept); returns the messages seen and whether the file was cut.
///
/// # Errors
/// [`ReadError`] when the file is not MCAP, or a record message does not decode.
pub fn scan(file: &[u8], each: impl FnMut(Item)) -> Result<(usize, bool), ReadError> {
    scan_from(file, each)
}

/// As [`scan`], reading `source` a buffer at a time: a file of any length in the memory of
/// one chunk.
///
/// # Errors
/// [`ReadError`] when the source cannot be read, is not MCAP, or a record message does not
/// decode.
pub fn scan_from(
    source: impl Read,
    mut each: impl FnMut(Item),
) -> Result<(usize, bool), ReadError> {
    let mut topics: HashMap<u16, Topic> = HashMap::new();
    let mut schemas: HashMap<u16, String> = HashMap::new();
    let mut messages = 0;
    let mut records = 0;
    let cut = each_record(source, |record| {
        match record {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => {
                let topic = Topic::of(&c.topic);
                if matches!(topic, Topic::Record) {
                    let schema = schemas.get(&c.schema_id).map(String::as_str);
                    record_channel_is_ours(schema, &c.message_encoding)
                        .map_err(ReadError::NotTheRecord)?;
                }
                topics.insert(c.id, topic);
            }
            Record::Message { header, data } => {
                match topics.get(&header.channel_id) {
                    Some(Topic::Record) => {
                        each(Item::Sample(sample(records, &data)?));
                        records += 1;
                    }
                    Some(Topic::Events) => {
                        if let Some((_, json, _)) = crate::channels::log_from_cdr(&data) {
                            each(Item::Event(json));
                        }
                    }
                    Some(Topic::Mocap) => each(Item::Mocap),
                    Some(Topic::Other) | None => {}
                }
                messages += 1;
            }
            _ => {}
        }
        Ok::<(), ReadError>(())
    })?;
    Ok((messages, cut))
}

/// Whether the record channel carries Beeline's record: its schema and encoding, or what they
/// are instead (another tool's file on the same topic would decode as garbage).
///
/// # Errors
/// The channel's schema and encoding, and what they should be.
pub(crate) fn record_channel_is_ours(schema: Option<&str>, encoding: &str) -> Result<(), String> {
    use crate::channels::RECORD_SCHEMA;
    if schema == Some(RECORD_SCHEMA) && encoding == "cdr" {
        return Ok(());
    }
    Err(format!(
        "channel {RECORD_TOPIC} has schema {} in {encoding:?}; a Beeline record is \
         {RECORD_SCHEMA} in \"cdr\"",
        schema.map_or_else(|| "none".to_owned(), |s| format!("{s:?}"))
    ))
}

/// The channels [`scan_from`] hands on.
#[derive(Debug, Clone, Copy)]
enum Topic {
    Record,
    Events,
    Mocap,
    Other,
}

impl Topic {
    fn of(topic: &str) -> Self {
        match topic {
            RECORD_TOPIC => Self::Record,
            EVENTS_TOPIC => Self::Events,
            MOCAP_TOPIC => Self::Mocap,
            _ => Self::Other,
        }
    }
}

/// Reads `source` front to back a buffer at a time, the chunks decompressed one at a time,
/// and hands `each` every record in file order (those inside chunks instead of the chunks);
/// returns true when the file was cut: it ended inside a record, or before its footer.
///
/// # Errors
/// The source's read errors, a source that is not MCAP, or `each`'s.
pub fn each_record<E>(
    mut source: impl Read,
    mut each: impl FnMut(Record<'_>) -> Result<(), E>,
) -> Result<bool, E>
where
    E: From<mcap::McapError> + From<std::io::Error>,
{
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default().with_record_length_limit(RECORD_LENGTH_LIMIT),
    );
    let mut seen = 0_usize;
    let mut footer = false;
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                // A length field past any record's limit (a crafted or damaged file) is refused
                // before its buffer is allocated.
                if need > RECORD_LENGTH_LIMIT.saturating_add(CHUNK_HEADER_SLACK) {
                    return Err(std::io::Error::new(
                        std::io::ErrorKind::InvalidData,
                        format!("a record asks for {need} bytes, past the {RECORD_LENGTH_LIMIT}-byte limit"),
                    )
                    .into());
                }
                let n = source.read(reader.insert(need))?;
                reader.notify_read(n);
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                let record = parse_record(opcode, data)?;
                footer |= matches!(record, Record::Footer(_));
                seen += 1;
                each(record)?;
            }
            // A file that began as MCAP and ends inside a record was cut there.
            Err(_) if seen > 0 => return Ok(true),
            Err(e) => return Err(e.into()),
        }
    }
    Ok(!footer)
}

/// Largest record outside a chunk a reader takes, bytes (a recording's attachments are
/// kilobytes; the events list of a long flight a few megabytes).
const RECORD_LENGTH_LIMIT: usize = 256 << 20;
/// A chunk's header beside its records (times, sizes, CRC, the compression's name), bytes.
const CHUNK_HEADER_SLACK: usize = 1 << 10;

/// `mcap::parse_record`, with the checks it lacks for a body that lies about its lengths: an
/// attachment whose name and media type leave no room for its CRC is an error, not a panic
/// (mcap 0.24 slices past the body's end).
///
/// # Errors
/// A record that does not parse.
pub(crate) fn parse_record(opcode: u8, body: &[u8]) -> Result<Record<'_>, mcap::McapError> {
    if opcode == mcap::records::op::ATTACHMENT {
        let length_at = |at: usize| {
            body.get(at..at + 4)
                .and_then(|b| b.try_into().ok())
                .map(|b| u32::from_le_bytes(b) as usize)
        };
        // Log and create times, name, media type, data length; then the data and a CRC.
        let header_len = length_at(16).and_then(|name| {
            let media_at = 20usize.checked_add(name)?;
            let media = length_at(media_at)?;
            media_at.checked_add(4)?.checked_add(media)?.checked_add(8)
        });
        let needed = header_len.and_then(|h| h.checked_add(4));
        if needed.is_none_or(|n| body.len() < n) {
            return Err(mcap::McapError::RecordTooShort {
                opcode,
                len: body.len() as u64,
                expected: needed.map_or(u64::MAX, |n| n as u64),
            });
        }
    }
    mcap::parse_record(opcode, body)
}

/// What [`recover`] copied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Recovered {
    /// Messages copied.
    pub messages: usize,
    /// Metadata records copied.
    pub metadata: usize,
    /// Attachments copied.
    pub attachments: usize,
}

/// Writes to `out` a complete, indexed copy of `file` — every message, metadata record and
/// attachment up to where a cut file ends — so that viewers can seek in it.
///
/// # Errors
/// When `file` is not MCAP or `out` fails.
pub fn recover<S: Storage>(file: &[u8], out: S) -> Result<Recovered, RecoverError> {
    recover_from(file, out)
}

/// As [`recover`], reading `source` a buffer at a time (a file of any length in the memory of
/// one chunk), in one pass.
///
/// # Errors
/// When `source` cannot be read or is not MCAP, or `out` fails.
pub fn recover_from<S: Storage>(source: impl Read, out: S) -> Result<Recovered, RecoverError> {
    let mut writer = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .library(concat!(
            "beeline ",
            env!("CARGO_PKG_VERSION"),
            " (recovered)"
        ))
        .create(out)?;
    let mut done = Recovered::default();
    let mut listed = false;
    // The input's schemas by id, and its channels' ids in the copy.
    let mut schemas: HashMap<u16, (String, String, Vec<u8>)> = HashMap::new();
    let mut channels: HashMap<u16, u16> = HashMap::new();
    // A cut file never got its event list (it is written at the end): it is made from the
    // event messages.
    let mut event_lines = Vec::new();
    let mut events_channel = None;
    each_record(source, |record| {
        match record {
            Record::Metadata(m) => {
                writer.write_metadata(&m)?;
                done.metadata += 1;
            }
            Record::Attachment { header, data, .. } => {
                listed |= header.name == EVENTS_ATTACHMENT;
                writer.attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })?;
                done.attachments += 1;
            }
            Record::Schema { header, data } => {
                schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) if !channels.contains_key(&c.id) => {
                let schema_id = match schemas.get(&c.schema_id) {
                    Some((name, encoding, data)) => writer.add_schema(name, encoding, data)?,
                    None => 0,
                };
                let id =
                    writer.add_channel(schema_id, &c.topic, &c.message_encoding, &c.metadata)?;
                channels.insert(c.id, id);
                if c.topic == EVENTS_TOPIC {
                    events_channel = Some(c.id);
                }
            }
            Record::Message { header, data } => {
                let Some(&channel_id) = channels.get(&header.channel_id) else {
                    return Ok(()); // a message of no channel: not the writer's
                };
                if events_channel == Some(header.channel_id)
                    && let Some((_, json, _)) = crate::channels::log_from_cdr(&data)
                {
                    event_lines.extend_from_slice(json.as_bytes());
                    event_lines.push(b'\n');
                }
                writer.write_to_known_channel(
                    &MessageHeader {
                        channel_id,
                        ..header
                    },
                    &data,
                )?;
                done.messages += 1;
            }
            _ => {}
        }
        Ok::<(), RecoverError>(())
    })?;
    if !listed {
        writer.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: EVENTS_ATTACHMENT.to_owned(),
            media_type: "application/jsonl".to_owned(),
            data: Cow::Owned(event_lines),
        })?;
        done.attachments += 1;
    }
    writer.finish()?;
    Ok(done)
}

/// Why a recovery failed.
#[derive(Debug, thiserror::Error)]
pub enum RecoverError {
    /// The input is not MCAP, or the output failed.
    #[error(transparent)]
    Mcap(#[from] mcap::McapError),
    /// The input cannot be read.
    #[error("reading: {0}")]
    Io(#[from] std::io::Error),
}

/// The metadata records of a file (name → its map), as far as the file reaches.
#[must_use]
pub fn metadata(file: &[u8]) -> BTreeMap<String, BTreeMap<String, String>> {
    let mut out = BTreeMap::new();
    let Ok(reader) =
        mcap::read::LinearReader::new_with_options(file, Options::IgnoreEndMagic.into())
    else {
        return out;
    };
    for record in reader {
        let Ok(record) = record else { break };
        if let mcap::records::Record::Metadata(m) = record {
            out.insert(m.name, m.metadata);
        }
    }
    out
}
