//! The reference paper's study, reproduced headless on the simulated Bee++ (SPEC §6):
//! back-to-back hover and circle runs for each controller/estimator configuration, run `i` of
//! every configuration with the same seed (a paired comparison), spread over the CPU cores.
//! Each seed's vehicle is first trimmed by a hover calibration ([`sim::trim`]), once for
//! all four configurations, as the lab trims its prototype before an experiment.
//!
//! Metrics (SPEC §6.2): per-axis RMS of the true position error over the protocol's own window
//! — the 20-s hover or the 30-s circle after take-off and the transfer blend, without take-off
//! and landing — and the vibration metric ν, the per-run sample standard deviation of each true
//! Euler angle over the same window, averaged over the runs.
//!
//! The same study of recorded flights, real or simulated ([`recorded`]), is measured from the
//! motion-capture measurements, as the paper measured its own.
//!
//! Pure computation and drawing: [`run`] flies the study, [`results::tabulate`] makes
//! `results.json` (with the paper's numbers from `assets/paper_results.toml` beside Beeline's),
//! [`figures::write_all`] draws the figures and [`report::render`] fills the report's template.
//! `beeline experiment paper` (the `server` crate's CLI) parses the arguments and writes the files.

pub mod figures;
pub mod paired;
pub mod population;
pub mod recorded;
pub mod report;
pub mod results;
pub mod robustness;
pub mod saved;
pub mod shard;

use std::sync::OnceLock;
use std::sync::atomic::{AtomicUsize, Ordering};

use controller::flight::{FlightConfig, Mode, PositionController, RateEstimator};
use controller::math::Vec3;
use controller::math::quat::euler_zyx;
use controller::metrics::{EulerStdAccumulator, RmsAccumulator, RunningStats, TimeWindow};
use controller::trajectory::Trajectory;
use serde::{Deserialize, Serialize};
use sim::scenario::Scenario;
use sim::simulation::{FlightError, FlightPlan, PhaseTimes, SimSample, fly};
use sim::trim::{HoverTrim, TrimPlan, calibrate_hover, trimmed};

/// The four configurations of the paper's study, in report order.
pub const PAPER_MODES: [Mode; 4] = [
    Mode::PAPER,
    Mode {
        controller: PositionController::Benchmark,
        estimator: RateEstimator::Lpf,
    },
    Mode {
        controller: PositionController::Benchmark,
        estimator: RateEstimator::Ekf,
    },
    Mode {
        controller: PositionController::Mrac,
        estimator: RateEstimator::Lpf,
    },
];

/// One protocol: a mission flown `runs` times per configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Protocol {
    /// `hover` or `circle`.
    pub name: &'static str,
    /// The trajectory flown after take-off.
    pub mission: Trajectory,
    /// Runs per configuration.
    pub runs: usize,
    /// Length of the measured window, s.
    pub mission_s: f64,
    /// Run `i` flies with seed `experiment seed + seed_offset + i`.
    pub seed_offset: u64,
}

/// A whole experiment.
#[derive(Debug, Clone)]
pub struct Experiment {
    /// Scenario name as given (for the report).
    pub scenario_name: String,
    /// The scenario.
    pub scenario: Scenario,
    /// Base seed.
    pub seed: u64,
    /// The protocols, in report order.
    pub protocols: Vec<Protocol>,
    /// The configurations, in report order.
    pub modes: Vec<Mode>,
    /// The flight configuration (gains, filters) shared by every run.
    pub config: FlightConfig,
    /// The `key=value` parameter overrides `config` was built with (empty: the defaults).
    pub param_overrides: Vec<String>,
    /// Keep every n-th tick of run 0 of each protocol and configuration for the figures.
    pub trace_decimation: u64,
    /// The hover trim flown on each seed's vehicle before its runs (SPEC §1.3 step 5); `None`
    /// flies the untrimmed vehicle with the nominal lift gains.
    pub trim: Option<TrimPlan>,
    /// The study is of recorded flights ([`recorded::study`]), not flown here: what it was
    /// made from (`None`: the simulated study).
    pub recorded: Option<RecordedFrom>,
    /// Each seed is another vehicle drawn from SPEC §1.1's ranges (the robustness study);
    /// `None`: every seed flies the scenario as given.
    pub population: Option<population::Population>,
    /// Fly only the seeds of this shard ([`shard`]).
    pub shard: shard::Shard,
    /// Where the study came from, for `results.json` and the report.
    pub provenance: Provenance,
}

