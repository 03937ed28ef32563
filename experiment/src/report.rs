//! `report.md`: the paper's tables with Beeline's simulated numbers beside the paper's, the
//! reductions in percent, ν per axis, and a discussion generated from the numbers themselves.
//!
//! The prose and the layout are a template (`templates/report.md.j2`, minijinja); this module
//! computes what goes into it, formatted, and the paper's side comes from the same table as
//! `results.json`'s (`assets/paper_results.toml`).

use std::collections::BTreeMap;

use controller::vehicle::VehicleParams;
use serde::Serialize;
use sim::trim::HoverTrim;

use crate::Experiment;
use crate::results::{ConfigResult, Results};

mod fidelity;
mod per_run;
mod robustness;

/// The report's template.
const TEMPLATE: &str = include_str!("../templates/report.md.j2");
const AXES: [&str; 3] = ["n1", "n2", "n3"];
/// The configurations compared by the MRAC's reduction of the RMS error (same rate estimator).
const REDUCTIONS: [(&str, &str); 2] =
    [("mrac+ekf", "benchmark+ekf"), ("mrac+lpf", "benchmark+lpf")];
/// The calibration target: the benchmark's RMS within this factor of the paper's on every axis.
const CALIBRATION_RATIO: std::ops::RangeInclusive<f64> = 0.7..=1.3;

/// One configuration's results by key.
type Table = BTreeMap<String, ConfigResult>;

fn cell(r: &ConfigResult, axis: usize) -> String {
    match r.rms_cm.esd {
        Some(esd) => format!("{:.2} ± {:.2}", r.rms_cm.mean[axis], esd[axis]),
        None => format!("{:.2}", r.rms_cm.mean[axis]),
    }
}

fn reduction(benchmark: f64, candidate: f64) -> f64 {
    100.0 * (benchmark - candidate) / benchmark
}

/// Per-axis reduction of `candidate` against `benchmark`, %.
fn reductions(benchmark: [f64; 3], candidate: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|a| reduction(benchmark[a], candidate[a]))
}

/// One table row: the configuration (or comparison), whose numbers, the cells.
#[derive(Serialize)]
struct Row {
    key: String,
    source: &'static str,
    cells: Vec<String>,
}

#[derive(Serialize)]
struct TrimRow {
    seed: u64,
    ratios: Vec<String>,
}

#[derive(Serialize)]
struct TrimSection {
    hover_s: String,
    average_s: String,
    rows: Vec<TrimRow>,
}

#[derive(Serialize)]
struct Failure<'a> {
    key: &'a str,
    seed: u64,
    reason: &'a str,
}

/// One paired comparison's row: per axis the mean per-seed reduction, its interval, p.
#[derive(Serialize)]
struct PairedRow {
    key: String,
    metric: &'static str,
    n: usize,
    cells: Vec<String>,
}

#[derive(Serialize)]
struct ProtocolSection<'a> {
    name: &'a str,
    /// Run by run: the RMS split, the mocap's RMS, the window.
    per_run_position: Vec<per_run::PositionRow>,
    /// Run by run: ν, mean attitude, ν/RMS and ω_eff, the mocap's ν.
    per_run_attitude: Vec<per_run::AttitudeRow>,
    rms: Vec<Row>,
    failures: Vec<Failure<'a>>,
    reductions: Vec<Row>,
    nu: Vec<Row>,
    paired: Vec<PairedRow>,
    /// Each configuration's failure rate with its interval.
    failure_rates: Vec<Row>,
}

#[derive(Serialize)]
struct Calibration {
    ratios: String,
    /// The axes outside the target, joined (empty: none).
    outside: String,
}

#[derive(Serialize)]
struct MracEffect {
    beeline: String,
    /// The paper's changes of the error, "−15/−44/−35".
    paper_errors: String,
    /// The same as improvements, "+15/+44/+35".
    paper: String,
}

#[derive(Serialize)]
struct EkfEffect {
    beeline: String,
    paper: String,
}

#[derive(Serialize)]
struct Failed {
    count: usize,
    hover_v: String,
    max_v: String,
    lag_ms: String,
}

