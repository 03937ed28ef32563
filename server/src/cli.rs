//! The `beeline` command line (clap): `serve` (the default) runs the ground station, `fly` one
//! headless flight to a CSV, `experiment paper` the reference paper's whole study.

use std::fs;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::{Parser, Subcommand, ValueEnum};
use controller::flight::{Mode, PositionController, RateEstimator};
use controller::metrics::{report_cm3_from_m, report_deg3_from_rad};
use sim::simulation::{FlightPlan, fly};
use sim::trim::{calibrate_hover, trimmed};

use crate::flight_csv::CsvWriter;

mod recordings;
mod report;
mod study;

use crate::flight_setup;
pub use crate::flight_setup::TrimArg;
use experiment::window_metrics;
use recordings::fly_recording;
pub use recordings::{ExportArgs, RecordingsCommand, run_export, run_recover};
pub use report::{ReportArgs, run_report};
use study::write_study;
pub use study::{MergeArgs, RobustnessArgs, run_experiment, run_merge, run_robustness};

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
    /// Whether this computer can hold the flight loop's 2 kHz: a probe with the loop's
    /// priority and pinning sleeps to the loop's deadlines (as `cyclictest` does), and the
    /// wake-ups' lateness, the OS's real-time settings and a verdict are printed. Exits with 1
    /// when the machine is not fit.
    Doctor(DoctorArgs),
}

/// `beeline doctor`.
#[derive(Debug, clap::Args)]
pub struct DoctorArgs {
    /// How long to probe, s.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Probe without asking for real-time priority.
    #[arg(long)]
    pub no_realtime_priority: bool,
    /// The core to pin the probe to (default: the last, where the loop goes).
    #[arg(long)]
    pub core: Option<usize>,
    /// Print the results as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `beeline doctor`: the probe, the OS's settings and the verdict.
///
/// # Errors
/// A bad `--seconds`, or a machine that is not fit (after the report is printed).
pub fn run_doctor(args: &DoctorArgs) -> anyhow::Result<()> {
    if !(args.seconds.is_finite() && args.seconds > 0.0 && args.seconds <= 3600.0) {
        bail!("--seconds must be in (0, 3600], got {}", args.seconds);
    }
    let placement = crate::flight_loop::Placement {
        realtime_priority: !args.no_realtime_priority,
        core: args.core.or_else(crate::flight_loop::last_core),
    };
    let spin = std::time::Duration::from_micros(150);
    let probe = crate::doctor::probe(args.seconds, placement, spin);
    let facts = crate::doctor::SystemFacts::read();
    let verdict = crate::doctor::verdict(&probe, &facts);
    if args.json {
        let priority = probe.placement.priority.clone();
        let pinning = probe.placement.pinning.clone();
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "probe": &probe,
                "realtime_priority": priority,
                "pinning": pinning,
                "system": &facts,
                "verdict": &verdict,
            }))?
        );
    } else {
        print!("{}", crate::doctor::report(&probe, &facts, &verdict));
    }
    if verdict.fit {
        Ok(())
    } else {
        bail!("this machine is not fit to fly at 2 kHz (see above)")
    }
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
    /// Beyond the paper: N vehicles drawn from SPEC §1.1's ranges, each flying the hover and
    /// the circle with MRAC+EKF and benchmark+EKF; failure probabilities, RMS distributions,
    /// the worst vehicles.
    Robustness(RobustnessArgs),
    /// One study from its shards (`--shard K/N` runs in the directories given): the same
    /// results.json, report and figures as the study flown in one piece.
    Merge(MergeArgs),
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
    /// Fly only shard K of N (`K/N`): the seeds s with s mod N = K − 1, for a job array;
    /// `beeline experiment merge` joins the shards' directories.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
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
        Command::Experiment(ExperimentCommand::Robustness(args)) => run_robustness(&args),
        Command::Experiment(ExperimentCommand::Merge(args)) => run_merge(&args),
        Command::Serve(args) => crate::serve::run_serve(&args),
        Command::Replay(args) => crate::serve::run_replay(&args),
        Command::Export(args) => run_export(&args),
        Command::Recordings(RecordingsCommand::Recover { file, out }) => {
            run_recover(&file, out.as_deref())
        }
        Command::Doctor(args) => run_doctor(&args),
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
    let (params, mut config) = flight_setup::certified_flags(&args.params)?;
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
        Some(fly_recording(args, &trajectory, mode, &params, scene)?)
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
            mcap_error = r.sample(s).err();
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
        r.finish().context("writing flight.mcap")?;
    }
    let times = times.context("the flight did not complete (the CSV holds it up to the end)")?;
    let metrics = window_metrics(&times, &samples);
    let (rms_m, std_rad) = (metrics.rms_m, metrics.euler_std_rad);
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
