//! `report.md`: the paper's tables with Beeline's simulated numbers beside the paper's, the
//! reductions in percent, ν per axis, and a discussion generated from the numbers themselves.

use std::fmt::Write as _;

use controller::vehicle::VehicleParams;
use sim::trim::HoverTrim;

use super::Experiment;
use super::results::{ConfigResult, Results};

const AXES: [&str; 3] = ["n1", "n2", "n3"];

fn cell(r: &ConfigResult, axis: usize) -> String {
    match r.rms_cm.esd {
        Some(esd) => format!("{:.2} ± {:.2}", r.rms_cm.mean[axis], esd[axis]),
        None => format!("{:.2}", r.rms_cm.mean[axis]),
    }
}

fn reduction(benchmark: f64, candidate: f64) -> f64 {
    100.0 * (benchmark - candidate) / benchmark
}

/// Renders the report; `trims` are the hover trims the seeds' vehicles flew with, by seed.
#[must_use]
pub fn render(experiment: &Experiment, results: &Results, trims: &[(u64, HoverTrim)]) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Beeline: the reference paper's experiments on the simulated Bee++\n"
    );
    let _ = writeln!(
        md,
        "Scenario `{}`, base seed {}. Each protocol flies run *i* of every configuration with the \
         same seed, so configurations meet the same disturbance realisation (a paired \
         comparison). Wall time of the whole study, figures included: {:.2} s for {:.0} s of \
         measured flight.\n",
        results.scenario,
        results.seed,
        results.wall_time_s,
        experiment.mission_time_s()
    );
    if !experiment.param_overrides.is_empty() {
        let _ = writeln!(
            md,
            "Parameters changed from the registry's defaults, for every run and configuration: \
             `{}`.\n",
            experiment.param_overrides.join("`, `")
        );
    }
    let _ = writeln!(
        md,
        "**Windows.** RMS errors are per axis of the *true* position error, over the protocol \
         itself: from the end of the take-off ramp and of the {:.1}-s transfer blend onto the \
         mission, for {} — take-off and landing excluded. ν is the per-run sample standard \
         deviation of each true Euler angle (intrinsic Z-Y-X) over the same window, averaged \
         over the runs (SPEC §6.2). Units: cm and degrees.\n",
        experiment.config.phases.transfer.seconds(),
        experiment
            .protocols
            .iter()
            .map(|p| format!("{} s of {} ({} runs)", p.mission_s, p.name, p.runs))
            .collect::<Vec<_>>()
            .join(" and "),
    );
    trim_section(&mut md, experiment, trims);
    for protocol in &experiment.protocols {
        if let Some(sim) = results.protocols.get(protocol.name) {
            protocol_section(
                &mut md,
                experiment,
                protocol.name,
                sim,
                results.paper.get(protocol.name),
            );
        }
    }
    discussion(&mut md, results, &experiment.config.vehicle);
    md
}

/// How the vehicles were trimmed, and what each seed's trim found.
fn trim_section(md: &mut String, experiment: &Experiment, trims: &[(u64, HoverTrim)]) {
    let Some(plan) = &experiment.trim else {
        let _ = writeln!(
            md,
            "**Trim.** None (`--trim none`): every vehicle flies with the nominal lift gains, so \
             its wings' gain and offset errors stand as torques the P-D attitude law holds with a \
             standing attitude error.\n"
        );
        return;
    };
    let _ = writeln!(
        md,
        "**Trim.** Before its runs, each seed's vehicle is trimmed as a lab trims a prototype \
         (SPEC §1.3 step 5): a {:.1}-s hover in still air with a slow attitude integral, whose \
         last {:.1} s of mean squared drive amplitudes give the mixer each wing's lift gain. The \
         same trim serves all four configurations of that seed. Calibrated gain / nominal gain \
         per wing:\n",
        plan.hover_s, plan.average_s
    );
    let _ = writeln!(md, "| seed | FL | BL | BR | FR |\n|---|---|---|---|---|");
    for (seed, trim) in trims {
        let cells: Vec<String> = trim
            .gain_ratio(&experiment.config.mixer.lift_gain_n_per_v2)
            .iter()
            .map(|r| format!("{r:.3}"))
            .collect();
        let _ = writeln!(md, "| {seed} | {} |", cells.join(" | "));
    }
    let _ = writeln!(md);
}