#[derive(Serialize)]
struct Stiffness {
    sim_pitch: String,
    sim_roll: String,
    paper_pitch: String,
    paper_roll: String,
    times_pitch: String,
    times_roll: String,
    scaled_nu: String,
    paper_nu: String,
    /// The paper's ω_eff = √(g ν/RMS), rad/s, both axes.
    paper_omega: String,
}

/// Where the study came from, formatted.
#[derive(Serialize)]
struct ProvenanceText {
    version: String,
    commit: String,
    scenario_sha1: String,
    command: String,
    merged_from: String,
}

#[derive(Serialize)]
struct Report<'a> {
    provenance: ProvenanceText,
    /// The extended study against the paper's intervals, axis by axis.
    fidelity: Vec<fidelity::FidelityRow>,
    /// The MEKF's ν criterion per protocol.
    ekf_criterion: Vec<fidelity::EkfCriterion>,
    /// A study of recorded flights: how many, and the ones that are not runs.
    recorded: Option<&'a crate::RecordedFrom>,
    scenario: &'a str,
    seed: u64,
    wall_time_s: String,
    mission_time_s: String,
    overrides: String,
    transfer_s: String,
    windows: String,
    trim: Option<TrimSection>,
    protocols: Vec<ProtocolSection<'a>>,
    calibration: Option<Calibration>,
    mrac: Option<MracEffect>,
    ekf: Option<EkfEffect>,
    failed: Option<Failed>,
    stiffness: Option<Stiffness>,
}

/// Renders the report; `trims` are the hover trims the seeds' vehicles flew with, by seed.
///
/// # Errors
/// When the template cannot be rendered (a bug in the template: a test renders every branch).
pub fn render(
    experiment: &Experiment,
    results: &Results,
    trims: &[(u64, HoverTrim)],
) -> Result<String, minijinja::Error> {
    if let Some(summary) = &results.robustness {
        return robustness::render(experiment, results, summary, &environment()?);
    }
    let hover = results.protocols.get("hover");
    let (fidelity, ekf_criterion) = fidelity::check(results);
    let paper_hover = results.paper.get("hover");
    // The discussion explains the simulation; a study of recorded flights has only its numbers
    // and the comparisons with the paper's.
    let simulated = experiment.recorded.is_none();
    let report = Report {
        provenance: provenance_text(&results.provenance),
        fidelity,
        ekf_criterion,
        recorded: experiment.recorded.as_ref(),
        scenario: &results.scenario,
        seed: results.seed,
        wall_time_s: format!("{:.2}", results.wall_time_s),
        mission_time_s: format!("{:.0}", experiment.mission_time_s()),
        overrides: experiment
            .param_overrides
            .iter()
            .map(|o| format!("`{o}`"))
            .collect::<Vec<_>>()
            .join(", "),
        transfer_s: format!("{:.1}", experiment.config.phases.transfer.seconds()),
        windows: experiment
            .protocols
            .iter()
            .map(|p| {
                if simulated {
                    format!("{} s of {} ({} runs)", p.mission_s, p.name, p.runs)
                } else {
                    format!("{:.1} s of {} ({} runs)", p.mission_s, p.name, p.runs)
                }
            })
            .collect::<Vec<_>>()
            .join(" and "),
        trim: trim_section(experiment, trims),
        protocols: experiment
            .protocols
            .iter()
            .filter_map(|p| {
                let sim = results.protocols.get(p.name)?;
                let mut section =
                    protocol_section(experiment, p.name, sim, results.paper.get(p.name));
                section.paired = results
                    .paired
                    .get(p.name)
                    .map(paired_rows)
                    .unwrap_or_default();
                Some(section)
            })
            .collect(),
        calibration: hover.and_then(|h| calibration(h, paper_hover?)),
        mrac: hover.and_then(|h| mrac_effect(h, paper_hover?)),
        ekf: hover
            .filter(|_| simulated)
            .and_then(|h| ekf_effect(h, paper_hover?)),
        failed: failed(results, &experiment.config.vehicle).filter(|_| simulated),
        stiffness: hover
            .filter(|_| simulated)
            .and_then(|h| stiffness(h, paper_hover?)),
    };
    environment()?.render_str(TEMPLATE, minijinja::value::Serde(report))
}

