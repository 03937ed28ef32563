//! `beeline experiment paper | robustness | merge`: fly a study, or one shard of it, and write
//! its `results.json`, `report.md`, `figures/` and `outcomes.json` (what `merge` reads); merge
//! the shards of a study into the study flown in one piece.

use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use experiment::saved::{SavedStudy, StudyDefinition};
use experiment::shard::Shard;
use experiment::{Experiment, PAPER_MODES, Provenance};
use sha1::{Digest, Sha1};
use sim::scenario::Scenario;

use super::{ExperimentArgs, create_dir};
use crate::cli::recordings::FlightMcap;
use crate::flight_setup;

/// `beeline experiment robustness`.
#[derive(Debug, clap::Args)]
pub struct RobustnessArgs {
    /// Output folder (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Vehicles to draw.
    #[arg(long, default_value_t = 200)]
    pub vehicles: usize,
    /// calm, nominal, paper, or a scenario file: the disturbances every vehicle flies in.
    #[arg(long, default_value = "paper")]
    pub scenario: String,
    /// Base seed: vehicle i is seed + i.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Parallel flights (default: the number of CPU cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Seconds per run instead of the paper's 20 s hover and 30 s circle (for quick checks).
    #[arg(long)]
    pub seconds: Option<f64>,
    /// Fly only shard K of N (`K/N`): the vehicles whose seed s has s mod N = K − 1.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<String>,
    /// Overrides a flight parameter's default for every flight (`key=value`, repeatable).
    #[arg(long = "param", value_name = "KEY=VALUE")]
    pub params: Vec<String>,
}

/// `beeline experiment merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// Output folder of the merged study (created).
    #[arg(long)]
    pub out: PathBuf,
    /// The shards' output folders (each with its `outcomes.json`), every shard 1..N once.
    #[arg(required = true, num_args = 1..)]
    pub dirs: Vec<PathBuf>,
}

/// What `outcomes.json` holds besides the definition and the outcomes: where they came from.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SavedFile {
    provenance: Provenance,
    #[serde(flatten)]
    study: SavedStudy,
}

/// The software, the scenario and this process's command line.
fn provenance(scenario: &Scenario) -> anyhow::Result<Provenance> {
    let json = serde_json::to_string(scenario)?;
    Ok(Provenance {
        software_version: env!("CARGO_PKG_VERSION").to_owned(),
        git_commit: env!("BEELINE_GIT_COMMIT").to_owned(),
        scenario_sha1: format!("{:x}", Sha1::digest(json.as_bytes())),
        command_line: std::env::args().collect(),
        merged_from: Vec::new(),
    })
}

fn shard(spec: Option<&str>) -> anyhow::Result<Shard> {
    spec.map_or(Ok(Shard::WHOLE), |s| {
        Shard::parse(s).with_context(|| format!("--shard {s}"))
    })
}

/// Longest flight a study flies, s (as `beeline fly --duration`).
const MAX_MISSION_S: f64 = 3600.0;
/// Most runs (vehicles) per protocol: a larger study runs as shards, each its own command.
const MAX_RUNS: usize = 10_000_000;
/// Most parallel flights.
const MAX_JOBS: usize = 1024;

fn check_seconds(seconds: Option<f64>, exp: &mut Experiment) -> anyhow::Result<()> {
    if let Some(seconds) = seconds {
        if !(seconds.is_finite() && seconds > 0.0 && seconds <= MAX_MISSION_S) {
            bail!("--seconds must be in (0, {MAX_MISSION_S}], got {seconds}");
        }
        for p in &mut exp.protocols {
            p.mission_s = seconds;
        }
    }
    Ok(())
}

/// The study's size within what one command flies, and every seed it flies within u64.
fn check_size(exp: &Experiment) -> anyhow::Result<()> {
    for p in &exp.protocols {
        if !(1..=MAX_RUNS).contains(&p.runs) {
            bail!(
                "{}: {} runs; a study flies 1–{MAX_RUNS} per protocol (more as shards)",
                p.name,
                p.runs
            );
        }
        if !(p.mission_s.is_finite() && p.mission_s > 0.0 && p.mission_s <= MAX_MISSION_S) {
            bail!(
                "{}: {} s of flight; at most {MAX_MISSION_S} s",
                p.name,
                p.mission_s
            );
        }
        let last_seed = exp
            .seed
            .checked_add(p.seed_offset)
            .and_then(|s| s.checked_add(p.runs as u64 - 1));
        if last_seed.is_none() {
            bail!(
                "seed {}: the {} runs of {} (seeds from seed + {}) pass 2^64",
                exp.seed,
                p.runs,
                p.name,
                p.seed_offset
            );
        }
    }
    Ok(())
}

fn jobs(jobs: Option<usize>) -> anyhow::Result<usize> {
    match jobs {
        Some(n) if !(1..=MAX_JOBS).contains(&n) => {
            bail!("--jobs must be 1–{MAX_JOBS}, got {n}")
        }
        Some(n) => Ok(n),
        None => Ok(std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)),
    }
}

