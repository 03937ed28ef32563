//! The binary telemetry frame: its header and records, encoded and decoded (the layout is in
//! the parent module's documentation).

use crate::record::BadCode;

use super::{FRAME_HEADER_BYTES, FRAME_MAGIC, RECORD_BYTES, TelemetrySample};

/// A malformed binary telemetry frame.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TelemetryDecodeError {
    /// Shorter than its header says.
    #[error("frame of {len} bytes is shorter than the {needed} its header announces")]
    Truncated {
        /// Bytes received.
        len: usize,
        /// Bytes needed.
        needed: usize,
    },
    /// Does not start with `BLT`.
    #[error("not a telemetry frame (bad magic)")]
    BadMagic,
    /// A telemetry frame of another record layout version.
    #[error("telemetry frame of layout version {found:?}; this reader reads version {}", char::from(FRAME_MAGIC[3]))]
    OtherVersion {
        /// The version byte found (ASCII).
        found: char,
    },
    /// The record size is smaller than this version's record.
    #[error("record size {0} is smaller than {RECORD_BYTES}")]
    RecordTooSmall(usize),
    /// An enum byte has no meaning.
    #[error("byte {offset} of record {record} holds {value}, which names no {what}")]
    BadCode {
        /// Record index.
        record: usize,
        /// Byte offset in the record.
        offset: usize,
        /// The value.
        value: u8,
        /// What it should name.
        what: &'static str,
    },
}

/// Most samples one frame can hold (its count is 16-bit).
pub const MAX_FRAME_SAMPLES: usize = u16::MAX as usize;

/// `samples` had more than [`MAX_FRAME_SAMPLES`] for one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{0} samples do not fit one frame (at most {MAX_FRAME_SAMPLES}); use encode_frames")]
pub struct FrameTooLong(pub usize);

/// Encodes `samples` as one binary frame into `out` (cleared first), announcing `skipped`
/// samples missed since the previous frame.
///
/// # Errors
/// [`FrameTooLong`] for more than [`MAX_FRAME_SAMPLES`] samples (`out` is left empty).
pub fn encode_frame(
    samples: &[TelemetrySample],
    skipped: u64,
    out: &mut Vec<u8>,
) -> Result<(), FrameTooLong> {
    out.clear();
    let count = u16::try_from(samples.len()).map_err(|_| FrameTooLong(samples.len()))?;
    out.reserve(FRAME_HEADER_BYTES + samples.len() * RECORD_BYTES);
    out.extend_from_slice(&FRAME_MAGIC);
    out.extend_from_slice(&count.to_le_bytes());
    #[expect(clippy::cast_possible_truncation, reason = "256 fits")]
    out.extend_from_slice(&(RECORD_BYTES as u16).to_le_bytes());
    out.extend_from_slice(&skipped.to_le_bytes());
    for s in samples {
        s.write_record(out);
    }
    Ok(())
}

/// Encodes any number of `samples` as consecutive frames of at most `per_frame` samples
/// (clamped to 1..=[`MAX_FRAME_SAMPLES`]); the first frame announces `skipped`.
#[must_use]
pub fn encode_frames(samples: &[TelemetrySample], skipped: u64, per_frame: usize) -> Vec<Vec<u8>> {
    let per_frame = per_frame.clamp(1, MAX_FRAME_SAMPLES);
    samples
        .chunks(per_frame)
        .enumerate()
        .map(|(i, chunk)| {
            let mut out = Vec::new();
            // A chunk never exceeds the limit.
            let _ = encode_frame(chunk, if i == 0 { skipped } else { 0 }, &mut out);
            out
        })
        .collect()
}

/// A decoded binary frame.
#[derive(Debug, Clone, PartialEq)]
pub struct TelemetryFrame {
    /// Samples the client skipped before this frame.
    pub skipped: u64,
    /// The samples, oldest first.
    pub samples: Vec<TelemetrySample>,
}

/// Decodes one binary frame.
///
/// # Errors
/// [`TelemetryDecodeError`] for a truncated frame, bad magic, a too-small record size or an
/// enum byte that names nothing.
pub fn decode_frame(b: &[u8]) -> Result<TelemetryFrame, TelemetryDecodeError> {
    if b.len() < FRAME_HEADER_BYTES {
        return Err(TelemetryDecodeError::Truncated {
            len: b.len(),
            needed: FRAME_HEADER_BYTES,
        });
    }
    if b[0..3] != FRAME_MAGIC[0..3] {
        return Err(TelemetryDecodeError::BadMagic);
    }
    if b[3] != FRAME_MAGIC[3] {
        return Err(TelemetryDecodeError::OtherVersion {
            found: char::from(b[3]),
        });
    }
    let count = usize::from(u16::from_le_bytes([b[4], b[5]]));
    let size = usize::from(u16::from_le_bytes([b[6], b[7]]));
    if size < RECORD_BYTES {
        return Err(TelemetryDecodeError::RecordTooSmall(size));
    }
    let needed = FRAME_HEADER_BYTES + count * size;
    if b.len() < needed {
        return Err(TelemetryDecodeError::Truncated {
            len: b.len(),
            needed,
        });
    }
    let mut skipped = [0; 8];
    skipped.copy_from_slice(&b[8..16]);
    let skipped = u64::from_le_bytes(skipped);
    let samples = (0..count)
        .map(|i| {
            let o = FRAME_HEADER_BYTES + i * size;
            TelemetrySample::read_record(&b[o..o + size]).map_err(
                |BadCode {
                     offset,
                     value,
                     what,
                 }| TelemetryDecodeError::BadCode {
                    record: i,
                    offset,
                    value,
                    what,
                },
            )
        })
        .collect::<Result<_, _>>()?;
    Ok(TelemetryFrame { skipped, samples })
}