/// One protocol's tables: RMS mean ± ESD, failures, reductions, ν.
fn protocol_section(
    md: &mut String,
    experiment: &Experiment,
    name: &str,
    sim: &std::collections::BTreeMap<String, ConfigResult>,
    paper: Option<&std::collections::BTreeMap<String, ConfigResult>>,
) {
    let _ = writeln!(md, "## {name} — RMS position error (cm), mean ± ESD\n");
    let _ = writeln!(
        md,
        "| configuration | source | n1 | n2 | n3 |\n|---|---|---|---|---|"
    );
    for mode in &experiment.modes {
        let key = mode.key();
        if let Some(r) = sim.get(key) {
            let _ = writeln!(
                md,
                "| {key} | Beeline | {} | {} | {} |",
                cell(r, 0),
                cell(r, 1),
                cell(r, 2)
            );
        }
        if let Some(r) = paper.and_then(|p| p.get(key)) {
            let _ = writeln!(
                md,
                "| {key} | paper | {} | {} | {} |",
                cell(r, 0),
                cell(r, 1),
                cell(r, 2)
            );
        }
    }
    let _ = writeln!(md);
    for mode in &experiment.modes {
        for f in sim
            .get(mode.key())
            .map_or(&[][..], |r| r.failures.as_slice())
        {
            let _ = writeln!(
                md,
                "* **{}, seed {} did not complete** ({}); it is left out of the statistics above.",
                mode.key(),
                f.seed,
                f.reason
            );
        }
    }
    let _ = writeln!(md);
    // Reductions MRAC vs benchmark, same estimator.
    let _ = writeln!(
        md,
        "Reduction of the RMS error by the MRAC (same rate estimator), %:\n"
    );
    let _ = writeln!(
        md,
        "| comparison | source | n1 | n2 | n3 |\n|---|---|---|---|---|"
    );
    for (mrac, bench) in [("mrac+ekf", "benchmark+ekf"), ("mrac+lpf", "benchmark+lpf")] {
        if let (Some(m), Some(b)) = (sim.get(mrac), sim.get(bench)) {
            let r: Vec<String> = (0..3)
                .map(|a| format!("{:+.1}", reduction(b.rms_cm.mean[a], m.rms_cm.mean[a])))
                .collect();
            let _ = writeln!(md, "| {mrac} vs {bench} | Beeline | {} |", r.join(" | "));
        }
        if let Some((m, b)) = paper.and_then(|p| p.get(mrac).zip(p.get(bench))) {
            let r: Vec<String> = (0..3)
                .map(|a| format!("{:+.1}", reduction(b.rms_cm.mean[a], m.rms_cm.mean[a])))
                .collect();
            let _ = writeln!(md, "| {mrac} vs {bench} | paper | {} |", r.join(" | "));
        }
    }
    let _ = writeln!(md);
    let _ = writeln!(md, "Vibration ν (deg):\n");
    let _ = writeln!(
        md,
        "| configuration | source | roll | pitch | yaw |\n|---|---|---|---|---|"
    );
    for mode in &experiment.modes {
        let key = mode.key();
        for (source, table) in [("Beeline", Some(sim)), ("paper", paper)] {
            if let Some([roll, pitch, yaw]) = table.and_then(|t| t.get(key)).and_then(|r| r.nu_deg)
            {
                let _ = writeln!(
                    md,
                    "| {key} | {source} | {roll:.2} | {pitch:.2} | {yaw:.2} |"
                );
            }
        }
    }
    let _ = writeln!(md);
}

fn discussion(md: &mut String, results: &Results, vehicle: &VehicleParams) {
    let _ = writeln!(md, "## Discussion\n");
    let Some(hover) = results.protocols.get("hover") else {
        return;
    };
    let paper_hover = results.paper.get("hover");
    if let (Some(b), Some(pb)) = (
        hover.get("benchmark+ekf"),
        paper_hover.and_then(|p| p.get("benchmark+ekf")),
    ) {
        let ratios: Vec<f64> = (0..3)
            .map(|a| b.rms_cm.mean[a] / pb.rms_cm.mean[a])
            .collect();
        let ratio: Vec<String> = (0..3)
            .map(|a| format!("{} {:.2}×", AXES[a], ratios[a]))
            .collect();
        let outside: Vec<&str> = (0..3)
            .filter(|&a| !(0.7..=1.3).contains(&ratios[a]))
            .map(|a| AXES[a])
            .collect();
        let verdict = if outside.is_empty() {
            "That is within the calibration target of ±30 % on every axis.".to_owned()
        } else {
            format!(
                "The calibration target, ±30 % on every axis, is not met on {}: the scenario's \
                 disturbances move the simulated vehicle less than the lab's moved the robot (see \
                 the last point below).",
                outside.join(", ")
            )
        };
        let _ = writeln!(
            md,
            "* **Calibration.** The same-prototype benchmark (benchmark+EKF) hovers with {} of \
             the paper's RMS error. {verdict}",
            ratio.join(", ")
        );
    }
    if let (Some(m), Some(b)) = (hover.get("mrac+ekf"), hover.get("benchmark+ekf")) {
        let r: Vec<String> = (0..3)
            .map(|a| {
                format!(
                    "{} {:+.0} %",
                    AXES[a],
                    reduction(b.rms_cm.mean[a], m.rms_cm.mean[a])
                )
            })
            .collect();
        let _ = writeln!(
            md,
            "* **What the MRAC does.** Against the benchmark with the same EKF rates it changes the \
             hover RMS by {} (positive = better; the paper: −15/−44/−35 % errors, i.e. +15/+44/+35). \
             With the paper's RBF layout the centres span ±5 m and ±5 m/s, twenty times the flight \
             envelope, so φ(x) is nearly constant and the network acts as a slowly adapting bias \
             estimator — extra integral action (SPEC §3.7). It helps most on the axis whose \
             disturbance is steadiest (z: tether weight, lift offsets) and little against zero-mean \
             gusts faster than its adaptation.",
            r.join(", ")
        );
    }
    if let (Some(ne), Some(nl)) = (
        hover.get("benchmark+ekf").and_then(|r| r.nu_deg),
        hover.get("benchmark+lpf").and_then(|r| r.nu_deg),
    ) {
        {
            let r: Vec<String> = (0..3)
                .map(|a| format!("{:.0} %", reduction(nl[a], ne[a])))
                .collect();
            let _ = writeln!(
                md,
                "* **EKF vs D(s) rates.** The MEKF lowers ν against the D(s) benchmark by {} \
                 (roll, pitch, yaw; the paper: 75/56/22 %, across papers and prototypes). The \
                 simulated D(s) path needs a fast attitude filter (λ = 500 rad/s) and a slow \
                 desired-rate filter (λ = 60 rad/s) to fly at all with the 8-ms actuator lag; the \
                 paper's Bena-2023 values are from another prototype and flight campaign.",
                r.join(", ")
            );
        }
    }
    failures_line(md, results, vehicle);
    stiffness_check(md, results);
}

