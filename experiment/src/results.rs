//! `results.json`: the experiment's numbers in the shape scripts rely on (issue 3), in cm and
//! degrees, with the paper's numbers beside them in the same shape.

use std::collections::BTreeMap;

use controller::flight::Mode;
use controller::math::Vec3;
use controller::metrics::{mean_and_esd_per_axis, report_cm3_from_m, report_deg3_from_rad};
use serde::{Deserialize, Serialize};

use crate::paired::{COMPARISONS, FailureRate, PairedComparison, RunsBySeed, compare};
use crate::{Experiment, Outcomes};

/// One run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunEntry {
    /// Seed of the disturbance realisation.
    pub seed: u64,
    /// Per-axis RMS position error, cm.
    pub rms_cm: [f64; 3],
    /// Per-axis standard deviation of roll, pitch, yaw, degrees.
    pub nu_deg: [f64; 3],
    /// Per-axis mean position error, cm (RMS² = mean² + variance).
    pub mean_error_cm: [f64; 3],
    /// Mean roll, pitch, yaw, degrees.
    pub mean_attitude_deg: [f64; 3],
    /// The measured window, flight clock, s.
    pub window_s: [f64; 2],
    /// A simulated run's metrics from its motion-capture measurements (as the paper could
    /// compute them); absent for recorded flights, whose metrics are these.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mocap: Option<MeasuredEntry>,
}

/// A run's metrics from the motion-capture measurements.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasuredEntry {
    /// Per-axis RMS of the measured position error, cm.
    pub rms_cm: [f64; 3],
    /// Per-axis standard deviation of the measured roll, pitch, yaw, degrees.
    pub nu_deg: [f64; 3],
}

impl RunEntry {
    fn of(o: &crate::RunOutcome) -> Self {
        let m = &o.metrics;
        Self {
            seed: o.seed,
            rms_cm: arr(&report_cm3_from_m(&m.rms_m)),
            nu_deg: arr(&report_deg3_from_rad(&m.euler_std_rad)),
            mean_error_cm: arr(&report_cm3_from_m(&m.mean_error_m)),
            mean_attitude_deg: arr(&report_deg3_from_rad(&m.mean_euler_rad)),
            window_s: [o.times.window_start_s, o.times.window_end_s],
            mocap: o.mocap.map(|m| MeasuredEntry {
                rms_cm: arr(&report_cm3_from_m(&m.rms_m)),
                nu_deg: arr(&report_deg3_from_rad(&m.euler_std_rad)),
            }),
        }
    }
}

/// Mean and experimental standard deviation (N − 1) over runs; `esd` is null for one run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeanEsd {
    /// Mean, cm.
    pub mean: [f64; 3],
    /// Experimental standard deviation, cm.
    pub esd: Option<[f64; 3]>,
}

/// One configuration in one protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigResult {
    /// The runs (empty for the paper's rows: it publishes only the statistics).
    pub runs: Vec<RunEntry>,
    /// RMS error statistics, cm.
    pub rms_cm: MeanEsd,
    /// Vibration metric ν (mean over runs of the per-run σ), degrees; null where unknown.
    pub nu_deg: Option<[f64; 3]>,
    /// The experimental standard deviation of the per-run σ over runs, degrees (absent for
    /// one run and for the paper's rows).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nu_esd_deg: Option<[f64; 3]>,
    /// The runs that did not complete, of those flown, with Wilson's 95 % interval (absent
    /// for the paper's rows).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure_rate: Option<FailureRate>,
    /// Runs that did not complete (failsafe or kill), excluded from the statistics; the key
    /// is absent when every run completed.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub failures: Vec<FailureEntry>,
}

/// A run that did not complete.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FailureEntry {
    /// Seed of the disturbance realisation.
    pub seed: u64,
    /// What ended it.
    pub reason: String,
}