/// What made a study: the software, the scenario and the command.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// Beeline's version.
    pub software_version: String,
    /// The git commit it was built from (`unknown` outside a checkout).
    pub git_commit: String,
    /// SHA-1 of the resolved scenario as JSON (the same for a file and a built-in with the same
    /// values).
    pub scenario_sha1: String,
    /// The command line, argument by argument.
    pub command_line: Vec<String>,
    /// The shards a merged study was made of (empty: flown in one piece).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub merged_from: Vec<String>,
}

/// What a study of recorded flights was made of.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct RecordedFrom {
    /// The recordings read.
    pub files: usize,
    /// The recordings that are not runs of the study, each with why.
    pub skipped: Vec<String>,
}

impl Experiment {
    /// The paper's protocol (SPEC §6.2): five 20-s hovers at [0, 0, 10] cm and three 30-s
    /// circles (radius 10 cm, 1 rad/s, height 10 cm), each with take-off and landing, for the
    /// four configurations MRAC+EKF, benchmark+LPF, benchmark+EKF and MRAC+LPF.
    #[must_use]
    pub fn paper(scenario_name: &str, scenario: Scenario, seed: u64) -> Self {
        Self {
            scenario_name: scenario_name.to_owned(),
            scenario,
            seed,
            protocols: vec![
                Protocol {
                    name: "hover",
                    mission: Trajectory::paper_hover(),
                    runs: 5,
                    mission_s: 20.0,
                    seed_offset: 0,
                },
                Protocol {
                    name: "circle",
                    mission: Trajectory::paper_circle(),
                    runs: 3,
                    mission_s: 30.0,
                    seed_offset: 1000,
                },
            ],
            modes: PAPER_MODES.to_vec(),
            config: FlightConfig::paper(),
            param_overrides: Vec::new(),
            trace_decimation: 20,
            trim: Some(TrimPlan::default()),
            recorded: None,
            population: None,
            shard: shard::Shard::WHOLE,
            provenance: Provenance::default(),
        }
    }

    /// The scenario seed `seed` flies in: the experiment's, or with the seed's own vehicle in a
    /// robustness study.
    #[must_use]
    pub fn scenario_for(&self, seed: u64) -> Scenario {
        self.population
            .map_or(self.scenario, |p| p.scenario_for(&self.scenario, seed))
    }

    /// Every (protocol, run) pair, each flown by every configuration.
    fn jobs(&self) -> Vec<Job> {
        let mut jobs = Vec::new();
        for (p, protocol) in self.protocols.iter().enumerate() {
            for run in 0..protocol.runs {
                let seed = self.seed + protocol.seed_offset + run as u64;
                if !self.shard.contains(seed) {
                    continue;
                }
                for mode in &self.modes {
                    jobs.push(Job {
                        protocol: p,
                        run,
                        mode: *mode,
                        seed,
                    });
                }
            }
        }
        jobs
    }

    /// Simulated flight time of the experiment's flights (mission windows only; a shard's
    /// own), s.
    #[must_use]
    pub fn mission_time_s(&self) -> f64 {
        self.jobs()
            .iter()
            .map(|j| self.protocols[j.protocol].mission_s)
            .sum()
    }
}

#[derive(Debug, Clone, Copy)]
struct Job {
    protocol: usize,
    run: usize,
    mode: Mode,
    seed: u64,
}