/// Writes a study's files into `out`: `figures/`, `report.md`, `results.json` (its wall time
/// counted from `started`) and, for a simulated study of the kind `saved_as`, `outcomes.json`;
/// returns the results.
pub(super) fn write_study(
    out: &Path,
    exp: &Experiment,
    outcomes: &experiment::Outcomes,
    started: Instant,
    saved_as: Option<&str>,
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
    if let Some(study) = saved_as {
        let saved = SavedFile {
            provenance: exp.provenance.clone(),
            study: SavedStudy {
                definition: StudyDefinition::of(study, exp),
                outcomes: outcomes.clone(),
            },
        };
        fs::write(
            out.join(experiment::saved::FILE_NAME),
            serde_json::to_string(&saved)?,
        )?;
    }
    Ok(results)
}

/// The experiment's progress on stderr (drawn only on a terminal; a pipe or CI log gets none).
fn flights_progress() -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(0);
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("flights {pos:>3}/{len} [{bar:30}] {elapsed}")
    {
        bar.set_style(style.progress_chars("#>-"));
    }
    bar
}

/// Flies `exp` on `jobs` threads with a progress bar, each flight's ticks to `sinks`.
fn fly_study(
    exp: &Experiment,
    jobs: usize,
    sinks: experiment::FlightSinks<'_>,
) -> experiment::Outcomes {
    let bar = flights_progress();
    // Flights finish on several threads, so their counts may arrive out of order: count them.
    let outcomes = experiment::run_with_sinks(
        exp,
        jobs,
        &|_done, total| {
            bar.set_length(total as u64);
            bar.inc(1);
        },
        sinks,
    );
    bar.finish_and_clear();
    outcomes
}

/// Prints the flights that did not complete and the one-line summary.
fn print_summary(
    exp: &Experiment,
    outcomes: &experiment::Outcomes,
    results: &experiment::results::Results,
    flights_s: f64,
    out: &Path,
) {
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
        out.display()
    );
}

/// `beeline experiment paper`: every run, `results.json` and `report.md`.
///
/// # Errors
/// Bad input, a run that aborts, or an unwritable output folder.
pub fn run_experiment(args: &ExperimentArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    let scenario = flight_setup::scenario(&args.scenario)?;
    let mut exp = Experiment::paper(&args.scenario, scenario, args.seed);
    let (params, config) = flight_setup::certified_flags(&args.params)?;
    exp.config = config;
    exp.param_overrides.clone_from(&args.params);
    exp.trim = args.trim.plan();
    exp.shard = shard(args.shard.as_deref())?;
    exp.provenance = provenance(&scenario)?;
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
    if let Some(runs) = args.runs {
        if runs == 0 {
            bail!("--runs must be at least 1");
        }
        for p in &mut exp.protocols {
            p.runs = runs;
        }
    }
    check_seconds(args.seconds, &mut exp)?;
    check_size(&exp)?;
    let jobs = jobs(args.jobs)?;
    create_dir(&args.out)?;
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
        match FlightMcap::create(&recordings.join(&name), args, label, &params) {
            Ok(sink) => Some(Box::new(
                sink.into_sink(name, std::sync::Arc::clone(&mcap_errors)),
            )),
            Err(e) => {
                crate::lock::lock(&mcap_errors).push(format!("{name}: {e:#}"));
                None
            }
        }
    };
    let outcomes = fly_study(&exp, jobs, &sinks);
    if let Some(e) = crate::lock::lock(&mcap_errors).first() {
        bail!("writing the recordings: {e}");
    }
    let flights_s = started.elapsed().as_secs_f64();
    let results = write_study(&args.out, &exp, &outcomes, started, Some("paper"))?;
    print_summary(&exp, &outcomes, &results, flights_s, &args.out);
    Ok(())
}

/// `beeline experiment robustness`: the vehicles, `results.json`, `report.md`, the CDF.
///
/// # Errors
/// Bad input or an unwritable output folder.
pub fn run_robustness(args: &RobustnessArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    if args.vehicles == 0 {
        bail!("--vehicles must be at least 1");
    }
    let scenario = flight_setup::scenario(&args.scenario)?;
    let mut exp =
        experiment::robustness::experiment(&args.scenario, scenario, args.seed, args.vehicles);
    exp.config = flight_setup::flight_config(&args.params)?;
    exp.param_overrides.clone_from(&args.params);
    exp.shard = shard(args.shard.as_deref())?;
    exp.provenance = provenance(&scenario)?;
    check_seconds(args.seconds, &mut exp)?;
    check_size(&exp)?;
    let jobs = jobs(args.jobs)?;
    create_dir(&args.out)?;
    let outcomes = fly_study(&exp, jobs, &|_| None);
    let flights_s = started.elapsed().as_secs_f64();
    let results = write_study(&args.out, &exp, &outcomes, started, Some("robustness"))?;
    print_summary(&exp, &outcomes, &results, flights_s, &args.out);
    Ok(())
}

