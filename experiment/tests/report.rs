//! `report.md` from hand-made results: every section of the template renders, the paper's side
//! of each comparison is computed from `assets/paper_results.toml`, and the optional sections
//! appear exactly when their facts do.

use std::collections::BTreeMap;

use experiment::Experiment;
use experiment::report::render;
use experiment::results::{
    ConfigResult, FailureEntry, MeanEsd, ProtocolTable, Results, paper_numbers,
};
use sim::scenario::Scenario;

fn config(rms: [f64; 3], nu: [f64; 3], failures: Vec<FailureEntry>) -> ConfigResult {
    ConfigResult {
        runs: Vec::new(),
        rms_cm: MeanEsd {
            mean: rms,
            esd: Some([0.1, 0.1, 0.01]),
        },
        nu_deg: Some(nu),
        nu_esd_deg: None,
        failure_rate: None,
        failures,
    }
}

/// A hover table with the four configurations; `benchmark+lpf` lost one flight.
fn results() -> Results {
    let mut hover = BTreeMap::new();
    hover.insert(
        "mrac+ekf".to_owned(),
        config([1.0, 0.5, 0.05], [2.0, 3.0, 1.0], Vec::new()),
    );
    hover.insert(
        "benchmark+ekf".to_owned(),
        config([2.0, 1.0, 0.1], [2.5, 3.5, 1.5], Vec::new()),
    );
    hover.insert(
        "benchmark+lpf".to_owned(),
        config(
            [2.5, 1.5, 0.2],
            [5.0, 7.0, 3.0],
            vec![FailureEntry {
                seed: 4,
                reason: "flight ended in Failsafe(Tilt)".to_owned(),
            }],
        ),
    );
    hover.insert(
        "mrac+lpf".to_owned(),
        config([1.5, 1.0, 0.1], [4.0, 6.0, 2.0], Vec::new()),
    );
    let mut protocols = ProtocolTable::new();
    protocols.insert("hover".to_owned(), hover);
    Results {
        scenario: "paper".to_owned(),
        seed: 9,
        protocols,
        paper: paper_numbers(),
        paired: BTreeMap::new(),
        paper_intervals: experiment::results::paper_intervals(),
        robustness: None,
        provenance: experiment::Provenance {
            software_version: "0.1.0".to_owned(),
            git_commit: "0123456789abcdef0123456789abcdef01234567".to_owned(),
            scenario_sha1: "89abcdef0123456789abcdef0123456789abcdef".to_owned(),
            command_line: vec!["beeline".to_owned(), "experiment".to_owned()],
            merged_from: Vec::new(),
        },
        wall_time_s: 1.5,
    }
}

fn study() -> Experiment {
    let mut study = Experiment::paper("paper", Scenario::paper(), 9);
    study.protocols.truncate(1);
    study
}

#[test]
fn the_report_computes_the_papers_comparisons_from_its_published_numbers() {
    let report = render(&study(), &results(), &[]).expect("the template renders");
    // RMS: the paper's MRAC+EKF hover row, as published (SPEC §6.3).
    assert!(
        report.contains("| mrac+ekf | paper | 2.32 ± 0.60 | 0.87 ± 0.39 | 0.13 ± 0.03 |"),
        "{report}"
    );
    // Beeline's row, with its own numbers.
    assert!(
        report.contains("| mrac+ekf | Beeline | 1.00 ± 0.10 | 0.50 ± 0.10 | 0.05 ± 0.01 |"),
        "{report}"
    );
    // Reductions (benchmark − MRAC) / benchmark: Beeline 50/50/50 %, the paper 15.3/43.5/35.0 %.
    assert!(
        report.contains("| mrac+ekf vs benchmark+ekf | Beeline | +50.0 | +50.0 | +50.0 |"),
        "{report}"
    );
    assert!(
        report.contains("| mrac+ekf vs benchmark+ekf | paper | +15.3 | +43.5 | +35.0 |"),
        "{report}"
    );
    assert!(report.contains("−15/−44/−35 % errors"), "{report}");
    // ν of D(s) rates (5.77/3.82/8.77) against the MEKF's (1.46/1.69/6.80): 75/56/22 %.
    assert!(report.contains("the paper: 75/56/22 %"), "{report}");
    // Spread per cm: paper pitch 1.69/2.32 = 0.73, roll 1.46/0.87 = 1.68; Beeline 3.0/1.0, 2.0/0.5.
    assert!(
        report.contains("0.73°/cm") && report.contains("1.68°/cm"),
        "{report}"
    );
    assert!(
        report.contains("3.0°/cm") && report.contains("4.0°/cm"),
        "{report}"
    );
    // ω_eff = √(g ν/RMS): 0.73 °/cm = 1.27 rad/m → 3.5 rad/s; 1.68 °/cm → 5.4 rad/s.
    assert!(report.contains("≈ 3.5–5.4 rad/s"), "{report}");
    assert!(!report.contains("at any disturbance level"), "{report}");
    // Scaled to the paper's n1 error, 3.0 °/cm × 2.32 cm ≈ 7°, against its 1.5–1.7°.
    assert!(
        report.contains("≈ 7°") && report.contains("1.5–1.7°"),
        "{report}"
    );
    // Calibration: benchmark+ekf 2.0/1.0/0.1 of 2.74/1.54/0.20 is outside ±30 % on every axis.
    assert!(report.contains("n1 0.73×, n2 0.65×, n3 0.50×"), "{report}");
    assert!(report.contains("is not met on n2, n3"), "{report}");
}