/// A decimated point of a flight, for the figures (SI).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TracePoint {
    /// Flight time, s.
    pub t_s: f64,
    /// Reference position, m.
    pub reference_m: Vec3,
    /// True position, m.
    pub position_m: Vec3,
    /// Adaptive force, N.
    pub adaptive_force_n: Vec3,
    /// True roll, pitch, yaw, rad.
    pub euler_rad: Vec3,
    /// Desired roll, pitch, yaw, rad.
    pub desired_euler_rad: Vec3,
}

/// What one flight's window measured from one source: the true state, or the motion capture.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WindowMetrics {
    /// Per-axis RMS of the position error (reference − position) over the window, m.
    pub rms_m: Vec3,
    /// Per-axis mean of the position error over the window, m (RMS² = mean² + variance).
    pub mean_error_m: Vec3,
    /// Per-axis sample standard deviation of the Euler angles over the window (ν), rad.
    pub euler_std_rad: Vec3,
    /// Mean roll, pitch, yaw over the window, rad (the paper's roll bias).
    pub mean_euler_rad: Vec3,
}

/// The measured result of one flight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunOutcome {
    /// Index into [`Experiment::protocols`].
    pub protocol: usize,
    /// Run index within the protocol.
    pub run: usize,
    /// Configuration.
    pub mode: Mode,
    /// Seed of the disturbance realisation.
    pub seed: u64,
    /// The study's metrics: from the true state (simulated), or from the motion capture
    /// (recorded flights, as the paper measured).
    pub metrics: WindowMetrics,
    /// A simulated flight's metrics from its motion-capture measurements, as the paper could
    /// compute them: the measured position error at each new frame and the reported attitude
    /// (`None` for recorded flights, whose `metrics` are these).
    pub mocap: Option<WindowMetrics>,
    /// When the phases happened.
    pub times: PhaseTimes,
    /// The hover trim this seed's vehicle flew with (`None`: untrimmed).
    pub trim: Option<HoverTrim>,
    /// The decimated flight (run 0 only).
    pub trace: Vec<TracePoint>,
}

/// Why the experiment could not complete.
#[derive(Debug, thiserror::Error)]
#[error("{protocol} run {run} ({mode}, seed {seed})")]
pub struct RunError {
    /// Protocol name.
    pub protocol: &'static str,
    /// Run index.
    pub run: usize,
    /// Configuration key.
    pub mode: &'static str,
    /// Seed.
    pub seed: u64,
    /// The failure.
    pub source: FlightError,
}

/// Which flight of an experiment a [`FlightSink`] is asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightLabel {
    /// The protocol's name (`hover`, `circle`).
    pub protocol: &'static str,
    /// The run's index within its protocol.
    pub run: usize,
    /// The configuration.
    pub mode: Mode,
    /// The seed.
    pub seed: u64,
}

/// What sees every tick of a flight (a recorder, say), made for each flight by a
/// [`FlightSinks`] on the thread that flies it; it only observes.
pub type FlightSink = Box<dyn FnMut(&SimSample)>;

/// Makes the [`FlightSink`] of each flight, or none.
pub type FlightSinks<'a> = &'a (dyn Fn(&FlightLabel) -> Option<FlightSink> + Sync);

