//! `results.json`: the experiment's numbers in the shape scripts rely on (issue 3), in cm and
//! degrees, with the paper's numbers beside them in the same shape.

use std::collections::BTreeMap;

use controller::math::Vec3;
use controller::metrics::{mean_and_esd_per_axis, report_cm3_from_m, report_deg3_from_rad};
use serde::{Deserialize, Serialize};

use super::{Experiment, Outcomes};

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
    /// Wall time of the whole experiment, figures included, s.
    pub wall_time_s: f64,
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
            let mut runs: Vec<&super::RunOutcome> = outcomes
                .runs
                .iter()
                .filter(|o| o.protocol == p && o.mode == *mode)
                .collect();
            runs.sort_by_key(|o| o.run);
            let rms_cm: Vec<Vec3> = runs.iter().map(|o| report_cm3_from_m(&o.rms_m)).collect();
            let std_deg: Vec<Vec3> = runs
                .iter()
                .map(|o| report_deg3_from_rad(&o.euler_std_rad))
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
                        failures,
                    },
                );
                continue;
            };
            let nu = std_deg.iter().fold(Vec3::zeros(), |a, b| a + b) / std_deg.len() as f64;
            table.insert(
                mode.key().to_owned(),
                ConfigResult {
                    runs: runs
                        .iter()
                        .zip(rms_cm.iter().zip(&std_deg))
                        .map(|(o, (r, n))| RunEntry {
                            seed: o.seed,
                            rms_cm: arr(r),
                            nu_deg: arr(n),
                        })
                        .collect(),
                    rms_cm: MeanEsd {
                        mean: arr(&stats.mean),
                        esd: stats.esd.as_ref().map(arr),
                    },
                    nu_deg: Some(arr(&nu)),
                    failures,
                },
            );
        }
    }
    Results {
        scenario: experiment.scenario_name.clone(),
        seed: experiment.seed,
        protocols,
        paper: paper_numbers(),
        wall_time_s,
    }
}

fn row(mean: [f64; 3], esd: Option<[f64; 3]>, nu: Option<[f64; 3]>) -> ConfigResult {
    ConfigResult {
        runs: Vec::new(),
        rms_cm: MeanEsd { mean, esd },
        nu_deg: nu,
        failures: Vec::new(),
    }
}

/// The reference paper's numbers (SPEC §6.3) in the same shape. `benchmark+lpf` is the earlier
/// published scheme (Bena 2023): its hover RMS is back-computed from the paper's percentage
/// claims, and its ν is the one the paper quotes for D(s) rates; the paper's MEKF ν is given for
/// `mrac+ekf`. The paper gives no ν for its same-prototype benchmark and no circle row for the
/// earlier scheme; those stay null or absent.
#[must_use]
pub fn paper_numbers() -> ProtocolTable {
    let mut hover = BTreeMap::new();
    hover.insert(
        "mrac+ekf".to_owned(),
        row(
            [2.32, 0.87, 0.13],
            Some([0.60, 0.39, 0.03]),
            Some([1.46, 1.69, 6.80]),
        ),
    );
    hover.insert(
        "benchmark+ekf".to_owned(),
        row([2.74, 1.54, 0.20], Some([0.63, 0.26, 0.02]), None),
    );
    hover.insert(
        "benchmark+lpf".to_owned(),
        row([2.90, 2.29, 1.08], None, Some([5.77, 3.82, 8.77])),
    );
    let mut circle = BTreeMap::new();
    circle.insert(
        "mrac+ekf".to_owned(),
        row([3.36, 1.32, 0.25], Some([0.07, 0.17, 0.04]), None),
    );
    circle.insert(
        "benchmark+ekf".to_owned(),
        row([3.54, 2.09, 0.35], Some([0.26, 0.19, 0.07]), None),
    );
    let mut table = ProtocolTable::new();
    table.insert("hover".to_owned(), hover);
    table.insert("circle".to_owned(), circle);
    table
}
