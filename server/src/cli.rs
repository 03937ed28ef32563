//! The `beeline` command line (clap): `serve` (the default) runs the ground station, `fly` one
//! headless flight to a CSV, `experiment paper` the reference paper's whole study.

use std::fs;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use clap::{Parser, Subcommand, ValueEnum};
use controller::flight::{Mode, PositionController, RateEstimator};
use controller::metrics::{report_cm3_from_m, report_deg3_from_rad};
use protocol::TelemetrySample;
use sim::simulation::{FlightPlan, fly};
use sim::trim::{calibrate_hover, trimmed};

use crate::flight_csv::CsvWriter;

mod recordings;
mod report;

use crate::flight_setup;
pub use crate::flight_setup::TrimArg;
use experiment::{Experiment, window_metrics};
pub use recordings::{ExportArgs, RecordingsCommand, run_export, run_recover};
use recordings::{FlightMcap, fly_recording};
pub use report::{ReportArgs, run_report};

/// Beeline: ground station and flight control for insect-scale flapping-wing robots.
#[derive(Debug, Parser)]
#[command(name = "beeline", version, about)]
pub struct Cli {
    /// What to do (default: serve).
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Fly one headless flight, unpaced, and write its per-tick CSV.
    Fly(FlyArgs),
    /// The reference paper's study: flown on the simulated Bee++ (`paper`), or measured from
    /// recorded flights (`report`); results.json, report.md and figures either way.
    #[command(subcommand)]
    Experiment(ExperimentCommand),
    /// Run the ground station: the 2 kHz flight loop with the simulated Bee++, the REST and
    /// WebSocket API, and the dashboard (the default).
    Serve(crate::serve::ServeArgs),
    /// Replay a recording in the dashboard: play, pause, speed, step and seek on a timeline
    /// with the events marked (a station that flies nothing).
    Replay(crate::serve::ReplayArgs),
    /// Export a recording's per-tick records as CSV (the columns of `fly`'s `flight.csv`).
    Export(ExportArgs),
    /// Work on flight recordings (MCAP files).
    #[command(subcommand)]
    Recordings(RecordingsCommand),
}

/// Position law.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum ControllerArg {
    /// Eq. 4 with the MRAC.
    Mrac,
    /// Eq. 4 without the adaptive term.
    Benchmark,
}

/// Rate estimator.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum EstimatorArg {
    /// Hybrid MEKF for ω and ω_d.
    Ekf,
    /// Low-pass derivative D(s).
    Lpf,
}

/// `beeline fly`.
#[derive(Debug, clap::Args)]
pub struct FlyArgs {
    /// hover, circle, figure8, or a trajectory file (TOML or JSON).
    #[arg(long, default_value = "hover")]
    pub trajectory: String,
    /// Position law.
    #[arg(long, value_enum, default_value = "mrac")]
    pub controller: ControllerArg,
    /// Rate estimator.
    #[arg(long, value_enum, default_value = "ekf")]
    pub estimator: EstimatorArg,
    /// calm, nominal, paper, or a scenario file (TOML or JSON).
    #[arg(long, default_value = "paper")]
    pub scenario: String,
    /// Seed of the disturbance realisation.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Time flown on the trajectory after take-off and the transfer, s.
    #[arg(long, default_value_t = 20.0)]
    pub duration: f64,
    /// Hover trim on the vehicle before flying: `hover` (a calibration hover on the same seed)
    /// or `none`.
    #[arg(long, value_enum, default_value = "hover")]
    pub trim: TrimArg,
    /// Overrides a flight parameter's default (`key=value`, repeatable; keys as in
    /// `GET /api/params/schema`).
    #[arg(long = "param", value_name = "KEY=VALUE")]
    pub params: Vec<String>,
    /// Output folder (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the flight as `flight.mcap` (the station's recording format, logged at
    /// flight time: Foxglove, Lichtblick and `beeline export` open it).
    #[arg(long)]
    pub mcap: bool,
}