/// Protocol name → configuration key → result.
pub type ProtocolTable = BTreeMap<String, BTreeMap<String, ConfigResult>>;

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Results {
    /// Scenario name or file.
    pub scenario: String,
    /// Base seed.
    pub seed: u64,
    /// Beeline's simulated numbers.
    pub protocols: ProtocolTable,
    /// The reference paper's numbers (SPEC §6.3).
    pub paper: ProtocolTable,
    /// Protocol → `a/b` → the paired comparison of configuration `a` against `b` over the
    /// seeds every configuration completed ([`paired`](crate::paired)); absent without pairs.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub paired: BTreeMap<String, BTreeMap<String, PairedComparison>>,
    /// The paper's own 95 % intervals of the MRAC's RMS reduction against the same-prototype
    /// benchmark, from its means ± ESD (delta method, Welch–Satterthwaite), by protocol.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub paper_intervals: BTreeMap<String, PaperInterval>,
    /// The robustness study's summary (absent for the paper's study).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robustness: Option<crate::robustness::Summary>,
    /// Software version, git commit, scenario hash, command line.
    pub provenance: crate::Provenance,
    /// Wall time of the whole experiment, figures included, s.
    pub wall_time_s: f64,
}

/// The paper's interval of the reduction `mrac+ekf/benchmark+ekf` in one protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperInterval {
    /// Runs per configuration in the paper.
    pub runs: usize,
    /// The reduction of the RMS error, %, per axis: mean and 95 % interval.
    pub rms_reduction_pct: crate::paired::AxisIntervals,
}