/// The experiment a study's definition describes (the shard aside): built as the command that
/// flew it built it, and checked to define the same study.
fn experiment_of(definition: &StudyDefinition) -> anyhow::Result<Experiment> {
    let d = definition;
    let runs = d.protocols.first().map_or(0, |p| p.runs);
    let mut exp = match d.study.as_str() {
        "paper" => Experiment::paper(&d.scenario_name, d.scenario, d.seed),
        "robustness" => {
            experiment::robustness::experiment(&d.scenario_name, d.scenario, d.seed, runs)
        }
        other => bail!("outcomes.json: unknown study {other:?}"),
    };
    exp.config = flight_setup::flight_config(&d.param_overrides)?;
    exp.param_overrides.clone_from(&d.param_overrides);
    exp.trim = d.trim;
    exp.population = d.population;
    exp.protocols
        .retain(|p| d.protocols.iter().any(|q| q.name == p.name));
    for p in &mut exp.protocols {
        if let Some(q) = d.protocols.iter().find(|q| q.name == p.name) {
            p.runs = q.runs;
            p.mission_s = q.mission_s;
        }
    }
    exp.modes = d
        .modes
        .iter()
        .map(|key| {
            PAPER_MODES
                .iter()
                .find(|m| m.key() == key)
                .copied()
                .with_context(|| format!("outcomes.json: unknown configuration {key:?}"))
        })
        .collect::<anyhow::Result<_>>()?;
    check_size(&exp).context("outcomes.json")?;
    d.scenario
        .validate()
        .map_err(|e| anyhow::anyhow!("outcomes.json: scenario: {e}"))?;
    if StudyDefinition::of(&d.study, &exp) != *d {
        bail!("outcomes.json describes a study this version of Beeline cannot rebuild");
    }
    Ok(exp)
}

/// `beeline experiment merge`: the study from its shards.
///
/// # Errors
/// A folder without `outcomes.json`, shards of different studies or builds, a shard missing.
pub fn run_merge(args: &MergeArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    let mut parts = Vec::new();
    let mut provenances: Vec<Provenance> = Vec::new();
    for dir in &args.dirs {
        let path = dir.join(experiment::saved::FILE_NAME);
        let text =
            fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
        let saved: SavedFile = serde_json::from_str(&text)
            .with_context(|| format!("{} is not a study's outcomes", path.display()))?;
        provenances.push(saved.provenance);
        parts.push((dir.display().to_string(), saved.study));
    }
    let first = provenances.first().cloned().unwrap_or_default();
    if let Some((i, p)) = provenances.iter().enumerate().find(|(_, p)| {
        (&p.software_version, &p.git_commit) != (&first.software_version, &first.git_commit)
    }) {
        bail!(
            "{} was flown by Beeline {} ({}), the first shard by {} ({}): shards of one study \
             must come from one build",
            parts[i].0,
            p.software_version,
            p.git_commit,
            first.software_version,
            first.git_commit
        );
    }
    let merged = experiment::saved::merge(&parts)?;
    let mut exp = experiment_of(&merged.definition)?;
    exp.provenance = Provenance {
        command_line: std::env::args().collect(),
        merged_from: parts.iter().map(|(name, _)| name.clone()).collect(),
        ..first
    };
    create_dir(&args.out)?;
    let study = merged.definition.study.clone();
    let results = write_study(&args.out, &exp, &merged.outcomes, started, Some(&study))?;
    print_summary(&exp, &merged.outcomes, &results, 0.0, &args.out);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{Experiment, MAX_JOBS, check_seconds, check_size, jobs};

    fn study(seed: u64) -> Experiment {
        Experiment::paper("calm", sim::scenario::Scenario::calm(), seed)
    }

    #[test]
    fn a_study_too_long_too_large_or_past_the_last_seed_is_refused_by_its_flag() {
        let mut exp = study(1);
        assert!(check_size(&exp).is_ok());
        for seconds in [1e300, 0.0, -1.0, f64::NAN] {
            let e = check_seconds(Some(seconds), &mut exp).unwrap_err();
            assert!(e.to_string().starts_with("--seconds"), "{e}");
        }
        let mut huge = study(1);
        huge.protocols[0].runs = 1 << 40;
        assert!(check_size(&huge).unwrap_err().to_string().contains("runs"));
        // The circle's three seeds start at seed + 1000: the last is seed + 1002.
        let last = study(u64::MAX - 1001);
        assert!(check_size(&last).unwrap_err().to_string().contains("2^64"));
        assert!(check_size(&study(u64::MAX - 1002)).is_ok());
        for n in [0, MAX_JOBS + 1] {
            let e = jobs(Some(n)).unwrap_err();
            assert!(e.to_string().starts_with("--jobs"), "{e}");
        }
        assert_eq!(jobs(Some(2)).ok(), Some(2));
    }
}
