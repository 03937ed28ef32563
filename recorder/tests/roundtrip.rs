//! A recording read back: every tick as it was recorded, no gap, no duplicate; a file cut at
//! any point after a safe point reads up to it and is recovered into a complete, indexed copy;
//! a storage that fails makes the recording fail, not panic.

use std::collections::BTreeMap;
use std::io::{Cursor, Seek, SeekFrom, Write};
use std::sync::{Arc, Mutex};

use controller::flight::FlightState;
use protocol::TelemetrySample;
use recorder::{FlightInfo, Recording, Storage, read, recover};

/// Memory shared with the test, optionally failing once `limit` bytes were written.
#[derive(Clone, Default)]
struct Memory {
    bytes: Arc<Mutex<Cursor<Vec<u8>>>>,
    limit: Option<u64>,
}

impl Memory {
    fn contents(&self) -> Vec<u8> {
        self.bytes.lock().expect("not poisoned").get_ref().clone()
    }
}

impl Write for Memory {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let mut c = self.bytes.lock().expect("not poisoned");
        if self
            .limit
            .is_some_and(|l| c.position() + buf.len() as u64 > l)
        {
            return Err(std::io::Error::new(
                std::io::ErrorKind::StorageFull,
                "no space left",
            ));
        }
        c.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for Memory {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.bytes.lock().expect("not poisoned").seek(pos)
    }
}

