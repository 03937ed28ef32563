//! `results.json`: the experiment's numbers in the shape scripts rely on (issue 3), in cm and
//! degrees, with the paper's numbers beside them in the same shape.

use std::collections::BTreeMap;

use controller::math::Vec3;
use controller::metrics::{mean_and_esd_per_axis, report_cm3_from_m, report_deg3_from_rad};
use serde::{Deserialize, Serialize};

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
            let mut runs: Vec<&crate::RunOutcome> = outcomes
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

/// One configuration's row in `assets/paper_results.toml`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PaperRow {
    rms_cm: [f64; 3],
    esd_cm: Option<[f64; 3]>,
    nu_deg: Option<[f64; 3]>,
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
    let table: BTreeMap<String, BTreeMap<String, PaperRow>> = toml::from_str(PAPER_RESULTS_TOML)
        .expect("assets/paper_results.toml is compiled in and its reading is tested");
    table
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
                        failures: Vec::new(),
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