/// The templates' environment: strict names, blocks that leave no blank lines.
fn environment() -> Result<minijinja::Environment<'static>, minijinja::Error> {
    let mut env = minijinja::Environment::new();
    // A name the template uses and the context lacks is an error, not an empty string.
    env.set_undefined_behavior(minijinja::UndefinedBehavior::Strict);
    env.set_syntax(
        minijinja::syntax::SyntaxConfig::builder()
            .trim_blocks(true)
            .lstrip_blocks(true)
            .keep_trailing_newline(true)
            .build()?,
    );
    Ok(env)
}

/// The provenance as the report prints it.
fn provenance_text(p: &crate::Provenance) -> ProvenanceText {
    let or_unknown = |s: &str| {
        if s.is_empty() {
            "unknown".to_owned()
        } else {
            s.to_owned()
        }
    };
    ProvenanceText {
        version: or_unknown(&p.software_version),
        commit: or_unknown(&p.git_commit),
        scenario_sha1: or_unknown(&p.scenario_sha1),
        command: p.command_line.join(" "),
        merged_from: p.merged_from.join(", "),
    }
}

/// How the vehicles were trimmed, and what each seed's trim found (`None`: untrimmed).
fn trim_section(experiment: &Experiment, trims: &[(u64, HoverTrim)]) -> Option<TrimSection> {
    let plan = experiment.trim.as_ref()?;
    Some(TrimSection {
        hover_s: format!("{:.1}", plan.hover_s),
        average_s: format!("{:.1}", plan.average_s),
        rows: trims
            .iter()
            .map(|(seed, trim)| TrimRow {
                seed: *seed,
                ratios: trim
                    .gain_ratio(&experiment.config.mixer.lift_gain_n_per_v2)
                    .iter()
                    .map(|r| format!("{r:.3}"))
                    .collect(),
            })
            .collect(),
    })
}

/// One protocol's tables: RMS mean ± ESD, failures, reductions, ν.
fn protocol_section<'a>(
    experiment: &Experiment,
    name: &'a str,
    sim: &'a Table,
    paper: Option<&'a Table>,
) -> ProtocolSection<'a> {
    let ours = if experiment.recorded.is_some() {
        "recorded"
    } else {
        "Beeline"
    };
    let sources = [(ours, Some(sim)), ("paper", paper)];
    // The paper's benchmark+lpf row is the earlier published scheme (Bena 2023): another
    // prototype, another filter.
    let label = |source: &'static str, key: &str| {
        if source == "paper" && key == "benchmark+lpf" {
            "earlier paper"
        } else {
            source
        }
    };
    let mut rms = Vec::new();
    let mut nu = Vec::new();
    for mode in &experiment.modes {
        let key = mode.key();
        for (source, table) in sources {
            if let Some(r) = table.and_then(|t| t.get(key)) {
                rms.push(Row {
                    key: key.to_owned(),
                    source: label(source, key),
                    cells: (0..3).map(|a| cell(r, a)).collect(),
                });
            }
        }
        for (source, table) in sources {
            let Some(r) = table.and_then(|t| t.get(key)) else {
                continue;
            };
            if let Some(angles) = r.nu_deg {
                nu.push(Row {
                    key: key.to_owned(),
                    source: label(source, key),
                    cells: (0..3)
                        .map(|a| match r.nu_esd_deg {
                            Some(esd) => format!("{:.2} ± {:.2}", angles[a], esd[a]),
                            None => format!("{:.2}", angles[a]),
                        })
                        .collect(),
                });
            }
        }
    }
    let failures = experiment
        .modes
        .iter()
        .filter_map(|mode| Some((mode.key(), sim.get(mode.key())?)))
        .flat_map(|(key, r)| {
            r.failures.iter().map(move |f| Failure {
                key,
                seed: f.seed,
                reason: &f.reason,
            })
        })
        .collect();
    let mut rows = Vec::new();
    for (mrac, bench) in REDUCTIONS {
        for (source, table) in sources {
            if let Some((m, b)) = table.and_then(|t| t.get(mrac).zip(t.get(bench))) {
                rows.push(Row {
                    key: format!("{mrac} vs {bench}"),
                    source,
                    cells: reductions(b.rms_cm.mean, m.rms_cm.mean)
                        .iter()
                        .map(|r| format!("{r:+.1}"))
                        .collect(),
                });
            }
        }
    }
    let failure_rates = failure_rates(experiment, sim, ours);
    let keys: Vec<&str> = experiment
        .modes
        .iter()
        .map(controller::flight::Mode::key)
        .collect();
    let (per_run_position, per_run_attitude) = per_run::rows(sim, &keys);
    ProtocolSection {
        name,
        per_run_position,
        per_run_attitude,
        rms,
        failures,
        reductions: rows,
        nu,
        paired: Vec::new(),
        failure_rates,
    }
}

