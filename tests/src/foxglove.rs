//! A Foxglove WebSocket client written from the protocol's spec (`foxglove/ws-protocol`,
//! `docs/spec.md`), for the station's `/foxglove` endpoint: the handshake with a subprotocol,
//! the server's JSON ops, Message Data frames, and a decoder of CDR messages driven by the
//! `ros2msg` schema text a channel advertises — so that the tests read what Foxglove would, from
//! the advertisement alone, without Beeline's own encoders.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::time::Duration;

use futures_util::SinkExt;
use serde_json::{Map, Value, json};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;

use crate::Socket;

/// One Message Data frame.
#[derive(Debug, Clone, PartialEq)]
pub struct MessageData {
    /// The subscription it answers.
    pub subscription: u32,
    /// Its time stamp, ns.
    pub timestamp_ns: u64,
    /// The payload.
    pub payload: Vec<u8>,
}

/// A connected client.
pub struct FoxgloveClient {
    socket: Socket,
    /// The subprotocol the server chose.
    pub subprotocol: String,
    /// The `serverInfo`.
    pub server_info: Value,
    /// The advertised channels by id.
    pub channels: BTreeMap<u64, Value>,
    /// Every `status` received, in order.
    pub statuses: Vec<Value>,
    /// Every Message Data frame received, in order.
    pub messages: Vec<MessageData>,
    /// Every other JSON op received after the handshake (`parameterValues`, …), in order.
    pub others: Vec<Value>,
}

/// Connects to `ws://addr/foxglove{query}` offering `subprotocols`, and reads the `serverInfo`
/// and the first `advertise`.
///
/// # Errors
/// The refusal's status code (or 0 when no HTTP answer came).
///
/// # Panics
/// When the server does not speak first with `serverInfo`, then `advertise`.
pub async fn connect(
    addr: SocketAddr,
    query: &str,
    subprotocols: &[&str],
) -> Result<FoxgloveClient, u16> {
    let mut request = format!("ws://{addr}/foxglove{query}")
        .into_client_request()
        .map_err(|_| 0_u16)?;
    if !subprotocols.is_empty() {
        request.headers_mut().insert(
            "sec-websocket-protocol",
            subprotocols.join(", ").parse().map_err(|_| 0_u16)?,
        );
    }
    let (socket, response) = match tokio_tungstenite::connect_async(request).await {
        Ok(ok) => ok,
        Err(tokio_tungstenite::tungstenite::Error::Http(r)) => return Err(r.status().as_u16()),
        Err(_) => return Err(0),
    };
    let subprotocol = response
        .headers()
        .get("sec-websocket-protocol")
        .and_then(|v| v.to_str().ok())
        .unwrap_or_default()
        .to_owned();
    let mut c = FoxgloveClient {
        socket,
        subprotocol,
        server_info: Value::Null,
        channels: BTreeMap::new(),
        statuses: Vec::new(),
        messages: Vec::new(),
        others: Vec::new(),
    };
    // The spec: serverInfo first, then at least one advertise.
    let first = c.next_json().await.ok_or(0_u16)?;
    assert_eq!(first["op"], "serverInfo", "serverInfo comes first: {first}");
    c.server_info = first;
    let second = c.next_json().await.ok_or(0_u16)?;
    assert_eq!(second["op"], "advertise", "then advertise: {second}");
    c.advertised(&second);
    Ok(c)
}

impl FoxgloveClient {
    fn advertised(&mut self, advertise: &Value) {
        for ch in advertise["channels"].as_array().into_iter().flatten() {
            if let Some(id) = ch["id"].as_u64() {
                self.channels.insert(id, ch.clone());
            }
        }
    }

    /// The advertised channel of `topic`.
    ///
    /// # Panics
    /// When no channel has that topic.
    #[must_use]
    pub fn channel(&self, topic: &str) -> &Value {
        self.channels
            .values()
            .find(|c| c["topic"] == topic)
            .unwrap_or_else(|| panic!("no channel {topic}: {:?}", self.channels))
    }

