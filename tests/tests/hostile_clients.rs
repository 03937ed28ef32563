//! Issue 17 §2: hostile clients over a real socket, where the station sees the client's address
//! and headers.
//!
//! Wrong operator tokens over REST, per address: after
//! `server.rest_auth_backoff_after` wrong tokens in a row the address is answered 429 with
//! `Retry-After` — even with the right token — for a back-off that doubles with each lock-out;
//! each lock-out is an event; a request without a token is not a guess; the right token after
//! the back-off works and starts the count afresh. A request under a DNS name the station does
//! not serve (DNS rebinding) and a WebSocket upgrade from another origin's page get 403.

use std::time::Duration;

use protocol::EventKind;
use tests::{TOKEN, start, test_config};
use tokio::io::{AsyncReadExt, AsyncWriteExt};

/// `PUT /api/mode` with `token` (none: no header); the status, the `Retry-After` header and the
/// body.
async fn put_mode(
    addr: std::net::SocketAddr,
    token: Option<&str>,
) -> (u16, Option<String>, String) {
    let body = r#"{"controller":"mrac","estimator":"ekf"}"#;
    let auth = token.map_or_else(String::new, |t| format!("authorization: Bearer {t}\r\n"));
    let request = format!(
        "PUT /api/mode HTTP/1.1\r\nhost: {addr}\r\n{auth}content-type: application/json\r\n\
         content-length: {}\r\nconnection: close\r\n\r\n{body}",
        body.len()
    );
    let (status, answer) = exchange(addr, &request).await;
    let retry = answer.lines().find_map(|l| {
        l.to_ascii_lowercase()
            .strip_prefix("retry-after:")
            .map(|v| v.trim().to_owned())
    });
    let body = answer
        .split("\r\n\r\n")
        .nth(1)
        .unwrap_or_default()
        .to_owned();
    (status, retry, body)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn wrong_tokens_in_a_row_earn_a_doubling_backoff_that_the_right_one_waits_out() {
    let mut config = test_config(4.0);
    config.server.rest_auth_backoff_after = 3;
    let station = start(&config).await;
    let mut events = station.hub.subscribe_events();
    let addr = station.addr;

    // No token: not a guess, never counted.
    for _ in 0..5 {
        assert_eq!(put_mode(addr, None).await.0, 401);
    }
    for _ in 0..3 {
        assert_eq!(put_mode(addr, Some("wrong-token-1")).await.0, 401);
    }
    // Locked out: even the right token waits.
    let (status, retry, body) = put_mode(addr, Some(TOKEN)).await;
    assert_eq!(status, 429, "{body}");
    assert_eq!(retry.as_deref(), Some("1"), "{body}");
    let json: serde_json::Value = serde_json::from_str(&body).expect("the error shape");
    assert_eq!(json["code"], "too_many_attempts");
    assert_eq!(json["retry_after_s"], 1);
    let mut warned = false;
    while let Ok(Ok(e)) = tokio::time::timeout(Duration::from_millis(300), events.recv()).await {
        if let EventKind::Warning { message } = &e.kind {
            warned |= message.contains("3 wrong operator tokens in a row");
        }
    }
    assert!(warned, "the lock-out is an event");

    // After the back-off, three more wrong ones lock out for twice as long.
    tokio::time::sleep(Duration::from_millis(1100)).await;
    for _ in 0..3 {
        assert_eq!(put_mode(addr, Some("wrong-token-2")).await.0, 401);
    }
    let (status, retry, _) = put_mode(addr, Some("wrong-token-3")).await;
    assert_eq!((status, retry.as_deref()), (429, Some("2")));

    // The right token after the back-off works and forgives the run.
    tokio::time::sleep(Duration::from_millis(2100)).await;
    assert_eq!(put_mode(addr, Some(TOKEN)).await.0, 200);
    for _ in 0..2 {
        assert_eq!(put_mode(addr, Some("wrong-token-4")).await.0, 401);
    }
    assert_eq!(put_mode(addr, Some(TOKEN)).await.0, 200);
    station.stop().await;
}

/// Sends `request` on a new connection and reads the answer to its end; the status and the
/// whole answer.
async fn exchange(addr: std::net::SocketAddr, request: &str) -> (u16, String) {
    let mut tcp = tokio::net::TcpStream::connect(addr)
        .await
        .expect("connects");
    tcp.write_all(request.as_bytes()).await.expect("writes");
    let mut answer = String::new();
    tcp.read_to_string(&mut answer).await.expect("reads");
    let status = answer
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .expect("a status line");
    (status, answer)
}

/// `GET path` with `headers`; the status and body.
async fn get_with(addr: std::net::SocketAddr, path: &str, headers: &str) -> (u16, String) {
    let request = format!("GET {path} HTTP/1.1\r\n{headers}connection: close\r\n\r\n");
    let (status, answer) = exchange(addr, &request).await;
    (
        status,
        answer
            .split("\r\n\r\n")
            .nth(1)
            .unwrap_or_default()
            .to_owned(),
    )
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_foreign_host_or_a_foreign_pages_websocket_is_refused() {
    let mut config = test_config(4.0);
    config.server.allowed_hosts = vec!["Station.Lab".to_owned()];
    config.server.allowed_origins = vec!["http://dev.lab:5173".to_owned()];
    let station = start(&config).await;
    let addr = station.addr;
    let ok = |host: &str| format!("host: {host}\r\n");
    assert_eq!(
        get_with(addr, "/api/status", &ok(&addr.to_string()))
            .await
            .0,
        200
    );
    assert_eq!(get_with(addr, "/api/status", &ok("localhost")).await.0, 200);
    assert_eq!(
        get_with(addr, "/api/status", &ok("station.lab:8080"))
            .await
            .0,
        200
    );
    // DNS rebinding: a page of evil.example reaching the station under that name.
    let (status, body) = get_with(addr, "/api/status", &ok("evil.example:8080")).await;
    assert_eq!(status, 403, "{body}");
    assert!(
        body.contains("forbidden") && body.contains("evil.example"),
        "{body}"
    );
    // A hostile page's WebSocket: refused before the upgrade; the station's own page and an
    // allowed origin are not.
    let upgrade = |origin: &str| {
        format!(
            "host: {addr}\r\norigin: {origin}\r\nupgrade: websocket\r\nconnection: Upgrade\r\n\
             sec-websocket-version: 13\r\nsec-websocket-key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
        )
    };
    let (status, body) = get_with(addr, "/api/ws", &upgrade("http://evil.example")).await;
    assert_eq!(status, 403, "{body}");
    assert!(body.contains("http://evil.example"), "{body}");
    // /foxglove the same, and Foxglove's web app (server.foxglove_origins) too.
    let foxglove = |origin: &str| {
        format!(
            "{}sec-websocket-protocol: foxglove.websocket.v1\r\n",
            upgrade(origin)
        )
    };
    let (status, body) = get_with(addr, "/foxglove", &foxglove("http://evil.example")).await;
    assert_eq!(status, 403, "{body}");
    let accepted = [
        ("/api/ws", upgrade(&format!("http://{addr}"))),
        ("/api/ws", upgrade("http://dev.lab:5173")),
        ("/foxglove", foxglove("https://app.foxglove.dev")),
        ("/foxglove", foxglove(&format!("http://{addr}"))),
    ];
    for (path, headers) in accepted {
        let mut tcp = tokio::net::TcpStream::connect(addr)
            .await
            .expect("connects");
        let request = format!("GET {path} HTTP/1.1\r\n{headers}\r\n");
        tcp.write_all(request.as_bytes()).await.expect("writes");
        let mut head = [0_u8; 12];
        tcp.read_exact(&mut head).await.expect("a status line");
        assert_eq!(&head, b"HTTP/1.1 101", "{path}: {headers}");
    }
    station.stop().await;
}

/// Writes `head` then trickles `trickle` one byte every 200 ms; what the station answered
/// (empty: it closed without an answer) once it closed the connection, and whether it closed
/// before the trickle was done.
async fn trickle(addr: std::net::SocketAddr, head: &str, trickle: &[u8]) -> (String, bool) {
    let mut tcp = tokio::net::TcpStream::connect(addr)
        .await
        .expect("connects");
    tcp.write_all(head.as_bytes())
        .await
        .expect("writes the head");
    let (mut read, mut write) = tcp.into_split();
    let bytes = trickle.to_vec();
    let writer = tokio::spawn(async move {
        for b in bytes {
            tokio::time::sleep(Duration::from_millis(200)).await;
            if write.write_all(&[b]).await.is_err() {
                return true; // the station closed first
            }
        }
        false
    });
    let mut answer = Vec::new();
    let _ = tokio::time::timeout(Duration::from_mins(1), read.read_to_end(&mut answer)).await;
    let closed_early = !writer.is_finished() || writer.await.unwrap_or(false);
    (String::from_utf8_lossy(&answer).into_owned(), closed_early)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_client_that_trickles_its_headers_or_its_body_is_dropped_before_it_is_done() {
    let mut config = test_config(4.0);
    config.server.header_read_timeout_s = 1.0;
    config.server.request_timeout_s = 1.0;
    let station = start(&config).await;
    let addr = station.addr;
    // A slowloris: a header byte every 200 ms (14 lines, 30 s of them); dropped after a second.
    let head = format!("GET /api/status HTTP/1.1\r\nhost: {addr}\r\n");
    let headers = "x-slow: 1\r\n".repeat(14);
    let (answer, early) = trickle(addr, &head, headers.as_bytes()).await;
    assert!(
        early,
        "the connection outlived its headers' deadline: {answer:?}"
    );
    assert!(!answer.contains("200 OK"), "{answer}");
    // A body of 100 bytes, a byte every 200 ms: 408 after a second, the connection closed.
    let body_head = format!(
        "PUT /api/mode HTTP/1.1\r\nhost: {addr}\r\nauthorization: Bearer {TOKEN}\r\n\
         content-type: application/json\r\ncontent-length: 100\r\n\r\n"
    );
    let (answer, early) = trickle(addr, &body_head, &[b' '; 100]).await;
    assert!(answer.starts_with("HTTP/1.1 408"), "{answer}");
    let lower = answer.to_ascii_lowercase();
    assert!(
        lower.contains("connection: close") && lower.contains("content-type: application/json"),
        "{answer}"
    );
    assert!(answer.contains(r#""code":"request_timeout""#), "{answer}");
    assert!(early, "answered only once the body was done");
    // The station answers everyone else meanwhile and after.
    let status = tests::http1::http(addr, TOKEN, "GET", "/api/status", None);
    assert!(matches!(status, Some((200, _))), "{status:?}");
    station.stop().await;
}