/// Each configuration's failure rate with its Wilson interval.
fn failure_rates(experiment: &Experiment, sim: &Table, ours: &'static str) -> Vec<Row> {
    experiment
        .modes
        .iter()
        .filter_map(|mode| {
            let f = sim.get(mode.key())?.failure_rate?;
            Some(Row {
                key: mode.key().to_owned(),
                source: ours,
                cells: vec![
                    format!("{} of {}", f.failed, f.flown),
                    format!(
                        "{:.1} % [{:.1}, {:.1}]",
                        100.0 * f.rate,
                        100.0 * f.ci95_low,
                        100.0 * f.ci95_high
                    ),
                ],
            })
        })
        .collect()
}

/// The paired comparisons' rows: mean reduction % [95 % interval], p.
fn paired_rows(comparisons: &BTreeMap<String, crate::paired::PairedComparison>) -> Vec<PairedRow> {
    comparisons
        .iter()
        .filter_map(|(key, c)| {
            let (metric, r) = match (&c.rms_reduction_pct, &c.nu_reduction_pct) {
                (Some(r), _) => ("RMS", r),
                (None, Some(r)) => ("ν", r),
                (None, None) => return None,
            };
            Some(PairedRow {
                key: key.replace('/', " vs "),
                metric,
                n: c.n,
                cells: (0..3)
                    .map(|a| {
                        format!(
                            "{:+.1} [{:+.1}, {:+.1}], p {}",
                            r.mean[a],
                            r.ci95_low[a],
                            r.ci95_high[a],
                            p_text(c.reduction_p_value[a])
                        )
                    })
                    .collect(),
            })
        })
        .collect()
}

/// A p-value as a reader wants it: two significant digits, or "< 0.001".
fn p_text(p: f64) -> String {
    if p < 1e-3 {
        "< 0.001".to_owned()
    } else if p < 0.01 {
        format!("{p:.3}")
    } else {
        format!("{p:.2}")
    }
}

/// The same-prototype benchmark's hover RMS against the paper's.
fn calibration(hover: &Table, paper: &Table) -> Option<Calibration> {
    let (b, pb) = (hover.get("benchmark+ekf")?, paper.get("benchmark+ekf")?);
    let ratios = [0, 1, 2].map(|a| b.rms_cm.mean[a] / pb.rms_cm.mean[a]);
    Some(Calibration {
        ratios: (0..3)
            .map(|a| format!("{} {:.2}×", AXES[a], ratios[a]))
            .collect::<Vec<_>>()
            .join(", "),
        outside: (0..3)
            .filter(|&a| !CALIBRATION_RATIO.contains(&ratios[a]))
            .map(|a| AXES[a])
            .collect::<Vec<_>>()
            .join(", "),
    })
}

