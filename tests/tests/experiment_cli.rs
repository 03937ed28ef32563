//! End-to-end: `beeline experiment paper` (shortened) and `beeline fly` through the library
//! entry points the binary calls; the files they write, their shape, their consistency with each
//! other and their determinism (issue 3).

use std::path::Path;

use serde_json::Value;
use server::cli::{ControllerArg, EstimatorArg, ExperimentArgs, FlyArgs, TrimArg};
use tests::scratch_dir;

const RUNS: usize = 2;
const SECONDS: f64 = 3.0;

fn experiment(out: &Path) -> Value {
    server::cli::run_experiment(&ExperimentArgs {
        out: out.to_path_buf(),
        scenario: "paper".into(),
        seed: 5,
        jobs: Some(2),
        runs: Some(RUNS),
        seconds: Some(SECONDS),
        params: Vec::new(),
        protocols: Vec::new(),
        shard: None,
        trim: TrimArg::Hover,
        mcap: false,
    })
    .expect("the shortened experiment runs");
    for file in ["results.json", "report.md"] {
        assert!(out.join(file).is_file(), "{file} missing");
    }
    let text = std::fs::read_to_string(out.join("results.json")).expect("results.json readable");
    serde_json::from_str(&text).expect("results.json is JSON")
}

fn triple(v: &Value) -> [f64; 3] {
    let a = v.as_array().expect("an array of three numbers");
    assert_eq!(a.len(), 3);
    [
        a[0].as_f64().expect("well-formed test output"),
        a[1].as_f64().expect("well-formed test output"),
        a[2].as_f64().expect("well-formed test output"),
    ]
}

fn check_config_shape(c: &Value, expect_runs: bool) {
    let runs = c["runs"].as_array().expect("runs");
    if expect_runs {
        assert!(!runs.is_empty());
    }
    for r in runs {
        assert!(r["seed"].is_u64());
        let rms = triple(&r["rms_cm"]);
        triple(&r["nu_deg"]);
        // Issue 16: the RMS splits into the mean and a spread (|mean| ≤ RMS), the window is the
        // protocol's, and the motion capture's metrics stand beside the true ones.
        let mean = triple(&r["mean_error_cm"]);
        assert!((0..3).all(|a| mean[a].abs() <= rms[a] + 1e-9), "{r}");
        triple(&r["mean_attitude_deg"]);
        let (start, end) = triple_or_pair(&r["window_s"]);
        assert!((end - start - SECONDS).abs() < 1e-3, "{r}");
        let mocap = triple(&r["mocap"]["rms_cm"]);
        // The measurement differs from the truth by noise and latency, not by its size.
        assert!((0..2).all(|a| (mocap[a] / rms[a] - 1.0).abs() < 0.5), "{r}");
        triple(&r["mocap"]["nu_deg"]);
    }
    triple(&c["rms_cm"]["mean"]);
    assert!(c["rms_cm"]["esd"].is_null() || c["rms_cm"]["esd"].is_array());
    assert!(c["nu_deg"].is_null() || c["nu_deg"].is_array());
}

/// The paired comparisons (issue 16): over the complete cases, the mean per-seed reduction is
/// the mean of the runs' own reductions, inside its interval.
fn paired_means_are_the_runs_own(results: &Value) {
    let rms = &results["paired"]["hover"]["mrac+ekf/benchmark+ekf"];
    let pairs: Vec<u64> = serde_json::from_value(rms["seeds"].clone()).expect("seeds");
    assert_eq!(rms["n"], pairs.len());
    let run_of = |key: &str, seed: u64| {
        let runs = results["protocols"]["hover"][key]["runs"]
            .as_array()
            .expect("runs")
            .clone();
        runs.into_iter()
            .find(|r| r["seed"] == seed)
            .map(|r| triple(&r["rms_cm"]))
            .expect("a completed run of every paired seed")
    };
    for axis in 0..3 {
        let by_hand: f64 = pairs
            .iter()
            .map(|s| {
                let (m, b) = (
                    run_of("mrac+ekf", *s)[axis],
                    run_of("benchmark+ekf", *s)[axis],
                );
                100.0 * (b - m) / b
            })
            .sum::<f64>()
            / pairs.len() as f64;
        let reported = triple(&rms["rms_reduction_pct"]["mean"])[axis];
        assert!(
            (reported - by_hand).abs() < 1e-9,
            "axis {axis}: {reported} against {by_hand}"
        );
        let low = triple(&rms["rms_reduction_pct"]["ci95_low"])[axis];
        let high = triple(&rms["rms_reduction_pct"]["ci95_high"])[axis];
        let p = triple(&rms["p_value"])[axis];
        assert!(
            low <= reported && reported <= high && (0.0..=1.0).contains(&p),
            "{rms}"
        );
    }
    assert!(
        results["paired"]["hover"]["benchmark+ekf/benchmark+lpf"]["nu_reduction_pct"].is_object()
    );
}

