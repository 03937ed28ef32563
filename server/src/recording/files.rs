//! The recordings' folder: file names from the wall clock, the summary written beside each
//! file (`NAME.mcap.json`: once a second while it is written, and when it is finished), the
//! listing, and the names a request may use.

use std::path::{Path, PathBuf};

use protocol::recordings::{FlightSummary, RecordingEntry, RecordingFileState};

/// The extension of a recording.
pub const EXTENSION: &str = "mcap";

/// `2026-12-17T22-14-05Z` for `unix_ns` (UTC; dashes for colons, which some file systems
/// refuse).
#[must_use]
pub fn stamp(unix_ns: u64) -> String {
    let secs = unix_ns / 1_000_000_000;
    let days = i64::try_from(secs / 86_400).unwrap_or(0);
    let rem = secs % 86_400;
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}-{:02}-{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// A name not yet taken in `dir`: `STAMP.mcap`, else `STAMP-2.mcap`, `STAMP-3.mcap`, …
#[must_use]
pub fn free_name(dir: &Path, stamp: &str) -> String {
    let mut name = format!("{stamp}.{EXTENSION}");
    let mut n = 2;
    while dir.join(&name).exists() {
        name = format!("{stamp}-{n}.{EXTENSION}");
        n += 1;
    }
    name
}

/// The summary's path beside a recording.
#[must_use]
pub fn summary_path(recording: &Path) -> PathBuf {
    let mut p = recording.as_os_str().to_owned();
    p.push(".json");
    PathBuf::from(p)
}

/// Whether `name` is a recording's name a request may use: a plain file name ending in
/// `.mcap`, no separators, no leading dot.
#[must_use]
pub fn valid_name(name: &str) -> bool {
    name.len() <= 128
        && !name.starts_with('.')
        && name
            .strip_suffix(".mcap")
            .is_some_and(|stem| !stem.is_empty())
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'))
}

/// Whether the file at `path` ends with MCAP's closing magic (a finished file; a cut one ends
/// inside a record).
fn finished(path: &Path) -> bool {
    use std::io::{Read, Seek, SeekFrom};
    const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
    let mut tail = [0_u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| {
            f.seek(SeekFrom::End(-8))?;
            f.read_exact(&mut tail)
        })
        .is_ok()
        && &tail == MAGIC
}

/// The recordings in `dir`, newest first; `live` is the file being written.
///
/// # Errors
/// When the folder cannot be read (a missing folder is an empty list).
pub fn list(dir: &Path, live: Option<&str>) -> std::io::Result<Vec<RecordingEntry>> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e),
    };
    let mut out = Vec::new();
    for entry in entries {
        let entry = entry?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if !valid_name(&name) {
            continue;
        }
        let path = entry.path();
        let size_bytes = entry.metadata().map_or(0, |m| m.len());
        let summary: Option<FlightSummary> = std::fs::read(summary_path(&path))
            .ok()
            .and_then(|b| serde_json::from_slice(&b).ok());
        // Complete when the file ends as a finished MCAP file does (with the station's summary
        // beside it or not: a headless flight's, one copied in). A cut one keeps the summary
        // the recorder wrote beside it once a second: its start and length up to then.
        let state = if live == Some(name.as_str()) {
            RecordingFileState::Recording
        } else if finished(&path) {
            RecordingFileState::Complete
        } else {
            RecordingFileState::Cut
        };
        out.push(RecordingEntry {
            name,
            size_bytes,
            state,
            summary,
        });
    }
    out.sort_by(|a, b| b.name.cmp(&a.name));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_are_utc_civil_time() {
        assert_eq!(stamp(0), "1970-01-01T00-00-00Z");
        // 2026-12-17 22:14:05 UTC.
        assert_eq!(stamp(1_797_545_645_000_000_000), "2026-12-17T22-14-05Z");
        // A leap day.
        assert_eq!(stamp(1_709_164_800_000_000_000), "2024-02-29T00-00-00Z");
    }

    #[test]
    fn only_plain_mcap_names_are_valid() {
        assert!(valid_name("2026-12-17T22-14-05Z.mcap"));
        assert!(valid_name("2026-12-17T22-14-05Z-2.mcap"));
        for bad in [
            "../x.mcap",
            "a/b.mcap",
            ".mcap",
            "x.json",
            ".hidden.mcap",
            "x y.mcap",
        ] {
            assert!(!valid_name(bad), "{bad}");
        }
    }

    #[test]
    fn a_finished_file_without_a_summary_is_complete_and_a_cut_one_is_cut() {
        let dir = std::env::temp_dir().join(format!("beeline-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("a folder");
        let whole = dir.join("whole.mcap");
        let file = recorder::SyncFile::create(&whole).expect("creates");
        let mut r =
            recorder::Recording::start(file, &recorder::FlightInfo::default()).expect("starts");
        for tick in 0..100 {
            let s = protocol::TelemetrySample::resting(
                tick,
                0.0,
                controller::flight::FlightState::Armed,
            );
            r.sample(&s).expect("records");
        }
        r.finish(&std::collections::BTreeMap::new())
            .expect("finishes");
        let bytes = std::fs::read(&whole).expect("reads");
        std::fs::write(dir.join("cut.mcap"), &bytes[..bytes.len() / 2]).expect("writes");
        let listed = list(&dir, None).expect("lists");
        let state = |name: &str| listed.iter().find(|e| e.name == name).map(|e| e.state);
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(state("whole.mcap"), Some(RecordingFileState::Complete));
        assert_eq!(state("cut.mcap"), Some(RecordingFileState::Cut));
    }
}
