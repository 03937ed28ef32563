//! The CLI's work on recordings: `beeline export`, `beeline recordings recover`, and the MCAP
//! files of headless flights (`fly --mcap`, `experiment paper --mcap`).

use std::fs;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Subcommand;
use controller::flight::Mode;
use protocol::TelemetrySample;

use super::{ExperimentArgs, FlyArgs};

/// `beeline recordings …`.
#[derive(Debug, Subcommand)]
pub enum RecordingsCommand {
    /// Write a complete, indexed copy of a recording cut short (the station was killed or lost
    /// power): every message up to where the file ends.
    Recover {
        /// The cut file.
        file: PathBuf,
        /// Where the copy goes (default: FILE with `.recovered.mcap` for `.mcap`).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// `beeline export`.
#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// The recording (`.mcap`; a cut one is read up to where it ends).
    pub file: PathBuf,
    /// Where the CSV goes.
    #[arg(long)]
    pub csv: PathBuf,
    /// First flight time kept, s.
    #[arg(long)]
    pub from: Option<f64>,
    /// Last flight time kept, s.
    #[arg(long)]
    pub to: Option<f64>,
    /// Rows per second of flight, decimated by tick (default: every tick, 2000).
    #[arg(long)]
    pub rate: Option<f64>,
}

/// `beeline export`: the records of `args.file` between `--from` and `--to`, every tick or
/// decimated to `--rate`, as CSV.
///
/// # Errors
/// Bad flags, an unreadable or foreign file, an unwritable output.
pub fn run_export(args: &ExportArgs) -> anyhow::Result<()> {
    let every = match args.rate {
        None => 1,
        Some(rate) if rate.is_finite() && rate > 0.0 && rate <= 2000.0 => {
            #[expect(
                clippy::cast_possible_truncation,
                clippy::cast_sign_loss,
                reason = "≥ 1"
            )]
            let every = (2000.0 / rate).round().max(1.0) as u64;
            every
        }
        Some(rate) => bail!("--rate must be in (0, 2000] rows per second, got {rate}"),
    };
    for (flag, v) in [("--from", args.from), ("--to", args.to)] {
        if v.is_some_and(|v| !v.is_finite()) {
            bail!("{flag} must be a number of seconds");
        }
    }
    if let (Some(from), Some(to)) = (args.from, args.to)
        && from > to
    {
        bail!("--from {from} is after --to {to}");
    }
    let bytes =
        fs::read(&args.file).with_context(|| format!("cannot read {}", args.file.display()))?;
    let out = fs::File::create(&args.csv)
        .with_context(|| format!("cannot create {}", args.csv.display()))?;
    let mut out = BufWriter::new(out);
    writeln!(out, "{}", protocol::TelemetrySample::csv_header())?;
    let mut row = String::new();
    let mut rows = 0_u64;
    let mut failed = None;
    let (_, cut) = recorder::read::scan(&bytes, |item| {
        let recorder::read::Item::Sample(s) = item else {
            return;
        };
        let inside =
            args.from.is_none_or(|f| s.time_s >= f) && args.to.is_none_or(|t| s.time_s <= t);
        if failed.is_some() || !inside || !s.tick.is_multiple_of(every) {
            return;
        }
        row.clear();
        s.write_csv_row(&mut row);
        row.push('\n');
        failed = out.write_all(row.as_bytes()).err();
        rows += 1;
    })
    .with_context(|| format!("{} is not a Beeline recording", args.file.display()))?;
    if let Some(e) = failed {
        return Err(e).with_context(|| format!("writing {}", args.csv.display()));
    }
    out.flush()
        .with_context(|| format!("writing {}", args.csv.display()))?;
    println!(
        "{}: {rows} rows → {}{}",
        args.file.display(),
        args.csv.display(),
        if cut {
            " (the file was cut short: read up to where it ends)"
        } else {
            ""
        }
    );
    Ok(())
}

