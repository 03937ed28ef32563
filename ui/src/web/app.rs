//! The eframe app: drains the link into the state once per frame, runs the keyboard shortcuts,
//! lays out the panels, and publishes a small status object on `window.beelineStatus` for
//! scripts and browser tests.

use eframe::egui;
use protocol::{ClientRequest, StateCommand};

use super::link::{Incoming, Link, station_url};
use super::perf::{Perf, now_ms};
use super::viewer3d::Viewer;
use crate::commands;
use crate::state::{Connection, DashState, TELEMETRY_RATE_HZ};
use crate::view::plots::Plots;
use crate::view::{Actions, panels, replay_bar};

/// How often the status document is refreshed (loop timing history), ms.
const STATUS_PERIOD_MS: f64 = 1000.0;

/// The dashboard.
pub struct Dashboard {
    /// What the dashboard knows.
    pub state: DashState,
    link: Link,
    /// The operator token as typed (or from `?token=`).
    pub token: String,
    /// The 3D viewer.
    pub viewer: Viewer,
    /// The plots.
    pub plots: Plots,
    /// Frame timing.
    pub perf: Perf,
    /// Show the debug overlay.
    pub show_perf: bool,
    last_status_ms: f64,
    /// The held A and T keys (arm and take off need a hold).
    holds: [crate::hold::Hold; 2],
    /// The graphics backend wgpu chose (`BrowserWebGpu` or `Gl`).
    backend: String,
}

/// The operator token of the page's `?token=`, taken out of the address bar (and so out of the
/// browser's history and any screenshot of it) once read.
fn token_from_url() -> Option<String> {
    let window = web_sys::window()?;
    let location = window.location();
    let params = web_sys::UrlSearchParams::new_with_str(&location.search().ok()?).ok()?;
    let token = params.get("token")?;
    params.delete("token");
    let rest = String::from(params.to_string());
    let query = if rest.is_empty() {
        String::new()
    } else {
        format!("?{rest}")
    };
    let url = format!(
        "{}{query}{}",
        location.pathname().unwrap_or_default(),
        location.hash().unwrap_or_default()
    );
    if let Ok(history) = window.history() {
        let _ = history.replace_state_with_url(&wasm_bindgen::JsValue::NULL, "", Some(&url));
    }
    Some(token)
}

impl Dashboard {
    /// Creates the app and the viewer's pipelines.
    #[must_use]
    pub fn new(cc: &eframe::CreationContext<'_>) -> Self {
        cc.egui_ctx.set_theme(egui::Theme::Dark);
        let offset_min = -js_sys::Date::new_0().get_timezone_offset();
        Self {
            state: DashState {
                #[expect(clippy::cast_possible_truncation, reason = "minutes east of UTC")]
                utc_offset_min: offset_min as i32,
                ..DashState::default()
            },
            link: Link::new(station_url()),
            token: token_from_url().unwrap_or_default(),
            viewer: Viewer::new(cc.wgpu_render_state.as_ref()),
            plots: Plots::new(),
            perf: Perf::new(),
            show_perf: true,
            last_status_ms: 0.0,
            holds: [crate::hold::Hold::default(); 2],
            backend: cc.wgpu_render_state.as_ref().map_or_else(
                || "none".to_owned(),
                |r| format!("{:?}", r.adapter.get_info().backend),
            ),
        }
    }

    /// Sends a request (dropped with a notice when the link is down).
    pub fn send(&mut self, request: ClientRequest) {
        let text = self.state.outbox.message(request);
        if !self.link.send(&text) {
            self.state.notice = Some("not connected: the request was not sent".to_owned());
        }
    }

    /// Sends a flight command (the server checks the token; the page says why it refused).
    pub fn command(&mut self, c: StateCommand) {
        self.send(commands::command(c));
    }

    /// Presents the token.
    pub fn authenticate(&mut self) {
        if !self.token.trim().is_empty() {
            let token = self.token.clone();
            self.send(commands::auth(&token));
        }
    }