#[test]
fn shortened_paper_experiment_writes_consistent_deterministic_results() {
    let out = scratch_dir("experiment-a");
    let results = experiment(&out);

    // Shape (issue 3): scenario, seed, protocols → configuration → runs/rms_cm/nu_deg, paper,
    // wall_time_s.
    assert_eq!(results["scenario"], "paper");
    assert_eq!(results["seed"], 5);
    // Provenance: the build, the resolved scenario's hash, the command line.
    let provenance = &results["provenance"];
    assert_eq!(provenance["software_version"], env!("CARGO_PKG_VERSION"));
    for key in ["git_commit", "scenario_sha1"] {
        let hex = provenance[key].as_str().expect("a string");
        assert!(
            hex == "unknown" || (hex.len() == 40 && hex.chars().all(|c| c.is_ascii_hexdigit())),
            "{key}: {hex}"
        );
    }
    assert!(
        provenance["command_line"]
            .as_array()
            .is_some_and(|a| !a.is_empty())
    );
    // The paper's own intervals of the MRAC's reduction (5 hovers, 3 circles).
    let hover = &results["paper_intervals"]["hover"];
    assert_eq!(hover["runs"], 5);
    let low = triple(&hover["rms_reduction_pct"]["ci95_low"]);
    assert!((low[0] + 15.0).abs() < 0.1, "{hover}");
    assert!(
        results["wall_time_s"]
            .as_f64()
            .expect("well-formed test output")
            > 0.0
    );
    for protocol in ["hover", "circle"] {
        for key in ["mrac+ekf", "benchmark+lpf", "benchmark+ekf", "mrac+lpf"] {
            let c = &results["protocols"][protocol][key];
            let completed = c["runs"].as_array().map_or(0, Vec::len);
            let failed = c
                .get("failures")
                .and_then(Value::as_array)
                .map_or(0, Vec::len);
            assert_eq!(completed + failed, RUNS, "{protocol} {key}");
            check_config_shape(c, false);
        }
    }
    for (protocol, key) in [
        ("hover", "mrac+ekf"),
        ("hover", "benchmark+ekf"),
        ("circle", "mrac+ekf"),
    ] {
        check_config_shape(&results["paper"][protocol][key], false);
    }
    let paper_benchmark = triple(&results["paper"]["hover"]["benchmark+ekf"]["rms_cm"]["mean"]);
    assert!(
        paper_benchmark
            .iter()
            .zip([2.74, 1.54, 0.20])
            .all(|(a, b)| (a - b).abs() < 1e-12)
    );

    // Paired seeds: run i of every configuration flies the same seed.
    let seeds = |key: &str| -> Vec<u64> {
        results["protocols"]["hover"][key]["runs"]
            .as_array()
            .expect("well-formed test output")
            .iter()
            .map(|r| r["seed"].as_u64().expect("well-formed test output"))
            .collect()
    };
    assert_eq!(seeds("mrac+ekf"), seeds("benchmark+ekf"));

    paired_means_are_the_runs_own(&results);

    // Every seed flown was trimmed once, and the report lists its calibrated gains.
    let report = std::fs::read_to_string(out.join("report.md")).expect("report.md readable");
    assert!(report.contains("**Trim.**"), "{report}");
    for seed in seeds("mrac+ekf").into_iter().chain([1005, 1006]) {
        assert!(
            report.contains(&format!("\n| {seed} | ")),
            "seed {seed} has no trim row"
        );
    }

    // Mean and ESD are the statistics of the runs (N − 1).
    let c = &results["protocols"]["hover"]["mrac+ekf"];
    let xs: Vec<f64> = c["runs"]
        .as_array()
        .expect("well-formed test output")
        .iter()
        .map(|r| triple(&r["rms_cm"])[0])
        .collect();
    let mean = xs.iter().sum::<f64>() / xs.len() as f64;
    let esd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (xs.len() as f64 - 1.0)).sqrt();
    assert!((triple(&c["rms_cm"]["mean"])[0] - mean).abs() < 1e-12);
    assert!((triple(&c["rms_cm"]["esd"])[0] - esd).abs() < 1e-12);

    // The metrics recomputed from `beeline fly`'s per-tick CSV of run 0 agree with results.json.
    fly_csv_agrees_with(&c["runs"][0], &out.join("fly"));

    // The same seed gives the same numbers.
    let again = experiment(&scratch_dir("experiment-b"));
    assert_eq!(results["protocols"], again["protocols"]);
    assert_eq!(results["paired"], again["paired"]);
}