/// `beeline recordings recover`.
///
/// # Errors
/// An unreadable input, an output that cannot be written, or an input that is not MCAP.
pub fn run_recover(file: &Path, out: Option<&Path>) -> anyhow::Result<()> {
    let bytes = fs::read(file).with_context(|| format!("cannot read {}", file.display()))?;
    let out = out.map_or_else(
        || file.with_extension("recovered.mcap"),
        std::path::Path::to_path_buf,
    );
    if out == file {
        bail!("--out must not be the input itself");
    }
    let sink = recorder::SyncFile::create(&out)
        .with_context(|| format!("cannot create {}", out.display()))?;
    let done = recorder::recover(&bytes, sink)
        .with_context(|| format!("{} is not a readable MCAP file", file.display()))?;
    println!(
        "{}: {} messages, {} metadata records, {} attachments → {} (complete, indexed)",
        file.display(),
        done.messages,
        done.metadata,
        done.attachments,
        out.display()
    );
    Ok(())
}

/// One experiment flight's recording, finished when the flight ends (its sink is dropped).
pub(super) struct FlightMcap {
    rec: Option<recorder::Recording<recorder::SyncFile>>,
}

impl FlightMcap {
    pub(super) fn create(
        path: &Path,
        args: &ExperimentArgs,
        label: &experiment::FlightLabel,
    ) -> anyhow::Result<Self> {
        let fields = [
            ("scenario", args.scenario.clone()),
            ("seed", label.seed.to_string()),
            ("mode", label.mode.key().to_owned()),
            ("protocol", label.protocol.to_owned()),
            ("run", label.run.to_string()),
        ];
        Ok(Self {
            rec: Some(start_headless(
                path,
                "beeline experiment",
                fields,
                recorder::scene::Scene::default(),
            )?),
        })
    }

    /// The sink that records every tick; the first error is kept in `errors`.
    pub(super) fn into_sink(
        mut self,
        name: String,
        errors: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
    ) -> impl FnMut(&sim::simulation::SimSample) {
        move |s| {
            let Some(rec) = self.rec.as_mut() else { return };
            let record = TelemetrySample::from_flight(&s.flight, 0, Some(&s.truth));
            if let Err(e) = rec.sample_at(&record, s.flight.tick * 500_000) {
                crate::lock::lock(&errors).push(format!("{name}: {e}"));
                self.rec = None;
            }
        }
    }
}

impl Drop for FlightMcap {
    fn drop(&mut self) {
        if let Some(rec) = self.rec.take() {
            let _ = rec.finish(&std::collections::BTreeMap::new());
        }
    }
}

/// `fly --mcap`'s recording, with what the flight is and its 3D `scene`.
pub(super) fn fly_recording(
    args: &FlyArgs,
    trajectory: &controller::trajectory::Trajectory,
    mode: Mode,
    scene: recorder::scene::Scene,
) -> anyhow::Result<recorder::Recording<recorder::SyncFile>> {
    let fields = [
        ("scenario", args.scenario.clone()),
        ("seed", args.seed.to_string()),
        ("mode", mode.key().to_owned()),
        ("trajectory_kind", trajectory.kind().to_owned()),
        ("trajectory", serde_json::to_string(trajectory)?),
    ];
    start_headless(&args.out.join("flight.mcap"), "beeline fly", fields, scene)
}

/// A recording of a headless flight of the simulated vehicle at `path`, written by
/// `software`, logged at flight time (it starts at 0), saying `fields` about itself, drawing
/// `scene`.
fn start_headless<const N: usize>(
    path: &Path,
    software: &str,
    fields: [(&str, String); N],
    scene: recorder::scene::Scene,
) -> anyhow::Result<recorder::Recording<recorder::SyncFile>> {
    let mut info = crate::recording::flight_info(software, fields);
    info.scene = scene;
    for (k, v) in [("vehicle", "sim"), ("started_unix_ns", "0")] {
        info.fields.insert(k.to_owned(), v.to_owned());
    }
    let file = recorder::SyncFile::create(path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    recorder::Recording::start(file, &info).with_context(|| format!("writing {}", path.display()))
}
