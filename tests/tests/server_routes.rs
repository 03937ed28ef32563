//! Every REST route in-process through the router (`server::api::app`): each success and each
//! error shape, and that a refused request changes nothing.

use std::time::Duration;

use serde_json::{Value, json};
use tests::{TOKEN, json as body, request, start, test_config};

/// Arms as soon as the attitude estimator has warmed up.
async fn arm(station: &server::serve::Station) {
    for _ in 0..200 {
        let a = request(station, "POST", "/api/flight/arm", Some(TOKEN), None).await;
        if a.status == 200 {
            assert_eq!(a.json["state"], "armed");
            return;
        }
        assert_eq!(a.json["code"], "not_ready", "{}", a.text);
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    panic!("the vehicle never became ready to arm");
}

fn assert_error_shape(a: &tests::Answer, status: u16, code: &str) {
    assert_eq!(a.status.as_u16(), status, "{}", a.text);
    assert!(
        a.content_type.starts_with("application/json"),
        "{}",
        a.content_type
    );
    assert_eq!(a.json["code"], code, "{}", a.text);
    assert!(a.json["message"].as_str().is_some_and(|m| !m.is_empty()));
    assert!(a.json["details"].is_array(), "{}", a.text);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn status_schema_and_values_describe_the_running_station() {
    let station = start(&test_config(4.0)).await;
    tokio::time::sleep(Duration::from_millis(1300)).await;
    let s = request(&station, "GET", "/api/status", None, None).await;
    assert_eq!(s.status, 200);
    assert_eq!(s.json["state"], "disarmed");
    assert_eq!(
        s.json["mode"],
        json!({"controller": "mrac", "estimator": "ekf"})
    );
    assert!(s.json["tick"].as_u64().unwrap() > 1000, "{}", s.text);
    assert!(
        s.json["timing"]["ticks"].as_u64().unwrap() > 0,
        "a timing window was published"
    );
    assert_eq!(s.json["vehicle"], "sim");
    let schema = request(&station, "GET", "/api/params/schema", None, None).await;
    let entries = schema.json.as_array().unwrap();
    assert_eq!(entries.len(), controller::params::REGISTRY.len());
    let kp = entries
        .iter()
        .find(|e| e["key"] == "position.kp_xy")
        .unwrap();
    for field in ["unit", "default", "min", "max", "step", "in_flight", "doc"] {
        assert!(!kp[field].is_null(), "schema entry lacks {field}");
    }
    let values = request(&station, "GET", "/api/params", None, None).await;
    assert_eq!(values.json["position.kp_xy"], kp["default"]);
    let doc = request(&station, "GET", "/api/openapi.json", None, None).await;
    assert_eq!(doc.json["openapi"], "3.1.0");
    assert_eq!(documented_routes(&doc.json), ROUTES);
    // The status document lists the keys the station sends, and no others.
    let mut sent: Vec<&String> = s.json.as_object().unwrap().keys().collect();
    let mut described: Vec<&String> = doc.json["components"]["schemas"]["Status"]["properties"]
        .as_object()
        .unwrap()
        .keys()
        .collect();
    sent.sort();
    described.sort();
    assert_eq!(sent, described);
    station.stop().await;
}

/// The API as its users know it (the README's), independently of the router and the document
/// that are generated together: each must be documented and served.
const ROUTES: [(&str, &str); 20] = [
    ("delete", "/api/control"),
    ("delete", "/api/recordings/{name}"),
    ("get", "/api/control"),
    ("get", "/api/mode"),
    ("get", "/api/openapi.json"),
    ("get", "/api/params"),
    ("get", "/api/params/schema"),
    ("get", "/api/recordings"),
    ("get", "/api/recordings/{name}"),
    ("get", "/api/sim/mocap"),
    ("get", "/api/status"),
    ("get", "/api/trajectory"),
    ("get", "/api/ws"),
    ("get", "/foxglove"),
    ("patch", "/api/params"),
    ("post", "/api/control"),
    ("post", "/api/flight/{command}"),
    ("put", "/api/mode"),
    ("put", "/api/sim/mocap"),
    ("put", "/api/trajectory"),
];

/// Every (method, path) of the OpenAPI document, sorted.
fn documented_routes(doc: &Value) -> Vec<(&str, &str)> {
    let mut routes: Vec<(&str, &str)> = doc["paths"]
        .as_object()
        .expect("the document has paths")
        .iter()
        .flat_map(|(path, operations)| {
            operations
                .as_object()
                .expect("a path has operations")
                .keys()
                .map(move |method| (method.as_str(), path.as_str()))
        })
        .collect();
    routes.sort_unstable();
    routes
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_documented_route_is_served() {
    let dir = tests::scratch_dir("routes-recordings");
    let mut config = test_config(4.0);
    config.recording.enabled = true;
    config.recording.dir = dir.to_path_buf();
    let station = start(&config).await;
    let doc = request(&station, "GET", "/api/openapi.json", None, None).await;
    for (method, path) in documented_routes(&doc.json) {
        // A recording to fetch or delete (a delete takes it away).
        std::fs::write(dir.join("x.mcap"), b"").expect("a file");
        let path = path
            .replace("{command}", "disarm")
            .replace("{name}", "x.mcap");
        let a = request(
            &station,
            &method.to_uppercase(),
            &path,
            Some(TOKEN),
            body(&json!({})),
        )
        .await;
        assert!(
            a.status != 404 && a.status != 405,
            "{method} {path} answered {}: {}",
            a.status,
            a.text
        );
    }
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn parameter_patches_apply_atomically_or_not_at_all() {
    let station = start(&test_config(4.0)).await;
    let before = request(&station, "GET", "/api/params", None, None)
        .await
        .json;
    let patch = json!({"position.kp_xy": 2.5e-4, "mrac.gamma": 1e-3});
    // No or a wrong token: 401, nothing applied.
    let a = request(&station, "PATCH", "/api/params", None, body(&patch)).await;
    assert_error_shape(&a, 401, "unauthorized");
    let a = request(
        &station,
        "PATCH",
        "/api/params",
        Some("wrong-token-x"),
        body(&patch),
    )
    .await;
    assert_error_shape(&a, 401, "unauthorized");
    // Bad entries: all reported, with bounds; nothing applied, not even the good one.
    let bad = json!({"position.kp_xy": 2.5e-4, "position.kd_xy": -1.0, "no.such": 1, "position.anti_windup": "maybe"});
    let a = request(&station, "PATCH", "/api/params", Some(TOKEN), body(&bad)).await;
    assert_error_shape(&a, 422, "invalid");
    let details = a.json["details"].as_array().unwrap();
    let keys: Vec<&str> = details.iter().map(|d| d["key"].as_str().unwrap()).collect();
    assert!(
        keys.contains(&"position.kd_xy")
            && keys.contains(&"no.such")
            && keys.contains(&"position.anti_windup"),
        "{keys:?}"
    );
    let kd = details
        .iter()
        .find(|d| d["key"] == "position.kd_xy")
        .unwrap();
    assert!(kd["min"].is_number() && kd["max"].is_number() && kd["value"] == "-1");
    // An uncertifiable gain set is rejected with the reason.
    let a = request(
        &station,
        "PATCH",
        "/api/params",
        Some(TOKEN),
        body(&json!({"position.kd_z": 5e-5})),
    )
    .await;
    assert_error_shape(&a, 422, "invalid");
    assert!(a.text.contains("Hurwitz"), "{}", a.text);
    // Malformed bodies: 400, 415, 413.
    let a = request(
        &station,
        "PATCH",
        "/api/params",
        Some(TOKEN),
        Some(b"{\"position.kp_xy\": ".to_vec()),
    )
    .await;
    assert_error_shape(&a, 400, "bad_request");
    let a = request(
        &station,
        "PATCH",
        "/api/params",
        Some(TOKEN),
        body(&json!([1, 2])),
    )
    .await;
    assert_error_shape(&a, 400, "bad_request");
    let a = request(
        &station,
        "PATCH",
        "/api/params",
        Some(TOKEN),
        Some(b"{\"position.kp_xy\": 1e999}".to_vec()),
    )
    .await;
    assert_error_shape(&a, 400, "bad_request");
    let mut huge = b"{\"position.kp_xy\": \"".to_vec();
    huge.resize(10 * 1024 * 1024, b'a');
    huge.extend_from_slice(b"\"}");
    let a = request(&station, "PATCH", "/api/params", Some(TOKEN), Some(huge)).await;
    assert_error_shape(&a, 413, "payload_too_large");
    assert_eq!(
        request(&station, "GET", "/api/params", None, None)
            .await
            .json,
        before,
        "nothing changed"
    );
    // A good patch: 200 with the applied values and the changes.
    let a = request(&station, "PATCH", "/api/params", Some(TOKEN), body(&patch)).await;
    assert_eq!(a.status, 200, "{}", a.text);
    assert_eq!(a.json["applied"], patch);
    assert_eq!(a.json["changes"].as_array().unwrap().len(), 2);
    let after = request(&station, "GET", "/api/params", None, None)
        .await
        .json;
    assert_eq!(after["position.kp_xy"], 2.5e-4);
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_key_given_twice_is_refused_by_name_and_changes_nothing() {
    let station = start(&test_config(4.0)).await;
    let before = request(&station, "GET", "/api/params", None, None)
        .await
        .json;
    // A key given twice: refused by name (serde alone would keep the last, valid one).
    let a = request(
        &station,
        "PATCH",
        "/api/params",
        Some(TOKEN),
        Some(br#"{"mrac.gamma": "bogus", "mrac.gamma": 0.0005}"#.to_vec()),
    )
    .await;
    assert_error_shape(&a, 400, "bad_request");
    assert!(
        a.text.contains("mrac.gamma") && a.text.contains("more than once"),
        "{}",
        a.text
    );
    assert_eq!(
        request(&station, "GET", "/api/params", None, None)
            .await
            .json,
        before,
        "nothing changed"
    );
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn trajectory_and_mode_are_validated_before_they_reach_the_loop() {
    let station = start(&test_config(4.0)).await;
    let a = request(&station, "GET", "/api/trajectory", None, None).await;
    assert_eq!(a.json["kind"], "hover");
    let outside = json!({"kind": "hover", "position_m": [5.0, 0.0, 0.1], "yaw_rad": 0.0});
    let a = request(
        &station,
        "PUT",
        "/api/trajectory",
        Some(TOKEN),
        body(&outside),
    )
    .await;
    assert_error_shape(&a, 422, "invalid");
    assert_eq!(
        a.json["details"][0]["key"], "hover.position_m",
        "{}",
        a.text
    );
    let fast = json!({"kind": "circle", "center_m": [0.0, 0.0, 0.1], "radius_m": 0.1, "rate_rad_s": 50.0, "phase_rad": 0.0, "yaw_rad": 0.0});
    let a = request(&station, "PUT", "/api/trajectory", Some(TOKEN), body(&fast)).await;
    assert_error_shape(&a, 422, "invalid");
    let unknown =
        json!({"kind": "hover", "position_m": [0.0, 0.0, 0.1], "yaw_rad": 0.0, "speed": 1});
    let a = request(
        &station,
        "PUT",
        "/api/trajectory",
        Some(TOKEN),
        body(&unknown),
    )
    .await;
    assert_error_shape(&a, 400, "bad_request");
    assert!(
        a.text.contains("speed"),
        "names the unknown field: {}",
        a.text
    );
    let wrong_type = json!({"kind": "hover", "position_m": "here", "yaw_rad": 0.0});
    let a = request(
        &station,
        "PUT",
        "/api/trajectory",
        Some(TOKEN),
        body(&wrong_type),
    )
    .await;
    assert_error_shape(&a, 400, "bad_request");
    assert_eq!(
        request(&station, "GET", "/api/trajectory", None, None)
            .await
            .json["kind"],
        "hover"
    );
    let circle = json!({"kind": "circle", "center_m": [0.0, 0.0, 0.1], "radius_m": 0.1, "rate_rad_s": 1.0, "phase_rad": 0.0, "yaw_rad": 0.0});
    let a = request(
        &station,
        "PUT",
        "/api/trajectory",
        Some(TOKEN),
        body(&circle),
    )
    .await;
    assert_eq!(a.status, 200, "{}", a.text);
    assert_eq!(
        request(&station, "GET", "/api/trajectory", None, None)
            .await
            .json,
        circle
    );

    let a = request(
        &station,
        "PUT",
        "/api/mode",
        Some(TOKEN),
        body(&json!({"controller": "pid", "estimator": "ekf"})),
    )
    .await;
    assert_error_shape(&a, 400, "bad_request");
    let a = request(
        &station,
        "PUT",
        "/api/mode",
        None,
        body(&json!({"controller": "benchmark", "estimator": "lpf"})),
    )
    .await;
    assert_error_shape(&a, 401, "unauthorized");
    let mode = json!({"controller": "benchmark", "estimator": "lpf"});
    let a = request(&station, "PUT", "/api/mode", Some(TOKEN), body(&mode)).await;
    assert_eq!((a.status.as_u16(), &a.json), (200, &mode));
    assert_eq!(
        request(&station, "GET", "/api/mode", None, None).await.json,
        mode
    );
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn flight_commands_follow_the_state_machine_and_kill_latches() {
    let station = start(&test_config(4.0)).await;
    let a = request(&station, "POST", "/api/flight/takeoff", Some(TOKEN), None).await;
    assert_error_shape(&a, 409, "invalid_transition");
    assert_eq!(a.json["state"], "disarmed");
    let a = request(&station, "POST", "/api/flight/hover", Some(TOKEN), None).await;
    assert_error_shape(&a, 404, "not_found");
    let a = request(&station, "POST", "/api/flight/arm", None, None).await;
    assert_error_shape(&a, 401, "unauthorized");
    arm(&station).await;
    let a = request(&station, "POST", "/api/flight/takeoff", Some(TOKEN), None).await;
    assert_eq!(
        (a.status.as_u16(), &a.json["state"]),
        (200, &json!("taking_off")),
        "{}",
        a.text
    );
    let a = request(&station, "POST", "/api/flight/kill", Some(TOKEN), None).await;
    assert_eq!(
        (a.status.as_u16(), &a.json["state"]),
        (200, &json!("killed")),
        "{}",
        a.text
    );
    for command in ["arm", "takeoff", "land", "disarm"] {
        let a = request(
            &station,
            "POST",
            &format!("/api/flight/{command}"),
            Some(TOKEN),
            None,
        )
        .await;
        assert_error_shape(&a, 409, "invalid_transition");
        assert_eq!(a.json["state"], "killed", "kill latches against {command}");
    }
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert_eq!(
        request(&station, "GET", "/api/status", None, None)
            .await
            .json["state"],
        "killed"
    );
    let a = request(&station, "POST", "/api/flight/reset", Some(TOKEN), None).await;
    assert_eq!(a.json["state"], "disarmed", "{}", a.text);
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unknown_routes_methods_and_the_missing_dashboard_answer_clearly() {
    let station = start(&test_config(4.0)).await;
    let a = request(&station, "GET", "/api/nothing/here", None, None).await;
    assert_error_shape(&a, 404, "not_found");
    let a = request(&station, "DELETE", "/api/status", Some(TOKEN), None).await;
    assert_error_shape(&a, 405, "method_not_allowed");
    let a = request(&station, "GET", "/api/ws", None, None).await;
    assert_error_shape(&a, 400, "bad_request");
    let a = request(
        &station,
        "PUT",
        "/api/sim/mocap",
        Some(TOKEN),
        Some(b"blocked".to_vec()),
    )
    .await;
    assert_error_shape(&a, 400, "bad_request");
    // Without a dashboard (a folder without one), `/` says so and points at the API.
    let app = server::api::app(
        station.hub.clone(),
        server::api::DashboardSource::Dir(tests::no_dashboard_dir()),
        server::api::limits::ConnectionLimits::default(),
        server::api::origins::AllowedOrigins::default(),
    );
    let request = axum::http::Request::get("/")
        .body(axum::body::Body::empty())
        .unwrap();
    let response = tower::ServiceExt::oneshot(app, request).await.unwrap();
    assert_eq!(response.status(), 200);
    let body = axum::body::to_bytes(response.into_body(), 1 << 20)
        .await
        .unwrap();
    let text = String::from_utf8_lossy(&body);
    assert!(
        text.contains("not available") && text.contains("/api/status"),
        "{text}"
    );
    station.stop().await;
}

/// `method path` through the router with `authorization` as given.
async fn with_authorization(
    station: &server::serve::Station,
    (method, path): (&str, &str),
    authorization: &str,
) -> axum::http::StatusCode {
    let app = tests::router(station);
    let request = axum::http::Request::builder()
        .method(method)
        .uri(path)
        .header("authorization", authorization)
        .body(axum::body::Body::empty())
        .expect("a request");
    tower::ServiceExt::oneshot(app, request)
        .await
        .expect("the router answers")
        .status()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn answers_carry_the_headers_http_clients_rely_on() {
    let station = start(&test_config(4.0)).await;
    let header = |a: &tests::Answer, name: &str| {
        a.headers
            .get(name)
            .and_then(|v| v.to_str().ok())
            .unwrap_or_default()
            .to_owned()
    };
    // Live data: no cache keeps it.
    let a = request(&station, "GET", "/api/status", None, None).await;
    assert_eq!(header(&a, "cache-control"), "no-store");
    // A 401 says which credential it wants (RFC 9110 §11.6.1) ...
    let a = request(&station, "POST", "/api/control", None, None).await;
    assert_error_shape(&a, 401, "unauthorized");
    assert!(
        header(&a, "www-authenticate").starts_with("Bearer"),
        "{:?}",
        a.headers
    );
    // ... and the scheme's name is read whatever its case (RFC 9110 §11.1).
    for authorization in [format!("bearer {TOKEN}"), format!("BEARER {TOKEN}")] {
        let status = with_authorization(&station, ("POST", "/api/control"), &authorization).await;
        assert_eq!(status, 200, "{authorization}");
    }
    let basic = format!("Basic {TOKEN}");
    let status = with_authorization(&station, ("POST", "/api/control"), &basic).await;
    assert_eq!(status, 401);
    // The dashboard is read, not written: a 405 in the error shape, with the methods it takes.
    let a = request(&station, "POST", "/", Some(TOKEN), None).await;
    assert_error_shape(&a, 405, "method_not_allowed");
    assert!(header(&a, "allow").contains("GET"), "{:?}", a.headers);
    let a = request(&station, "DELETE", "/no-such-file.js", Some(TOKEN), None).await;
    assert_error_shape(&a, 404, "not_found");
    if tests::dashboard_embedded("answers_carry_the_headers_http_clients_rely_on") {
        let a = request(&station, "DELETE", "/ui.js", Some(TOKEN), None).await;
        assert_error_shape(&a, 405, "method_not_allowed");
        assert_eq!(header(&a, "allow"), "GET, HEAD");
    }
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_embedded_dashboard_is_served_compressed() {
    if !tests::dashboard_embedded("the_embedded_dashboard_is_served_compressed") {
        return;
    }
    let station = start(&test_config(4.0)).await;
    let app = tests::router(&station);
    for (path, content_type) in [
        ("/", "text/html"),
        ("/ui.js", "text/javascript"),
        ("/ui_bg.wasm", "application/wasm"),
    ] {
        let request = axum::http::Request::get(path)
            .header("accept-encoding", "gzip, br")
            .body(axum::body::Body::empty())
            .unwrap();
        let response = tower::ServiceExt::oneshot(app.clone(), request)
            .await
            .unwrap();
        assert_eq!(response.status(), 200, "{path}");
        let h = response.headers();
        assert!(
            h["content-type"]
                .to_str()
                .unwrap()
                .starts_with(content_type),
            "{path}"
        );
        assert_eq!(h["content-encoding"], "gzip", "{path}");
        let body = axum::body::to_bytes(response.into_body(), 64 << 20)
            .await
            .unwrap();
        assert_eq!(&body[..2], &[0x1f, 0x8b], "{path} is gzip");
    }
    let request = axum::http::Request::get("/ui_bg.wasm")
        .body(axum::body::Body::empty())
        .unwrap();
    let response = tower::ServiceExt::oneshot(app, request).await.unwrap();
    assert!(
        response.headers().get("content-encoding").is_none(),
        "plain for clients without gzip"
    );
    let body = axum::body::to_bytes(response.into_body(), 64 << 20)
        .await
        .unwrap();
    assert_eq!(&body[..4], b"\0asm");
    station.stop().await;
}
