//! The Foxglove WebSocket endpoint (`/foxglove`) against a client written from the protocol's
//! spec (`tests::foxglove`): either subprotocol connects and gets `serverInfo` then `advertise`
//! of the recorder's channels and schemas; subscriptions get Message Data frames, decoded with
//! the advertised `ros2msg` schemas alone, time-stamped in order, at the rate asked for; a client
//! offering neither subprotocol is refused with a clear HTTP error; garbage and unknown ops get
//! a `status` error and close nothing; the scene draws the vehicle, the geofence in force and the
//! mission's path; the parameters are the registry's, set only with the operator token, through
//! the validation of `PATCH /api/params`.

#![expect(
    clippy::float_cmp,
    reason = "the scene carries the geofence's own numbers, unchanged"
)]

use std::time::Duration;

use serde_json::{Value, json};
use server::api::foxglove::SUBPROTOCOLS;
use tests::foxglove::{FoxgloveClient, connect};
use tests::{TOKEN, WsClient, request, start, test_config};
use tokio_tungstenite::tungstenite::Message;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn either_subprotocol_gets_the_recorders_channels_decoded_from_their_schemas_at_their_rate() {
    let station = start(&test_config(4.0)).await;
    let mut sessions = std::collections::BTreeSet::new();
    for subprotocol in SUBPROTOCOLS {
        // A client offering several picks the one the server knows.
        let mut c = connect(station.addr, "", &["x-unknown", subprotocol])
            .await
            .expect("connects");
        assert_eq!(c.subprotocol, subprotocol);
        sessions.insert(c.server_info["sessionId"].to_string());
        let name = c.server_info["name"].as_str().expect("a name");
        assert!(name.starts_with("beeline "), "{name}");
        assert!(c.server_info["capabilities"].is_array());
        for (topic, schema_name, definition) in [
            (
                "/beeline/record",
                "beeline_msgs/msg/Record",
                recorder::channels::record_definition(),
            ),
            (
                "/beeline/pose",
                "foxglove_msgs/msg/PoseInFrame",
                recorder::channels::pose_definition(),
            ),
            (
                "/beeline/reference",
                "foxglove_msgs/msg/PoseInFrame",
                recorder::channels::pose_definition(),
            ),
            (
                "/tf",
                "foxglove_msgs/msg/FrameTransform",
                recorder::channels::tf_definition(),
            ),
            (
                "/beeline/events",
                "foxglove_msgs/msg/Log",
                recorder::channels::log_definition(),
            ),
        ] {
            let ch = c.channel(topic);
            assert_eq!(ch["schemaName"], schema_name, "{topic}");
            assert_eq!(ch["schema"], definition, "{topic}: the recorder's schema");
            assert_eq!(
                (&ch["encoding"], &ch["schemaEncoding"]),
                (&json!("cdr"), &json!("ros2msg"))
            );
        }
        c.subscribe(1, "/beeline/pose", &json!({})).await;
        c.subscribe(2, "/beeline/record", &json!({"rateHz": 50}))
            .await;
        assert!(c.pump_for(Duration::from_millis(1500)).await, "still open");
        assert!(c.statuses.is_empty(), "{:?}", c.statuses);

        let records = c.decoded(2, "/beeline/record");
        assert!(records.len() > 50, "{} records", records.len());
        let ticks: Vec<u64> = records
            .iter()
            .map(|(_, r)| r["tick"].as_u64().expect("a tick"))
            .collect();
        assert!(
            ticks.windows(2).all(|w| w[1] == w[0] + 40),
            "every 40th tick at 50 Hz: {:?}",
            &ticks[..ticks.len().min(10)]
        );
        let poses = c.decoded(1, "/beeline/pose");
        for (stamp, p) in &poses {
            assert_eq!(p["frame_id"], "world");
            let ns = p["timestamp"]["sec"].as_u64().expect("sec") * 1_000_000_000
                + p["timestamp"]["nanosec"].as_u64().expect("nanosec");
            assert_eq!(ns, *stamp, "the frame's time stamp is the message's");
            assert!(p["pose"]["orientation"]["w"].as_f64().expect("w").abs() <= 1.0);
        }
        for stamps in [
            records.iter().map(|(t, _)| *t).collect::<Vec<_>>(),
            poses.iter().map(|(t, _)| *t).collect(),
        ] {
            assert!(
                stamps.windows(2).all(|w| w[1] > w[0]),
                "time stamps increase"
            );
        }
        // 200 Hz against 50 Hz: four poses per record.
        #[expect(clippy::cast_precision_loss, reason = "counts")]
        let ratio = poses.len() as f64 / records.len() as f64;
        assert!(
            (3.6..=4.4).contains(&ratio),
            "{} poses, {} records",
            poses.len(),
            records.len()
        );
    }
    // One station run, one session: a viewer that reconnects knows it found the same server.
    assert_eq!(sessions.len(), 1, "{sessions:?}");
    assert!(
        sessions.iter().all(|s| s.starts_with('"') && s.len() > 2),
        "{sessions:?}"
    );
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_without_the_subprotocol_is_refused_and_bad_input_gets_a_status_not_a_close() {
    let station = start(&test_config(4.0)).await;
    for offered in [&[][..], &["foxglove.websocket.v0"][..]] {
        let refused = connect(station.addr, "", offered).await.err();
        assert_eq!(refused, Some(400), "offering {offered:?}");
    }
    let refused = connect(station.addr, "?rate_hz=0", &[SUBPROTOCOLS[0]])
        .await
        .err();
    assert_eq!(refused, Some(422), "a rate of 0");

    let mut watcher = connect(station.addr, "", &[SUBPROTOCOLS[1]])
        .await
        .expect("connects");
    watcher.subscribe(7, "/tf", &json!({})).await;
    let mut bad = connect(station.addr, "", &[SUBPROTOCOLS[0]])
        .await
        .expect("connects");
    bad.subscribe(1, "/beeline/record", &json!({})).await;
    for (input, says) in [
        (Message::Text("{not json".into()), "not JSON"),
        (Message::Text("[1, 2]".into()), "\"op\""),
        (Message::Text(r#"{"op": "fly"}"#.into()), "unknown op \"fly\""),
        (Message::Text(r#"{"op": "setParameters", "parameters": [{"name": "mrac.gamma", "value": 1e-3}]}"#.into()), "operator token"),
        (Message::Text(r#"{"op": "getParameters"}"#.into()), "bad getParameters"),
        (Message::Text(r#"{"op": "subscribeConnectionGraph"}"#.into()), "not supported"),
        (Message::Text(r#"{"op": "subscribe", "subscriptions": [{"id": 1, "channelId": 2}]}"#.into()), "in use"),
        (Message::Text(r#"{"op": "subscribe", "subscriptions": [{"id": 9, "channelId": 99}]}"#.into()), "no channel 99"),
        (Message::Text(r#"{"op": "subscribe", "subscriptions": [{"id": 9, "channelId": 2, "rateHz": -1}]}"#.into()), "rateHz"),
        (Message::Text(r#"{"op": "subscribe"}"#.into()), "bad subscribe"),
        (Message::Binary(vec![1, 2, 3].into()), "binary client messages"),
    ] {
        bad.send_raw(input.clone()).await;
        let status = bad.next_status().await.unwrap_or_else(|| panic!("a status for {input:?}"));
        assert_eq!(status["level"], 2, "{status}");
        let message = status["message"].as_str().expect("a message");
        assert!(message.contains(says), "{input:?}: {message}");
    }
    // Both connections go on: the bad one still gets its record, the other its transform.
    let before = (bad.messages.len(), watcher.messages.len());
    assert!(bad.pump_for(Duration::from_millis(300)).await);
    assert!(watcher.pump_for(Duration::from_millis(300)).await);
    assert!(
        bad.messages.len() > before.0,
        "the bad client is still served"
    );
    assert!(
        watcher.messages.len() > before.1,
        "the other client is untouched"
    );
    assert!(watcher.statuses.is_empty(), "{:?}", watcher.statuses);
    // Unsubscribing stops the messages.
    bad.send(&json!({"op": "unsubscribe", "subscriptionIds": [1]}))
        .await;
    assert!(bad.pump_for(Duration::from_millis(200)).await);
    let stopped = bad.messages.len();
    assert!(bad.pump_for(Duration::from_millis(300)).await);
    assert_eq!(bad.messages.len(), stopped, "no messages after unsubscribe");
    station.stop().await;
}

/// The scene messages of subscription `id`, decoded.
fn scenes(c: &FoxgloveClient, id: u32) -> Vec<Value> {
    c.decoded(id, "/beeline/scene")
        .into_iter()
        .map(|(_, v)| v)
        .collect()
}

fn entity<'a>(scene: &'a Value, id: &str) -> Option<&'a Value> {
    scene["entities"]
        .as_array()
        .and_then(|a| a.iter().find(|e| e["id"] == id))
}

fn points(line_entity: &Value) -> Vec<[f64; 3]> {
    line_entity["lines"][0]["points"]
        .as_array()
        .expect("points")
        .iter()
        .map(|p| ["x", "y", "z"].map(|k| p[k].as_f64().expect("a coordinate")))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_scene_draws_the_vehicle_on_its_frame_the_geofence_in_force_and_the_missions_path() {
    let station = start(&test_config(4.0)).await;
    let mut c = connect(station.addr, "", &[SUBPROTOCOLS[0]])
        .await
        .expect("connects");
    let ch = c.channel("/beeline/scene").clone();
    assert_eq!(ch["schemaName"], "foxglove_msgs/msg/SceneUpdate");
    assert_eq!(ch["schema"], recorder::scene::scene_definition());
    c.subscribe(1, "/beeline/scene", &json!({})).await;
    assert!(c.pump_for(Duration::from_millis(1500)).await);
    assert!(c.statuses.is_empty(), "{:?}", c.statuses);
    let got = scenes(&c, 1);
    // 10 per flight second by default: 60 in 1.5 s at 4× real time.
    assert!(
        (40..=70).contains(&got.len()),
        "{} scenes in 1.5 s",
        got.len()
    );
    let first = &got[0];
    let vehicle = entity(first, "vehicle").expect("the vehicle");
    assert_eq!(vehicle["frame_id"], "body");
    assert_eq!(vehicle["frame_locked"], true);
    assert_eq!(
        vehicle["cubes"].as_array().map(Vec::len),
        Some(5),
        "body and four wings"
    );
    assert_eq!(
        vehicle["metadata"].as_array().map(Vec::len),
        Some(4),
        "each wing's drive"
    );
    // The geofence's twelve edges span the box in force.
    let status = request(&station, "GET", "/api/status", None, None)
        .await
        .json;
    let fence = entity(first, "geofence").expect("the geofence in the first message");
    assert_eq!(fence["frame_id"], "world");
    let corners = points(fence);
    assert_eq!(corners.len(), 24);
    for axis in 0..3 {
        let lo = corners
            .iter()
            .map(|p| p[axis])
            .fold(f64::INFINITY, f64::min);
        let hi = corners
            .iter()
            .map(|p| p[axis])
            .fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(
            [lo, hi],
            [
                status["geofence"]["min_m"][axis].as_f64().expect("min"),
                status["geofence"]["max_m"][axis].as_f64().expect("max")
            ],
            "axis {axis}"
        );
    }
    assert!(entity(first, "reference_path").is_some());
    // The vehicle alone in between.
    assert!(entity(&got[1], "geofence").is_none(), "{}", got[1]);

    // The mission changes: the scene draws its path.
    let circle = json!({"kind": "circle", "center_m": [0.0, 0.0, 0.1], "radius_m": 0.05,
        "rate_rad_s": 1.0, "phase_rad": 0.0, "yaw_rad": 0.0});
    let a = request(
        &station,
        "PUT",
        "/api/trajectory",
        Some(TOKEN),
        tests::json(&circle),
    )
    .await;
    assert_eq!(a.status, 200, "{}", a.text);
    let seen = c.messages.len();
    assert!(c.pump_for(Duration::from_millis(500)).await);
    let after = scenes(&c, 1);
    let path = after[after.len() - (c.messages.len() - seen)..]
        .iter()
        .rev()
        .find_map(|s| entity(s, "reference_path"))
        .map(points)
        .expect("the new path within 0.5 s");
    assert!(path.len() > 100);
    for p in &path {
        let r = p[0].hypot(p[1]);
        assert!(
            (r - 0.05).abs() < 1e-9 && (p[2] - 0.1).abs() < 1e-9,
            "{p:?}"
        );
    }
    station.stop().await;
}

fn value_of<'a>(values: &'a Value, name: &str) -> Option<&'a Value> {
    values["parameters"]
        .as_array()
        .and_then(|a| a.iter().find(|p| p["name"] == name))
        .map(|p| &p["value"])
}

/// `c`'s set (request `id`) was refused with a `status` error saying `says`, and the values in
/// force came back: the geofence ceiling unchanged at its default.
async fn set_refused(c: &mut FoxgloveClient, says: &[&str], id: &str) {
    let refusal = c.next_status().await.expect("a refusal");
    let message = refusal["message"].as_str().expect("a message");
    assert!(
        refusal["level"] == 2 && says.iter().all(|w| message.contains(w)),
        "{refusal}"
    );
    let back = c.next_op("parameterValues").await.expect("values back");
    assert_eq!(back["id"], id);
    assert_eq!(
        value_of(&back, "failsafe.geofence_z_max_m"),
        Some(&json!(0.6))
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn parameters_are_the_registry_and_only_the_operator_token_sets_them_through_patch_validation()
 {
    let station = start(&test_config(4.0)).await;
    let info = |c: &FoxgloveClient| c.server_info["capabilities"].clone();
    let mut watcher = connect(station.addr, "", &[SUBPROTOCOLS[1]])
        .await
        .expect("connects");
    assert_eq!(info(&watcher), json!(["parameters", "parametersSubscribe"]));
    // A wrong token is refused at the door.
    let refused = connect(station.addr, "?token=wrong", &[SUBPROTOCOLS[0]])
        .await
        .err();
    assert_eq!(refused, Some(401));

    // Get: every parameter of GET /api/params, with its value; floats typed float64.
    let rest = request(&station, "GET", "/api/params", None, None)
        .await
        .json;
    watcher
        .send(&json!({"op": "getParameters", "parameterNames": [], "id": "all"}))
        .await;
    let all = watcher.next_op("parameterValues").await.expect("values");
    assert_eq!(all["id"], "all");
    let listed = all["parameters"].as_array().expect("parameters");
    assert_eq!(listed.len(), rest.as_object().expect("an object").len());
    for p in listed {
        let name = p["name"].as_str().expect("a name");
        assert_eq!(p["value"], rest[name], "{name}");
        assert_eq!(p["type"] == "float64", p["value"].is_number(), "{p}");
    }
    watcher
        .send(&json!({"op": "subscribeParameterUpdates",
            "parameterNames": ["failsafe.geofence_z_max_m", "no.such"]}))
        .await;
    let warning = watcher.next_status().await.expect("a warning");
    assert!(
        warning["level"] == 1
            && warning["message"]
                .as_str()
                .is_some_and(|m| m.contains("no.such")),
        "{warning}"
    );

    // Set without the token: refused, the values in force sent back, nothing changed.
    let set = |value: Value, id: &str| {
        json!({"op": "setParameters", "id": id,
            "parameters": [{"name": "failsafe.geofence_z_max_m", "value": value, "type": "float64"}]})
    };
    watcher.send(&set(json!(0.8), "ro")).await;
    set_refused(&mut watcher, &["operator token"], "ro").await;

    // With the token: validated like PATCH (out of bounds refused, nothing changed) ...
    let mut operator = connect(station.addr, &format!("?token={TOKEN}"), &[SUBPROTOCOLS[0]])
        .await
        .expect("connects");
    let mut native = WsClient::connect(&station, "").await;
    operator.send(&set(json!(50.0), "far")).await;
    set_refused(&mut operator, &["failsafe.geofence_z_max_m", "10"], "far").await;
    // ... and a good value changes what the loop flies.
    let refusals = operator.statuses.len();
    operator.send(&set(json!(0.8), "up")).await;
    let done = operator
        .next_op("parameterValues")
        .await
        .expect("the new value");
    assert_eq!(done["id"], "up");
    assert_eq!(
        value_of(&done, "failsafe.geofence_z_max_m"),
        Some(&json!(0.8))
    );
    assert_eq!(operator.statuses.len(), refusals, "{:?}", operator.statuses);
    let status = request(&station, "GET", "/api/status", None, None)
        .await
        .json;
    assert_eq!(status["geofence"]["max_m"][2], 0.8, "the loop's geofence");
    // The native clients get the event, naming the Foxglove client; the subscriber its update.
    native.pump_for(Duration::from_millis(300)).await;
    let event = native
        .events
        .iter()
        .find(|e| matches!(e.kind, protocol::EventKind::ParamsChanged { .. }))
        .expect("a params_changed event");
    assert!(event.who.starts_with("foxglove#"), "{}", event.who);
    let update = watcher.next_op("parameterValues").await.expect("an update");
    assert!(update.get("id").is_none(), "{update}");
    assert_eq!(
        value_of(&update, "failsafe.geofence_z_max_m"),
        Some(&json!(0.8))
    );
    both_sets_are_answered(
        &mut operator,
        [set(json!(0.7), "first"), set(json!(0.75), "second")],
    )
    .await;
    // Booleans and choices are set by value, without a type.
    operator
        .send(&json!({"op": "setParameters", "id": "b", "parameters": [
            {"name": "ekf.drag_torque_input", "value": true},
            {"name": "ekf.latency_mode", "value": "extrapolate"}]}))
        .await;
    let done = operator
        .next_op("parameterValues")
        .await
        .expect("the new values");
    assert_eq!(value_of(&done, "ekf.drag_torque_input"), Some(&json!(true)));
    assert_eq!(
        value_of(&done, "ekf.latency_mode"),
        Some(&json!("extrapolate"))
    );
    control_is_given_up_when_the_client_leaves(&station, operator).await;
    station.stop().await;
}

/// Every set with an id is answered with the values in force under that id, even the second of
/// `sets` (ids `first` and `second`), sent while the first is still being applied (refused then,
/// with those values).
async fn both_sets_are_answered(operator: &mut FoxgloveClient, sets: [Value; 2]) {
    operator.send_together(&sets).await;
    let seen = operator.statuses.len();
    let answered: std::collections::BTreeSet<String> = [
        operator.next_op("parameterValues").await,
        operator.next_op("parameterValues").await,
    ]
    .into_iter()
    .map(|v| v.expect("an answer")["id"].to_string())
    .collect();
    assert_eq!(
        answered,
        ["\"first\"".to_owned(), "\"second\"".to_owned()].into()
    );
    assert!(
        operator.statuses[seen..].iter().all(|s| s["message"]
            .as_str()
            .is_some_and(|m| m.contains("still being applied"))),
        "{:?}",
        &operator.statuses[seen..]
    );
}

/// Setting parameters took control (one operator in control); the client's going away gives
/// it up.
async fn control_is_given_up_when_the_client_leaves(
    station: &server::serve::Station,
    client: FoxgloveClient,
) {
    let holder = |c: &Value| c["holder"].clone();
    let control = request(station, "GET", "/api/control", None, None)
        .await
        .json;
    assert!(
        holder(&control)["who"]
            .as_str()
            .is_some_and(|w| w.starts_with("foxglove#")),
        "{control}"
    );
    drop(client);
    let mut freed = false;
    for _ in 0..100 {
        let control = request(station, "GET", "/api/control", None, None)
            .await
            .json;
        if holder(&control).is_null() {
            freed = true;
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    assert!(
        freed,
        "a Foxglove client that went away still holds control"
    );
}

/// The panels of a Foxglove layout: the mosaic's leaves.
fn leaves(node: &Value, out: &mut Vec<String>) {
    match node {
        Value::String(id) => out.push(id.clone()),
        Value::Object(o) => {
            for side in ["first", "second"] {
                leaves(&o[side], out);
            }
        }
        other => panic!("a layout node that is neither a panel nor a split: {other}"),
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_shipped_layout_shows_only_advertised_topics_and_fields_their_schemas_have() {
    let station = start(&test_config(4.0)).await;
    let c = connect(station.addr, "", &[SUBPROTOCOLS[0]])
        .await
        .expect("connects");
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/foxglove/beeline-layout.json"
    );
    let layout: Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("the layout")).expect("JSON");
    let configs = layout["configById"].as_object().expect("configById");
    let mut panels = Vec::new();
    leaves(&layout["layout"], &mut panels);
    panels.sort();
    let mut configured: Vec<String> = configs.keys().cloned().collect();
    configured.sort();
    assert_eq!(panels, configured, "every panel placed once and configured");
    let kinds: Vec<&str> = panels.iter().filter_map(|p| p.split('!').next()).collect();
    for kind in ["3D", "Plot", "RosOut"] {
        assert!(kinds.contains(&kind), "a {kind} panel: {kinds:?}");
    }
    let schema_of = |topic: &str| {
        let ch = c.channel(topic);
        tests::foxglove::Schema::parse(
            ch["schemaName"].as_str().expect("a name"),
            ch["schema"].as_str().expect("a schema"),
        )
    };
    let mut plotted = Vec::new();
    for (id, config) in configs {
        if id.starts_with("3D!") {
            assert_eq!(config["followTf"], "world");
            assert!(
                config["cameraState"]["near"].as_f64().expect("near") <= 0.005,
                "a 14-mm robot"
            );
            let topics = config["topics"].as_object().expect("topics");
            for topic in [
                "/beeline/scene",
                "/beeline/pose",
                "/beeline/reference",
                "/tf",
            ] {
                assert_eq!(topics[topic]["visible"], true, "{topic}");
            }
            for topic in topics.keys() {
                let _ = c.channel(topic);
            }
        } else if id.starts_with("Plot!") {
            for p in config["paths"].as_array().expect("paths") {
                let value = p["value"].as_str().expect("a message path");
                let (topic, fields) = value.split_once('.').expect("topic.field");
                let fields: Vec<&str> = fields.split('.').collect();
                let ty = schema_of(topic).field_type(&fields);
                assert!(
                    ty.as_deref().is_some_and(|t| t.starts_with("float")),
                    "{value}: {ty:?}"
                );
                plotted.push(value.to_owned());
            }
        } else if id.starts_with("RosOut!") {
            let topic = config["topicToRender"].as_str().expect("a topic");
            assert_eq!(c.channel(topic)["schemaName"], "foxglove_msgs/msg/Log");
        }
    }
    for wanted in [
        "/beeline/record.position_m.x",
        "/beeline/record.reference_m.x",
        "/beeline/record.adaptive_force_n.z",
        "/beeline/record.attitude_rpy_rad.roll",
        "/beeline/record.desired_rpy_rad.roll",
    ] {
        assert!(plotted.iter().any(|p| p == wanted), "{wanted} is plotted");
    }
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_foxglove_client_that_stops_reading_skips_and_slows_neither_the_loop_nor_other_clients() {
    let station = start(&test_config(4.0)).await;
    let mut native = WsClient::connect(&station, "?rate_hz=2000&history=false").await;
    let mut slow = connect(station.addr, "?rate_hz=2000", &[SUBPROTOCOLS[1]])
        .await
        .expect("connects");
    for (id, topic) in ["/beeline/record", "/beeline/pose", "/tf", "/beeline/scene"]
        .into_iter()
        .enumerate()
    {
        slow.subscribe(u32::try_from(id).expect("small"), topic, &json!({}))
            .await;
    }
    let drops_before = station.hub.status().timing.telemetry_drops_total;
    // `slow` reads nothing for 5 s (about 20 MB of messages at 4× real time) ...
    let t_sleep = tokio::time::Instant::now();
    while t_sleep.elapsed() < Duration::from_secs(5) {
        native.pump_for(Duration::from_millis(100)).await;
    }
    // ... then reads on: told it skipped, still connected, the record it got in tick order.
    assert!(
        slow.pump_for(Duration::from_millis(1500)).await,
        "still open"
    );
    assert!(
        slow.statuses.iter().any(|s| s["level"] == 1
            && s["message"]
                .as_str()
                .is_some_and(|m| m.contains("too slowly"))),
        "{:?}",
        slow.statuses
    );
    // Each warning replaces the one before in a viewer: one id, one text.
    let warnings: std::collections::BTreeSet<String> =
        slow.statuses.iter().map(ToString::to_string).collect();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(
        slow.statuses
            .iter()
            .all(|s| s["id"] == "beeline.slow_client"),
        "{:?}",
        slow.statuses
    );
    let ticks: Vec<u64> = slow
        .decoded(0, "/beeline/record")
        .iter()
        .map(|(_, r)| r["tick"].as_u64().expect("a tick"))
        .collect();
    assert!(ticks.windows(2).all(|w| w[1] > w[0]), "in order");
    assert!(
        ticks.windows(2).any(|w| w[1] > w[0] + 1000),
        "a gap where it skipped"
    );
    // The native client saw every tick meanwhile; the loop dropped nothing.
    assert!(
        native
            .samples
            .windows(2)
            .all(|w| w[1].tick == w[0].tick + 1)
    );
    assert_eq!(native.skipped, 0);
    assert_eq!(
        station.hub.status().timing.telemetry_drops_total,
        drops_before
    );
    station.stop().await;
}