/// Flies one run and measures it, with the seed's hover trim (`None`: untrimmed); `sink`, when
/// given, sees every tick.
///
/// # Errors
/// When the flight aborts (failsafe, kill, timeout) or the scenario is invalid.
#[expect(
    clippy::too_many_arguments,
    reason = "one flight of the study, as it is named"
)]
pub fn measure(
    experiment: &Experiment,
    protocol_index: usize,
    run: usize,
    mode: Mode,
    seed: u64,
    trim: Option<HoverTrim>,
    keep_trace: bool,
    mut sink: Option<FlightSink>,
) -> Result<RunOutcome, RunError> {
    let protocol = &experiment.protocols[protocol_index];
    let config = trimmed(experiment.config.clone(), trim.as_ref());
    let plan = FlightPlan::paper(protocol.mission.clone(), protocol.mission_s);
    let mut trace = Vec::new();
    let decimation = experiment.trace_decimation.max(1);
    // The window is known only once the take-off is over, so the metrics are computed after the
    // flight from the in-window samples, kept compactly.
    let mut in_flight: Vec<(f64, Vec3, controller::math::Quat)> = Vec::new();
    let mut measured: Vec<(f64, Vec3, controller::math::Quat)> = Vec::new();
    let scenario = experiment.scenario_for(seed);
    let times = fly(config, mode, &plan, &scenario, seed, |s| {
        if let Some(sink) = sink.as_mut() {
            sink(s);
        }
        in_flight.push((s.flight.time_s, s.position_error_m(), s.truth.attitude));
        if let (true, Some(q)) = (s.flight.new_frame, s.flight.mocap_attitude) {
            let error = s.flight.setpoint.position_m - s.flight.position_m;
            measured.push((s.flight.time_s, error, q));
        }
        if keep_trace && s.flight.tick % decimation == 0 {
            trace.push(TracePoint {
                t_s: s.flight.time_s,
                reference_m: s.flight.setpoint.position_m,
                position_m: s.truth.position_m,
                adaptive_force_n: s.flight.adaptive_force_n,
                euler_rad: euler_zyx(&s.truth.attitude),
                desired_euler_rad: euler_zyx(&s.flight.desired_attitude),
            });
        }
    })
    .map_err(|source| RunError {
        protocol: protocol.name,
        run,
        mode: mode.key(),
        seed,
        source,
    })?;
    Ok(RunOutcome {
        protocol: protocol_index,
        run,
        mode,
        seed,
        metrics: window_metrics(&times, &in_flight),
        mocap: Some(window_metrics(&times, &measured)),
        times,
        trim,
        trace,
    })
}

/// The hover trim of each seed that flew, by seed (seeds flown untrimmed are absent).
#[must_use]
pub fn trims(outcomes: &Outcomes) -> Vec<(u64, HoverTrim)> {
    let mut trims: Vec<(u64, HoverTrim)> = outcomes
        .runs
        .iter()
        .filter_map(|r| r.trim.map(|t| (r.seed, t)))
        .collect();
    trims.sort_by_key(|(seed, _)| *seed);
    trims.dedup_by_key(|(seed, _)| *seed);
    trims
}

/// The metrics of the measurement window of a flight from `(time s, position error m,
/// attitude)` samples: RMS and mean error, Euler-angle standard deviation and mean.
#[must_use]
pub fn window_metrics(
    times: &PhaseTimes,
    samples: &[(f64, Vec3, controller::math::Quat)],
) -> WindowMetrics {
    let window = TimeWindow::new(times.window_start_s, times.window_end_s).ok();
    let mut rms = window.map_or_else(RmsAccumulator::new, RmsAccumulator::with_window);
    let mut euler = EulerStdAccumulator::new();
    let mut mean = [RunningStats::new(); 3];
    for (t, error, attitude) in samples {
        rms.push(*t, error);
        if window.is_none_or(|w| w.contains(*t)) {
            euler.push(attitude);
            for (m, e) in mean.iter_mut().zip(error.iter()) {
                m.push(*e);
            }
        }
    }
    let nan = Vec3::repeat(f64::NAN);
    let [x, y, z] = mean.map(|m| m.mean().unwrap_or(f64::NAN));
    WindowMetrics {
        rms_m: rms.rms().unwrap_or(nan),
        mean_error_m: Vec3::new(x, y, z),
        euler_std_rad: euler.std_rad().unwrap_or(nan),
        mean_euler_rad: euler.mean_rad().unwrap_or(nan),
    }
}

/// A run that did not complete (failsafe, kill, timeout): kept and reported, not hidden.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunFailure {
    /// Index into [`Experiment::protocols`].
    pub protocol: usize,
    /// Run index.
    pub run: usize,
    /// Configuration.
    pub mode: Mode,
    /// Seed.
    pub seed: u64,
    /// What happened.
    pub reason: String,
}

/// Every run's result, in job order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Outcomes {
    /// Completed runs.
    pub runs: Vec<RunOutcome>,
    /// Runs that aborted.
    pub failures: Vec<RunFailure>,
}