/// `beeline experiment …`.
#[derive(Debug, Subcommand)]
pub enum ExperimentCommand {
    /// The reference paper's hover and circle study (SPEC §6), flown on the simulated Bee++:
    /// several flights per configuration, metrics, figures, report.
    Paper(ExperimentArgs),
    /// The same study from recorded flights, real or simulated (MCAP files, or folders of
    /// them), measured from the motion capture as the paper measured its flights.
    Report(report::ReportArgs),
}

/// `beeline experiment paper`.
#[derive(Debug, clap::Args)]
pub struct ExperimentArgs {
    /// Output folder (created).
    #[arg(long)]
    pub out: PathBuf,
    /// calm, nominal, paper, or a scenario file.
    #[arg(long, default_value = "paper")]
    pub scenario: String,
    /// Base seed: run i of every configuration flies with seed + i.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Parallel flights (default: the number of CPU cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Runs per protocol instead of the paper's 5 hovers and 3 circles (for quick checks).
    #[arg(long)]
    pub runs: Option<usize>,
    /// Seconds per run instead of the paper's 20 s hover and 30 s circle (for quick checks).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Fly only these protocols (`hover`, `circle`; repeatable; default both), e.g. to calibrate
    /// a scenario on the hover with the circle held out.
    #[arg(long = "protocol", value_name = "NAME")]
    pub protocols: Vec<String>,
    /// Hover trim on the vehicle before flying: `hover` (a calibration hover on the same seed)
    /// or `none`.
    #[arg(long, value_enum, default_value = "hover")]
    pub trim: TrimArg,
    /// Overrides a flight parameter's default for every run and configuration (`key=value`,
    /// repeatable).
    #[arg(long = "param", value_name = "KEY=VALUE")]
    pub params: Vec<String>,
    /// Also write every flight as an MCAP recording into `OUT/recordings/`
    /// (`PROTOCOL-RUN-CONTROLLER_ESTIMATOR.mcap`, logged at flight time).
    #[arg(long)]
    pub mcap: bool,
}

fn mode(controller: ControllerArg, estimator: EstimatorArg) -> Mode {
    Mode {
        controller: match controller {
            ControllerArg::Mrac => PositionController::Mrac,
            ControllerArg::Benchmark => PositionController::Benchmark,
        },
        estimator: match estimator {
            EstimatorArg::Ekf => RateEstimator::Ekf,
            EstimatorArg::Lpf => RateEstimator::Lpf,
        },
    }
}

/// Entry point of the binary: parses the arguments, runs, reports errors once.
#[must_use]
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli
        .command
        .unwrap_or_else(|| Command::Serve(crate::serve::ServeArgs::default()))
    {
        Command::Fly(args) => run_fly(&args),
        Command::Experiment(ExperimentCommand::Paper(args)) => run_experiment(&args),
        Command::Experiment(ExperimentCommand::Report(args)) => report::run_report(&args),
        Command::Serve(args) => crate::serve::run_serve(&args),
        Command::Replay(args) => crate::serve::run_replay(&args),
        Command::Export(args) => run_export(&args),
        Command::Recordings(RecordingsCommand::Recover { file, out }) => {
            run_recover(&file, out.as_deref())
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("beeline: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn create_dir(out: &Path) -> anyhow::Result<()> {
    fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))
}