#[test]
fn failures_overrides_and_the_missing_trim_appear_only_when_they_happened() {
    let mut untrimmed = study();
    untrimmed.trim = None;
    untrimmed.param_overrides = vec!["mrac.gamma=2".to_owned(), "ekf.q_rate=1".to_owned()];
    let report = render(&untrimmed, &results(), &[]).expect("the template renders");
    assert!(
        report.contains(
            "* **benchmark+lpf, seed 4 did not complete** (flight ended in Failsafe(Tilt))"
        ),
        "{report}"
    );
    assert!(
        report.contains("1 flight(s) ended in a failsafe"),
        "{report}"
    );
    assert!(
        report.contains("`mrac.gamma=2`, `ekf.q_rate=1`"),
        "{report}"
    );
    assert!(
        report.contains("**Trim.** None (`--trim none`)"),
        "{report}"
    );

    let mut clean = results();
    for c in clean.protocols.values_mut().flat_map(BTreeMap::values_mut) {
        c.failures.clear();
    }
    let report = render(&study(), &clean, &[]).expect("the template renders");
    assert!(!report.contains("did not complete"), "{report}");
    assert!(!report.contains("ended in a failsafe"), "{report}");
    assert!(!report.contains("Parameters changed"), "{report}");
    assert!(report.contains("| seed | FL | BL | BR | FR |"), "{report}");
}

#[test]
fn without_a_hover_the_discussion_is_empty_and_the_report_still_renders() {
    let mut circle_only = results();
    let mut hover = circle_only.protocols.remove("hover").expect("built above");
    for c in hover.values_mut() {
        c.failures.clear();
    }
    circle_only.protocols.insert("circle".to_owned(), hover);
    let mut experiment = Experiment::paper("paper", Scenario::paper(), 9);
    experiment.protocols.remove(0);
    let report = render(&experiment, &circle_only, &[]).expect("the template renders");
    assert!(
        report.contains("## circle — RMS position error"),
        "{report}"
    );
    // Only the library defaults, which are not facts of the hover, are discussed.
    let discussion = report.split("## Discussion").nth(1).expect("a discussion");
    assert!(
        discussion
            .trim()
            .starts_with("* **Library defaults against SPEC.**"),
        "{report}"
    );
    assert_eq!(discussion.matches("\n* **").count(), 1, "{report}");
}

#[test]
fn a_report_of_recorded_flights_says_so_names_what_it_skipped_and_keeps_to_its_numbers() {
    let mut recorded = study();
    recorded.recorded = Some(experiment::RecordedFrom {
        files: 6,
        skipped: vec!["f8.mcap: its trajectory is \"figure_eight\"".to_owned()],
    });
    let report = render(&recorded, &results(), &[]).expect("the template renders");
    assert!(
        report.starts_with("# Beeline: the reference paper's experiments from recorded flights"),
        "{report}"
    );
    assert!(report.contains("6 recordings read"), "{report}");
    assert!(
        report.contains("Not a run of the study: f8.mcap"),
        "{report}"
    );
    assert!(report.contains("*measured* position error"), "{report}");
    assert!(report.contains("| mrac+ekf | recorded |"), "{report}");
    assert!(!report.contains("*true* position error"), "{report}");
    assert!(
        !report.contains("simulated Bee++"),
        "the simulation's discussion: {report}"
    );
    // The simulated study's report is unchanged.
    let simulated = render(&study(), &results(), &[]).expect("renders");
    assert!(
        simulated.contains("on the simulated Bee++")
            && simulated.contains("| mrac+ekf | Beeline |")
    );
}

#[test]
fn paired_comparisons_and_failure_rates_are_tabled_with_their_intervals() {
    use experiment::paired::{AxisIntervals, FailureRate, PairedComparison};
    let mut results = results();
    let hover = results.protocols.get_mut("hover").expect("hover");
    hover.get_mut("benchmark+lpf").expect("a row").failure_rate = FailureRate::new(1, 5);
    let mut comparisons = BTreeMap::new();
    comparisons.insert(
        "mrac+ekf/benchmark+ekf".to_owned(),
        PairedComparison {
            n: 4,
            seeds: vec![9, 10, 11, 12],
            rms_reduction_pct: Some(AxisIntervals {
                mean: [12.34, -5.0, 40.0],
                ci95_low: [2.0, -15.04, 30.0],
                ci95_high: [20.0, 4.0, 50.0],
                bootstrap_ci95: None,
            }),
            rms_difference_cm: None,
            nu_reduction_pct: None,
            nu_difference_deg: None,
            p_value: [0.5, 0.5, 0.5],
            reduction_p_value: [0.0312, 0.5, 0.0002],
        },
    );
    results.paired.insert("hover".to_owned(), comparisons);
    let report = render(&study(), &results, &[]).expect("the template renders");
    assert!(
        report.contains(
            "| mrac+ekf vs benchmark+ekf | RMS | 4 | +12.3 [+2.0, +20.0], p 0.03 | \
             -5.0 [-15.0, +4.0], p 0.50 | +40.0 [+30.0, +50.0], p < 0.001 |"
        ),
        "{report}"
    );
    assert!(
        report.contains("| benchmark+lpf | Beeline | 1 of 5 | 20.0 % [3.6, 62.4] |"),
        "{report}"
    );
    // Without comparisons, no table.
    let plain = render(&study(), &self::results(), &[]).expect("renders");
    assert!(!plain.contains("Paired comparisons"), "{plain}");
}