/// Flies every run of `experiment` on `jobs` threads (a rayon pool), calling `progress(done,
/// total)` after each flight, from the thread that flew it (so two calls may arrive out of order).
#[must_use]
pub fn run(
    experiment: &Experiment,
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Outcomes {
    run_with_sinks(experiment, jobs, progress, &|_| None)
}

/// As [`run`], with every flight's ticks also handed to the sink `sinks` makes for it (on the
/// thread that flies it); the results are the same.
#[must_use]
pub fn run_with_sinks(
    experiment: &Experiment,
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
    sinks: FlightSinks<'_>,
) -> Outcomes {
    let work = experiment.jobs();
    let total = work.len();
    // Longest flights first, so that no core is left with a long flight at the end; within a
    // length, the runs of one configuration follow each other, so that the flights in progress
    // have different seeds and rarely wait for the same seed's trim.
    let mut order: Vec<usize> = (0..total).collect();
    let mode_index = |i: usize| experiment.modes.iter().position(|m| *m == work[i].mode);
    order.sort_by(|&a, &b| {
        let length = |i: usize| experiment.protocols[work[i].protocol].mission_s;
        length(b)
            .total_cmp(&length(a))
            .then(mode_index(a).cmp(&mode_index(b)))
    });
    // One trim per seed, flown by whichever flight of that seed comes first.
    let mut seeds: Vec<u64> = work.iter().map(|j| j.seed).collect();
    seeds.sort_unstable();
    seeds.dedup();
    let trims: Vec<OnceLock<Result<Option<HoverTrim>, String>>> =
        seeds.iter().map(|_| OnceLock::new()).collect();
    let slot_of: Vec<usize> = work
        .iter()
        .map(|j| seeds.partition_point(|&s| s < j.seed))
        .collect();
    let trim_of = |job: usize| {
        let seed = work[job].seed;
        trims[slot_of[job]]
            .get_or_init(|| match &experiment.trim {
                None => Ok(None),
                Some(plan) => calibrate_hover(
                    &experiment.config,
                    &experiment.scenario_for(seed),
                    seed,
                    plan,
                )
                .map(Some)
                .map_err(|e| format!("hover trim: {e}")),
            })
            .clone()
    };
    let done = AtomicUsize::new(0);
    let fly = |i: usize| {
        let job = &work[i];
        let outcome = trim_of(i).and_then(|trim| {
            let label = FlightLabel {
                protocol: experiment.protocols[job.protocol].name,
                run: job.run,
                mode: job.mode,
                seed: job.seed,
            };
            measure(
                experiment,
                job.protocol,
                job.run,
                job.mode,
                job.seed,
                trim,
                job.run == 0,
                sinks(&label),
            )
            .map_err(|e| e.source.to_string())
        });
        progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
        outcome
    };
    // One task per flight, started in `order` (FIFO) as threads come free.
    let slots: Vec<OnceLock<Result<RunOutcome, String>>> =
        work.iter().map(|_| OnceLock::new()).collect();
    // Each slot is set once, by the only task that flies its job.
    let keep = |i: usize| {
        let _ = slots[i].set(fly(i));
    };
    match rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.clamp(1, total.max(1)))
        .build()
    {
        Ok(pool) => pool.scope_fifo(|scope| {
            for &i in &order {
                scope.spawn_fifo(move |_| keep(i));
            }
        }),
        // No threads to be had: fly them one after the other.
        Err(_) => order.iter().for_each(|&i| keep(i)),
    }
    let slots = slots.into_iter().map(OnceLock::into_inner);
    let mut outcomes = Outcomes::default();
    for (job, slot) in work.iter().zip(slots) {
        match slot {
            Some(Ok(o)) => outcomes.runs.push(o),
            Some(Err(reason)) => outcomes.failures.push(RunFailure {
                protocol: job.protocol,
                run: job.run,
                mode: job.mode,
                seed: job.seed,
                reason,
            }),
            None => {}
        }
    }
    outcomes
}
