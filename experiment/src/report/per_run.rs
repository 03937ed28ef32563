//! The report's per-seed tables: each run's RMS split into mean² + variance, its mean attitude
//! (the paper's roll bias), ν/RMS and ω_eff = √(g ν/RMS), the metrics the motion capture gives
//! beside the true ones, and the window.

use serde::Serialize;

use crate::results::{ConfigResult, RunEntry};

/// g, m/s², for ω_eff.
const G_M_S2: f64 = 9.81;

/// One run's row of the position table.
#[derive(Serialize)]
pub(super) struct PositionRow {
    seed: u64,
    key: String,
    window: String,
    rms: String,
    mean: String,
    std: String,
    mocap_rms: String,
}

/// One run's row of the attitude table.
#[derive(Serialize)]
pub(super) struct AttitudeRow {
    seed: u64,
    key: String,
    nu: String,
    mean: String,
    mocap_nu: String,
    per_cm: String,
    omega: String,
}

fn three(v: [f64; 3], digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}")).join(" / ")
}

/// √(RMS² − mean²), the standard deviation about the mean (0 where rounding makes it negative).
fn spread(run: &RunEntry) -> [f64; 3] {
    [0, 1, 2].map(|a| {
        (run.rms_cm[a] * run.rms_cm[a] - run.mean_error_cm[a] * run.mean_error_cm[a])
            .max(0.0)
            .sqrt()
    })
}

/// Pitch ν over the n1 RMS and roll ν over the n2 RMS, °/cm (tilting about b2 moves along n1).
fn per_cm(run: &RunEntry) -> [f64; 2] {
    [run.nu_deg[1] / run.rms_cm[0], run.nu_deg[0] / run.rms_cm[1]]
}

/// ω_eff = √(g ν/RMS) for a ratio in °/cm, rad/s.
pub(super) fn omega_eff(per_cm: f64) -> f64 {
    (G_M_S2 * per_cm.to_radians() / 0.01).sqrt()
}

/// The two tables of one protocol, run by run, configuration by configuration (in `keys`
/// order), from `table`.
pub(super) fn rows(
    table: &std::collections::BTreeMap<String, ConfigResult>,
    keys: &[&str],
) -> (Vec<PositionRow>, Vec<AttitudeRow>) {
    let mut runs: Vec<(u64, usize, &str, &RunEntry)> = keys
        .iter()
        .enumerate()
        .filter_map(|(i, k)| Some((i, *k, table.get(*k)?)))
        .flat_map(|(i, k, r)| r.runs.iter().map(move |run| (run.seed, i, k, run)))
        .collect();
    runs.sort_by_key(|(seed, i, _, _)| (*seed, *i));
    let mut position = Vec::new();
    let mut attitude = Vec::new();
    for (seed, _, key, run) in runs {
        let mocap = run.mocap.as_ref();
        let ratio = per_cm(run);
        position.push(PositionRow {
            seed,
            key: key.to_owned(),
            window: format!("{:.1}–{:.1}", run.window_s[0], run.window_s[1]),
            rms: three(run.rms_cm, 2),
            mean: three(run.mean_error_cm, 2),
            std: three(spread(run), 2),
            mocap_rms: mocap.map_or_else(|| "—".to_owned(), |m| three(m.rms_cm, 2)),
        });
        attitude.push(AttitudeRow {
            seed,
            key: key.to_owned(),
            nu: three(run.nu_deg, 2),
            mean: three(run.mean_attitude_deg, 2),
            mocap_nu: mocap.map_or_else(|| "—".to_owned(), |m| three(m.nu_deg, 2)),
            per_cm: format!("{:.2} / {:.2}", ratio[0], ratio[1]),
            omega: format!("{:.1} / {:.1}", omega_eff(ratio[0]), omega_eff(ratio[1])),
        });
    }
    (position, attitude)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn omega_eff_of_the_papers_ratio_is_its_quoted_value() {
        // The paper's hover: 0.73 °/cm (pitch over n1) → 3.5 rad/s; 1.68 °/cm → 5.4 rad/s.
        assert!((omega_eff(0.73) - 3.54).abs() < 0.01);
        assert!((omega_eff(1.68) - 5.37).abs() < 0.01);
    }

    #[test]
    fn a_runs_rms_splits_into_its_mean_and_spread() {
        let run = RunEntry {
            seed: 1,
            rms_cm: [0.5, 1.3, 0.1],
            nu_deg: [1.0, 1.0, 1.0],
            mean_error_cm: [0.3, -1.2, 0.0],
            mean_attitude_deg: [0.0; 3],
            window_s: [3.0, 23.0],
            mocap: None,
        };
        let s = spread(&run);
        // 0.5² = 0.3² + 0.4²; 1.3² = 1.2² + 0.5².
        assert!(
            (s[0] - 0.4).abs() < 1e-12 && (s[1] - 0.5).abs() < 1e-12,
            "{s:?}"
        );
    }
}
