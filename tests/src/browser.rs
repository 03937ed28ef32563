//! A headless Chromium driven over the Chrome DevTools Protocol, with just what the dashboard
//! test needs: open a page, evaluate JavaScript, press keys, click, take a screenshot, and
//! collect console errors and uncaught exceptions. Talks CDP JSON over the WebSocket client the
//! project already uses (no browser-automation crate to build).

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

use base64::Engine as _;
use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use tokio::io::{AsyncBufReadExt, BufReader};
use tokio_tungstenite::tungstenite::Message;

type Socket =
    tokio_tungstenite::WebSocketStream<tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>>;

/// Where Chromium is: `BEELINE_CHROMIUM`, else Debian's `/usr/bin/chromium`, else `chromium` or
/// `chromium-browser` on `PATH`.
#[must_use]
pub fn find_chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("BEELINE_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let candidates = ["/usr/bin/chromium", "/usr/bin/chromium-browser"];
    if let Some(p) = candidates.iter().map(PathBuf::from).find(|p| p.is_file()) {
        return Some(p);
    }
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .flat_map(|d| [d.join("chromium"), d.join("chromium-browser")])
            .find(|p| p.is_file())
    })
}

/// A running browser with one page attached.
pub struct Browser {
    child: tokio::process::Child,
    socket: Socket,
    next_id: u64,
    session: Option<String>,
    /// Console errors, uncaught exceptions and error log entries, as text.
    pub errors: Vec<String>,
    /// Every console message, as text.
    pub console: Vec<String>,
}

fn describe(args: &Value) -> String {
    args.as_array()
        .map(|a| {
            a.iter()
                .map(|v| {
                    v["value"]
                        .as_str()
                        .map_or_else(|| v["description"].to_string(), str::to_owned)
                })
                .collect::<Vec<_>>()
                .join(" ")
        })
        .unwrap_or_default()
}

impl Browser {
    /// Starts `chromium` headless with a fresh profile in `profile`, WebGL through SwiftShader
    /// (BUILD-NOTES' flags) and the `extra` flags, and connects to its DevTools endpoint.
    ///
    /// # Errors
    /// When it does not start or does not announce its endpoint within 30 s.
    pub async fn launch(chromium: &Path, profile: &Path, extra: &[&str]) -> Result<Self, String> {
        let mut child = tokio::process::Command::new(chromium)
            .args([
                "--headless=new",
                "--no-sandbox",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
                "--disable-quic",
                "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader",
                "--window-size=1400,900",
                "--remote-debugging-port=0",
            ])
            .args(extra)
            .arg(format!("--user-data-dir={}", profile.display()))
            .arg("about:blank")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .kill_on_drop(true)
            .spawn()
            .map_err(|e| format!("cannot start {}: {e}", chromium.display()))?;
        let stderr = child.stderr.take().ok_or("no stderr")?;
        let mut lines = BufReader::new(stderr).lines();
        let url = tokio::time::timeout(Duration::from_secs(30), async {
            while let Ok(Some(line)) = lines.next_line().await {
                if let Some(rest) = line.split("DevTools listening on ").nth(1) {
                    return Some(rest.trim().to_owned());
                }
            }
            None
        })
        .await
        .ok()
        .flatten()
        .ok_or("Chromium did not announce its DevTools endpoint")?;
        // Keep draining stderr so the browser never blocks on a full pipe.
        tokio::spawn(async move { while let Ok(Some(_)) = lines.next_line().await {} });
        let (socket, _) = tokio_tungstenite::connect_async(url.as_str())
            .await
            .map_err(|e| format!("DevTools connect: {e}"))?;
        Ok(Self {
            child,
            socket,
            next_id: 0,
            session: None,
            errors: Vec::new(),
            console: Vec::new(),
        })
    }

    fn note_event(&mut self, m: &Value) {
        let p = &m["params"];
        match m["method"].as_str() {
            Some("Runtime.consoleAPICalled") => {
                let text = format!(
                    "{}: {}",
                    p["type"].as_str().unwrap_or("?"),
                    describe(&p["args"])
                );
                if p["type"] == "error" || p["type"] == "assert" {
                    self.errors.push(text.clone());
                }
                self.console.push(text);
            }
            Some("Runtime.exceptionThrown") => {
                let d = &p["exceptionDetails"];
                self.errors.push(format!(
                    "exception: {} {}",
                    d["text"], d["exception"]["description"]
                ));
            }
            Some("Log.entryAdded") if p["entry"]["level"] == "error" => {
                self.errors.push(format!("log: {}", p["entry"]["text"]));
            }
            _ => {}
        }
    }

    /// Sends one CDP command (to the attached page when there is one) and waits for its result.
    ///
    /// # Errors
    /// A CDP error or a closed connection.
    pub async fn call(&mut self, method: &str, params: Value) -> Result<Value, String> {
        self.next_id += 1;
        let id = self.next_id;
        let mut m = json!({"id": id, "method": method, "params": params});
        if let Some(s) = &self.session {
            m["sessionId"] = s.clone().into();
        }
        self.socket
            .send(Message::Text(m.to_string().into()))
            .await
            .map_err(|e| e.to_string())?;
        loop {
            let msg = tokio::time::timeout(Duration::from_mins(1), self.socket.next())
                .await
                .map_err(|_| format!("{method}: no answer in 60 s"))?
                .ok_or("DevTools connection closed")?
                .map_err(|e| e.to_string())?;
            let Message::Text(text) = msg else { continue };
            let v: Value = serde_json::from_str(text.as_str()).map_err(|e| e.to_string())?;
            if v["id"] == id {
                if !v["error"].is_null() {
                    return Err(format!("{method}: {}", v["error"]));
                }
                return Ok(v["result"].clone());
            }
            self.note_event(&v);
        }
    }

