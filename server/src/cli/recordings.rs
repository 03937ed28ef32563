//! The CLI's work on recordings: `beeline export`, `beeline recordings recover`, and the MCAP
//! files of headless flights (`fly --mcap`, `experiment paper --mcap`).

use std::fs;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Subcommand;
use controller::flight::{FailsafeReason, FlightState, Mode};
use controller::params::ParamSet;
use protocol::{EventKind, TelemetrySample};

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
    // Read a buffer at a time: an hour-long recording is gigabytes.
    let input = fs::File::open(&args.file)
        .with_context(|| format!("cannot read {}", args.file.display()))?;
    let out = fs::File::create(&args.csv)
        .with_context(|| format!("cannot create {}", args.csv.display()))?;
    let mut out = BufWriter::new(out);
    writeln!(out, "{}", protocol::TelemetrySample::csv_header())?;
    let mut row = String::new();
    let mut rows = 0_u64;
    let mut failed = None;
    let (_, cut) = recorder::read::scan_from(std::io::BufReader::new(input), |item| {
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
    let input = fs::File::open(file).with_context(|| format!("cannot read {}", file.display()))?;
    let out = out.map_or_else(
        || file.with_extension("recovered.mcap"),
        std::path::Path::to_path_buf,
    );
    if out == file {
        bail!("--out must not be the input itself");
    }
    let sink = recorder::SyncFile::create(&out)
        .with_context(|| format!("cannot create {}", out.display()))?;
    let done = recorder::read::recover_from(std::io::BufReader::new(input), sink)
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

/// A headless flight's recording, as complete as a station's: every tick, the state changes
/// and failsafes as events (every tick is seen, so they are exact), the parameters, the
/// configuration and the parameter schema at the start, the summary at the end.
pub(super) struct HeadlessMcap {
    rec: recorder::Recording<recorder::SyncFile>,
    tally: crate::recording::tally::Tally,
    /// The previous tick's state and failsafe.
    last: Option<(FlightState, Option<FailsafeReason>)>,
    events: u64,
}

/// The parameter values of `params` by key.
fn params_by_key(
    params: &ParamSet,
) -> std::collections::BTreeMap<&'static str, controller::params::ParamValue> {
    params.iter().collect()
}

/// Who a headless flight's own events are attributed to (as the station's loop).
const LOOP_WHO: &str = "loop";

impl HeadlessMcap {
    /// Starts a recording at `path`, written by `software`, saying `fields` about itself, with
    /// `params` in force and `configuration` (what the command line asked for) attached,
    /// drawing `scene`; logged at flight time (it starts at 0).
    fn start<const N: usize>(
        path: &Path,
        software: &str,
        fields: [(&str, String); N],
        params: &ParamSet,
        configuration: &serde_json::Value,
        scene: recorder::scene::Scene,
    ) -> anyhow::Result<Self> {
        let mut info = crate::recording::flight_info(software, fields);
        info.scene = scene;
        for (k, v) in [("vehicle", "sim"), ("started_unix_ns", "0")] {
            info.fields.insert(k.to_owned(), v.to_owned());
        }
        info.params = params
            .iter()
            .map(|(k, v)| (k.to_owned(), serde_json::to_string(&v).unwrap_or_default()))
            .collect();
        for (name, json) in [
            ("configuration.json", configuration.clone()),
            (
                "parameter_schema.json",
                serde_json::to_value(protocol::api::ParamSchemaEntry::all())?,
            ),
        ] {
            info.attachments.push((
                name.to_owned(),
                "application/json".to_owned(),
                serde_json::to_vec_pretty(&json)?,
            ));
        }
        let file = recorder::SyncFile::create(path)
            .with_context(|| format!("cannot create {}", path.display()))?;
        let rec = recorder::Recording::start(file, &info)
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(Self {
            rec,
            tally: crate::recording::tally::Tally::default(),
            last: None,
            events: 0,
        })
    }

    /// Records one tick, and the events it made.
    pub(super) fn sample(
        &mut self,
        s: &sim::simulation::SimSample,
    ) -> Result<(), recorder::RecordError> {
        let record = TelemetrySample::from_flight(&s.flight, 0, Some(&s.truth));
        let log_time_ns = s.flight.tick * 500_000;
        self.rec.sample_at(&record, log_time_ns)?;
        self.tally.add(&record);
        let now = (record.state, record.failsafe);
        let before = self.last.replace(now);
        let Some((from, failsafe_before)) = before else {
            return Ok(());
        };
        if let Some(reason) = record.failsafe.filter(|_| failsafe_before.is_none()) {
            self.event(
                &record,
                EventKind::Failsafe {
                    reason,
                    state: record.state,
                },
            )?;
        }
        if from != record.state {
            self.event(
                &record,
                EventKind::StateChanged {
                    from,
                    to: record.state,
                },
            )?;
        }
        Ok(())
    }

    fn event(
        &mut self,
        at: &TelemetrySample,
        kind: EventKind,
    ) -> Result<(), recorder::RecordError> {
        self.events += 1;
        self.tally.events += 1;
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "flight time in ms, from 0"
        )]
        let unix_ms = (at.time_s * 1e3).round() as u64;
        self.rec.event(&protocol::Event {
            seq: self.events,
            tick: at.tick,
            time_s: at.time_s,
            unix_ms,
            who: LOOP_WHO.to_owned(),
            kind,
        })
    }

    /// Ends the recording with its summary.
    pub(super) fn finish(self) -> Result<(), recorder::RecordError> {
        let summary = self.tally.summary(0, controller::flight::CONTROL_PERIOD_S);
        self.rec
            .finish(&crate::recording::tally::summary_metadata(&summary))
    }
}