    fn drain_link(&mut self, now: f64) {
        for m in self.link.poll(now) {
            match m {
                Incoming::Opened => {
                    self.send(commands::subscribe(TELEMETRY_RATE_HZ));
                    self.authenticate();
                }
                Incoming::Text(t) => {
                    if let Err(e) = self.state.apply_text(&t) {
                        self.state.notice = Some(format!("unreadable server message: {e}"));
                    }
                }
                Incoming::Binary(b) => {
                    self.state.apply_frame(&b);
                    if self.perf.first_telemetry_ms.is_none() && !self.state.samples.is_empty() {
                        self.perf.first_telemetry_ms = Some(now);
                    }
                }
                Incoming::Closed => self.state.disconnected(),
            }
        }
        if self.state.connection == Connection::Open && self.state.recordings_stale {
            self.state.recordings_stale = false;
            self.send(ClientRequest::ListRecordings {});
        }
        if self.state.connection == Connection::Open && now - self.last_status_ms > STATUS_PERIOD_MS
        {
            self.last_status_ms = now;
            self.send(ClientRequest::GetStatus {});
        }
        if let (Some(status), Some(s)) = (&self.state.status, self.state.latest())
            && self
                .plots
                .timing
                .last()
                .is_none_or(|(_, t)| *t != status.timing)
        {
            self.plots.timing.push((s.time_s, status.timing));
        }
    }

    /// Sends what the panels asked for.
    fn act(&mut self, actions: Actions) {
        for r in actions.requests {
            self.send(r);
        }
        if actions.authenticate {
            self.authenticate();
        }
    }

    fn shortcuts(&mut self, ctx: &egui::Context) {
        if ctx.egui_wants_keyboard_input() {
            return;
        }
        let pressed = |k| ctx.input(|i| i.key_pressed(k));
        if let Some(replay) = &self.state.replay {
            // A replay flies nothing: its keys drive the playback.
            let playing = replay.state.is_some_and(|s| s.playing);
            if pressed(egui::Key::Space) {
                self.send(if playing {
                    ClientRequest::ReplayPause {}
                } else {
                    ClientRequest::ReplayPlay {}
                });
            }
            for (key, ticks) in [
                (egui::Key::ArrowLeft, -replay_bar::STEP_TICKS),
                (egui::Key::ArrowRight, replay_bar::STEP_TICKS),
            ] {
                if pressed(key) {
                    self.send(ClientRequest::ReplayStep { ticks });
                }
            }
            return;
        }
        let keys = [
            egui::Key::K,
            egui::Key::Escape,
            egui::Key::A,
            egui::Key::T,
            egui::Key::L,
            egui::Key::R,
            egui::Key::D,
        ];
        if !self.state.operator {
            // A viewer's key press gets a sentence, not the station's refusal.
            if keys.iter().any(|k| pressed(*k)) {
                self.state.notice = Some(crate::state::VIEWER_SENTENCE.to_owned());
            }
            return;
        }
        // Kill first, so it is never behind another shortcut of the same frame.
        if pressed(egui::Key::K) || pressed(egui::Key::Escape) {
            self.command(StateCommand::Kill);
        }
        // Arm and take off need the key held (a stray press does nothing).
        let now_s = ctx.input(|i| i.time);
        for (i, (key, c)) in [
            (egui::Key::A, StateCommand::Arm),
            (egui::Key::T, StateCommand::Takeoff),
        ]
        .into_iter()
        .enumerate()
        {
            let down = ctx.input(|inp| inp.key_down(key));
            if self.holds[i].update(down, now_s) {
                self.command(c);
            }
            if down {
                ctx.request_repaint();
            }
        }
        for (key, c) in [
            (egui::Key::L, StateCommand::Land),
            (egui::Key::R, StateCommand::Reset),
            (egui::Key::D, StateCommand::Disarm),
        ] {
            if pressed(key) {
                self.command(c);
            }
        }
    }

    /// The debug overlay: frame time, FPS, time to first telemetry, the graphics backend.
    fn perf_overlay(&mut self, ui: &mut egui::Ui) {
        // Above the replay bar, when there is one.
        let above = if self.state.replaying() { -80.0 } else { -8.0 };
        egui::Window::new("debug")
            .anchor(egui::Align2::RIGHT_BOTTOM, egui::vec2(-8.0, above))
            .resizable(false)
            .collapsible(true)
            // Collapsed until asked for: the operator's plots come first.
            .default_open(false)
            .show(ui.ctx(), |ui| {
                let p = &self.perf;
                let [panels, viewer, plots] = p.sections_p95_ms();
                ui.label(format!(
                    "app p95 {:.2} ms · whole frame p95 {:.2} ms · {:.0} fps",
                    p.cpu_p95_ms(),
                    p.whole_p95_ms(),
                    p.fps()
                ));
                ui.label(format!(
                    "p95: panels {panels:.2} · 3D {viewer:.2} · plots {plots:.2} ms"
                ));
                ui.label(format!(
                    "first telemetry {} · samples {} · {}",
                    p.first_telemetry_ms
                        .map_or("—".to_owned(), |t| format!("{t:.0} ms")),
                    self.state.samples.len(),
                    self.backend
                ));
            });
    }

