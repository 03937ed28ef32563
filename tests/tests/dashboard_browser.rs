//! The dashboard in a real headless Chromium against an in-process station, once through WebGL2
//! (SwiftShader) and once through WebGPU (Chromium's SwiftShader adapter): it loads without
//! console errors, connects, draws a non-blank 3D view with the backend it was meant to use, and
//! an operator's keyboard shortcuts (arm, take off) change the flight state seen through REST.
//! Saves screenshots as `target/test-artifacts/dashboard-*.png` and prints the dashboard's own
//! performance figures. Without Chromium the tests fail when `CI` is set, so CI can never pass
//! by skipping them.

use std::collections::HashSet;
use std::time::{Duration, Instant};

use serde_json::Value;
use tests::browser::{Browser, find_chromium};
use tests::{TOKEN, request, scratch_dir, start, test_config};

async fn status(browser: &mut Browser) -> Value {
    let text = browser
        .eval("window.beelineStatus || null")
        .await
        .unwrap_or(Value::Null);
    text.as_str()
        .and_then(|t| serde_json::from_str(t).ok())
        .unwrap_or(Value::Null)
}

/// Distinct colours in the rectangle, from a PNG.
fn distinct_colours(png_bytes: &[u8], (x0, y0, x1, y1): (u32, u32, u32, u32)) -> usize {
    let decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("a frame");
    let channels = info.color_type.samples();
    let mut colours = HashSet::new();
    for y in y0..y1.min(info.height) {
        for x in x0..x1.min(info.width) {
            let i = (y as usize * info.width as usize + x as usize) * channels;
            colours.insert(buf[i..i + 3].to_vec());
        }
    }
    colours.len()
}