fn arr(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Aggregates run outcomes into the results table.
#[must_use]
pub fn tabulate(experiment: &Experiment, outcomes: &Outcomes, wall_time_s: f64) -> Results {
    let mut protocols = ProtocolTable::new();
    for (p, protocol) in experiment.protocols.iter().enumerate() {
        let table = protocols.entry(protocol.name.to_owned()).or_default();
        for mode in &experiment.modes {
            let failures: Vec<FailureEntry> = outcomes
                .failures
                .iter()
                .filter(|f| f.protocol == p && f.mode == *mode)
                .map(|f| FailureEntry {
                    seed: f.seed,
                    reason: f.reason.clone(),
                })
                .collect();
            let mut runs: Vec<&crate::RunOutcome> = outcomes
                .runs
                .iter()
                .filter(|o| o.protocol == p && o.mode == *mode)
                .collect();
            runs.sort_by_key(|o| o.run);
            let failure_rate = FailureRate::new(failures.len(), failures.len() + runs.len());
            let rms_cm: Vec<Vec3> = runs
                .iter()
                .map(|o| report_cm3_from_m(&o.metrics.rms_m))
                .collect();
            let std_deg: Vec<Vec3> = runs
                .iter()
                .map(|o| report_deg3_from_rad(&o.metrics.euler_std_rad))
                .collect();
            let Ok(stats) = mean_and_esd_per_axis(&rms_cm) else {
                // Every run failed: report the failures with no statistics.
                table.insert(
                    mode.key().to_owned(),
                    ConfigResult {
                        runs: Vec::new(),
                        rms_cm: MeanEsd {
                            mean: [f64::NAN; 3],
                            esd: None,
                        },
                        nu_deg: None,
                        nu_esd_deg: None,
                        failures,
                        failure_rate,
                    },
                );
                continue;
            };
            let nu = mean_and_esd_per_axis(&std_deg).ok();
            table.insert(
                mode.key().to_owned(),
                ConfigResult {
                    runs: runs.iter().map(|o| RunEntry::of(o)).collect(),
                    rms_cm: MeanEsd {
                        mean: arr(&stats.mean),
                        esd: stats.esd.as_ref().map(arr),
                    },
                    nu_deg: nu.as_ref().map(|n| arr(&n.mean)),
                    nu_esd_deg: nu.and_then(|n| n.esd).as_ref().map(arr),
                    failures,
                    failure_rate,
                },
            );
        }
    }
    let paired = protocols
        .iter()
        .enumerate()
        .map(|(p, (name, table))| {
            let keys: Vec<&str> = experiment.modes.iter().map(Mode::key).collect();
            (
                name.clone(),
                paired_comparisons(table, &keys, experiment.seed, p),
            )
        })
        .filter(|(_, c)| !c.is_empty())
        .collect();
    let mut results = Results {
        scenario: experiment.scenario_name.clone(),
        seed: experiment.seed,
        protocols,
        paper: paper_numbers(),
        paired,
        paper_intervals: paper_intervals(),
        robustness: None,
        provenance: experiment.provenance.clone(),
        wall_time_s,
    };
    results.robustness = experiment
        .population
        .map(|p| crate::robustness::summarize(experiment, &p, &results));
    results
}

/// The paper's intervals of the MRAC's reduction against the same-prototype benchmark, per
/// protocol, from `assets/paper_results.toml`'s means, ESDs and run counts.
#[must_use]
pub fn paper_intervals() -> BTreeMap<String, PaperInterval> {
    let rows = paper_rows();
    rows.iter()
        .filter_map(|(protocol, rows)| {
            let (m, b) = (rows.get("mrac+ekf")?, rows.get("benchmark+ekf")?);
            let (m_esd, b_esd, m_n, b_n) = (m.esd_cm?, b.esd_cm?, m.runs?, b.runs?);
            let intervals: Option<Vec<crate::paired::Interval>> = (0..3)
                .map(|a| {
                    crate::paired::reduction_interval_from_published(
                        crate::paired::Published {
                            mean: m.rms_cm[a],
                            esd: m_esd[a],
                            n: m_n,
                        },
                        crate::paired::Published {
                            mean: b.rms_cm[a],
                            esd: b_esd[a],
                            n: b_n,
                        },
                    )
                })
                .collect();
            let three: [crate::paired::Interval; 3] = intervals?.try_into().ok()?;
            Some((
                protocol.clone(),
                PaperInterval {
                    runs: m_n.min(b_n),
                    rms_reduction_pct: crate::paired::AxisIntervals::of(three),
                },
            ))
        })
        .collect()
}

/// The paired comparisons of one protocol's `table` over its complete cases: the seeds that
/// completed in every configuration of `keys` (a seed that failed anywhere leaves every
/// comparison). The bootstrap's resampling is fixed by the study's `seed` and the protocol's
/// index.
fn paired_comparisons(
    table: &BTreeMap<String, ConfigResult>,
    keys: &[&str],
    seed: u64,
    protocol: usize,
) -> BTreeMap<String, PairedComparison> {
    let runs: BTreeMap<&str, RunsBySeed> = keys
        .iter()
        .filter_map(|&k| {
            let by_seed = table.get(k)?.runs.iter();
            Some((k, by_seed.map(|r| (r.seed, (r.rms_cm, r.nu_deg))).collect()))
        })
        .collect();
    let complete: Vec<u64> = runs.values().next().map_or_else(Vec::new, |first| {
        first
            .keys()
            .filter(|s| runs.values().all(|r| r.contains_key(s)))
            .copied()
            .collect()
    });
    let mut out = BTreeMap::new();
    for (i, (a, b, metric)) in COMPARISONS.into_iter().enumerate() {
        let (Some(ra), Some(rb)) = (runs.get(a), runs.get(b)) else {
            continue;
        };
        let bootstrap_seed = seed
            .wrapping_mul(0x2545_f491_4f6c_dd1d)
            .wrapping_add((protocol * 16 + i * 4) as u64);
        if let Some(c) = compare(ra, rb, &complete, metric, bootstrap_seed) {
            out.insert(format!("{a}/{b}"), c);
        }
    }
    out
}

/// One configuration's row in `assets/paper_results.toml`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PaperRow {
    rms_cm: [f64; 3],
    esd_cm: Option<[f64; 3]>,
    nu_deg: Option<[f64; 3]>,
    /// Runs behind the mean and ESD.
    runs: Option<usize>,
}

