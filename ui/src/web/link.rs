//! The WebSocket link to the station (`/api/ws` on the page's own host), reconnecting with a
//! back-off when it drops. Browser callbacks only queue what arrives; the app drains the queue
//! once per frame.

use std::cell::RefCell;
use std::rc::Rc;

use wasm_bindgen::JsCast as _;
use wasm_bindgen::prelude::Closure;
use web_sys::{BinaryType, MessageEvent, WebSocket};

/// Something that arrived on the link.
#[derive(Debug)]
pub enum Incoming {
    /// The socket opened.
    Opened,
    /// A text message.
    Text(String),
    /// A binary message.
    Binary(Vec<u8>),
    /// The socket closed (or failed).
    Closed,
}

type Queue = Rc<RefCell<Vec<Incoming>>>;

/// The link.
pub struct Link {
    url: String,
    socket: Option<WebSocket>,
    queue: Queue,
    retry_at_ms: f64,
    backoff_ms: f64,
    /// The socket's callbacks, kept alive as long as the socket.
    handlers: Vec<Closure<dyn FnMut(web_sys::Event)>>,
}

/// `ws://host/api/ws` for the page's own host (`wss://` on https).
#[must_use]
pub fn station_url() -> String {
    let location = web_sys::window().map(|w| w.location());
    let host = location
        .as_ref()
        .and_then(|l| l.host().ok())
        .unwrap_or_else(|| "127.0.0.1:8080".to_owned());
    let secure = location
        .and_then(|l| l.protocol().ok())
        .is_some_and(|p| p == "https:");
    let scheme = if secure { "wss" } else { "ws" };
    match replay_from_url() {
        // The name is passed on encoded, whatever it holds (the station checks it).
        Some(name) => format!(
            "{scheme}://{host}/api/ws?replay={}",
            String::from(js_sys::encode_uri_component(&name))
        ),
        None => format!("{scheme}://{host}/api/ws"),
    }
}

/// The recording the page was asked to replay (`?replay=NAME`), if any.
fn replay_from_url() -> Option<String> {
    let search = web_sys::window()?.location().search().ok()?;
    web_sys::UrlSearchParams::new_with_str(&search)
        .ok()?
        .get("replay")
        .filter(|n| !n.is_empty())
}

impl Link {
    /// A link that connects on the first [`Link::poll`].
    #[must_use]
    pub fn new(url: String) -> Self {
        Self {
            url,
            socket: None,
            queue: Rc::default(),
            retry_at_ms: 0.0,
            backoff_ms: 250.0,
            handlers: Vec::new(),
        }
    }

    fn open(&mut self) {
        let Ok(ws) = WebSocket::new(&self.url) else {
            self.queue.borrow_mut().push(Incoming::Closed);
            return;
        };
        ws.set_binary_type(BinaryType::Arraybuffer);
        let on = |queue: &Queue, f: fn(web_sys::Event) -> Option<Incoming>| {
            let queue = Rc::clone(queue);
            Closure::<dyn FnMut(web_sys::Event)>::new(move |e: web_sys::Event| {
                if let Some(m) = f(e) {
                    queue.borrow_mut().push(m);
                }
            })
        };
        let on_open = on(&self.queue, |_| Some(Incoming::Opened));
        let on_close = on(&self.queue, |_| Some(Incoming::Closed));
        let on_message = on(&self.queue, |e| {
            let e: MessageEvent = e.dyn_into().ok()?;
            let data = e.data();
            if let Some(text) = data.as_string() {
                Some(Incoming::Text(text))
            } else {
                let buffer: js_sys::ArrayBuffer = data.dyn_into().ok()?;
                Some(Incoming::Binary(js_sys::Uint8Array::new(&buffer).to_vec()))
            }
        });
        ws.set_onopen(Some(on_open.as_ref().unchecked_ref()));
        ws.set_onclose(Some(on_close.as_ref().unchecked_ref()));
        ws.set_onmessage(Some(on_message.as_ref().unchecked_ref()));
        self.handlers = vec![on_open, on_close, on_message];
        self.socket = Some(ws);
    }

    /// What arrived since the last call; (re)connects when due.
    pub fn poll(&mut self, now_ms: f64) -> Vec<Incoming> {
        if self.socket.is_none() && now_ms >= self.retry_at_ms {
            self.open();
        }
        let arrived = std::mem::take(&mut *self.queue.borrow_mut());
        for m in &arrived {
            match m {
                Incoming::Closed => {
                    if let Some(ws) = self.socket.take() {
                        ws.set_onopen(None);
                        ws.set_onclose(None);
                        ws.set_onmessage(None);
                    }
                    self.retry_at_ms = now_ms + self.backoff_ms;
                    self.backoff_ms = (self.backoff_ms * 2.0).min(5000.0);
                }
                Incoming::Opened => self.backoff_ms = 250.0,
                _ => {}
            }
        }
        arrived
    }

    /// Sends a text message; false when the link is down.
    pub fn send(&self, text: &str) -> bool {
        self.socket
            .as_ref()
            .is_some_and(|ws| ws.ready_state() == WebSocket::OPEN && ws.send_with_str(text).is_ok())
    }
}