/// Attitude spread per centimetre of position error (pitch ν over n1 RMS, roll ν over n2 RMS)
/// of the MRAC+EKF hover, simulated and published: a ratio set by the loop, not by the size of
/// the disturbances.
fn spread_per_cm(r: &ConfigResult) -> Option<[f64; 2]> {
    let nu = r.nu_deg?;
    let rms = r.rms_cm.mean;
    let ratio = [nu[1] / rms[0], nu[0] / rms[1]];
    ratio.iter().all(|x| x.is_finite()).then_some(ratio)
}

/// The discussion's word on why the simulated and published errors differ in size.
fn stiffness_check(md: &mut String, results: &Results) {
    let sim = results
        .protocols
        .get("hover")
        .and_then(|p| p.get("mrac+ekf"))
        .and_then(spread_per_cm);
    let paper = results
        .paper
        .get("hover")
        .and_then(|p| p.get("mrac+ekf"))
        .and_then(spread_per_cm);
    let (Some(sim), Some(paper)) = (sim, paper) else {
        return;
    };
    let _ = writeln!(
        md,
        "* **Why the published errors are larger: the loop, not the disturbances.** A lateral \
         error is corrected by tilting the thrust, so the attitude spread per centimetre of \
         position error is set by the loop gains, whatever the disturbance's size: with \
         K_p = 0.018 N/m an error of 1 cm asks for K_p·1 cm/(m g) ≈ 11° of tilt. In this \
         simulation the MRAC+EKF hover has {:.1}°/cm (pitch ν over n1 RMS) and {:.1}°/cm (roll \
         over n2); the attitude follows only part of q_d, because the P-D attitude law holds \
         the drag torques of the vehicle's own motion with a standing error (and, with EKF \
         rates, those torques bias the rate estimate: `ekf.drag_torque_input`). The paper's own numbers give {:.2}°/cm and \
         {:.2}°/cm, {:.0}× and {:.0}× less: its robot moved centimetres with the attitude spread \
         of a loop several times softer than the published gains flown by this attitude law. \
         Scaling the disturbances until the RMS errors match would scale ν with them, to ≈ {:.0}° \
         against the paper's 1.5–1.7°. The published errors and ν cannot both be reproduced \
         with K_p = 0.018 N/m at any disturbance level; \
         what was different in the lab (the gains' units or scaling, the attitude loop, the \
         mocap-to-body alignment) is not in the paper.",
        sim[0],
        sim[1],
        paper[0],
        paper[1],
        sim[0] / paper[0],
        sim[1] / paper[1],
        sim[0] * 2.32,
    );
}

/// The discussion's word on flights that ended in a failsafe (nothing when none did).
fn failures_line(md: &mut String, results: &Results, vehicle: &VehicleParams) {
    let failed: usize = results
        .protocols
        .values()
        .flat_map(|p| p.values())
        .map(|c| c.failures.len())
        .sum();
    if failed > 0 {
        let _ = writeln!(
            md,
            "* **Flights that did not complete.** {failed} flight(s) ended in a failsafe. The \
             simulated Bee++ has small margins: it hovers at {:.0} V of its {:.0}-V drive, so with \
             per-wing lift gains 10–20 % low the wings that must rise for a torque saturate, and \
             with the {:.0}-ms envelope lag and the mocap latency on top the attitude loop can stop \
             tracking and diverge in the stronger gusts of a realisation.",
            sim::plant::nominal_hover_voltage_v(vehicle),
            vehicle.voltage_max_v,
            vehicle.actuator_time_constant_s * 1e3,
        );
    }
}
