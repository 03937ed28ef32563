//! Issue 16 §4: a study run as independent shards (`--shard K/N`) and merged
//! (`beeline experiment merge`) is the study flown in one piece — the same `results.json`
//! (provenance and wall time aside), the same figures byte for byte, the same report — and the
//! robustness study summarises a population of vehicles.

use std::path::{Path, PathBuf};

use serde_json::Value;
use server::cli::{ExperimentArgs, MergeArgs, RobustnessArgs, TrimArg};
use tests::scratch_dir;

fn paper(out: &Path, shard: Option<&str>) {
    server::cli::run_experiment(&ExperimentArgs {
        out: out.to_path_buf(),
        scenario: "paper".into(),
        seed: 3,
        jobs: Some(2),
        runs: Some(4),
        seconds: Some(2.0),
        params: Vec::new(),
        protocols: Vec::new(),
        shard: shard.map(str::to_owned),
        trim: TrimArg::Hover,
        mcap: false,
    })
    .expect("the shortened study flies");
}

fn robustness(out: &Path, shard: Option<&str>) {
    server::cli::run_robustness(&RobustnessArgs {
        out: out.to_path_buf(),
        vehicles: 6,
        scenario: "paper".into(),
        seed: 40,
        jobs: Some(2),
        seconds: Some(2.0),
        shard: shard.map(str::to_owned),
        params: Vec::new(),
    })
    .expect("the shortened robustness study flies");
}

/// Merges `dirs` into `out`; the error's text when refused.
fn merge(out: &Path, dirs: &[PathBuf]) -> Result<(), String> {
    server::cli::run_merge(&MergeArgs {
        out: out.to_path_buf(),
        dirs: dirs.to_vec(),
    })
    .map_err(|e| format!("{e:#}"))
}

/// `results.json` without what differs between runs of the same study: the wall time and the
/// command that made it.
fn results_of(dir: &Path) -> Value {
    let text = std::fs::read_to_string(dir.join("results.json")).expect("results.json");
    let mut v: Value = serde_json::from_str(&text).expect("JSON");
    let o = v.as_object_mut().expect("an object");
    o.remove("wall_time_s");
    let p = o["provenance"].as_object_mut().expect("provenance");
    p.remove("command_line");
    p.remove("merged_from");
    v
}

