//! A declared record as a ROS 2 message, so that tools that read ROS 2 data — Foxglove,
//! Lichtblick, `mcap` with `mcap-ros2-support`, rosbag2 — decode it without knowing Beeline:
//! the message definition in the `ros2msg` text form (the root definition, then each nested
//! type after a line of `=` and `MSG: package/Type`, as rosbag2 writes it into MCAP), and the
//! record's bytes in CDR (little-endian, the 4-byte encapsulation header `00 01 00 00`, each
//! primitive aligned to its size from the end of the header).
//!
//! A field with named components (`x`, `y`, `z`; `roll`, `pitch`, `yaw`; …) becomes a nested
//! message with those members, so a plot path reads `position_m.x`; a field whose components
//! are not names (the wings `1`–`4`) becomes a fixed array; a scalar stays a scalar. Each
//! field's unit and meaning are a comment above it. Codes (flight state, failsafe reason, mode)
//! are the `uint8` codes of `RECORD.md`.

use std::fmt::Write as _;

use super::{Element, Field};

/// The separator rosbag2 writes between the definitions of one message and its nested types.
pub const SEPARATOR: &str =
    "================================================================================";

/// The CDR encapsulation header: plain CDR, little-endian.
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// The package of the nested types.
const PACKAGE: &str = "beeline_msgs";

fn is_name(part: &str) -> bool {
    part.starts_with(|c: char| c.is_ascii_lowercase())
        && part
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
}

/// The nested type of a field with named components, `None` for scalars and unnamed parts.
fn nested_type(field: &Field) -> Option<String> {
    if field.parts.is_empty() || !field.parts.iter().all(|p| is_name(p)) {
        return None;
    }
    let base = match field.parts {
        ["x", "y", "z"] => "Vector3".to_owned(),
        ["w", "x", "y", "z"] => "QuaternionWxyz".to_owned(),
        ["roll", "pitch", "yaw"] => "RollPitchYaw".to_owned(),
        parts => parts
            .iter()
            .map(|p| {
                let mut c = p.chars();
                c.next()
                    .map(|f| f.to_ascii_uppercase().to_string() + c.as_str())
                    .unwrap_or_default()
            })
            .collect(),
    };
    let suffix = match field.element {
        Element::U8 => "U8",
        Element::U16 => "U16",
        Element::U64 => "U64",
        Element::F32 => "F32",
        Element::F64 => "F64",
    };
    Some(format!("{base}{suffix}"))
}

/// The `ros2msg` definition of a record of `fields`, with its nested types; `about` is the
/// comment at its top.
#[must_use]
pub fn definition(fields: &[Field], about: &str) -> String {
    let mut out = String::new();
    for line in about.lines() {
        let _ = writeln!(out, "# {line}");
    }
    let mut nested: Vec<(String, &Field)> = Vec::new();
    for f in fields {
        let unit = f.unit.symbol();
        let unit = if unit.is_empty() {
            String::new()
        } else {
            format!("[{unit}] ")
        };
        let _ = writeln!(out, "\n# {unit}{}", f.doc);
        match nested_type(f) {
            Some(name) => {
                let _ = writeln!(out, "{PACKAGE}/{name} {}", f.name);
                if !nested.iter().any(|(n, _)| *n == name) {
                    nested.push((name, f));
                }
            }
            None if f.width == 1 => {
                let _ = writeln!(out, "{} {}", f.element.ros2(), f.name);
            }
            None => {
                let _ = writeln!(out, "{}[{}] {}", f.element.ros2(), f.width, f.name);
            }
        }
    }
    for (name, f) in nested {
        let _ = writeln!(out, "{SEPARATOR}\nMSG: {PACKAGE}/{name}");
        for part in f.parts {
            let _ = writeln!(out, "{} {part}", f.element.ros2());
        }
    }
    out
}

/// A CDR message being written: the encapsulation header, then primitives aligned to their
/// size counted from the end of the header.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// A message with only its header.
    #[must_use]
    pub fn new() -> Self {
        Self {
            buf: CDR_LE.to_vec(),
        }
    }

    fn align(&mut self, size: usize) {
        let at = self.buf.len() - CDR_LE.len();
        let pad = (size - at % size) % size;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    /// Appends one primitive's little-endian bytes, aligned to their length.
    pub fn primitive(&mut self, le_bytes: &[u8]) {
        self.align(le_bytes.len());
        self.buf.extend_from_slice(le_bytes);
    }

    /// A `uint8`.
    pub fn u8(&mut self, v: u8) {
        self.primitive(&[v]);
    }

    /// A `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.primitive(&v.to_le_bytes());
    }

    /// An `int32`.
    pub fn i32(&mut self, v: i32) {
        self.primitive(&v.to_le_bytes());
    }

    /// A `float64`.
    pub fn f64(&mut self, v: f64) {
        self.primitive(&v.to_le_bytes());
    }

    /// A `string`: its length with the terminating NUL (uint32), the bytes, the NUL.
    pub fn string(&mut self, s: &str) {
        let len = u32::try_from(s.len() + 1).unwrap_or(u32::MAX);
        self.u32(len);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// The message's bytes.
    #[must_use]
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// The CDR message of a binary record of `fields` (`record` holds at least their bytes, as the
/// record's `write_record` writes them).
///
/// # Panics
/// When `record` is shorter than the fields.
#[must_use]
pub fn cdr_from_record(fields: &[Field], record: &[u8]) -> Vec<u8> {
    let mut w = CdrWriter::new();
    let mut at = 0;
    for f in fields {
        let size = f.element.size();
        for _ in 0..f.width {
            w.primitive(&record[at..at + size]);
            at += size;
        }
    }
    w.finish()
}

/// Why CDR bytes are not a record of the fields.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CdrError {
    /// No encapsulation header, or another one than plain little-endian CDR.
    #[error("not little-endian CDR (header {0:02x?})")]
    Header(Vec<u8>),
    /// Shorter than the fields.
    #[error("CDR message of {got} bytes ends before its fields ({needed} bytes)")]
    Short {
        /// Its length.
        got: usize,
        /// What the fields need.
        needed: usize,
    },
}

