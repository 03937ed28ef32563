//! Beeline's recordings as the official MCAP readers for Python see them (`mcap` and
//! `mcap-ros2-support`, decoding the CDR messages from the `ros2msg` schemas in the file alone):
//! every record, pose, transform, scene and event decodes, with the values written; the finished file
//! is indexed; a file cut by a crash reads front to back up to its last safe point.
//!
//! The readers come from PyPI: `.ci/run` installs them in a virtual environment and points
//! `BEELINE_MCAP_PYTHON` at its interpreter. Without it this test says that it skips (under
//! `CI` it fails).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::Command;

use controller::flight::FlightState;
use controller::trajectory::Trajectory;
use protocol::{Event, EventKind, TelemetrySample};
use recorder::scene::{Scene, SceneWorld};
use recorder::{FlightInfo, MocapReport, Recording, SyncFile};

fn python() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("BEELINE_MCAP_PYTHON") {
        return Some(PathBuf::from(p));
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "BEELINE_MCAP_PYTHON is not set: under CI the official readers must check the files"
    );
    eprintln!(
        "\n*** SKIPPED: BEELINE_MCAP_PYTHON is not set (a Python with `mcap` and \
         `mcap-ros2-support`; .ci/run installs one) ***\n"
    );
    None
}

fn read_with_python(python: &PathBuf, file: &PathBuf, stream: bool) -> serde_json::Value {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/official/read_recording.py");
    let mut c = Command::new(python);
    c.arg(script).arg(file);
    if stream {
        c.arg("--stream");
    }
    let out = c.output().expect("python runs");
    assert!(
        out.status.success(),
        "the official reader failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("the script prints JSON")
}

fn sample(tick: u64) -> TelemetrySample {
    #[expect(clippy::cast_precision_loss, reason = "small ticks")]
    let mut s = TelemetrySample::resting(tick, tick as f64 * 5e-4, FlightState::Flying);
    s.unix_time_ns = 1_700_000_000_000_000_000 + tick * 500_000;
    s.position_m = [0.01, -0.02, 0.1];
    s.voltages_v = [180.0, 181.0, 182.0, 183.0];
    s
}

fn event() -> Event {
    Event {
        seq: 1,
        tick: 0,
        time_s: 0.0,
        unix_ms: 1_700_000_000_000,
        who: "rest 127.0.0.1".to_owned(),
        kind: EventKind::StateChanged {
            from: FlightState::Disarmed,
            to: FlightState::Armed,
        },
    }
}

fn mocap_report() -> MocapReport {
    MocapReport {
        received_unix_ns: 1_700_000_000_004_000_000,
        sender_unix_ns: 1_700_000_000_000_000_000,
        tracker: "Bee".to_owned(),
        reported_position: [100.0, 300.0, -200.0],
        reported_quaternion_xyzw: [0.0, 0.0, 0.0, 1.0],
        position_m: [0.1, -0.2, 0.3],
        attitude_wxyz: [1.0, 0.0, 0.0, 0.0],
        verdict: "accepted".to_owned(),
    }
}

#[test]
fn the_official_python_readers_decode_every_channel_of_a_finished_and_of_a_cut_recording() {
    let Some(python) = python() else { return };
    let dir = std::env::temp_dir().join(format!("beeline-official-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a folder");
    let path = dir.join("flight.mcap");
    let world = SceneWorld::new([-0.5; 3], [0.5, 0.5, 0.6], &Trajectory::paper_circle());
    let info = FlightInfo {
        scene: Scene::new(Some(world), 250.0),
        ..FlightInfo::default()
    };
    let mut r = Recording::start(SyncFile::create(&path).expect("creates"), &info).expect("starts");
    r.event(&event()).expect("records");
    r.mocap(&mocap_report()).expect("records");
    for tick in 0..2000 {
        r.sample(&sample(tick)).expect("records");
    }
    r.finish(&BTreeMap::new()).expect("finishes");
    let v = read_with_python(&python, &path, false);
    assert_eq!(v["indexed"], true, "{v}");
    assert_eq!(v["topics"]["/beeline/record"], 2000, "{v}");
    assert_eq!(v["topics"]["/beeline/pose"], 200, "{v}");
    assert_eq!(v["topics"]["/tf"], 200, "{v}");
    assert_eq!(v["topics"]["/beeline/events"], 1, "{v}");
    assert_eq!(v["topics"]["/beeline/mocap"], 1, "{v}");
    assert_eq!(
        v["mocap"],
        serde_json::json!({
            "tracker": "Bee", "sent_sec": 1_700_000_000, "position": [0.1, -0.2, 0.3],
            "reported_x": 100.0, "verdict": "accepted",
        }),
        "{v}"
    );
    assert_eq!(v["topics"]["/beeline/scene"], 10, "{v}");
    assert_eq!(
        v["schemas"]["/beeline/scene"],
        "foxglove_msgs/msg/SceneUpdate"
    );
    let scene = &v["scene"];
    assert_eq!(scene[0]["id"], "vehicle", "{scene}");
    assert_eq!(
        (
            &scene[0]["frame_id"],
            &scene[0]["frame_locked"],
            &scene[0]["cubes"]
        ),
        (
            &serde_json::json!("body"),
            &serde_json::json!(true),
            &serde_json::json!(5)
        )
    );
    assert_eq!(scene[0]["metadata"]["drive_FR_v"], "183.0");
    assert_eq!(scene[1]["id"], "geofence");
    assert_eq!(scene[1]["points"], serde_json::json!([24]));
    assert_eq!(scene[2]["id"], "reference_path");
    assert_eq!(scene[2]["points"], serde_json::json!([161]));
    let ticks: Vec<u64> = serde_json::from_value(v["ticks"].clone()).expect("ticks");
    assert_eq!(
        ticks,
        (0..2000).collect::<Vec<_>>(),
        "every tick once, in order"
    );
    let first = &v["first"];
    assert_eq!(first["state"], 3, "flying's code");
    assert!((first["position_m"][1].as_f64().expect("a number") + 0.02).abs() < 1e-6);
    assert_eq!(first["voltages_v"][3], 183.0);
    assert_eq!(
        v["schemas"]["/beeline/pose"],
        "foxglove_msgs/msg/PoseInFrame"
    );
    assert_eq!(v["pose"]["frame_id"], "world");
    assert_eq!(v["pose"]["sec"], 1_700_000_000);
    assert_eq!(v["tf"], serde_json::json!(["world", "body"]));
    assert_eq!(v["log"]["level"], 2);
    assert_eq!(v["log"]["name"], "rest 127.0.0.1");
    assert!(
        v["log"]["message"]
            .as_str()
            .expect("text")
            .contains("\"armed\"")
    );

    // Cut after a safe point, as by a SIGKILL: the stream reader reads up to it.
    let bytes = std::fs::read(&path).expect("reads");
    let cut_path = dir.join("cut.mcap");
    let mut r = Recording::start(
        SyncFile::create(&cut_path).expect("creates"),
        &FlightInfo::default(),
    )
    .expect("starts");
    for tick in 0..1500 {
        r.sample(&sample(tick)).expect("records");
    }
    r.keep_safe(true).expect("safe point");
    let safe_len = std::fs::metadata(&cut_path).expect("a file").len();
    std::mem::forget(r);
    let cut = std::fs::read(&cut_path).expect("reads");
    #[expect(clippy::cast_possible_truncation, reason = "a small file")]
    std::fs::write(&cut_path, &cut[..safe_len as usize]).expect("writes");
    let v = read_with_python(&python, &cut_path, true);
    assert_eq!(v["topics"]["/beeline/record"], 1500, "{v}");
    assert!(bytes.len() > cut.len() / 2);
    let _ = std::fs::remove_dir_all(&dir);
}
