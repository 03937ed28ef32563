//! The recorder's writer (issue 14): one minute of a simulated circle flight (120 000 ticks of
//! the per-tick record with the simulator's truth, 12 000 each of the pose, reference and
//! transform) written to a file in the system's temporary folder as the station writes it —
//! zstd chunks closed and the file synced once per 2000 ticks (a second of flight) — timed on
//! one core. Prints ticks per second (the target is ≥ 20× the loop's 2 kHz), bytes per minute
//! of flight, and the file read back.
//!
//! `cargo bench -p recorder --bench write`

use std::collections::BTreeMap;
use std::time::Instant;

use controller::flight::{FlightConfig, Mode};
use controller::trajectory::Trajectory;
use protocol::TelemetrySample;
use recorder::{FlightInfo, Recording, SyncFile};
use sim::scenario::Scenario;
use sim::simulation::Simulation;

const TICKS: u64 = 120_000;

fn flight() -> Vec<TelemetrySample> {
    let mut sim = Simulation::new(
        FlightConfig::paper(),
        Mode::PAPER,
        Trajectory::paper_circle(),
        &Scenario::paper(),
        1,
    )
    .expect("the paper scenario");
    sim.arm_and_take_off().expect("takes off");
    (0..TICKS)
        .map(|k| {
            let s = sim.step();
            TelemetrySample::from_flight(
                &s.flight,
                1_800_000_000_000_000_000 + k * 500_000,
                Some(&s.truth),
            )
        })
        .collect()
}

fn main() {
    if std::env::args().any(|a| a == "--test") {
        return;
    }
    let samples = flight();
    let path = std::env::temp_dir().join(format!("beeline-bench-{}.mcap", std::process::id()));
    for run in 1..=3 {
        let started = Instant::now();
        let mut r = Recording::start(
            SyncFile::create(&path).expect("creates"),
            &FlightInfo::default(),
        )
        .expect("starts");
        for (k, s) in samples.iter().enumerate() {
            r.sample(s).expect("writes");
            if (k + 1) % 2000 == 0 {
                r.keep_safe(true).expect("syncs");
            }
        }
        r.finish(&BTreeMap::new()).expect("finishes");
        let took = started.elapsed().as_secs_f64();
        let bytes = std::fs::metadata(&path).expect("a file").len();
        #[expect(clippy::cast_precision_loss, reason = "counts")]
        let rate = TICKS as f64 / took;
        println!(
            "run {run}: {TICKS} ticks in {took:.3} s = {rate:.0} ticks/s ({:.0}× the loop's 2 kHz); \
             {:.2} MB per minute of flight",
            rate / 2000.0,
            bytes as f64 / 1e6
        );
    }
    let read = recorder::read(&std::fs::read(&path).expect("reads")).expect("decodes");
    assert_eq!(read.samples, samples, "read back tick for tick");
    let _ = std::fs::remove_file(&path);
}
