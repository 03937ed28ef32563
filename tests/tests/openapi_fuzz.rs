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
    let output = tokio::task::spawn_blocking(move || {
        Command::new(st)
            .arg("--config-file")
            .arg(config)
            .args(["run", &url, "--checks", "all", "--seed", "1"])
            .args(["--max-examples", MAX_EXAMPLES])
            .args(["-H", &format!("Authorization: Bearer {}", tests::TOKEN)])
            .env("NO_COLOR", "1")
            .output()
    })
    .await
    .expect("the fuzzer's thread")
    .expect("schemathesis runs");
    let report = String::from_utf8_lossy(&output.stdout);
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
