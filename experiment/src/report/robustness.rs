//! The robustness study's `report.md` (`templates/robustness.md.j2`): per protocol and
//! controller the failure probability and the RMS distribution, then the worst vehicles.

use serde::Serialize;

use crate::Experiment;
use crate::results::Results;
use crate::robustness::{Distribution, Summary};

const TEMPLATE: &str = include_str!("../../templates/robustness.md.j2");

#[derive(Serialize)]
struct ControllerRow {
    protocol: String,
    key: String,
    failed: String,
    rate: String,
    lateral: String,
    vertical: String,
}

#[derive(Serialize)]
struct VehicleRow {
    seed: u64,
    failed: usize,
    lateral: String,
    mass_mg: String,
    inertia: String,
    gains: String,
    tau_ms: String,
    bias: String,
    mocap: String,
    notes: String,
}

#[derive(Serialize)]
struct RobustnessReport {
    provenance: super::ProvenanceText,
    scenario: String,
    seed: u64,
    vehicles: usize,
    wall_time_s: String,
    population: String,
    controllers: Vec<ControllerRow>,
    worst: Vec<VehicleRow>,
}

fn distribution(d: Option<&Distribution>) -> String {
    d.map_or_else(
        || "—".to_owned(),
        |d| format!("{:.2} / {:.2} / {:.2}", d.median, d.p90, d.worst),
    )
}

/// Renders the robustness report with `env` (the paper report's environment).
pub(super) fn render(
    experiment: &Experiment,
    results: &Results,
    summary: &Summary,
    env: &minijinja::Environment<'static>,
) -> Result<String, minijinja::Error> {
    let p = &summary.population;
    let report = RobustnessReport {
        provenance: super::provenance_text(&results.provenance),
        scenario: results.scenario.clone(),
        seed: results.seed,
        vehicles: summary.vehicles,
        wall_time_s: format!("{:.1}", results.wall_time_s),
        population: format!(
            "mocap σ_p {:.2}–{:.2} mm, σ_m {:.1}–{:.1}°, latency {:.0}–{:.0} ms; τ_act ± {:.0} % std",
            p.mocap_position_std_m[0] * 1e3,
            p.mocap_position_std_m[1] * 1e3,
            p.mocap_attitude_std_rad[0].to_degrees(),
            p.mocap_attitude_std_rad[1].to_degrees(),
            p.mocap_latency_s[0] * 1e3,
            p.mocap_latency_s[1] * 1e3,
            p.actuator_time_constant_rel_std * 100.0
        ),
        controllers: summary
            .protocols
            .iter()
            .flat_map(|(protocol, table)| {
                experiment.modes.iter().filter_map(move |m| {
                    let c = table.get(m.key())?;
                    let f = c.failure_rate?;
                    Some(ControllerRow {
                        protocol: protocol.clone(),
                        key: m.key().to_owned(),
                        failed: format!("{} of {}", f.failed, f.flown),
                        rate: format!(
                            "{:.1} % [{:.1}, {:.1}]",
                            100.0 * f.rate,
                            100.0 * f.ci95_low,
                            100.0 * f.ci95_high
                        ),
                        lateral: distribution(c.lateral_rms_cm.as_ref()),
                        vertical: distribution(c.vertical_rms_cm.as_ref()),
                    })
                })
            })
            .collect(),
        worst: summary
            .worst
            .iter()
            .map(|w| {
                let v = &w.vehicle;
                VehicleRow {
                    seed: v.seed,
                    failed: w.failed_flights,
                    lateral: format!("{:.2}", w.worst_lateral_rms_cm),
                    mass_mg: format!("{:.1}", v.mass_mg),
                    inertia: (v.inertia_diag_kg_m2 * 1e9)
                        .iter()
                        .map(|j| format!("{j:.2}"))
                        .collect::<Vec<_>>()
                        .join(" / "),
                    gains: v
                        .lift_gain_rel
                        .iter()
                        .map(|g| format!("{g:.2}"))
                        .collect::<Vec<_>>()
                        .join(" / "),
                    tau_ms: v
                        .actuator_time_constant_ms
                        .iter()
                        .map(|t| format!("{t:.1}"))
                        .collect::<Vec<_>>()
                        .join(" / "),
                    bias: (v.torque_bias_nm * 1e6)
                        .iter()
                        .map(|t| format!("{t:+.2}"))
                        .collect::<Vec<_>>()
                        .join(" / "),
                    mocap: format!(
                        "{:.1} ms, {:.2} mm, {:.2}°",
                        v.mocap_latency_ms, v.mocap_position_std_mm, v.mocap_attitude_std_deg
                    ),
                    notes: w.notes.join("; "),
                }
            })
            .collect(),
    };
    env.render_str(TEMPLATE, minijinja::value::Serde(report))
}