/// One experiment flight's recording, finished when the flight ends (its sink is dropped).
pub(super) struct FlightMcap {
    rec: Option<HeadlessMcap>,
}

impl FlightMcap {
    pub(super) fn create(
        path: &Path,
        args: &ExperimentArgs,
        label: &experiment::FlightLabel,
        params: &ParamSet,
    ) -> anyhow::Result<Self> {
        let fields = [
            ("scenario", args.scenario.clone()),
            ("seed", label.seed.to_string()),
            ("mode", label.mode.key().to_owned()),
            ("protocol", label.protocol.to_owned()),
            ("run", label.run.to_string()),
        ];
        let configuration = serde_json::json!({
            "command_line": std::env::args().collect::<Vec<_>>(),
            "scenario": args.scenario,
            "seed": label.seed,
            "mode": label.mode,
            "protocol": label.protocol,
            "run": label.run,
            "trim": args.trim,
            "params": params_by_key(params),
        });
        Ok(Self {
            rec: Some(HeadlessMcap::start(
                path,
                "beeline experiment",
                fields,
                params,
                &configuration,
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
            if let Err(e) = rec.sample(s) {
                crate::lock::lock(&errors).push(format!("{name}: {e}"));
                self.rec = None;
            }
        }
    }
}

impl Drop for FlightMcap {
    fn drop(&mut self) {
        if let Some(rec) = self.rec.take() {
            let _ = rec.finish();
        }
    }
}

/// `fly --mcap`'s recording, with what the flight is, the parameters in force and its 3D
/// `scene`.
pub(super) fn fly_recording(
    args: &FlyArgs,
    trajectory: &controller::trajectory::Trajectory,
    mode: Mode,
    params: &ParamSet,
    scene: recorder::scene::Scene,
) -> anyhow::Result<HeadlessMcap> {
    let fields = [
        ("scenario", args.scenario.clone()),
        ("seed", args.seed.to_string()),
        ("mode", mode.key().to_owned()),
        ("trajectory_kind", trajectory.kind().to_owned()),
        ("trajectory", serde_json::to_string(trajectory)?),
    ];
    let configuration = serde_json::json!({
        "command_line": std::env::args().collect::<Vec<_>>(),
        "scenario": args.scenario,
        "seed": args.seed,
        "mode": mode,
        "trajectory": trajectory,
        "duration_s": args.duration,
        "trim": args.trim,
        "params": params_by_key(params),
    });
    HeadlessMcap::start(
        &args.out.join("flight.mcap"),
        "beeline fly",
        fields,
        params,
        &configuration,
        scene,
    )
}