/// The rows of `assets/paper_results.toml`, by protocol and configuration.
fn paper_rows() -> BTreeMap<String, BTreeMap<String, PaperRow>> {
    toml::from_str(PAPER_RESULTS_TOML)
        .expect("assets/paper_results.toml is compiled in and its reading is tested")
}

/// `assets/paper_results.toml`, compiled in.
const PAPER_RESULTS_TOML: &str = include_str!("../../assets/paper_results.toml");

/// The reference paper's numbers (SPEC §6.3) in the same shape, from `assets/paper_results.toml`
/// (whose comments say where each row comes from). The paper gives no ν for its same-prototype
/// benchmark and no circle row for the earlier scheme; those stay null or absent.
///
/// # Panics
/// Never for the file shipped: it is compiled in, and a test reads it.
#[must_use]
pub fn paper_numbers() -> ProtocolTable {
    paper_rows()
        .into_iter()
        .map(|(protocol, rows)| {
            let rows = rows
                .into_iter()
                .map(|(key, row)| {
                    let result = ConfigResult {
                        runs: Vec::new(),
                        rms_cm: MeanEsd {
                            mean: row.rms_cm,
                            esd: row.esd_cm,
                        },
                        nu_deg: row.nu_deg,
                        nu_esd_deg: None,
                        failures: Vec::new(),
                        failure_rate: None,
                    };
                    (key, result)
                })
                .collect();
            (protocol, rows)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[expect(
        clippy::float_cmp,
        reason = "the file's decimals must read back as exactly the published numbers"
    )]
    fn paper_numbers_are_spec_6_3_rows() {
        let paper = paper_numbers();
        let keys: Vec<(&str, Vec<&str>)> = paper
            .iter()
            .map(|(p, rows)| (p.as_str(), rows.keys().map(String::as_str).collect()))
            .collect();
        assert_eq!(
            keys,
            [
                ("circle", vec!["benchmark+ekf", "mrac+ekf"]),
                ("hover", vec!["benchmark+ekf", "benchmark+lpf", "mrac+ekf"]),
            ]
        );
        let mrac = &paper["hover"]["mrac+ekf"];
        assert_eq!(mrac.rms_cm.mean, [2.32, 0.87, 0.13]);
        assert_eq!(mrac.rms_cm.esd, Some([0.60, 0.39, 0.03]));
        assert_eq!(mrac.nu_deg, Some([1.46, 1.69, 6.80]));
        assert_eq!(paper["hover"]["benchmark+ekf"].nu_deg, None);
        assert_eq!(paper["hover"]["benchmark+lpf"].rms_cm.esd, None);
        assert_eq!(
            paper["circle"]["benchmark+ekf"].rms_cm.mean,
            [3.54, 2.09, 0.35]
        );
    }

    fn config(runs: &[(u64, [f64; 3], [f64; 3])], failed: &[u64]) -> ConfigResult {
        ConfigResult {
            runs: runs
                .iter()
                .map(|(seed, rms_cm, nu_deg)| RunEntry {
                    seed: *seed,
                    rms_cm: *rms_cm,
                    nu_deg: *nu_deg,
                    mean_error_cm: [0.0; 3],
                    mean_attitude_deg: [0.0; 3],
                    window_s: [0.0, 20.0],
                    mocap: None,
                })
                .collect(),
            rms_cm: MeanEsd {
                mean: [0.0; 3],
                esd: None,
            },
            nu_deg: None,
            nu_esd_deg: None,
            failures: failed
                .iter()
                .map(|s| FailureEntry {
                    seed: *s,
                    reason: "failsafe".to_owned(),
                })
                .collect(),
            failure_rate: None,
        }
    }

    fn near(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
    }

    #[test]
    fn comparisons_pair_only_the_seeds_every_configuration_completed() {
        let one = [1.0, 1.0, 1.0];
        // Seed 3 failed in benchmark+lpf: it leaves both comparisons, though mrac+ekf and
        // benchmark+ekf both flew it (with a difference that would change the means).
        let mut table = BTreeMap::new();
        table.insert(
            "mrac+ekf".to_owned(),
            config(
                &[
                    (1, [1.0, 2.0, 0.1], one),
                    (2, [3.0, 2.0, 0.1], one),
                    (3, [9.0; 3], one),
                ],
                &[],
            ),
        );
        table.insert(
            "benchmark+ekf".to_owned(),
            config(
                &[
                    (1, [2.0, 2.0, 0.2], [1.0, 2.0, 3.0]),
                    (2, [4.0, 4.0, 0.2], [1.0, 2.0, 3.0]),
                    (3, [1.0; 3], one),
                ],
                &[],
            ),
        );
        table.insert(
            "benchmark+lpf".to_owned(),
            config(
                &[(1, one, [2.0, 4.0, 3.0]), (2, one, [4.0, 4.0, 6.0])],
                &[3],
            ),
        );
        let keys = ["mrac+ekf", "benchmark+ekf", "benchmark+lpf"];
        let c = paired_comparisons(&table, &keys, 1, 0);
        let rms = &c["mrac+ekf/benchmark+ekf"];
        assert_eq!((rms.n, rms.seeds.clone()), (2, vec![1, 2]));
        let reduction = rms.rms_reduction_pct.as_ref().expect("RMS");
        // Per seed: n1 50 % and 25 %, n2 0 % and 50 %, n3 50 % and 50 %.
        assert!(near(reduction.mean, [37.5, 25.0, 50.0]), "{reduction:?}");
        // n1's reductions 50 and 25 %: s = 17.68, se = 12.5, t₀.₉₇₅,₁ = 12.706.
        let half = 12.706_204_736 * 12.5;
        assert!(
            (reduction.ci95_low[0] - (37.5 - half)).abs() < 1e-4
                && (reduction.ci95_high[0] - (37.5 + half)).abs() < 1e-4,
            "{reduction:?}"
        );
        assert!(reduction.bootstrap_ci95.is_some());
        let difference = rms.rms_difference_cm.as_ref().expect("RMS");
        assert!(near(difference.mean, [-1.0, -1.0, -0.1]), "{difference:?}");
        assert!(rms.nu_reduction_pct.is_none());
        // n1: differences −1 and −1, no spread: p 0.
        assert!(rms.p_value[0].abs() < 1e-12, "{rms:?}");
        let nu = &c["benchmark+ekf/benchmark+lpf"];
        let reduction = nu.nu_reduction_pct.as_ref().expect("ν");
        // roll 50 % and 75 %, pitch 50 % and 50 %, yaw 0 % and 50 %.
        assert!(near(reduction.mean, [62.5, 50.0, 25.0]), "{reduction:?}");
        assert!(nu.rms_reduction_pct.is_none());
        // One complete case is no comparison.
        let mut short = table.clone();
        short
            .get_mut("benchmark+lpf")
            .expect("a row")
            .runs
            .truncate(1);
        assert!(paired_comparisons(&short, &keys, 1, 0).is_empty());
    }

    #[test]
    fn a_paper_row_with_an_unknown_key_is_refused() {
        let bad = "[hover.\"mrac+ekf\"]\nrms_cm = [1.0, 1.0, 1.0]\nrms = 2.0\n";
        let parsed: Result<BTreeMap<String, BTreeMap<String, PaperRow>>, _> = toml::from_str(bad);
        let error = parsed
            .expect_err("`rms` is not a field of a row")
            .to_string();
        assert!(error.contains("unknown field `rms`"), "{error}");
    }
}