fn triple_or_pair(v: &Value) -> (f64, f64) {
    let a = v.as_array().expect("a pair");
    (
        a[0].as_f64().expect("a number"),
        a[1].as_f64().expect("a number"),
    )
}

#[test]
fn fly_refuses_an_unknown_scenario_and_writes_nothing() {
    let out = scratch_dir("fly-bad");
    let err = server::cli::run_fly(&FlyArgs {
        trajectory: "hover".into(),
        controller: ControllerArg::Benchmark,
        estimator: EstimatorArg::Lpf,
        scenario: "hurricane".into(),
        seed: 1,
        duration: 1.0,
        out: out.join("x"),
        mcap: false,
        params: Vec::new(),
        trim: TrimArg::Hover,
    })
    .unwrap_err();
    assert!(err.to_string().contains("hurricane"), "{err}");
    assert!(!out.join("x").exists());
}

fn fly_hover(out: &Path, params: &[&str]) -> Result<Value, String> {
    fly_hover_trimmed(out, params, TrimArg::Hover)
}

fn fly_hover_trimmed(out: &Path, params: &[&str], trim: TrimArg) -> Result<Value, String> {
    server::cli::run_fly(&FlyArgs {
        trajectory: "hover".into(),
        controller: ControllerArg::Benchmark,
        estimator: EstimatorArg::Ekf,
        scenario: "paper".into(),
        seed: 3,
        duration: 1.0,
        out: out.to_path_buf(),
        params: params.iter().map(|p| (*p).to_owned()).collect(),
        trim,
        mcap: false,
    })
    .map_err(|e| e.to_string())?;
    let text = std::fs::read_to_string(out.join("summary.json")).map_err(|e| e.to_string())?;
    serde_json::from_str(&text).map_err(|e| e.to_string())
}

#[test]
fn a_bad_parameter_override_is_refused_by_name_and_writes_nothing() {
    let out = scratch_dir("fly-bad-param");
    for (bad, named) in [
        ("position.kp_xy=-1", "position.kp_xy"),
        ("position.no_such_gain=1", "position.no_such_gain"),
        ("position.kp_xy", "key=value"),
        (
            "attitude.gyroscopic_compensation=maybe",
            "attitude.gyroscopic_compensation",
        ),
    ] {
        let err = fly_hover(&out.join("x"), &[bad]).unwrap_err();
        assert!(err.contains(named), "{bad}: {err}");
        assert!(!out.join("x").exists(), "{bad} wrote files");
    }
}

