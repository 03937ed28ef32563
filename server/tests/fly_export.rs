//! `beeline fly --mcap` and `beeline export`: the recording of a headless flight exports to
//! exactly the CSV that `fly` wrote for it, and `--from`, `--to` and `--rate` cut and decimate
//! by flight time and tick.

use std::process::Command;

fn beeline(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_beeline"))
        .args(args)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "beeline {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn a_flights_recording_exports_to_the_csv_fly_wrote_and_cuts_and_decimates_by_time() {
    let dir = std::env::temp_dir().join(format!("beeline-fly-export-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.to_string_lossy().into_owned();
    beeline(&[
        "fly",
        "--trajectory",
        "hover",
        "--scenario",
        "nominal",
        "--seed",
        "3",
        "--duration",
        "1",
        "--trim",
        "none",
        "--out",
        &out,
        "--mcap",
    ]);
    let mcap = dir.join("flight.mcap");
    let csv = dir.join("export.csv");
    let (m, c) = (mcap.to_string_lossy(), csv.to_string_lossy());
    beeline(&["export", &m, "--csv", &c]);
    let flown = std::fs::read_to_string(dir.join("flight.csv")).expect("fly's CSV");
    let exported = std::fs::read_to_string(&csv).expect("the export");
    assert!(flown.lines().count() > 2000);
    assert_eq!(exported, flown, "the export is fly's CSV, byte for byte");

    // The file is as complete as a station's: the state changes as events, the parameters,
    // the configuration and schema, the summary.
    let bytes = std::fs::read(&mcap).expect("the recording");
    let contents = recorder::read(&bytes).expect("reads");
    let states: Vec<String> = contents
        .events
        .iter()
        .map(|e| serde_json::from_str::<serde_json::Value>(e).expect("JSON"))
        .filter(|e| e["type"] == "state_changed")
        .map(|e| e["to"].as_str().expect("a state").to_owned())
        .collect();
    for state in ["taking_off", "flying"] {
        assert!(states.iter().any(|s| s == state), "{state} in {states:?}");
    }
    let meta = recorder::read::metadata(&bytes);
    assert!(meta["beeline.params"].contains_key("position.kp_xy"));
    assert_eq!(meta["beeline.flight"]["seed"], "3");
    assert_eq!(
        meta["beeline.summary"]["ticks"],
        contents.samples.len().to_string()
    );
    assert_eq!(
        meta["beeline.summary"]["events"],
        contents.events.len().to_string()
    );
    let replay = recorder::ReplayFile::open(&mcap).expect("indexed");
    let configuration: serde_json::Value =
        serde_json::from_slice(replay.attachment("configuration.json").expect("attached"))
            .expect("JSON");
    assert_eq!(configuration["seed"], 3);
    assert_eq!(configuration["trim"], "none");
    assert!(replay.attachment("parameter_schema.json").is_some());

    beeline(&[
        "export", &m, "--csv", &c, "--from", "0.9999", "--to", "2.0001", "--rate", "100",
    ]);
    let part = std::fs::read_to_string(&csv).expect("the export");
    let rows: Vec<&str> = part.lines().skip(1).collect();
    // Ticks 2000 to 4000, every 20th.
    assert_eq!(rows.len(), 101, "{}", rows.len());
    assert!(rows[0].starts_with("2000,"), "{}", rows[0]);
    assert!(rows[100].starts_with("4000,"), "{}", rows[100]);

    let bad = Command::new(env!("CARGO_BIN_EXE_beeline"))
        .args(["export", &m, "--csv", &c, "--rate", "0"])
        .output()
        .expect("runs");
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--rate"));
    let _ = std::fs::remove_dir_all(&dir);
}