    /// Opens `url` in a new page and attaches to it (console, exceptions and log enabled first).
    ///
    /// # Errors
    /// As [`Browser::call`].
    pub async fn open(&mut self, url: &str) -> Result<(), String> {
        let target = self
            .call("Target.createTarget", json!({"url": "about:blank"}))
            .await?;
        let attached = self
            .call(
                "Target.attachToTarget",
                json!({"targetId": target["targetId"], "flatten": true}),
            )
            .await?;
        self.session = attached["sessionId"].as_str().map(str::to_owned);
        for domain in ["Runtime.enable", "Log.enable", "Page.enable"] {
            self.call(domain, json!({})).await?;
        }
        self.call("Page.navigate", json!({"url": url})).await?;
        Ok(())
    }

    /// Evaluates `expression` in the page and returns its value.
    ///
    /// # Errors
    /// A JavaScript exception or a CDP error.
    pub async fn eval(&mut self, expression: &str) -> Result<Value, String> {
        let r = self
            .call(
                "Runtime.evaluate",
                json!({"expression": expression, "returnByValue": true}),
            )
            .await?;
        if !r["exceptionDetails"].is_null() {
            return Err(format!("{expression}: {}", r["exceptionDetails"]));
        }
        Ok(r["result"]["value"].clone())
    }

    /// Clicks at page coordinates (CSS pixels).
    ///
    /// # Errors
    /// As [`Browser::call`].
    pub async fn click(&mut self, x: f64, y: f64) -> Result<(), String> {
        for kind in ["mousePressed", "mouseReleased"] {
            self.call(
                "Input.dispatchMouseEvent",
                json!({"type": kind, "x": x, "y": y, "button": "left", "clickCount": 1}),
            )
            .await?;
        }
        Ok(())
    }

    /// Presses and releases a letter key (`'t'`), as a user would.
    ///
    /// # Errors
    /// As [`Browser::call`].
    pub async fn press(&mut self, key: char) -> Result<(), String> {
        let upper = key.to_ascii_uppercase();
        self.press_key(&key.to_string(), &format!("Key{upper}"), u32::from(upper))
            .await
    }

    /// Holds the letter key `key` down for `held`, then releases it (the dashboard's arm and
    /// take-off keys act only when held).
    ///
    /// # Errors
    /// As [`Browser::call`].
    pub async fn hold(&mut self, key: char, held: Duration) -> Result<(), String> {
        let upper = key.to_ascii_uppercase();
        let (text, code, vk) = (key.to_string(), format!("Key{upper}"), u32::from(upper));
        self.call(
            "Input.dispatchKeyEvent",
            json!({"type": "keyDown", "key": text, "code": code, "windowsVirtualKeyCode": vk, "text": text}),
        )
        .await?;
        tokio::time::sleep(held).await;
        self.call(
            "Input.dispatchKeyEvent",
            json!({"type": "keyUp", "key": text, "code": code, "windowsVirtualKeyCode": vk}),
        )
        .await?;
        Ok(())
    }

    /// Presses and releases the key named `key` (DOM `KeyboardEvent.key`: `" "`,
    /// `"ArrowRight"`, …) with DOM `code` and Windows virtual key code `vk`.
    ///
    /// # Errors
    /// As [`Browser::call`].
    pub async fn press_key(&mut self, key: &str, code: &str, vk: u32) -> Result<(), String> {
        // A printable key carries its text, as a real keyboard's does.
        let text = if key.chars().count() == 1 { key } else { "" };
        self.call(
            "Input.dispatchKeyEvent",
            json!({"type": "keyDown", "key": key, "code": code, "windowsVirtualKeyCode": vk, "text": text}),
        )
        .await?;
        self.call(
            "Input.dispatchKeyEvent",
            json!({"type": "keyUp", "key": key, "code": code, "windowsVirtualKeyCode": vk}),
        )
        .await?;
        Ok(())
    }

    /// A PNG screenshot of the viewport.
    ///
    /// # Errors
    /// As [`Browser::call`], or undecodable data.
    pub async fn screenshot(&mut self) -> Result<Vec<u8>, String> {
        let r = self
            .call("Page.captureScreenshot", json!({"format": "png"}))
            .await?;
        base64::engine::general_purpose::STANDARD
            .decode(r["data"].as_str().unwrap_or_default())
            .map_err(|e| e.to_string())
    }

    /// Closes the browser.
    pub async fn close(mut self) {
        let _ = self.call("Browser.close", json!({})).await;
        let _ = tokio::time::timeout(Duration::from_secs(5), self.child.wait()).await;
        let _ = self.child.kill().await;
    }
}