#[test]
fn a_parameter_override_changes_the_flight_it_is_given_to() {
    let out = scratch_dir("fly-param");
    let default = fly_hover(&out.join("default"), &[]).expect("default flight");
    let again = fly_hover(&out.join("again"), &["position.kp_xy=0.018"]).expect("same value");
    let softer = fly_hover(&out.join("softer"), &["position.kp_xy=0.009"]).expect("softer");
    assert_eq!(
        default, again,
        "overriding with the default changes nothing"
    );
    assert_ne!(default["rms_cm"], softer["rms_cm"], "{default} vs {softer}");
}

#[test]
fn fly_reports_the_hover_trim_it_flew_with_and_none_flies_untrimmed() {
    let out = scratch_dir("fly-trim");
    let trimmed = fly_hover(&out.join("hover"), &[]).expect("trimmed flight");
    let untrimmed =
        fly_hover_trimmed(&out.join("none"), &[], TrimArg::None).expect("untrimmed flight");
    let gains = trimmed["trim"]["lift_gain_n_per_v2"]
        .as_array()
        .expect("four calibrated gains");
    assert_eq!(gains.len(), 4);
    // Seed 3's wings are not all nominal: some calibrated gain is off by more than 2 %.
    let nominal = 5.6e-9;
    assert!(
        gains
            .iter()
            .any(|g| (g.as_f64().expect("a number") / nominal - 1.0).abs() > 0.02),
        "{gains:?}"
    );
    assert!(untrimmed["trim"].is_null());
    assert_ne!(trimmed["rms_cm"], untrimmed["rms_cm"]);
}

/// Flies run 0 again through `beeline fly` and recomputes its RMS error from the CSV.
fn fly_csv_agrees_with(run0: &Value, fly_out: &Path) {
    server::cli::run_fly(&FlyArgs {
        trajectory: "hover".into(),
        controller: ControllerArg::Mrac,
        estimator: EstimatorArg::Ekf,
        scenario: "paper".into(),
        seed: run0["seed"].as_u64().expect("well-formed test output"),
        duration: SECONDS,
        out: fly_out.to_path_buf(),
        mcap: false,
        params: Vec::new(),
        trim: TrimArg::Hover,
    })
    .expect("fly");
    let summary: Value = serde_json::from_str(
        &std::fs::read_to_string(fly_out.join("summary.json")).expect("well-formed test output"),
    )
    .expect("well-formed test output");
    let window = triple_or_pair(&summary["window_s"]);
    let csv = std::fs::read_to_string(fly_out.join("flight.csv")).expect("well-formed test output");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines
        .next()
        .expect("well-formed test output")
        .split(',')
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .expect("well-formed test output")
    };
    let (t, rx, ry, rz, x, y, z) = (
        col("time_s"),
        col("reference_m_x"),
        col("reference_m_y"),
        col("reference_m_z"),
        col("true_position_m_x"),
        col("true_position_m_y"),
        col("true_position_m_z"),
    );
    let (mut sum, mut n) = ([0.0f64; 3], 0usize);
    for line in lines {
        let v: Vec<f64> = line
            .split(',')
            .map(|s| s.parse().unwrap_or(f64::NAN))
            .collect();
        if v[t] >= window.0 && v[t] < window.1 {
            for (axis, (r, p)) in [(rx, x), (ry, y), (rz, z)].iter().enumerate() {
                sum[axis] += (v[*r] - v[*p]).powi(2);
            }
            n += 1;
        }
    }
    let from_csv: Vec<f64> = sum.iter().map(|s| 100.0 * (s / n as f64).sqrt()).collect();
    let reported = triple(&run0["rms_cm"]);
    // The CSV holds the telemetry record, whose positions are single precision (~1e-8 m at
    // 10 cm); the metrics are computed in double precision from the same flight.
    for axis in 0..3 {
        assert!(
            (from_csv[axis] - reported[axis]).abs() < 1e-4 * reported[axis].max(1e-6),
            "axis {axis}: CSV {} vs results.json {}",
            from_csv[axis],
            reported[axis]
        );
    }
}

