//! `beeline experiment report FILES…`: the paper's study from recorded flights, real or
//! simulated — each recording read through its index one flight at a time, measured from the
//! motion capture in its own window (`experiment::recorded`), then the same `results.json`,
//! `report.md` and figures as `experiment paper`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use experiment::recorded::{MeasuredFlight, measure_flight, study};
use protocol::TelemetrySample;
use recorder::ReplayFile;

use super::{create_dir, write_study};

/// The figures keep every this many ticks (100 Hz), as `experiment paper`'s.
const TRACE_DECIMATION: u64 = 20;

/// `beeline experiment report`.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// Recordings (`.mcap`), or folders of them (every `.mcap` directly inside).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Output folder (created).
    #[arg(long)]
    pub out: PathBuf,
}

/// The recordings `paths` name, folders expanded, in name order within each folder.
fn recordings(paths: &[PathBuf]) -> anyhow::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for path in paths {
        if path.is_dir() {
            let mut inside: Vec<PathBuf> = std::fs::read_dir(path)
                .with_context(|| format!("cannot read the folder {}", path.display()))?
                .filter_map(|e| Some(e.ok()?.path()))
                .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "mcap"))
                .collect();
            inside.sort();
            if inside.is_empty() {
                bail!("{} holds no recording (.mcap)", path.display());
            }
            out.extend(inside);
        } else {
            out.push(path.clone());
        }
    }
    Ok(out)
}

/// One recording, measured: its records are read through its index and dropped once measured.
fn measure_file(path: &Path) -> anyhow::Result<MeasuredFlight> {
    let name = path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let mut file = ReplayFile::open(path).with_context(|| format!("{name} cannot be read"))?;
    let flight = file
        .metadata()
        .get("beeline.flight")
        .cloned()
        .unwrap_or_default();
    // `experiment paper --mcap` names the protocol; a station's recording, its trajectory.
    let protocol = flight
        .get("protocol")
        .or_else(|| flight.get("trajectory_kind"))
        .cloned()
        .unwrap_or_else(|| "unknown".to_owned());
    // Runs pair by seed (a simulation's); a real vehicle's flights (its `vehicle_id` is the
    // tracker's name for it) pair by their order, as their names are their start times.
    let seed = flight
        .get("seed")
        .filter(|_| !flight.contains_key("vehicle_id"))
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let start = file.first().time_s;
    let mut cursor = file
        .seek(start)
        .with_context(|| format!("{name} cannot be read"))?;
    let mut records: Vec<TelemetrySample> = Vec::new();
    while let Some(s) = file
        .next(&mut cursor)
        .with_context(|| format!("{name} cannot be read"))?
    {
        records.push(s);
    }
    Ok(measure_flight(
        &name,
        &protocol,
        seed,
        &records,
        TRACE_DECIMATION,
    ))
}

/// `beeline experiment report`: the study of the recordings in `args.files`.
///
/// # Errors
/// A file that cannot be read, no recording that is a run of the study, an unwritable output.
pub fn run_report(args: &ReportArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    let files = recordings(&args.files)?;
    let flights = files
        .iter()
        .map(|p| measure_file(p))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let (exp, outcomes, skipped) = study(flights, TRACE_DECIMATION);
    for s in &skipped {
        eprintln!(
            "beeline: {} is not a run of the study: {}",
            s.name, s.reason
        );
    }
    if outcomes.runs.is_empty() && outcomes.failures.is_empty() {
        bail!(
            "none of the {} recordings is a hover or circle flight of the study",
            files.len()
        );
    }
    create_dir(&args.out)?;
    let results = write_study(&args.out, &exp, &outcomes, started, None)?;
    for f in &outcomes.failures {
        eprintln!(
            "beeline: {} run {} ({}) is not measured: {}",
            exp.protocols[f.protocol].name,
            f.run,
            f.mode.key(),
            f.reason
        );
    }
    println!(
        "{} recordings: {} runs measured, {} not ({} skipped), in {:.2} s → {}",
        files.len(),
        outcomes.runs.len(),
        outcomes.failures.len(),
        skipped.len(),
        results.wall_time_s,
        args.out.display()
    );
    Ok(())
}