/// The MRAC's change of the hover RMS against the benchmark with the same EKF rates.
fn mrac_effect(hover: &Table, paper: &Table) -> Option<MracEffect> {
    let [m, b] = ["mrac+ekf", "benchmark+ekf"].map(|k| hover.get(k));
    let beeline = reductions(b?.rms_cm.mean, m?.rms_cm.mean);
    let [pm, pb] = ["mrac+ekf", "benchmark+ekf"].map(|k| paper.get(k));
    let published = reductions(pb?.rms_cm.mean, pm?.rms_cm.mean);
    let joined = |sign: &str| {
        published
            .iter()
            .map(|r| format!("{sign}{r:.0}"))
            .collect::<Vec<_>>()
            .join("/")
    };
    Some(MracEffect {
        beeline: (0..3)
            .map(|a| format!("{} {:+.0} %", AXES[a], beeline[a]))
            .collect::<Vec<_>>()
            .join(", "),
        paper_errors: joined("−"),
        paper: joined("+"),
    })
}

/// The MEKF's lowering of ν against D(s) rates; the paper's is across papers (its MRAC+EKF
/// against the earlier scheme).
fn ekf_effect(hover: &Table, paper: &Table) -> Option<EkfEffect> {
    let ne = hover.get("benchmark+ekf")?.nu_deg?;
    let nl = hover.get("benchmark+lpf")?.nu_deg?;
    let published = reductions(
        paper.get("benchmark+lpf")?.nu_deg?,
        paper.get("mrac+ekf")?.nu_deg?,
    );
    Some(EkfEffect {
        beeline: reductions(nl, ne)
            .iter()
            .map(|r| format!("{r:.0} %"))
            .collect::<Vec<_>>()
            .join(", "),
        paper: published
            .iter()
            .map(|r| format!("{r:.0}"))
            .collect::<Vec<_>>()
            .join("/"),
    })
}

/// Attitude spread per centimetre of position error (pitch ν over n1 RMS, roll ν over n2 RMS)
/// of the MRAC+EKF hover: a ratio set by the loop, not by the size of the disturbances.
fn spread_per_cm(r: &ConfigResult) -> Option<[f64; 2]> {
    let nu = r.nu_deg?;
    let rms = r.rms_cm.mean;
    let ratio = [nu[1] / rms[0], nu[0] / rms[1]];
    ratio.iter().all(|x| x.is_finite()).then_some(ratio)
}

/// Why the simulated and published errors differ in size.
fn stiffness(hover: &Table, paper: &Table) -> Option<Stiffness> {
    let published = paper.get("mrac+ekf")?;
    let sim = spread_per_cm(hover.get("mrac+ekf")?)?;
    let spread = spread_per_cm(published)?;
    let nu = published.nu_deg?;
    Some(Stiffness {
        sim_pitch: format!("{:.1}", sim[0]),
        sim_roll: format!("{:.1}", sim[1]),
        paper_pitch: format!("{:.2}", spread[0]),
        paper_roll: format!("{:.2}", spread[1]),
        times_pitch: format!("{:.0}", sim[0] / spread[0]),
        times_roll: format!("{:.0}", sim[1] / spread[1]),
        scaled_nu: format!("{:.0}", sim[0] * published.rms_cm.mean[0]),
        paper_nu: format!("{:.1}–{:.1}", nu[0].min(nu[1]), nu[0].max(nu[1])),
        paper_omega: {
            let omega = spread.map(per_run::omega_eff);
            format!(
                "{:.1}–{:.1}",
                omega[0].min(omega[1]),
                omega[0].max(omega[1])
            )
        },
    })
}

/// Flights that ended in a failsafe (`None` when none did).
fn failed(results: &Results, vehicle: &VehicleParams) -> Option<Failed> {
    let count: usize = results
        .protocols
        .values()
        .flat_map(BTreeMap::values)
        .map(|c| c.failures.len())
        .sum();
    (count > 0).then(|| Failed {
        count,
        hover_v: format!("{:.0}", sim::plant::nominal_hover_voltage_v(vehicle)),
        max_v: format!("{:.0}", vehicle.voltage_max_v),
        lag_ms: format!("{:.0}", vehicle.actuator_time_constant_s * 1e3),
    })
}