#[test]
fn with_mcap_the_experiment_writes_every_flight_as_a_complete_recording() {
    let out = scratch_dir("experiment-mcap");
    server::cli::run_experiment(&ExperimentArgs {
        out: out.to_path_buf(),
        scenario: "paper".into(),
        seed: 5,
        jobs: Some(2),
        runs: Some(1),
        seconds: Some(1.0),
        params: Vec::new(),
        protocols: Vec::new(),
        shard: None,
        trim: TrimArg::None,
        mcap: true,
    })
    .expect("the shortened experiment runs");
    let mut names: Vec<String> = std::fs::read_dir(out.join("recordings"))
        .expect("the recordings folder")
        .map(|e| {
            e.expect("an entry")
                .file_name()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    names.sort();
    // Two protocols, one run each, four configurations.
    assert_eq!(
        names,
        [
            "circle-0-benchmark_ekf.mcap",
            "circle-0-benchmark_lpf.mcap",
            "circle-0-mrac_ekf.mcap",
            "circle-0-mrac_lpf.mcap",
            "hover-0-benchmark_ekf.mcap",
            "hover-0-benchmark_lpf.mcap",
            "hover-0-mrac_ekf.mcap",
            "hover-0-mrac_lpf.mcap",
        ]
    );
    let bytes = std::fs::read(out.join("recordings/hover-0-mrac_ekf.mcap")).expect("reads");
    let c = recorder::read(&bytes).expect("decodes");
    assert!(!c.cut, "finished when the flight ended");
    assert!(
        c.samples.windows(2).all(|w| w[1].tick == w[0].tick + 1),
        "every tick"
    );
    assert_eq!(c.samples[0].tick, 0);
    let meta = recorder::read::metadata(&bytes);
    assert_eq!(meta["beeline.flight"]["protocol"], "hover");
    assert_eq!(meta["beeline.flight"]["mode"], "mrac+ekf");

    // The study again, from its recordings and the motion capture alone.
    let text = std::fs::read_to_string(out.join("results.json")).expect("results.json");
    let flown: Value = serde_json::from_str(&text).expect("JSON");
    let from = out.join("report");
    server::cli::run_report(&server::cli::ReportArgs {
        files: vec![out.join("recordings")],
        out: from.clone(),
    })
    .expect("the report from the recordings");
    let text = std::fs::read_to_string(from.join("results.json")).expect("results.json");
    let recorded: Value = serde_json::from_str(&text).expect("JSON");
    let report = std::fs::read_to_string(from.join("report.md")).expect("report.md");
    assert!(report.contains("from recorded flights"), "{report}");
    assert!(report.contains("8 recordings read"), "{report}");
    assert!(from.join("figures/hover_top.png").is_file(), "the figures");
    for protocol in ["hover", "circle"] {
        for (key, sim) in flown["protocols"][protocol]
            .as_object()
            .expect("configurations")
        {
            let rec = &recorded["protocols"][protocol][key];
            let (sim_run, rec_run) = (&sim["runs"][0], &rec["runs"][0]);
            assert_eq!(rec_run["seed"], sim_run["seed"], "{protocol} {key}");
            // Measured against true position error: the motion capture's noise and latency
            // apart, the same flight.
            let (a, b) = (triple(&sim_run["rms_cm"]), triple(&rec_run["rms_cm"]));
            for axis in 0..3 {
                assert!(
                    (a[axis] - b[axis]).abs() <= 0.2 * a[axis] + 0.02,
                    "{protocol} {key} axis {axis}: true {a:?} cm, measured {b:?} cm"
                );
            }
            // ν: the true spread with the motion capture's white attitude noise added in
            // quadrature (σ_m = 0.3°, SPEC D7).
            let (a, b) = (triple(&sim_run["nu_deg"]), triple(&rec_run["nu_deg"]));
            for axis in 0..3 {
                let noise_deg = 0.45;
                assert!(
                    b[axis] >= 0.8 * a[axis] - 0.02
                        && b[axis].powi(2)
                            <= (1.2 * a[axis] + 0.02).powi(2) + noise_deg * noise_deg,
                    "{protocol} {key} axis {axis}: true ν {a:?}°, measured {b:?}°"
                );
            }
        }
    }
    let _ = std::fs::remove_dir_all(&out);
}