    /// Sends a JSON op.
    ///
    /// # Panics
    /// When the socket is closed.
    pub async fn send(&mut self, op: &Value) {
        self.socket
            .send(Message::Text(op.to_string().into()))
            .await
            .expect("sends");
    }

    /// Sends JSON ops in one write, so that the server reads them back to back.
    ///
    /// # Panics
    /// When the socket is closed.
    pub async fn send_together(&mut self, ops: &[Value]) {
        for op in ops {
            self.socket
                .feed(Message::Text(op.to_string().into()))
                .await
                .expect("queues");
        }
        self.socket.flush().await.expect("sends");
    }

    /// Sends raw text or bytes.
    ///
    /// # Panics
    /// When the socket is closed.
    pub async fn send_raw(&mut self, m: Message) {
        self.socket.send(m).await.expect("sends");
    }

    /// Subscribes `id` to the channel of `topic`, with `extra` fields in the entry.
    pub async fn subscribe(&mut self, id: u32, topic: &str, extra: &Value) {
        let channel_id = self.channel(topic)["id"].clone();
        let mut entry = Map::new();
        entry.insert("id".to_owned(), id.into());
        entry.insert("channelId".to_owned(), channel_id);
        if let Some(more) = extra.as_object() {
            entry.extend(more.clone());
        }
        self.send(&json!({"op": "subscribe", "subscriptions": [entry]}))
            .await;
    }

    /// Receives one message and keeps it: Message Data in `messages`, statuses in `statuses`,
    /// other JSON in `others`; false when closed or 20 s passed silently.
    async fn receive(&mut self) -> bool {
        let Some(m) = crate::next_message(&mut self.socket).await else {
            return false;
        };
        match m {
            Message::Text(t) => {
                let v: Value = serde_json::from_str(t.as_str()).expect("the server sends JSON");
                if v["op"] == "status" {
                    self.statuses.push(v);
                } else {
                    if v["op"] == "advertise" {
                        self.advertised(&v);
                    }
                    self.others.push(v);
                }
            }
            Message::Binary(b) => {
                assert_eq!(b.first(), Some(&0x01), "Message Data opcode");
                assert!(b.len() >= 13, "a Message Data frame of {} bytes", b.len());
                self.messages.push(MessageData {
                    subscription: u32::from_le_bytes(b[1..5].try_into().expect("4 bytes")),
                    timestamp_ns: u64::from_le_bytes(b[5..13].try_into().expect("8 bytes")),
                    payload: b[13..].to_vec(),
                });
            }
            Message::Close(_) => return false,
            _ => {}
        }
        true
    }

    /// Receives until `done` holds or `wait` passed; false when the connection closed first.
    async fn receive_until(&mut self, wait: Duration, done: impl Fn(&Self) -> bool) -> bool {
        let deadline = tokio::time::Instant::now() + wait;
        while !done(self) {
            let Some(left) = deadline.checked_duration_since(tokio::time::Instant::now()) else {
                break;
            };
            if let Ok(false) = tokio::time::timeout(left, self.receive()).await {
                return false;
            }
        }
        true
    }

    /// The next JSON op other than a status, whatever it is (the handshake's).
    async fn next_json(&mut self) -> Option<Value> {
        self.receive_until(Duration::from_secs(20), |c| !c.others.is_empty())
            .await;
        (!self.others.is_empty()).then(|| self.others.remove(0))
    }

    /// Receives for `d`, keeping every op; false when the connection closed.
    pub async fn pump_for(&mut self, d: Duration) -> bool {
        self.receive_until(d, |_| false).await
    }

    /// The next op named `op` (kept ones first, in order); `None` when the connection closed
    /// or 10 s passed without it.
    pub async fn next_op(&mut self, op: &str) -> Option<Value> {
        let named = |c: &Self| c.others.iter().position(|v| v["op"] == op);
        self.receive_until(Duration::from_secs(10), |c| named(c).is_some())
            .await;
        named(self).map(|i| self.others.remove(i))
    }

