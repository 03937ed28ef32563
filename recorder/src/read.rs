//! Reading recordings back: the per-tick records of a file (complete, or cut short by a crash),
//! and [`recover`], which writes a complete, indexed copy of a cut file.

use std::borrow::Cow;
use std::collections::BTreeMap;

use mcap::read::Options;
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
pub fn scan(file: &[u8], mut each: impl FnMut(Item)) -> Result<(usize, bool), ReadError> {
    let stream = mcap::MessageStream::new_with_options(file, Options::IgnoreEndMagic.into())?;
    let mut messages = 0;
    let mut records = 0;
    let mut cut = false;
    for message in stream {
        let Ok(m) = message else {
            cut = true;
            break;
        };
        if m.channel.topic == RECORD_TOPIC {
            each(Item::Sample(sample(records, &m.data)?));
            records += 1;
        } else if m.channel.topic == EVENTS_TOPIC
            && let Some((_, json, _)) = crate::channels::log_from_cdr(&m.data)
        {
            each(Item::Event(json));
        } else if m.channel.topic == MOCAP_TOPIC {
            each(Item::Mocap);
        }
        messages += 1;
    }
    cut |= mcap::Summary::read(file).ok().flatten().is_none();
    Ok((messages, cut))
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
    let reader = mcap::read::LinearReader::new_with_options(file, Options::IgnoreEndMagic.into())?;
    for record in reader {
        let Ok(record) = record else { break };
        match record {
            mcap::records::Record::Metadata(m) => {
                writer.write_metadata(&m)?;
                done.metadata += 1;
            }
            mcap::records::Record::Attachment { header, data, .. } => {
                listed |= header.name == EVENTS_ATTACHMENT;
                writer.attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data: Cow::Owned(data.into_owned()),
                })?;
                done.attachments += 1;
            }
            _ => {}
        }
    }
    // A cut file never got its event list (it is written at the end): it is made from the
    // event messages.
    let mut event_lines = (!listed).then(Vec::new);
    let stream = mcap::MessageStream::new_with_options(file, Options::IgnoreEndMagic.into())?;
    for message in stream {
        let Ok(m) = message else { break };
        if let Some(lines) = event_lines.as_mut()
            && m.channel.topic == EVENTS_TOPIC
            && let Some((_, json, _)) = crate::channels::log_from_cdr(&m.data)
        {
            lines.extend_from_slice(json.as_bytes());
            lines.push(b'\n');
        }
        writer.write(&m)?;
        done.messages += 1;
    }
    if let Some(lines) = event_lines {
        writer.attach(&mcap::Attachment {
            log_time: 0,
            create_time: 0,
            name: EVENTS_ATTACHMENT.to_owned(),
            media_type: "application/jsonl".to_owned(),
            data: Cow::Owned(lines),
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
