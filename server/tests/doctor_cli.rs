//! `beeline doctor` as a lab runs it: the probe's figures, the OS's settings and a verdict
//! that the exit status agrees with; a bad `--seconds` is refused by name.

use std::process::Command;

#[test]
fn the_doctor_reports_the_probe_and_a_verdict_its_exit_status_agrees_with() {
    let out = Command::new(env!("CARGO_BIN_EXE_beeline"))
        .args([
            "doctor",
            "--seconds",
            "0.3",
            "--json",
            "--no-realtime-priority",
        ])
        .output()
        .expect("runs");
    let report: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("the report is JSON");
    let probe = &report["probe"];
    assert_eq!(probe["wakeups"], 600, "{report}");
    assert_eq!(probe["period_us"], 500.0);
    let histogram: u64 = probe["histogram"]
        .as_array()
        .expect("bins")
        .iter()
        .map(|b| b.as_u64().expect("a count"))
        .sum();
    assert_eq!(histogram, 600);
    for key in ["p50_us", "p99_us", "p999_us", "max_us"] {
        assert!(
            probe[key].as_f64().is_some_and(|v| v >= 0.0),
            "{key}: {report}"
        );
    }
    assert!(report["realtime_priority"].is_null(), "not asked: {report}");
    assert!(report["system"]["cores"].as_u64().expect("cores") >= 1);
    let fit = report["verdict"]["fit"].as_bool().expect("a verdict");
    assert_eq!(
        out.status.success(),
        fit,
        "exit status and verdict: {report}"
    );
    assert!(
        !report["verdict"]["reasons"]
            .as_array()
            .expect("reasons")
            .is_empty()
    );

    let text = Command::new(env!("CARGO_BIN_EXE_beeline"))
        .args(["doctor", "--seconds", "0.1"])
        .output()
        .expect("runs");
    let printed = String::from_utf8_lossy(&text.stdout);
    assert!(
        printed.contains("wake-up lateness") && printed.contains("verdict:"),
        "{printed}"
    );

    let bad = Command::new(env!("CARGO_BIN_EXE_beeline"))
        .args(["doctor", "--seconds", "0"])
        .output()
        .expect("runs");
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--seconds"));
}
