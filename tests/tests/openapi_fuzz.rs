//! Issue 17 §1: an OpenAPI-driven fuzzer written by others — schemathesis, from PyPI — against
//! a station over a real socket, with the operator token: every check, the stateful phase, a
//! fixed seed and a bounded number of examples. Zero failures is the bar: no server error, no
//! answer the document does not describe, no valid request refused (but the cross-field rules
//! of `tests/schemathesis.toml`), no invalid one accepted.
//!
//! `.ci/run` installs schemathesis in a virtual environment and points `BEELINE_SCHEMATHESIS` at
//! its `schemathesis` executable. Without it this test says that it skips (under `CI` it fails).

use std::path::PathBuf;
use std::process::Command;

/// Examples per operation and phase: about 900 requests in ≈ 15 s here.
const MAX_EXAMPLES: &str = "100";

fn schemathesis() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("BEELINE_SCHEMATHESIS") {
        return Some(PathBuf::from(p));
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "BEELINE_SCHEMATHESIS is not set: under CI schemathesis must fuzz the API"
    );
    eprintln!(
        "\n*** SKIPPED: BEELINE_SCHEMATHESIS is not set (schemathesis 4 from PyPI; .ci/run \
         installs one) ***\n"
    );
    None
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn schemathesis_finds_nothing_the_document_does_not_say() {
    let Some(st) = schemathesis() else {
        return;
    };
    let station = tests::start(&tests::test_config(1.0)).await;
    let url = format!("http://{}/api/openapi.json", station.addr);
    let config = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("schemathesis.toml");
    let run = || {
        let (st, config, url) = (st.clone(), config.clone(), url.clone());
        tokio::task::spawn_blocking(move || {
            Command::new(st)
                .arg("--config-file")
                .arg(config)
                .args(["run", &url, "--checks", "all", "--seed", "1"])
                .args(["--max-examples", MAX_EXAMPLES])
                .args(["-H", &format!("Authorization: Bearer {}", tests::TOKEN)])
                .env("NO_COLOR", "1")
                .output()
        })
    };
    let mut output = run()
        .await
        .expect("the fuzzer's thread")
        .expect("schemathesis runs");
    let mut report = String::from_utf8_lossy(&output.stdout).into_owned();
    // schemathesis' HTTP client is no WebSocket client: when the station's first frame after a
    // 101 arrives in the same read as the 101, the client drops the connection as aborted. That
    // is the client's, not the station's: the run is made once more, and must then pass whole.
    if !output.status.success() && only_upgrade_aborts(&report) {
        eprintln!("{report}\n(the client aborted after a 101; once more)");
        output = run()
            .await
            .expect("the fuzzer's thread")
            .expect("schemathesis runs");
        report = String::from_utf8_lossy(&output.stdout).into_owned();
    }
    eprintln!("{report}\n{}", String::from_utf8_lossy(&output.stderr));
    assert!(
        output.status.success(),
        "schemathesis found failures:\n{report}"
    );
    // It tested every operation (a document it could not read would test none): the 19 of
    // `server_routes.rs`' list.
    assert!(report.contains("Tested: 19"), "{report}");
    station.stop().await;
}

/// Whether the run's only problems are network errors on the WebSocket upgrades, the connection
/// aborted by the client after the station's 101 (no failed check, no other operation).
fn only_upgrade_aborts(report: &str) -> bool {
    let errors: Vec<&str> = report
        .lines()
        .filter(|l| l.starts_with('_') && l.trim_matches('_').trim().len() > 1)
        .map(|l| l.trim_matches('_').trim())
        .collect();
    !report.contains("FAILURES")
        && report.contains("Connection aborted")
        && !errors.is_empty()
        && errors
            .iter()
            .all(|op| *op == "GET /api/ws" || *op == "GET /foxglove")
}

#[test]
fn only_an_abort_after_an_upgrade_earns_a_second_run() {
    let aborted = "=== ERRORS ===\n____ GET /api/ws ____\nNetwork Error\nConnection failed\n    Connection aborted.\n";
    assert!(only_upgrade_aborts(aborted));
    let other =
        "=== ERRORS ===\n____ GET /api/status ____\nNetwork Error\n    Connection aborted.\n";
    assert!(!only_upgrade_aborts(other));
    let failed = "=== FAILURES ===\n____ GET /api/ws ____\n    Connection aborted.\n";
    assert!(!only_upgrade_aborts(failed));
}
