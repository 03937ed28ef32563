//! The Foxglove WebSocket endpoint (`/foxglove`) against a client written from the protocol's
//! spec (`tests::foxglove`): either subprotocol connects and gets `serverInfo` then `advertise`
//! of the recorder's channels and schemas; subscriptions get Message Data frames, decoded with
//! the advertised `ros2msg` schemas alone, time-stamped in order, at the rate asked for; a client
//! offering neither subprotocol is refused with a clear HTTP error; garbage and unknown ops get
//! a `status` error and close nothing.

use std::time::Duration;

use serde_json::json;
use server::api::foxglove::SUBPROTOCOLS;
use tests::foxglove::connect;
use tests::{start, test_config};
use tokio_tungstenite::tungstenite::Message;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn either_subprotocol_gets_the_recorders_channels_decoded_from_their_schemas_at_their_rate() {
    let station = start(&test_config(4.0)).await;
    for subprotocol in SUBPROTOCOLS {
        // A client offering several picks the one the server knows.
        let mut c = connect(station.addr, "", &["x-unknown", subprotocol])
            .await
            .expect("connects");
        assert_eq!(c.subprotocol, subprotocol);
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
        (Message::Text(r#"{"op": "setParameters", "parameters": []}"#.into()), "not supported"),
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
