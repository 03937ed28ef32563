//! Shared helpers for Beeline's end-to-end tests (see `tests/tests/`): scratch folders, an
//! in-process ground station, HTTP requests through the router, and a WebSocket client.

pub mod browser;
pub mod foxglove;
pub mod http1;

use std::path::{Path, PathBuf};
use std::time::Duration;

use axum::body::Body;
use axum::http::{Request, StatusCode};
use controller::flight::FlightState;
use futures_util::{SinkExt, StreamExt};
use protocol::telemetry::decode_frame;
use protocol::{ServerMessage, TelemetrySample};
use server::config::{Overrides, ServerConfig};
use server::serve::Station;
use tokio_tungstenite::tungstenite::Message;
use tower::ServiceExt;

/// Queues `command` for the loop's next tick as the hub does: offered under `id`, expiring in a
/// minute.
///
/// # Panics
/// When the command queue is full.
pub fn queue_command(
    channels: &server::flight_loop::LoopChannels,
    id: u64,
    command: server::flight_loop::LoopCommand,
) {
    channels.offer(id);
    let expires_ns = channels.mono_ns() + 60_000_000_000;
    let envelope = server::flight_loop::Envelope {
        id,
        expires_ns,
        command,
    };
    assert!(
        channels.commands.push(envelope).is_ok(),
        "the command queue is full"
    );
}

/// The operator token of test stations.
pub const TOKEN: &str = "test-operator-token";

/// A fresh, empty folder under the system's temporary directory for one test, removed with
/// everything in it when the value is dropped (also when the test fails), so that test runs
/// do not fill the disk.
#[derive(Debug)]
pub struct ScratchDir(PathBuf);

impl ScratchDir {
    /// The folder's path.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.0
    }
}

impl std::ops::Deref for ScratchDir {
    type Target = Path;

    fn deref(&self) -> &Path {
        &self.0
    }
}