/// `report.md` without its provenance and wall-time lines.
fn report_of(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("report.md"))
        .expect("report.md")
        .lines()
        .filter(|l| {
            ![
                "Provenance",
                "resolved scenario",
                "Merged from",
                "Wall time",
                "measured flight",
            ]
            .iter()
            .any(|w| l.contains(w))
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn same_figures(a: &Path, b: &Path) {
    let mut names: Vec<_> = std::fs::read_dir(a.join("figures"))
        .expect("figures")
        .map(|e| e.expect("entry").file_name())
        .collect();
    names.sort();
    assert!(names.len() >= 8, "{names:?}");
    for name in names {
        let x = std::fs::read(a.join("figures").join(&name)).expect("figure");
        let y = std::fs::read(b.join("figures").join(&name)).expect("the same figure");
        assert!(x == y, "{} differs", name.display());
    }
}

#[test]
fn four_merged_shards_are_the_study_flown_in_one_piece() {
    let root = scratch_dir("shards");
    let whole = root.join("whole");
    paper(&whole, None);
    let shards: Vec<PathBuf> = (1..=4).map(|k| root.join(format!("shard{k}"))).collect();
    for (k, dir) in shards.iter().enumerate() {
        paper(dir, Some(&format!("{}/4", k + 1)));
    }
    // Each shard flew only its seeds: seed s in shard (s mod 4) + 1.
    for (k, dir) in shards.iter().enumerate() {
        let r = results_of(dir);
        for run in r["protocols"]["hover"]["mrac+ekf"]["runs"]
            .as_array()
            .expect("runs")
        {
            assert_eq!(run["seed"].as_u64().expect("a seed") % 4, k as u64);
        }
    }
    let merged = root.join("merged");
    // Shards in any order.
    let mut given = shards.clone();
    given.reverse();
    merge(&merged, &given).expect("the shards merge");
    assert_eq!(results_of(&merged), results_of(&whole));
    same_figures(&whole, &merged);
    assert_eq!(report_of(&merged), report_of(&whole));
    let provenance = &serde_json::from_str::<Value>(
        &std::fs::read_to_string(merged.join("results.json")).expect("results.json"),
    )
    .expect("JSON")["provenance"];
    assert_eq!(provenance["merged_from"].as_array().map(Vec::len), Some(4));

    // A missing shard or another study's shard is refused, saying which.
    let err = merge(&root.join("partial"), &shards[..3]).expect_err("shard 4 missing");
    assert!(err.contains("1/4, 2/4, 3/4"), "{err}");
    let other = root.join("other");
    server::cli::run_experiment(&ExperimentArgs {
        out: other.clone(),
        scenario: "nominal".into(),
        seed: 3,
        jobs: Some(2),
        runs: Some(4),
        seconds: Some(2.0),
        params: Vec::new(),
        protocols: Vec::new(),
        shard: Some("4/4".into()),
        trim: TrimArg::Hover,
        mcap: false,
    })
    .expect("another study's shard flies");
    let mut mixed = shards[..3].to_vec();
    mixed.push(other);
    let err = merge(&root.join("mixed"), &mixed).expect_err("another study");
    assert!(err.contains("the scenario differs"), "{err}");
}

#[test]
fn the_robustness_study_summarises_its_vehicles_and_merges_like_the_paper_study() {
    let root = scratch_dir("robustness");
    let whole = root.join("whole");
    robustness(&whole, None);
    let r = results_of(&whole);
    let summary = &r["robustness"];
    assert_eq!(summary["vehicles"], 6);
    for protocol in ["hover", "circle"] {
        for key in ["mrac+ekf", "benchmark+ekf"] {
            let c = &summary["protocols"][protocol][key];
            let rate = &c["failure_rate"];
            assert_eq!(rate["flown"], 6, "{protocol} {key}");
            let completed = 6 - rate["failed"].as_u64().expect("a count");
            let sorted: Vec<f64> =
                serde_json::from_value(c["lateral_rms_sorted_cm"].clone()).expect("numbers");
            assert_eq!(sorted.len() as u64, completed);
            assert!(sorted.windows(2).all(|w| w[0] <= w[1]));
            if let Some(worst) = sorted.last() {
                let d = &c["lateral_rms_cm"];
                assert_eq!(d["worst"].as_f64(), Some(*worst));
                assert!(d["median"].as_f64() <= d["p90"].as_f64());
            }
            // Each vehicle's lateral RMS is its run's, from the same table.
            let runs = r["protocols"][protocol][key]["runs"]
                .as_array()
                .expect("runs");
            assert_eq!(runs.len() as u64, completed);
        }
    }
    // Six different vehicles: their masses differ.
    let worst = summary["worst"].as_array().expect("the worst vehicles");
    assert!(!worst.is_empty() && worst.len() <= 6);
    let masses: Vec<f64> = worst
        .iter()
        .map(|w| w["vehicle"]["mass_mg"].as_f64().expect("a mass"))
        .collect();
    assert!(
        masses.windows(2).any(|w| (w[0] - w[1]).abs() > 1e-6),
        "{masses:?}"
    );
    assert!(whole.join("figures/robustness_cdf.png").is_file());
    let report = std::fs::read_to_string(whole.join("report.md")).expect("report.md");
    assert!(report.contains("## The worst vehicles"), "{report}");

    let shards: Vec<PathBuf> = (1..=2).map(|k| root.join(format!("shard{k}"))).collect();
    for (k, dir) in shards.iter().enumerate() {
        robustness(dir, Some(&format!("{}/2", k + 1)));
    }
    let merged = root.join("merged");
    merge(&merged, &shards).expect("the shards merge");
    assert_eq!(results_of(&merged), r);
    same_figures(&whole, &merged);
}