impl Storage for Memory {
    fn sync(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

fn sample(tick: u64) -> TelemetrySample {
    #[expect(clippy::cast_precision_loss, reason = "small ticks")]
    let t = tick as f64 * 5e-4;
    let mut s = TelemetrySample::resting(tick, t, FlightState::Flying);
    s.unix_time_ns = 1_700_000_000_000_000_000 + tick * 500_000;
    #[expect(clippy::cast_possible_truncation, reason = "test values")]
    let x = (t.sin() * 0.05) as f32;
    s.position_m = [x, -x, 0.1];
    s.reference_m = [0.0, 0.0, 0.1];
    s.mocap_age_s = Some(0.001);
    s
}

fn info() -> FlightInfo {
    let mut info = FlightInfo::default();
    info.fields.insert("vehicle".to_owned(), "sim".to_owned());
    info.attachments.push((
        "configuration.json".to_owned(),
        "application/json".to_owned(),
        b"{}".to_vec(),
    ));
    info
}

#[test]
fn every_tick_reads_back_as_recorded_with_the_summary_for_seeking() {
    let memory = Memory::default();
    let mut r = Recording::start(memory.clone(), &info()).expect("starts");
    let event = protocol::Event {
        seq: 7,
        tick: 3,
        time_s: 0.0015,
        unix_ms: 1_700_000_000_000,
        who: "ws#1 127.0.0.1".to_owned(),
        kind: protocol::EventKind::Warning {
            message: "a test".to_owned(),
        },
    };
    r.event(&event).expect("records");
    let samples: Vec<_> = (0..5000).map(sample).collect();
    for s in &samples {
        r.sample(s).expect("records");
    }
    r.finish(&BTreeMap::from([("ticks".to_owned(), "5000".to_owned())]))
        .expect("finishes");
    let file = memory.contents();
    let contents = read(&file).expect("reads");
    assert!(!contents.cut);
    assert_eq!(
        contents.samples, samples,
        "every tick, in order, bit for bit"
    );
    // 5000 records, 500 each of the pose, reference and transform, the event.
    // The record, every 10th tick pose, reference and transform, every 200th the scene; the event.
    assert_eq!(contents.messages, 5000 + 3 * 500 + 25 + 1);
    let back: protocol::Event =
        serde_json::from_str(&contents.events[0]).expect("the event's JSON");
    assert_eq!(back, event);
    let summary = mcap::Summary::read(&file)
        .expect("a summary")
        .expect("present");
    assert!(!summary.chunk_indexes.is_empty(), "chunk index for seeking");
    let meta = recorder::read::metadata(&file);
    assert_eq!(meta["beeline.flight"]["vehicle"], "sim");
    assert_eq!(meta["beeline.summary"]["ticks"], "5000");
}

#[test]
fn a_file_cut_after_a_safe_point_reads_up_to_it_and_recovers_complete() {
    let memory = Memory::default();
    let mut r = Recording::start(memory.clone(), &info()).expect("starts");
    for tick in 0..3000 {
        r.sample(&sample(tick)).expect("records");
    }
    r.keep_safe(true).expect("safe point");
    let safe_len = memory.contents().len();
    for tick in 3000..3500 {
        r.sample(&sample(tick)).expect("records");
    }
    // The station dies: nothing after the safe point reached the disk but a part of a chunk.
    let mut cut = memory.contents()[..safe_len].to_vec();
    cut.extend_from_slice(&[0x06, 0x20, 0x00]);
    std::mem::forget(r);
    let contents = read(&cut).expect("a cut file still reads");
    assert!(contents.cut);
    assert_eq!(contents.samples.len(), 3000);
    assert_eq!(contents.samples.last(), Some(&sample(2999)));
    let out = Memory::default();
    let recovered = recover(&cut, out.clone()).expect("recovers");
    assert_eq!(recovered.messages, 3000 + 3 * 300 + 15);
    // The configuration, and the event list a cut file never got (made from its messages).
    assert_eq!(recovered.attachments, 2);
    let fixed = out.contents();
    assert!(
        mcap::Summary::read(&fixed).expect("reads").is_some(),
        "indexed"
    );
    let again = read(&fixed).expect("reads");
    assert!(!again.cut);
    assert_eq!(again.samples.len(), 3000);
}

#[test]
fn a_storage_that_fills_up_fails_the_recording_with_its_error() {
    let memory = Memory {
        limit: Some(64 * 1024),
        ..Memory::default()
    };
    let mut r = Recording::start(memory, &info()).expect("starts");
    let mut failed = None;
    for tick in 0..200_000 {
        if let Err(e) = r
            .sample(&sample(tick))
            .and_then(|()| r.keep_safe(tick % 2000 == 0))
        {
            failed = Some(e);
            break;
        }
    }
    let e = failed.expect("the storage fills up");
    assert!(e.to_string().contains("no space left"), "{e}");
}

/// The first `builtin_interfaces/Time` of a CDR message, ns: the message's own after the 4-byte
/// encapsulation header, or a scene update's first entity's (after the deletions' and the
/// entities' counts).
fn stamp_ns(cdr: &[u8], topic: &str) -> u64 {
    let at = if topic == "/beeline/scene" { 12 } else { 4 };
    let word = |at: usize| u32::from_le_bytes(cdr[at..at + 4].try_into().expect("4 bytes"));
    u64::from(word(at)) * 1_000_000_000 + u64::from(word(at + 4))
}

#[test]
fn a_headless_flight_stamps_its_viewer_messages_with_their_log_time() {
    let memory = Memory::default();
    let mut r = Recording::start(memory.clone(), &info()).expect("starts");
    for tick in 0..400 {
        // A headless flight: no wall clock in the record, logged at its flight time.
        let mut s = sample(tick);
        s.unix_time_ns = 0;
        r.sample_at(&s, tick * 500_000).expect("records");
    }
    r.finish(&BTreeMap::new()).expect("finishes");
    let file = memory.contents();
    let mut stamped = BTreeMap::<String, usize>::new();
    for m in mcap::MessageStream::new(&file).expect("a file") {
        let m = m.expect("a message");
        let topic = m.channel.topic.clone();
        if topic == "/beeline/record" {
            continue;
        }
        assert_eq!(stamp_ns(&m.data, &topic), m.log_time, "{topic}");
        *stamped.entry(topic).or_default() += 1;
    }
    assert_eq!(
        stamped,
        BTreeMap::from([
            ("/beeline/pose".to_owned(), 40),
            ("/beeline/reference".to_owned(), 40),
            ("/beeline/scene".to_owned(), 2),
            ("/tf".to_owned(), 40),
        ])
    );
}