/// The binary record (as `write_record` writes it) of a CDR message of `fields`: the inverse
/// of [`cdr_from_record`].
///
/// # Errors
/// [`CdrError`] for a message that is not plain little-endian CDR or ends early.
pub fn record_from_cdr(fields: &[Field], cdr: &[u8]) -> Result<Vec<u8>, CdrError> {
    if cdr.len() < CDR_LE.len() || cdr[..CDR_LE.len()] != CDR_LE {
        return Err(CdrError::Header(cdr[..cdr.len().min(4)].to_vec()));
    }
    let body = &cdr[CDR_LE.len()..];
    let mut out = Vec::with_capacity(fields.iter().map(|f| f.bytes).sum());
    let mut at = 0;
    for f in fields {
        let size = f.element.size();
        for _ in 0..f.width {
            at += (size - at % size) % size;
            let chunk = body.get(at..at + size).ok_or(CdrError::Short {
                got: cdr.len(),
                needed: CDR_LE.len() + at + size,
            })?;
            out.extend_from_slice(chunk);
            at += size;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{Unit, parts};

    const FIELDS: &[Field] = &[
        Field {
            name: "state",
            unit: Unit::None,
            parts: parts::SCALAR,
            doc: "Flight state code.",
            wire: "u8 code",
            bytes: 1,
            width: 1,
            plotted: false,
            element: Element::U8,
        },
        Field {
            name: "time_s",
            unit: Unit::Second,
            parts: parts::SCALAR,
            doc: "Time.",
            wire: "f64",
            bytes: 8,
            width: 1,
            plotted: false,
            element: Element::F64,
        },
        Field {
            name: "position_m",
            unit: Unit::Metre,
            parts: parts::XYZ,
            doc: "Position.",
            wire: "3 × f32",
            bytes: 12,
            width: 3,
            plotted: true,
            element: Element::F32,
        },
        Field {
            name: "voltages_v",
            unit: Unit::Volt,
            parts: parts::WINGS,
            doc: "Wings.",
            wire: "4 × f32",
            bytes: 16,
            width: 4,
            plotted: true,
            element: Element::F32,
        },
    ];

    #[test]
    fn the_definition_nests_named_components_and_keeps_unnamed_ones_as_arrays() {
        let text = definition(FIELDS, "A test record.");
        let expected = format!(
            "# A test record.\n\
             \n# Flight state code.\nuint8 state\n\
             \n# [s] Time.\nfloat64 time_s\n\
             \n# [m] Position.\nbeeline_msgs/Vector3F32 position_m\n\
             \n# [V] Wings.\nfloat32[4] voltages_v\n\
             {SEPARATOR}\nMSG: beeline_msgs/Vector3F32\nfloat32 x\nfloat32 y\nfloat32 z\n"
        );
        assert_eq!(text, expected);
    }

    #[test]
    fn cdr_aligns_each_primitive_to_its_size_after_the_header() {
        let mut record = vec![7_u8];
        record.extend_from_slice(&1.5_f64.to_le_bytes());
        for x in [1.0_f32, 2.0, 3.0, 10.0, 20.0, 30.0, 40.0] {
            record.extend_from_slice(&x.to_le_bytes());
        }
        let cdr = cdr_from_record(FIELDS, &record);
        assert_eq!(record_from_cdr(FIELDS, &cdr), Ok(record.clone()));
        assert!(matches!(
            record_from_cdr(FIELDS, &cdr[..cdr.len() - 1]),
            Err(CdrError::Short { .. })
        ));
        // Header, the u8 at 0, seven bytes of padding, the f64 at 8, the floats from 16.
        assert_eq!(&cdr[..5], &[0, 1, 0, 0, 7]);
        assert_eq!(&cdr[5..12], &[0; 7]);
        assert_eq!(&cdr[12..20], &1.5_f64.to_le_bytes());
        assert_eq!(&cdr[20..24], &1.0_f32.to_le_bytes());
        assert_eq!(cdr.len(), 4 + 16 + 7 * 4);
    }

    #[test]
    fn a_cdr_string_carries_its_length_with_the_nul() {
        let mut w = CdrWriter::new();
        w.u8(1);
        w.string("ab");
        assert_eq!(
            w.finish(),
            vec![0, 1, 0, 0, 1, 0, 0, 0, 3, 0, 0, 0, b'a', b'b', 0]
        );
    }
}