impl AsRef<Path> for ScratchDir {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for ScratchDir {
    fn drop(&mut self) {
        // Best effort: a file still open elsewhere must not turn a passing test into a panic.
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A fresh, empty [`ScratchDir`] named for one test (and this process).
///
/// # Panics
/// When the folder cannot be created.
#[must_use]
pub fn scratch_dir(name: &str) -> ScratchDir {
    let dir = std::env::temp_dir().join(format!("beeline-{name}-{}", std::process::id()));
    if dir.exists() {
        std::fs::remove_dir_all(&dir).expect("clear the scratch folder");
    }
    std::fs::create_dir_all(&dir).expect("create the scratch folder");
    ScratchDir(dir)
}

/// A dashboard folder that does not exist (the station then serves its "not built" page).
#[must_use]
pub fn no_dashboard_dir() -> PathBuf {
    std::env::temp_dir().join("beeline-no-dashboard-here")
}

/// Whether this build of the station embeds the dashboard (`cargo xtask test` builds it first).
/// Under CI a test that needs it fails without it; elsewhere it says it skips, and why.
///
/// # Panics
/// Under CI, when the dashboard is not embedded.
#[must_use]
pub fn dashboard_embedded(test: &str) -> bool {
    if server::api::dashboard::embedded() {
        return true;
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "{test}: this build does not embed the dashboard, and CI must run this test \
         (`cargo xtask test` builds and embeds it)"
    );
    eprintln!(
        "\n*** SKIPPED {test}: the dashboard is not embedded in this build (run `cargo xtask test`) ***\n"
    );
    false
}

/// The configuration of a test station: loopback on a free port, the test token, paced at
/// `speed`× real time without spinning, real-time priority and pinning (tests share the cores).
#[must_use]
pub fn test_config(speed: f64) -> ServerConfig {
    let mut c = ServerConfig::builtin();
    "127.0.0.1:0".clone_into(&mut c.server.addr);
    c.server.token = Some(TOKEN.to_owned());
    c.server.dashboard_dir = None;
    c.flight_loop.speed = speed;
    c.flight_loop.spin_window_us = 0.0;
    c.flight_loop.realtime_priority = false;
    c.flight_loop.pin_core = false;
    c.flight_loop.preflight_s = 0.0;
    c.server.track_runs = false;
    // Tests that record say where (a scratch folder); the others leave no files behind.
    c.recording.enabled = false;
    c
}

/// Starts an in-process station from `config`.
///
/// # Panics
/// When it cannot start.
pub async fn start(config: &ServerConfig) -> Station {
    let resolved = config
        .resolve(&Overrides::default())
        .expect("test configuration resolves");
    Station::start(&resolved).await.expect("station starts")
}

/// The answer to one in-process request.
#[derive(Debug)]
pub struct Answer {
    /// HTTP status.
    pub status: StatusCode,
    /// The `content-type` header.
    pub content_type: String,
    /// The body as JSON (`Null` when it is not JSON).
    pub json: serde_json::Value,
    /// The body as text.
    pub text: String,
    /// Every header.
    pub headers: axum::http::HeaderMap,
}

/// The station's router over its hub, with the embedded dashboard and the default limits and
/// origins, for requests in-process.
pub fn router(station: &Station) -> axum::Router {
    server::api::app(
        station.hub.clone(),
        server::api::DashboardSource::Embedded,
        server::api::limits::ConnectionLimits::default(),
        server::api::origins::AllowedOrigins::default(),
    )
}

/// Sends one request through the station's router (in-process, no socket).
///
/// # Panics
/// When the router fails (it never should: errors are answers).
pub async fn request(
    station: &Station,
    method: &str,
    path: &str,
    token: Option<&str>,
    body: Option<Vec<u8>>,
) -> Answer {
    let app = router(station);
    let mut b = Request::builder().method(method).uri(path);
    if let Some(t) = token {
        b = b.header("authorization", format!("Bearer {t}"));
    }
    let request = match body {
        Some(bytes) => b
            .header("content-type", "application/json")
            .body(Body::from(bytes)),
        None => b.body(Body::empty()),
    }
    .expect("valid request");
    let response = app.oneshot(request).await.expect("the router answers");
    let status = response.status();
    let headers = response.headers().clone();
    let content_type = response
        .headers()
        .get("content-type")
        .and_then(|v| v.to_str().ok())
        .unwrap_or_default()
        .to_owned();
    let bytes = axum::body::to_bytes(response.into_body(), 16 * 1024 * 1024)
        .await
        .expect("body");
    let text = String::from_utf8_lossy(&bytes).into_owned();
    let json = serde_json::from_slice(&bytes).unwrap_or(serde_json::Value::Null);
    Answer {
        status,
        content_type,
        json,
        text,
        headers,
    }
}

/// A JSON body.
#[must_use]
pub fn json(v: &serde_json::Value) -> Option<Vec<u8>> {
    Some(v.to_string().into_bytes())
}

/// A test client's WebSocket.
pub(crate) type Socket =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// The next message on `socket`; `None` when it closed, failed or was silent for 20 s.
pub(crate) async fn next_message(socket: &mut Socket) -> Option<Message> {
    tokio::time::timeout(Duration::from_secs(20), socket.next())
        .await
        .ok()??
        .ok()
}

/// A WebSocket client of a station that keeps what it received.
pub struct WsClient {
    socket: Socket,
    next_id: u64,
    /// Every event received, in order.
    pub events: Vec<protocol::Event>,
    /// Every telemetry sample received, in order.
    pub samples: Vec<TelemetrySample>,
    /// Sum of the `skipped` counts of the telemetry frames.
    pub skipped: u64,
    /// The hello.
    pub hello: Option<ServerMessage>,
    /// A replay connection's recording (`replay_opened`).
    pub replay: Option<protocol::replay::ReplayInfo>,
    /// A replay connection's states, each with how many samples had arrived before it.
    pub replay_states: Vec<(protocol::replay::ReplayState, usize)>,
    /// A real vehicle's links, as pushed once a second.
    pub links: Vec<protocol::links::Links>,
    /// The largest message received, bytes.
    pub largest_message_bytes: usize,
}

impl WsClient {
    /// Connects to `ws://addr/api/ws?query` and reads the hello.
    ///
    /// # Panics
    /// When the connection fails or the first message is not a hello.
    pub async fn connect(station: &Station, query: &str) -> Self {
        Self::connect_to(station.addr, query).await
    }

    /// Connects to `ws://addr/api/ws?query` (a station in another process) and reads the
    /// hello.
    ///
    /// # Panics
    /// When the connection fails or the first message is not a hello.
    pub async fn connect_to(addr: std::net::SocketAddr, query: &str) -> Self {
        let url = format!("ws://{addr}/api/ws{query}");
        let (socket, _) = tokio_tungstenite::connect_async(url)
            .await
            .expect("WebSocket connects");
        let mut c = Self {
            socket,
            next_id: 1,
            events: Vec::new(),
            samples: Vec::new(),
            skipped: 0,
            hello: None,
            replay: None,
            replay_states: Vec::new(),
            links: Vec::new(),
            largest_message_bytes: 0,
        };
        match c.next_message().await {
            Some(m @ ServerMessage::Hello { .. }) => c.hello = Some(m),
            other => panic!("expected a hello, got {other:?}"),
        }
        c
    }

    /// Sends raw text.
    ///
    /// # Panics
    /// When the socket is closed.
    pub async fn send_text(&mut self, text: &str) {
        self.socket
            .send(Message::Text(text.into()))
            .await
            .expect("send");
    }

    /// Sends raw bytes as a binary message.
    ///
    /// # Panics
    /// When the socket is closed.
    pub async fn send_binary(&mut self, bytes: Vec<u8>) {
        self.socket
            .send(Message::Binary(bytes.into()))
            .await
            .expect("send");
    }

    /// Receives one message: telemetry and events are kept (`Some(None)`), anything else is
    /// returned (`Some(Some(m))`); `None` when the connection closed or 20 s passed silently.
    async fn receive(&mut self) -> Option<Option<ServerMessage>> {
        let m = next_message(&mut self.socket).await?;
        self.largest_message_bytes = self.largest_message_bytes.max(m.len());
        match m {
            Message::Text(t) => {
                let m: ServerMessage = serde_json::from_str(t.as_str()).expect("valid server JSON");
                match m {
                    ServerMessage::Event { event } => self.events.push(event),
                    ServerMessage::Telemetry { skipped, samples } => {
                        self.skipped += skipped;
                        self.samples.extend(samples);
                    }
                    ServerMessage::ReplayOpened { replay } => self.replay = Some(*replay),
                    ServerMessage::ReplayState { replay } => {
                        self.replay_states.push((replay, self.samples.len()));
                    }
                    ServerMessage::Links { links } => self.links.push(*links),
                    other => return Some(Some(other)),
                }
            }
            Message::Binary(b) => {
                let frame = decode_frame(&b).expect("valid telemetry frame");
                self.skipped += frame.skipped;
                self.samples.extend(frame.samples);
            }
            Message::Close(_) => return None,
            _ => {}
        }
        Some(None)
    }

    /// The next message that is neither telemetry nor an event.
    async fn next_message(&mut self) -> Option<ServerMessage> {
        loop {
            if let Some(m) = self.receive().await? {
                return Some(m);
            }
        }
    }

    /// Sends `request` (a JSON object without id) and returns the reply's `(ok, result or error)`.
    ///
    /// # Panics
    /// When no reply arrives.
    pub async fn call(&mut self, request: serde_json::Value) -> (bool, serde_json::Value) {
        let id = self.next_id;
        self.next_id += 1;
        let mut r = request;
        r["id"] = id.into();
        self.call_text(id, &r.to_string()).await
    }

    /// Sends `text` as it is and returns the reply with `id` as `(ok, result or error)`.
    ///
    /// # Panics
    /// When no reply arrives.
    pub async fn call_text(&mut self, id: u64, text: &str) -> (bool, serde_json::Value) {
        self.send_text(text).await;
        loop {
            match self.next_message().await {
                Some(ServerMessage::Reply {
                    id: Some(got),
                    ok,
                    result,
                    error,
                }) if got == id => {
                    let v = if ok {
                        result.unwrap_or_default()
                    } else {
                        serde_json::to_value(error).unwrap_or_default()
                    };
                    return (ok, v);
                }
                Some(_) => {}
                None => panic!("connection closed while waiting for reply {id}"),
            }
        }
    }

    /// Receives until `done` holds for the newest sample or `timeout` passes; returns whether
    /// it held.
    pub async fn until(
        &mut self,
        timeout: Duration,
        done: impl Fn(&TelemetrySample) -> bool,
    ) -> bool {
        let deadline = tokio::time::Instant::now() + timeout;
        while tokio::time::Instant::now() < deadline {
            if self.samples.last().is_some_and(&done) {
                return true;
            }
            let left = deadline - tokio::time::Instant::now();
            match tokio::time::timeout(left, self.receive()).await {
                Ok(Some(_)) | Err(_) => {}
                Ok(None) => return false,
            }
        }
        self.samples.last().is_some_and(&done)
    }

    /// Keeps receiving for `d`.
    pub async fn pump_for(&mut self, d: Duration) {
        let _ = self.until(d, |_| false).await;
    }

    /// Sends a flight command; `(ok, result or error)`.
    pub async fn command(&mut self, command: &str) -> (bool, serde_json::Value) {
        self.call(serde_json::json!({"type": "command", "command": command}))
            .await
    }

    /// Authenticates as the operator, arms once the estimator is warm, takes off and waits
    /// until the vehicle flies.
    ///
    /// # Panics
    /// When the token is refused, the vehicle never gets ready or never flies.
    pub async fn take_off(&mut self) {
        const WAIT: Duration = Duration::from_secs(30);
        let (ok, _) = self
            .call(serde_json::json!({"type": "auth", "token": TOKEN}))
            .await;
        assert!(ok, "the operator token is accepted");
        for _ in 0..500 {
            let (ok, r) = self.command("arm").await;
            if ok {
                let (ok, r) = self.command("takeoff").await;
                assert!(ok, "{r}");
                assert!(
                    self.until(WAIT, |s| s.state == FlightState::Flying).await,
                    "never flying"
                );
                return;
            }
            assert_eq!(r["code"], "not_ready", "{r}");
            self.pump_for(Duration::from_millis(20)).await;
        }
        panic!("never ready to arm");
    }
}

/// The HTTP status with which the station at `addr` refuses the WebSocket upgrade of
/// `/api/ws{query}`; `None` when it accepts it (or cannot be reached).
pub async fn ws_refusal(addr: std::net::SocketAddr, query: &str) -> Option<u16> {
    match tokio_tungstenite::connect_async(format!("ws://{addr}/api/ws{query}")).await {
        Err(tokio_tungstenite::tungstenite::Error::Http(response)) => {
            Some(response.status().as_u16())
        }
        _ => None,
    }
}

/// Every drive packet `socket` holds until a read fails (its timeout, or at once when it is
/// non-blocking), each checked by the drive side's decoder.
///
/// # Panics
/// On a packet the decoder refuses.
#[must_use]
pub fn drive_packets(socket: &std::net::UdpSocket) -> Vec<protocol::drive::DrivePacket> {
    let mut got = Vec::new();
    let mut buf = [0u8; 128];
    while let Ok(n) = socket.recv(&mut buf) {
        got.push(protocol::drive::DrivePacket::decode(&buf[..n]).expect("a valid drive packet"));
    }
    got
}
