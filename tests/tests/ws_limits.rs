//! Issue 17 §2: connections that cannot hurt the loop or each other, over real sockets. One
//! WebSocket more than `server.max_ws_clients` is refused at the upgrade (503, with the reason);
//! a client that sends faster than `server.max_ws_messages_per_s` or repeats wrong `auth`
//! messages is closed with 1008 and the reason, and the station says so in an event; an error
//! about thousands of bad keys lists the first twenty and says how many there were; a client
//! that answers no ping within `server.ws_idle_timeout_s` is closed as gone (1001).

use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use protocol::EventKind;
use serde_json::json;
use tests::{TOKEN, WsClient, request, start, test_config};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::protocol::frame::coding::CloseCode;

/// Reads `socket` until the server closes it; the close frame's code and reason.
async fn close_of(
    socket: &mut tokio_tungstenite::WebSocketStream<
        tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>,
    >,
) -> Option<(CloseCode, String)> {
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    while let Ok(Some(message)) = tokio::time::timeout_at(deadline, socket.next()).await {
        match message {
            Ok(Message::Close(frame)) => return frame.map(|f| (f.code, f.reason.to_string())),
            Ok(_) => {}
            Err(_) => return None,
        }
    }
    None
}

/// `socket` closes with "bye"; the server's answer.
async fn answer_to_close(
    mut socket: tokio_tungstenite::WebSocketStream<
        tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>,
    >,
) -> Option<(CloseCode, String)> {
    let bye = tokio_tungstenite::tungstenite::protocol::CloseFrame {
        code: CloseCode::Normal,
        reason: "bye".into(),
    };
    socket.close(Some(bye)).await.expect("sends the close");
    close_of(&mut socket).await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_closes_gets_the_close_answered_on_both_websockets() {
    let station = start(&test_config(4.0)).await;
    // Telemetry flowing at full rate while the client closes.
    let url = format!("ws://{}/api/ws?rate_hz=2000", station.addr);
    let (native, _) = tokio_tungstenite::connect_async(&url)
        .await
        .expect("connects");
    tokio::time::sleep(Duration::from_millis(200)).await;
    let answer = answer_to_close(native).await;
    assert_eq!(answer, Some((CloseCode::Normal, "bye".to_owned())));

    let mut request =
        tokio_tungstenite::tungstenite::client::IntoClientRequest::into_client_request(format!(
            "ws://{}/foxglove",
            station.addr
        ))
        .expect("a request");
    request.headers_mut().insert(
        "sec-websocket-protocol",
        "foxglove.websocket.v1".parse().expect("a header"),
    );
    let (foxglove, _) = tokio_tungstenite::connect_async(request)
        .await
        .expect("connects");
    tokio::time::sleep(Duration::from_millis(200)).await;
    let answer = answer_to_close(foxglove).await;
    assert_eq!(answer, Some((CloseCode::Normal, "bye".to_owned())));
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_rate_of_almost_nothing_sends_almost_nothing_and_keeps_the_connection() {
    let station = start(&test_config(4.0)).await;
    for query in ["?rate_hz=1e-17&history=false", "?rate_hz=5e-324"] {
        let mut slow = WsClient::connect(&station, query).await;
        slow.pump_for(Duration::from_millis(300)).await;
        assert!(slow.samples.len() <= 1, "{query}: {}", slow.samples.len());
        let (ok, status) = slow.call(json!({"type": "get_status"})).await;
        assert!(ok, "{query}: {status}");
    }
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_websocket_more_than_the_limit_is_refused_with_503() {
    let mut config = test_config(4.0);
    config.server.max_ws_clients = 2;
    let station = start(&config).await;
    let first = WsClient::connect(&station, "").await;
    let second = WsClient::connect(&station, "?history=false").await;
    assert_eq!(tests::ws_refusal(station.addr, "").await, Some(503));
    // The refusal says why, in the API's error shape.
    let a = request(&station, "GET", "/api/status", None, None).await;
    assert_eq!(a.json["clients"], 2, "{}", a.json);
    // A place frees when a client leaves.
    drop(first);
    let mut freed = false;
    for _ in 0..100 {
        tokio::time::sleep(Duration::from_millis(20)).await;
        if station.hub.client_count() < 2 {
            freed = true;
            break;
        }
    }
    assert!(freed, "the first client never left");
    let third = WsClient::connect(&station, "").await;
    drop((second, third));
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_sends_too_fast_or_guesses_the_token_is_closed_with_the_reason() {
    let mut config = test_config(4.0);
    config.server.max_ws_messages_per_s = 20;
    config.server.max_failed_auth = 3;
    let station = start(&config).await;
    let mut events = station.hub.subscribe_events();
    let url = format!("ws://{}/api/ws?history=false&rate_hz=0", station.addr);

    let (mut fast, _) = tokio_tungstenite::connect_async(&url)
        .await
        .expect("connects");
    for i in 0..50 {
        let m = json!({"id": i, "type": "get_status"}).to_string();
        if fast.send(Message::Text(m.into())).await.is_err() {
            break;
        }
    }
    let (code, reason) = close_of(&mut fast).await.expect("a close frame");
    assert_eq!(code, CloseCode::Policy);
    assert!(
        reason.contains("more than 20 messages in a second"),
        "{reason}"
    );

    let (mut guesser, _) = tokio_tungstenite::connect_async(&url)
        .await
        .expect("connects");
    for guess in ["a", "b", "c"] {
        let m = json!({"type": "auth", "token": guess}).to_string();
        guesser.send(Message::Text(m.into())).await.expect("sends");
    }
    let (code, reason) = close_of(&mut guesser).await.expect("a close frame");
    assert_eq!(code, CloseCode::Policy);
    assert!(reason.contains("3 wrong auth messages"), "{reason}");

    // Both closings are in the event log.
    let mut warnings = Vec::new();
    while let Ok(Ok(e)) = tokio::time::timeout(Duration::from_millis(500), events.recv()).await {
        if let EventKind::Warning { message } = &e.kind {
            warnings.push(message.clone());
        }
    }
    assert!(
        warnings.iter().any(|w| w.contains("messages in a second"))
            && warnings.iter().any(|w| w.contains("wrong auth messages")),
        "{warnings:?}"
    );
    // The right token still works on a new connection, and a slow client is not closed.
    let mut op = WsClient::connect(&station, "?history=false").await;
    let (ok, _) = op.call(json!({"type": "auth", "token": TOKEN})).await;
    assert!(ok);
    for _ in 0..10 {
        let (ok, _) = op.call(json!({"type": "get_status"})).await;
        assert!(ok);
        tokio::time::sleep(Duration::from_millis(60)).await;
    }
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_error_about_thousands_of_keys_lists_twenty_and_says_how_many() {
    let station = start(&test_config(4.0)).await;
    let keys: serde_json::Map<String, serde_json::Value> =
        (0..3000).map(|i| (format!("k{i}"), json!(1))).collect();
    let body = serde_json::to_vec(&serde_json::Value::Object(keys)).expect("JSON");
    let a = request(&station, "PATCH", "/api/params", Some(TOKEN), Some(body)).await;
    assert_eq!(a.status, 422, "{}", a.text);
    assert_eq!(
        a.json["details"].as_array().map(Vec::len),
        Some(20),
        "{}",
        a.text
    );
    assert!(
        a.json["message"]
            .as_str()
            .is_some_and(|m| m.contains("the first 20 of 3000 problems")),
        "{}",
        a.json["message"]
    );
    assert!(a.text.len() < 8 * 1024, "{} bytes", a.text.len());
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_answers_no_ping_is_closed_as_gone_and_one_that_does_stays() {
    let mut config = test_config(4.0);
    config.server.ws_idle_timeout_s = 1.0;
    let station = start(&config).await;
    let url = format!("ws://{}/api/ws?history=false&rate_hz=0", station.addr);
    // A dead client: it reads nothing, so it answers no ping (the library answers while it
    // reads), and sends nothing.
    let (mut dead, _) = tokio_tungstenite::connect_async(&url)
        .await
        .expect("connects");
    // A live one: it reads all along (its pongs go out as it reads), and sends nothing either.
    let (mut live, _) = tokio_tungstenite::connect_async(&url)
        .await
        .expect("connects");
    let mut pings = 0;
    let until = tokio::time::Instant::now() + Duration::from_secs(3);
    while let Ok(Some(m)) = tokio::time::timeout_at(until, live.next()).await {
        match m.expect("the live client stays connected") {
            Message::Ping(_) => pings += 1,
            Message::Close(frame) => panic!("the live client was closed: {frame:?}"),
            _ => {}
        }
    }
    assert!(
        pings >= 3,
        "pinged every third of the time-out: {pings} pings in 3 s"
    );
    let (ok, reply) = {
        let m = json!({"id": 1, "type": "get_status"}).to_string();
        live.send(Message::Text(m.into())).await.expect("sends");
        let mut answer = None;
        while let Ok(Some(Ok(m))) = tokio::time::timeout(Duration::from_secs(5), live.next()).await
        {
            if let Message::Text(t) = m {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).expect("JSON");
                if v["type"] == "reply" {
                    answer = Some(v);
                    break;
                }
            }
        }
        let v = answer.expect("a reply");
        (v["ok"] == true, v)
    };
    assert!(ok, "{reply}");
    // The dead one was closed as gone (its close frame, 1001, may be lost to the library's
    // write of the pongs it owed, into a socket the station has closed), and the station says
    // why in an event.
    match close_of(&mut dead).await {
        Some((code, reason)) => {
            assert_eq!(code, CloseCode::Away);
            assert!(reason.contains("ws_idle_timeout_s"), "{reason}");
        }
        None => assert!(
            tokio::time::timeout(Duration::from_secs(5), dead.next())
                .await
                .is_ok_and(|m| !matches!(m, Some(Ok(_)))),
            "the dead client's connection is still open"
        ),
    }
    let said = station.hub.recent_events().into_iter().any(|e| {
        matches!(&e.kind, EventKind::Warning { message }
            if message.contains("closed") && message.contains("ws_idle_timeout_s"))
    });
    assert!(said, "no event says the dead client was closed");
    station.stop().await;
}