    /// Receives until a `status` arrives (or 10 s pass); the newest one.
    pub async fn next_status(&mut self) -> Option<Value> {
        let seen = self.statuses.len();
        self.receive_until(Duration::from_secs(10), |c| c.statuses.len() > seen)
            .await;
        self.statuses.get(seen).cloned()
    }

    /// The messages of subscription `id`, decoded with its channel's advertised schema.
    ///
    /// # Panics
    /// When a message does not decode.
    #[must_use]
    pub fn decoded(&self, id: u32, topic: &str) -> Vec<(u64, Value)> {
        let channel = self.channel(topic);
        assert_eq!(channel["encoding"], "cdr");
        assert_eq!(channel["schemaEncoding"], "ros2msg");
        let schema = Schema::parse(
            channel["schemaName"].as_str().expect("a schema name"),
            channel["schema"].as_str().expect("a schema"),
        );
        self.messages
            .iter()
            .filter(|m| m.subscription == id)
            .map(|m| {
                (
                    m.timestamp_ns,
                    schema
                        .decode(&m.payload)
                        .unwrap_or_else(|e| panic!("{topic}: {e}")),
                )
            })
            .collect()
    }
}

/// A `ros2msg` schema: the root message's fields and the nested types' (`MSG:` sections).
#[derive(Debug, Clone)]
pub struct Schema {
    root: String,
    types: BTreeMap<String, Vec<(String, String)>>,
}

/// The ROS 2 primitive types and their sizes.
fn primitive_size(t: &str) -> Option<usize> {
    Some(match t {
        "bool" | "byte" | "char" | "int8" | "uint8" => 1,
        "int16" | "uint16" => 2,
        "int32" | "uint32" | "float32" => 4,
        "int64" | "uint64" | "float64" => 8,
        _ => return None,
    })
}

impl Schema {
    /// Parses the `ros2msg` text of type `name` (nested types after lines of `=`, each
    /// starting `MSG: pkg/msg/Type`).
    ///
    /// # Panics
    /// On a line that is not `type name` (comments, blank lines and constants are skipped).
    #[must_use]
    pub fn parse(name: &str, text: &str) -> Self {
        let mut types = BTreeMap::new();
        let mut current = name.to_owned();
        let mut fields = Vec::new();
        for line in text.lines() {
            let line = line.split('#').next().unwrap_or_default().trim();
            if line.is_empty() {
                continue;
            }
            if line.chars().all(|c| c == '=') {
                types.insert(std::mem::take(&mut current), std::mem::take(&mut fields));
                continue;
            }
            if let Some(nested) = line.strip_prefix("MSG:") {
                nested.trim().clone_into(&mut current);
                continue;
            }
            let mut parts = line.split_whitespace();
            let (Some(t), Some(n)) = (parts.next(), parts.next()) else {
                panic!("a schema line that is not `type name`: {line:?}");
            };
            if n.contains('=') || parts.next().is_some_and(|p| p.starts_with('=')) {
                continue; // a constant
            }
            fields.push((t.to_owned(), n.to_owned()));
        }
        types.insert(current, fields);
        Self {
            root: name.to_owned(),
            types,
        }
    }

    /// The fields of type `t` (given as `pkg/msg/T`, `pkg/T` or, within its package, `T`).
    fn fields(&self, t: &str) -> Option<&Vec<(String, String)>> {
        let long = t.replacen('/', "/msg/", 1);
        self.types
            .get(t)
            .or_else(|| self.types.get(&long))
            .or_else(|| {
                self.types
                    .iter()
                    .find(|(k, _)| k.rsplit('/').next() == Some(t))
                    .map(|(_, v)| v)
            })
    }

    /// The type of the field at `path` (`["position_m", "x"]`) from the root; `None` when there
    /// is none.
    #[must_use]
    pub fn field_type(&self, path: &[&str]) -> Option<String> {
        let mut t = self.root.clone();
        for name in path {
            let (ty, _) = self.fields(&t)?.iter().find(|(_, n)| n == name)?;
            t.clone_from(ty);
        }
        Some(t)
    }

