//! A finished recording replayed through its index: any flight time is found by seeking, the
//! records from there on come back in order across chunk boundaries, the events come from the
//! file's event list; a cut file is refused with the way to recover it, and its recovered copy
//! replays with its events.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use controller::flight::FlightState;
use protocol::{Event, EventKind, TelemetrySample};
use recorder::{FlightInfo, Recording, ReplayError, ReplayFile, SyncFile, recover};

const TICKS: u64 = 30_000;

fn sample(tick: u64) -> TelemetrySample {
    #[expect(clippy::cast_precision_loss, reason = "small ticks")]
    let t = tick as f64 * 5e-4;
    let mut s = TelemetrySample::resting(tick, t, FlightState::Flying);
    s.unix_time_ns = 1_700_000_000_000_000_000 + tick * 500_000;
    #[expect(clippy::cast_possible_truncation, reason = "test values")]
    let x = (t.sin() * 0.05) as f32;
    s.position_m = [x, -x, 0.1];
    s
}

fn event(seq: u64, tick: u64) -> Event {
    #[expect(clippy::cast_precision_loss, reason = "small ticks")]
    let time_s = tick as f64 * 5e-4;
    Event {
        seq,
        tick,
        time_s,
        unix_ms: 1_700_000_000_000 + tick / 2,
        who: "loop".to_owned(),
        kind: EventKind::Warning {
            message: format!("event {seq}"),
        },
    }
}

struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let dir =
            std::env::temp_dir().join(format!("beeline-replay-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("a scratch folder");
        Self(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Records `TICKS` ticks with an event every 5000, finished (`finish`) or cut off.
fn record(path: &Path, finish: bool) -> (Vec<TelemetrySample>, Vec<Event>) {
    let mut info = FlightInfo::default();
    info.fields.insert("vehicle".to_owned(), "sim".to_owned());
    info.params
        .insert("position.kp_xy".to_owned(), "0.0002".to_owned());
    info.attachments.push((
        "configuration.json".to_owned(),
        "application/json".to_owned(),
        br#"{"seed": 7}"#.to_vec(),
    ));
    let mut r = Recording::start(SyncFile::create(path).expect("creates"), &info).expect("starts");
    let samples: Vec<_> = (0..TICKS).map(sample).collect();
    let mut events = Vec::new();
    for s in &samples {
        if s.tick.is_multiple_of(5000) {
            let e = event(s.tick / 5000 + 1, s.tick);
            r.event(&e).expect("records");
            events.push(e);
        }
        r.sample(s).expect("records");
        if s.tick.is_multiple_of(2000) {
            r.keep_safe(true).expect("syncs");
        }
    }
    if finish {
        r.finish(&BTreeMap::new()).expect("finishes");
    } else {
        // The file as a kill would leave it: up to its last safe point, no summary.
        r.keep_safe(true).expect("syncs");
        let cut = std::fs::read(path).expect("reads");
        drop(r);
        std::fs::write(path, cut).expect("writes");
    }
    (samples, events)
}

#[test]
fn a_finished_recording_replays_from_any_flight_time_through_its_index() {
    let dir = Scratch::new("finished");
    let path = dir.0.join("flight.mcap");
    let (samples, events) = record(&path, true);
    let mut replay = ReplayFile::open(&path).expect("opens");
    assert!(
        replay.chunk_count() >= 3,
        "several chunks: {}",
        replay.chunk_count()
    );
    assert_eq!(replay.first(), &samples[0]);
    assert_eq!(replay.last(), &samples[samples.len() - 1]);
    assert_eq!(replay.events(), events.as_slice(), "from the event list");
    assert_eq!(replay.metadata()["beeline.flight"]["vehicle"], "sim");
    assert_eq!(
        replay.metadata()["beeline.params"]["position.kp_xy"],
        "0.0002"
    );
    assert_eq!(
        replay.attachment("configuration.json"),
        Some(br#"{"seed": 7}"#.as_slice())
    );

    // Every seek lands on the first record at or after the time asked for, in any chunk.
    let end_s = samples[samples.len() - 1].time_s;
    for t in [
        -1.0,
        0.0,
        0.000_25,
        0.37,
        4.0,
        4.000_1,
        7.5,
        10.0,
        12.345,
        end_s - 1e-4,
        end_s,
    ] {
        let mut cursor = replay.seek(t).expect("seeks");
        let got = replay.next(&mut cursor).expect("reads").expect("a record");
        let want = samples
            .iter()
            .find(|s| s.time_s >= t)
            .expect("one is at or after t");
        assert_eq!(got.tick, want.tick, "seek to {t}");
        assert_eq!(&got, want, "seek to {t}: the record as recorded");
    }
    let mut cursor = replay.seek(end_s + 1.0).expect("seeks");
    assert_eq!(
        replay.next(&mut cursor).expect("reads"),
        None,
        "past the end"
    );

    // From a seek on, every record to the end comes back in order, across chunks.
    let mut cursor = replay.seek(3.0).expect("seeks");
    let mut rest = Vec::new();
    while let Some(s) = replay.next(&mut cursor).expect("reads") {
        rest.push(s);
    }
    let from = samples.iter().position(|s| s.time_s >= 3.0).expect("there");
    assert_eq!(rest.as_slice(), &samples[from..], "no gap, no duplicate");
}

#[test]
fn a_cut_file_is_refused_with_the_way_to_recover_it_and_its_recovered_copy_replays() {
    let dir = Scratch::new("cut");
    let path = dir.0.join("cut.mcap");
    let (samples, events) = record(&path, false);
    let e = ReplayFile::open(&path).expect_err("no index");
    assert!(matches!(e, ReplayError::NoIndex), "{e}");
    assert!(e.to_string().contains("beeline recordings recover"), "{e}");

    let bytes = std::fs::read(&path).expect("reads");
    let copy = dir.0.join("cut.recovered.mcap");
    recover(&bytes, SyncFile::create(&copy).expect("creates")).expect("recovers");
    let mut replay = ReplayFile::open(&copy).expect("the copy opens");
    assert_eq!(replay.first(), &samples[0]);
    let last = replay.last().tick;
    assert!(
        last + 2000 >= TICKS,
        "all but the unsynced end: last tick {last}"
    );
    assert_eq!(
        replay.events(),
        &events[..replay.events().len()],
        "the event list made from the event messages"
    );
    assert!(replay.events().len() >= 5, "{:?}", replay.events());
    let mut cursor = replay.seek(5.0).expect("seeks");
    assert_eq!(
        replay.next(&mut cursor).expect("reads").map(|s| s.tick),
        Some(10_000)
    );
}

#[test]
fn a_file_that_is_not_mcap_is_refused_by_name_not_by_a_panic() {
    let dir = Scratch::new("garbage");
    let path = dir.0.join("garbage.mcap");
    std::fs::write(&path, b"not an mcap file at all, just words").expect("writes");
    let e = ReplayFile::open(&path).expect_err("refused");
    assert!(matches!(e, ReplayError::NoIndex), "{e}");
    let missing = ReplayFile::open(&dir.0.join("missing.mcap")).expect_err("refused");
    assert!(matches!(missing, ReplayError::Io(_)), "{missing}");
}