    fn publish_status(&self) {
        let Some(window) = web_sys::window() else {
            return;
        };
        let s = &self.state;
        let status = serde_json::json!({
            "connected": s.connection == Connection::Open,
            "operator": s.operator,
            "state": s.flight_state(),
            "samples": s.samples.len(),
            "events": s.events.len(),
            "bad_frames": s.bad_frames,
            "first_telemetry_ms": self.perf.first_telemetry_ms,
            "frame_cpu_p95_ms": self.perf.cpu_p95_ms(),
            "whole_frame_p95_ms": self.perf.whole_p95_ms(),
            "sections_p95_ms": self.perf.sections_p95_ms(),
            "fps": self.perf.fps(),
            "backend": self.backend,
            "notice": s.notice,
            "banner": crate::view::banner::banner(s).map(|b| b.title),
            "mocap_lost_s": s.mocap_lost_for_s(),
            "rms_m": s.flight_rms_m(),
            "flight_time_s": s.status.as_ref().map(|st| st.flight_time_s),
            "event_sentences": s.event_lines.iter().rev().take(30).map(|l| l.sentence.clone()).collect::<Vec<_>>(),
            "replay": s.replay.as_ref().map(|r| serde_json::json!({
                "name": r.info.name,
                "events": r.info.events.len(),
                "state": r.state,
                "position_s": replay_bar::position_s(s),
            })),
        });
        let _ = js_sys::Reflect::set(&window, &"beelineStatus".into(), &status.to_string().into());
    }
}

impl eframe::App for Dashboard {
    fn logic(&mut self, ctx: &egui::Context, _frame: &mut eframe::Frame) {
        self.drain_link(now_ms());
        self.shortcuts(ctx);
    }

    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let start = now_ms();
        let mut actions = Actions::default();
        panels::top_bar(ui, &self.state, &mut actions);
        panels::operator_panel(ui, &mut self.state, &mut self.token, &mut actions);
        panels::event_panel(ui, &self.state);
        replay_bar::replay_bar(ui, &self.state, &mut actions);
        self.act(actions);
        let panels_done = now_ms();
        self.perf.section(0, panels_done - start);
        egui::CentralPanel::default().show(ui, |ui| {
            let height = ui.available_height();
            // Before the hello there is nothing to draw (no samples either): an empty box.
            let (lo, hi) = panels::geofence(&self.state).unwrap_or_default();
            #[expect(clippy::cast_possible_truncation, reason = "drawing precision")]
            let weight = self.state.vehicle.map_or(0.0, |v| v.weight_n() as f32);
            let stale = self.state.mocap_lost_for_s().is_some();
            let followed = self
                .state
                .latest()
                .is_some_and(|s| crate::state::reference_followed(s.state, s.failsafe));
            self.viewer.controls(ui);
            let width = ui.available_width();
            ui.horizontal(|ui| {
                ui.allocate_ui(egui::vec2(width * 0.6, height * 0.45), |ui| {
                    self.viewer.show(
                        ui,
                        &self.state.samples,
                        self.state.trajectory.as_ref(),
                        (lo, hi),
                        weight,
                        stale,
                        followed,
                    );
                });
                ui.allocate_ui(egui::vec2(ui.available_width(), height * 0.45), |ui| {
                    ui.vertical(|ui| self.plots.top_down(ui, &self.state));
                });
            });
            let viewer_done = now_ms();
            self.perf.section(1, viewer_done - panels_done);
            self.plots.show(ui, &self.state);
            self.perf.section(2, now_ms() - viewer_done);
        });
        if self.show_perf {
            self.perf_overlay(ui);
        }
        ui.ctx().request_repaint();
        self.perf.frame(
            start,
            now_ms() - start,
            frame.info().cpu_usage.map(f64::from),
        );
        self.publish_status();
    }
}