/// `beeline fly`: one flight, its CSV (`flight.csv`) and a `summary.json`.
///
/// # Errors
/// Bad input, a flight that aborts, or an unwritable output folder.
pub fn run_fly(args: &FlyArgs) -> anyhow::Result<()> {
    if !(args.duration.is_finite() && args.duration > 0.0 && args.duration <= 3600.0) {
        bail!("--duration must be in (0, 3600] s, got {}", args.duration);
    }
    let scenario = flight_setup::scenario(&args.scenario)?;
    let mut config = flight_setup::flight_config(&args.params)?;
    let trajectory = flight_setup::trajectory(&args.trajectory, &config.trajectory_limits)?;
    let trim = args
        .trim
        .plan()
        .map(|plan| calibrate_hover(&config, &scenario, args.seed, &plan))
        .transpose()
        .context("the hover trim did not complete")?;
    config = trimmed(config, trim.as_ref());
    let mode = mode(args.controller, args.estimator);
    create_dir(&args.out)?;
    let csv_path = args.out.join("flight.csv");
    let file = fs::File::create(&csv_path)
        .with_context(|| format!("cannot create {}", csv_path.display()))?;
    let mut csv = CsvWriter::new(BufWriter::new(file))?;
    let mut io_error = None;
    let mut mcap = if args.mcap {
        let world = recorder::scene::SceneWorld::new(
            config.failsafe.geofence_min_m.into(),
            config.failsafe.geofence_max_m.into(),
            &trajectory,
        );
        let scene = recorder::scene::Scene::new(Some(world), config.vehicle.voltage_max_v);
        Some(fly_recording(args, &trajectory, mode, scene)?)
    } else {
        None
    };
    let mut mcap_error = None;
    let mut samples = Vec::new();
    let plan = FlightPlan::paper(trajectory.clone(), args.duration);
    let times = fly(config, mode, &plan, &scenario, args.seed, |s| {
        samples.push((s.flight.time_s, s.position_error_m(), s.truth.attitude));
        if io_error.is_none() {
            io_error = csv.write(s).err();
        }
        if let Some(r) = mcap.as_mut().filter(|_| mcap_error.is_none()) {
            let record = TelemetrySample::from_flight(&s.flight, 0, Some(&s.truth));
            mcap_error = r.sample_at(&record, s.flight.tick * 500_000).err();
        }
    });
    if let Some(e) = io_error {
        return Err(e).context("writing flight.csv");
    }
    csv.finish().context("writing flight.csv")?;
    if let Some(e) = mcap_error {
        return Err(e).context("writing flight.mcap");
    }
    if let Some(r) = mcap {
        r.finish(&std::collections::BTreeMap::new())
            .context("writing flight.mcap")?;
    }
    let times = times.context("the flight did not complete (the CSV holds it up to the end)")?;
    let (rms_m, std_rad) = window_metrics(&times, &samples);
    let summary = serde_json::json!({
        "trajectory": args.trajectory,
        "kind": trajectory.kind(),
        "controller": mode.key(),
        "scenario": args.scenario,
        "seed": args.seed,
        "duration_s": args.duration,
        "window_s": [times.window_start_s, times.window_end_s],
        "takeoff_s": times.takeoff_s,
        "end_s": times.end_s,
        "rms_cm": report_cm3_from_m(&rms_m).as_slice(),
        "nu_deg": report_deg3_from_rad(&std_rad).as_slice(),
        "trim": trim,
    });
    fs::write(
        args.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    let r = report_cm3_from_m(&rms_m);
    println!(
        "{} {} on {}: RMS {:.3} / {:.3} / {:.3} cm over [{:.2}, {:.2}] s → {}",
        mode.key(),
        args.trajectory,
        args.scenario,
        r.x,
        r.y,
        r.z,
        times.window_start_s,
        times.window_end_s,
        csv_path.display()
    );
    Ok(())
}

/// The experiment's progress on stderr (drawn only on a terminal; a pipe or CI log gets none).
/// Writes a study's files into `out`: `figures/`, `report.md` and `results.json` (its wall
/// time counted from `started`); returns the results.
fn write_study(
    out: &Path,
    exp: &Experiment,
    outcomes: &experiment::Outcomes,
    started: Instant,
) -> anyhow::Result<experiment::results::Results> {
    let mut results = experiment::results::tabulate(exp, outcomes, 0.0);
    let figures = out.join("figures");
    create_dir(&figures)?;
    experiment::figures::write_all(&figures, exp, outcomes, &results)
        .map_err(|e| anyhow::anyhow!("drawing the figures: {e}"))?;
    results.wall_time_s = started.elapsed().as_secs_f64();
    let report = experiment::report::render(exp, &results, &experiment::trims(outcomes))
        .map_err(|e| anyhow::anyhow!("rendering report.md: {e}"))?;
    fs::write(out.join("report.md"), report)?;
    fs::write(
        out.join("results.json"),
        serde_json::to_string_pretty(&results)?,
    )?;
    Ok(results)
}

fn flights_progress() -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(0);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("flights {pos:>3}/{len} [{bar:30}] {elapsed}")
    {
        bar.set_style(style.progress_chars("#>-"));
    }
    bar
}