    /// Decodes a little-endian CDR message (4-byte encapsulation header, primitives aligned to
    /// their size from the end of the header) into JSON.
    ///
    /// # Errors
    /// A short message, an unknown type, a bad header.
    pub fn decode(&self, cdr: &[u8]) -> Result<Value, String> {
        let Some(body) = cdr
            .strip_prefix(&[0x00, 0x01, 0x00, 0x00])
            .filter(|_| cdr.len() >= 4)
        else {
            return Err(format!(
                "not plain little-endian CDR: header {:?}",
                cdr.get(..4)
            ));
        };
        let mut r = Reader { body, at: 0 };
        let v = self.decode_type(&self.root, &mut r)?;
        // The schema describes the whole message: nothing may be left over.
        if r.at == body.len() {
            Ok(v)
        } else {
            Err(format!(
                "{} bytes left after the schema's fields (read {} of {})",
                body.len() - r.at,
                r.at,
                body.len()
            ))
        }
    }

    fn decode_type(&self, t: &str, r: &mut Reader<'_>) -> Result<Value, String> {
        let fields = self
            .fields(t)
            .ok_or_else(|| format!("unknown type {t}"))?
            .clone();
        let mut out = Map::new();
        for (ty, name) in fields {
            let v = if let Some((element, len)) =
                ty.strip_suffix(']').and_then(|t| t.split_once('['))
            {
                let n: usize = if len.is_empty() {
                    r.u32()? as usize
                } else {
                    len.parse().map_err(|_| format!("array length {len:?}"))?
                };
                let mut items = Vec::with_capacity(n);
                for _ in 0..n {
                    items.push(self.decode_one(element, r)?);
                }
                Value::Array(items)
            } else {
                self.decode_one(&ty, r)?
            };
            out.insert(name, v);
        }
        Ok(Value::Object(out))
    }

    fn decode_one(&self, t: &str, r: &mut Reader<'_>) -> Result<Value, String> {
        if t == "string" {
            let n = r.u32()? as usize;
            let bytes = r.take(n)?;
            let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
            return Ok(Value::String(String::from_utf8_lossy(text).into_owned()));
        }
        let Some(size) = primitive_size(t) else {
            return self.decode_type(t, r);
        };
        r.align(size);
        let b = r.take(size)?;
        Ok(match t {
            "bool" => json!(b[0] != 0),
            "int8" => json!(i8::from_le_bytes([b[0]])),
            "byte" | "char" | "uint8" => json!(b[0]),
            "int16" => json!(i16::from_le_bytes([b[0], b[1]])),
            "uint16" => json!(u16::from_le_bytes([b[0], b[1]])),
            "int32" => json!(i32::from_le_bytes(b.try_into().map_err(|_| "4 bytes")?)),
            "uint32" => json!(u32::from_le_bytes(b.try_into().map_err(|_| "4 bytes")?)),
            "float32" => json!(f32::from_le_bytes(b.try_into().map_err(|_| "4 bytes")?)),
            "int64" => json!(i64::from_le_bytes(b.try_into().map_err(|_| "8 bytes")?)),
            "uint64" => json!(u64::from_le_bytes(b.try_into().map_err(|_| "8 bytes")?)),
            _ => json!(f64::from_le_bytes(b.try_into().map_err(|_| "8 bytes")?)),
        })
    }
}

struct Reader<'a> {
    body: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn align(&mut self, size: usize) {
        self.at += (size - self.at % size) % size;
    }

    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        let b = self
            .body
            .get(self.at..self.at + n)
            .ok_or_else(|| format!("message ends at {} of {} bytes", self.at, self.at + n))?;
        self.at += n;
        Ok(b)
    }

    fn u32(&mut self) -> Result<u32, String> {
        self.align(4);
        let b = self.take(4)?;
        Ok(u32::from_le_bytes(b.try_into().map_err(|_| "4 bytes")?))
    }
}
