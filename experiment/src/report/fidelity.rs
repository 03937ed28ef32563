//! The fidelity check of the study against the paper's own uncertainty: the extended study's
//! mean per-seed reduction of the RMS error by the MRAC should lie inside the paper's 95 %
//! interval (from its means ± ESD over 5 hovers and 3 circles) on every axis and protocol, and
//! the MEKF should lower ν against D(s) on roll and pitch by more than on yaw.

use serde::Serialize;

use crate::results::Results;

const AXES: [&str; 3] = ["n1", "n2", "n3"];

/// One axis of one protocol.
#[derive(Serialize)]
pub(super) struct FidelityRow {
    protocol: String,
    axis: &'static str,
    beeline: String,
    paper: String,
    inside: &'static str,
}

/// The MEKF's ν criterion in one protocol.
#[derive(Serialize)]
pub(super) struct EkfCriterion {
    protocol: String,
    reductions: String,
    met: &'static str,
}

/// The fidelity rows (empty without paired comparisons) and the ν criterion per protocol.
pub(super) fn check(results: &Results) -> (Vec<FidelityRow>, Vec<EkfCriterion>) {
    let mut rows = Vec::new();
    let mut ekf = Vec::new();
    for (protocol, comparisons) in &results.paired {
        if let (Some(ours), Some(paper)) = (
            comparisons
                .get("mrac+ekf/benchmark+ekf")
                .and_then(|c| c.rms_reduction_pct.as_ref()),
            results.paper_intervals.get(protocol),
        ) {
            let p = &paper.rms_reduction_pct;
            for (a, axis) in AXES.iter().enumerate() {
                let inside = (p.ci95_low[a]..=p.ci95_high[a]).contains(&ours.mean[a]);
                rows.push(FidelityRow {
                    protocol: protocol.clone(),
                    axis,
                    beeline: format!(
                        "{:+.1} [{:+.1}, {:+.1}]",
                        ours.mean[a], ours.ci95_low[a], ours.ci95_high[a]
                    ),
                    paper: format!(
                        "{:+.1} [{:+.1}, {:+.1}]",
                        p.mean[a], p.ci95_low[a], p.ci95_high[a]
                    ),
                    inside: if inside { "yes" } else { "no" },
                });
            }
        }
        if let Some(nu) = comparisons
            .get("benchmark+ekf/benchmark+lpf")
            .and_then(|c| c.nu_reduction_pct.as_ref())
        {
            let [roll, pitch, yaw] = nu.mean;
            ekf.push(EkfCriterion {
                protocol: protocol.clone(),
                reductions: format!("{roll:+.1} / {pitch:+.1} / {yaw:+.1}"),
                met: if roll > yaw && pitch > yaw {
                    "yes"
                } else {
                    "no"
                },
            });
        }
    }
    (rows, ekf)
}