/// `beeline experiment paper`: every run, `results.json` and `report.md`.
///
/// # Errors
/// Bad input, a run that aborts, or an unwritable output folder.
pub fn run_experiment(args: &ExperimentArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    let scenario = flight_setup::scenario(&args.scenario)?;
    let mut exp = Experiment::paper(&args.scenario, scenario, args.seed);
    exp.config = flight_setup::flight_config(&args.params)?;
    exp.param_overrides.clone_from(&args.params);
    exp.trim = args.trim.plan();
    if let Some(unknown) = args
        .protocols
        .iter()
        .find(|name| !exp.protocols.iter().any(|p| p.name == name.as_str()))
    {
        bail!("--protocol {unknown}: the protocols are hover and circle");
    }
    if !args.protocols.is_empty() {
        exp.protocols
            .retain(|p| args.protocols.iter().any(|name| name == p.name));
    }
    for p in &mut exp.protocols {
        if let Some(runs) = args.runs {
            if runs == 0 {
                bail!("--runs must be at least 1");
            }
            p.runs = runs;
        }
        if let Some(seconds) = args.seconds {
            if !(seconds.is_finite() && seconds > 0.0) {
                bail!("--seconds must be positive, got {seconds}");
            }
            p.mission_s = seconds;
        }
    }
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    create_dir(&args.out)?;
    let bar = flights_progress();
    // Flights finish on several threads, so their counts may arrive out of order: count them.
    let recordings = args.out.join("recordings");
    if args.mcap {
        create_dir(&recordings)?;
    }
    let mcap_errors = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let sinks = |label: &experiment::FlightLabel| -> Option<experiment::FlightSink> {
        if !args.mcap {
            return None;
        }
        let name = format!(
            "{}-{}-{}.mcap",
            label.protocol,
            label.run,
            label.mode.key().replace('+', "_")
        );
        match FlightMcap::create(&recordings.join(&name), args, label) {
            Ok(sink) => Some(Box::new(
                sink.into_sink(name, std::sync::Arc::clone(&mcap_errors)),
            )),
            Err(e) => {
                crate::lock::lock(&mcap_errors).push(format!("{name}: {e:#}"));
                None
            }
        }
    };
    let outcomes = experiment::run_with_sinks(
        &exp,
        jobs,
        &|_done, total| {
            bar.set_length(total as u64);
            bar.inc(1);
        },
        &sinks,
    );
    if let Some(e) = crate::lock::lock(&mcap_errors).first() {
        bail!("writing the recordings: {e}");
    }
    bar.finish_and_clear();
    let flights_s = started.elapsed().as_secs_f64();
    let results = write_study(&args.out, &exp, &outcomes, started)?;
    for f in &outcomes.failures {
        eprintln!(
            "beeline: {} run {} ({}, seed {}) did not complete: {}",
            exp.protocols[f.protocol].name,
            f.run,
            f.mode.key(),
            f.seed,
            f.reason
        );
    }
    println!(
        "{} flights ({} did not complete), {:.0} s of measured flight in {:.2} s (flights {:.2} s, \
         figures and tables {:.2} s) → {}",
        outcomes.runs.len() + outcomes.failures.len(),
        outcomes.failures.len(),
        exp.mission_time_s(),
        results.wall_time_s,
        flights_s,
        results.wall_time_s - flights_s,
        args.out.display()
    );
    Ok(())
}