/// One browser at a time: two on two cores would only slow each other down.
static ONE_BROWSER: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn through_webgl2_the_dashboard_connects_draws_and_flies_from_the_keyboard() {
    if let Some(s) = fly_the_dashboard("webgl2", &[]).await {
        assert_eq!(s["backend"], "Gl", "{s}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn through_webgpu_when_the_browser_offers_it_the_dashboard_renders_with_webgpu() {
    if let Some(s) = fly_the_dashboard(
        "webgpu",
        &[
            "--enable-unsafe-webgpu",
            "--enable-features=Vulkan",
            "--use-vulkan=swiftshader",
            "--use-webgpu-adapter=swiftshader",
        ],
    )
    .await
    {
        assert_eq!(s["backend"], "BrowserWebGpu", "{s}");
    }
}

/// Chromium, when it is installed and the dashboard embedded (`None` outside CI otherwise,
/// saying why; under CI a missing one fails the test).
fn chromium_for(name: &str) -> Option<std::path::PathBuf> {
    let Some(chromium) = find_chromium() else {
        assert!(
            std::env::var_os("CI").is_none(),
            "Chromium is missing, and CI must run this test"
        );
        eprintln!(
            "\n*** SKIPPED: no Chromium found (install Debian's `chromium` or set BEELINE_CHROMIUM) ***\n"
        );
        return None;
    };
    tests::dashboard_embedded(&format!("the dashboard in Chromium ({name})")).then_some(chromium)
}

/// Polls the page's status until `done` holds for it (two minutes at most); the last status.
async fn page_until(browser: &mut Browser, done: impl Fn(&Value) -> bool) -> Value {
    let started = Instant::now();
    let mut s = status(browser).await;
    while !done(&s) && started.elapsed() < Duration::from_mins(2) {
        tokio::time::sleep(Duration::from_millis(200)).await;
        s = status(browser).await;
    }
    s
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recording_replays_in_the_dashboard_and_its_keys_drive_the_playback() {
    let Some(chromium) = chromium_for("replay") else {
        return;
    };
    // A 20-s hover recorded by `beeline fly --mcap`, among the station's recordings.
    let dir = scratch_dir("browser-replay");
    server::cli::run_fly(&server::cli::FlyArgs {
        trajectory: "hover".into(),
        controller: server::cli::ControllerArg::Mrac,
        estimator: server::cli::EstimatorArg::Ekf,
        scenario: "paper".into(),
        seed: 2,
        duration: 20.0,
        out: dir.join("fly"),
        mcap: true,
        params: Vec::new(),
        trim: server::cli::TrimArg::None,
    })
    .unwrap();
    std::fs::create_dir_all(dir.join("recordings")).unwrap();
    std::fs::rename(
        dir.join("fly/flight.mcap"),
        dir.join("recordings/flight.mcap"),
    )
    .unwrap();
    let _one = ONE_BROWSER.lock().await;
    let mut config = test_config(1.0);
    config.recording.enabled = true;
    config.recording.dir = dir.join("recordings");
    let station = start(&config).await;
    let profile = scratch_dir("chromium-profile-replay");
    let mut browser = Browser::launch(&chromium, &profile, &[]).await.unwrap();
    browser
        .open(&format!("http://{}/?replay=flight.mcap", station.addr))
        .await
        .unwrap();
    let s = page_until(&mut browser, |s| {
        s["connected"] == true
            && s["replay"]["name"] == "flight.mcap"
            && s["samples"].as_u64().unwrap_or(0) > 200
    })
    .await;
    assert!(
        s["replay"]["name"] == "flight.mcap" && s["samples"].as_u64().unwrap_or(0) > 200,
        "the page replays the recording: {s}; errors: {:?}",
        browser.errors
    );
    let png = browser.screenshot().await.unwrap();
    let artefacts =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/test-artifacts");
    std::fs::create_dir_all(&artefacts).unwrap();
    std::fs::write(artefacts.join("dashboard-replay.png"), &png).unwrap();
    let colours = distinct_colours(&png, (360, 60, 1100, 420));
    assert!(colours > 20, "the 3D view looks blank ({colours} colours)");

    // Space pauses (or plays), → steps 20 ticks while paused.
    browser.click(700.0, 250.0).await.unwrap();
    let playing = |s: &Value| s["replay"]["state"]["playing"] == true;
    if playing(&s) {
        browser.press_key(" ", "Space", 32).await.unwrap();
        let s = page_until(&mut browser, |s| !playing(s)).await;
        assert!(!playing(&s), "space pauses: {s}");
    }
    let tick = |s: &Value| s["replay"]["state"]["tick"].as_u64().unwrap_or(0);
    let before = tick(&status(&mut browser).await);
    browser
        .press_key("ArrowRight", "ArrowRight", 39)
        .await
        .unwrap();
    let s = page_until(&mut browser, |s| tick(s) == before + 20).await;
    assert_eq!(tick(&s), before + 20, "→ steps 20 ticks: {s}");
    browser.press_key(" ", "Space", 32).await.unwrap();
    let s = page_until(&mut browser, playing).await;
    assert!(playing(&s), "space plays again: {s}");
    // The live station was never touched.
    let live = request(&station, "GET", "/api/status", None, None).await;
    assert_eq!(live.json["state"], "disarmed");
    close_clean(browser, station, &s).await;
}

/// Loads the dashboard in Chromium started with `flags`, checks it, flies from the keyboard and
/// returns the page's final status (`None` when Chromium is missing outside CI).
#[expect(clippy::unwrap_used, reason = "the body of both tests")]
async fn fly_the_dashboard(name: &str, flags: &[&str]) -> Option<Value> {
    let chromium = chromium_for(name)?;
    let _one = ONE_BROWSER.lock().await;
    let station = start(&test_config(1.0)).await;
    let profile = scratch_dir(&format!("chromium-profile-{name}"));
    let mut browser = Browser::launch(&chromium, &profile, flags).await.unwrap();
    let opened = Instant::now();
    browser
        .open(&format!("http://{}/?token={TOKEN}", station.addr))
        .await
        .unwrap();

    // It loads, connects, takes the token and draws telemetry.
    let mut s = Value::Null;
    while opened.elapsed() < Duration::from_mins(2) {
        s = status(&mut browser).await;
        if s["connected"] == true
            && s["operator"] == true
            && s["samples"].as_u64().unwrap_or(0) > 500
        {
            break;
        }
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
    assert!(
        s["connected"] == true && s["operator"] == true,
        "page status: {s}; errors: {:?}",
        browser.errors
    );
    // The token was taken out of the address bar (and the history) once read.
    let address = browser.eval("window.location.href").await.unwrap();
    assert!(
        !address.to_string().contains("token"),
        "the token stays in the address bar: {address}"
    );
    let load_s = opened.elapsed().as_secs_f64();

    take_off_from_the_keyboard(&mut browser, &station).await;
    // `BEELINE_MEASURE=1` keeps flying until the plots hold a full 30-s window at 500 Hz (the
    // performance figures of the README), `BEELINE_MEASURE_S=600` for ten minutes, and
    // `BEELINE_MEASURE_TWO=1` with a second dashboard open beside it (issue 18's measurement);
    // otherwise a few seconds suffice for the assertions.
    let settle = std::env::var("BEELINE_MEASURE_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(if std::env::var_os("BEELINE_MEASURE").is_some() {
            33
        } else {
            3
        });
    let second = if std::env::var_os("BEELINE_MEASURE_TWO").is_some() {
        let profile = scratch_dir(&format!("chromium-profile-{name}-second"));
        let mut other = Browser::launch(&chromium, &profile, flags).await.unwrap();
        other
            .open(&format!("http://{}/", station.addr))
            .await
            .unwrap();
        Some(other)
    } else {
        None
    };
    tokio::time::sleep(Duration::from_secs(settle)).await;

    // A non-blank 3D view, saved as an artefact.
    let png = browser.screenshot().await.unwrap();
    let artefacts =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/test-artifacts");
    std::fs::create_dir_all(&artefacts).unwrap();
    std::fs::write(artefacts.join(format!("dashboard-{name}.png")), &png).unwrap();
    let colours = distinct_colours(&png, (360, 60, 1100, 420));
    assert!(
        colours > 20,
        "the 3D view looks blank ({colours} colours); page: {}; errors: {:?}",
        status(&mut browser).await,
        browser.errors
    );

    let s = status(&mut browser).await;
    let measured = s.clone();
    if let Some(mut other) = second {
        eprintln!(
            "the second dashboard after {settle} s: {}",
            status(&mut other).await
        );
        other.close().await;
    }
    mocap_dropout_then_a_late_viewer(&mut browser, &station).await;
    let s = measured;
    eprintln!(
        "dashboard ({name}, {}): loaded and connected in {load_s:.1} s; first telemetry {} ms after page start; \
         app p95 {} ms (panels, 3D, plots: {}); whole frame p95 {} ms; {} fps (headless, SwiftShader); \
         3D view {colours} colours",
        s["backend"],
        s["first_telemetry_ms"],
        s["frame_cpu_p95_ms"],
        s["sections_p95_ms"],
        s["whole_frame_p95_ms"],
        s["fps"]
    );
    close_clean(browser, station, &s).await;
    Some(s)
}

/// The operator arms and takes off from the keyboard (focus the canvas first). A tap of A
/// arms nothing: arming and take-off need the key held.
#[expect(clippy::unwrap_used, reason = "part of the tests' body")]
async fn take_off_from_the_keyboard(browser: &mut Browser, station: &server::serve::Station) {
    browser.click(700.0, 250.0).await.unwrap();
    browser.press('a').await.unwrap();
    tokio::time::sleep(Duration::from_millis(800)).await;
    assert_eq!(
        request(station, "GET", "/api/status", None, None)
            .await
            .json["state"],
        "disarmed",
        "a tap of A armed the vehicle"
    );
    let mut flying = String::new();
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut pressed_takeoff = false;
    // Longer than the 0.6 s the page needs: software WebGPU draws 3 frames a second here, and
    // the page must see the key down in two frames 0.6 s apart.
    let hold = Duration::from_secs(2);
    while Instant::now() < deadline {
        let state = request(station, "GET", "/api/status", None, None)
            .await
            .json["state"]
            .as_str()
            .unwrap_or_default()
            .to_owned();
        match state.as_str() {
            "disarmed" => browser.hold('a', hold).await.unwrap(),
            "armed" if !pressed_takeoff => {
                browser.hold('t', hold).await.unwrap();
                pressed_takeoff = true;
            }
            "taking_off" | "flying" => {
                flying = state;
                break;
            }
            _ => {}
        }
        tokio::time::sleep(Duration::from_millis(300)).await;
    }
    assert!(
        !flying.is_empty(),
        "the keyboard did not take off; page: {}",
        status(browser).await
    );
}

/// Motion capture is lost in flight: the page shows the failsafe banner in words and how long
/// the frames have been missing. Then the page is opened again without the token — a viewer
/// joining late — and shows the same flight figures and the events from before it came.
#[expect(clippy::unwrap_used, reason = "part of the tests' body")]
async fn mocap_dropout_then_a_late_viewer(browser: &mut Browser, station: &server::serve::Station) {
    // The page has control (it flew): the drill takes it over, and the page hears of it.
    let taken = request(station, "POST", "/api/control", Some(TOKEN), None).await;
    assert_eq!(taken.status, 200, "{}", taken.text);
    let blocked = request(
        station,
        "PUT",
        "/api/sim/mocap",
        Some(TOKEN),
        tests::json(&serde_json::json!({"blocked": true})),
    )
    .await;
    assert_eq!(blocked.status, 200, "{}", blocked.text);
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut s = Value::Null;
    while Instant::now() < deadline {
        s = status(browser).await;
        if s["banner"]
            .as_str()
            .is_some_and(|b| b.starts_with("FAILSAFE: motion capture lost"))
            && s["mocap_lost_s"].as_f64().is_some_and(|a| a > 0.5)
        {
            break;
        }
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
    assert!(
        s["banner"]
            .as_str()
            .is_some_and(|b| b.starts_with("FAILSAFE: motion capture lost")),
        "no failsafe banner: {s}"
    );
    assert!(s["mocap_lost_s"].as_f64().is_some_and(|a| a > 0.5), "{s}");
    assert!(
        s["notice"]
            .as_str()
            .is_some_and(|n| n.starts_with("rest") && n.contains("took control")),
        "the page was not told it lost control: {s}"
    );
    // Not flying any more: the station's figures are final.
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let first = status(browser).await;
    browser
        .open(&format!("http://{}/", station.addr))
        .await
        .unwrap();
    let deadline = Instant::now() + Duration::from_mins(1);
    let mut late = Value::Null;
    while Instant::now() < deadline {
        late = status(browser).await;
        if late["connected"] == true && late["rms_m"] == first["rms_m"] {
            break;
        }
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
    assert_eq!(late["operator"], false, "{late}");
    assert_eq!(
        late["rms_m"], first["rms_m"],
        "late: {late}; first: {first}"
    );
    assert!(
        first["rms_m"][0].as_f64().is_some_and(|x| x > 0.0),
        "{first}"
    );
    let said = |v: &Value, what: &str| {
        v["event_sentences"].as_array().is_some_and(|a| {
            a.iter()
                .any(|e| e.as_str().is_some_and(|e| e.contains(what)))
        })
    };
    for what in ["taking off, was armed", "FAILSAFE: motion capture lost"] {
        assert!(said(&first, what), "{what}: {first}");
        assert!(said(&late, what), "the late viewer lacks {what}: {late}");
    }
}

/// The page decoded every frame and logged no console error; then the browser and the station
/// stop.
async fn close_clean(browser: Browser, station: server::serve::Station, s: &Value) {
    assert_eq!(s["bad_frames"], 0);
    assert!(
        browser.errors.is_empty(),
        "console errors: {:?}",
        browser.errors
    );
    browser.close().await;
    station.stop().await;
}
