//! The live 3D viewer: arena grid, axes with a scale, geofence box, the robot (body and four
//! wings oriented by the live quaternion), a fading trail, the reference path and the desired
//! point, arrows for thrust and f_ad; orbit, pan, zoom and follow. Drawn with wgpu through an
//! `egui_wgpu` paint callback ([`super::viewer_gpu`]); the pipelines are created once. Geometry
//! is rebuilt on the CPU
//! each frame (a few thousand vertices) and drawn back to front — the web surface has no depth
//! buffer — with WebGL2-compatible features only.

use std::sync::Arc;

use eframe::egui;
use eframe::egui_wgpu;
use protocol::{TelemetrySample, Trajectory};

use nalgebra::{Matrix4, Point3, Quaternion, UnitQuaternion, Vector3, Vector4};

use super::viewer_gpu::{Frame, Mat4, Vertex};
use crate::ring::Ring;

/// Default trail length, s.
const TRAIL_S: f64 = 4.0;
/// Longest trail, s.
pub const MAX_TRAIL_S: f64 = 30.0;
/// Body height of the drawn robot before scaling, m (Bee++ is about 1.4 cm tall).
const BODY_M: f32 = 0.014;

/// The orbit camera.
#[derive(Debug, Clone, Copy)]
pub struct Camera {
    yaw: f32,
    pitch: f32,
    distance_m: f32,
    target: [f32; 3],
    /// Keep the robot at the centre.
    pub follow: bool,
}

impl Default for Camera {
    fn default() -> Self {
        Self {
            yaw: -0.9,
            pitch: 0.45,
            distance_m: 0.75,
            target: [0.0, 0.0, 0.08],
            follow: false,
        }
    }
}

impl Camera {
    /// Looks at the middle of `path` from far enough to see all of it (and the robot).
    fn frame(&mut self, path: &[[f32; 3]]) {
        let Some(first) = path.first() else {
            return;
        };
        let (lo, hi) = path.iter().fold((*first, *first), |(lo, hi), p| {
            (
                [lo[0].min(p[0]), lo[1].min(p[1]), lo[2].min(p[2])],
                [hi[0].max(p[0]), hi[1].max(p[1]), hi[2].max(p[2])],
            )
        });
        let centre = V3::from(lo).lerp(&V3::from(hi), 0.5);
        let radius = (V3::from(hi) - V3::from(lo)).norm() * 0.5;
        self.target = [centre.x, centre.y, centre.z.max(0.02)];
        self.distance_m = (3.0 * radius).clamp(0.25, 2.0);
    }

    fn eye(&self) -> V3 {
        let (cp, sp) = (self.pitch.cos(), self.pitch.sin());
        let dir = V3::new(cp * self.yaw.cos(), cp * self.yaw.sin(), sp);
        V3::from(self.target) + dir * self.distance_m
    }

    fn view_proj(&self, aspect: f32) -> Mat4 {
        let view = Matrix4::look_at_rh(
            &Point3::from(self.eye()),
            &Point3::from(self.target),
            &V3::z(),
        );
        perspective(0.8, aspect, 0.01, 20.0) * view
    }
}

/// What the viewer shows, and its camera.
pub struct Viewer {
    /// Camera.
    pub camera: Camera,
    /// Drawn robot size relative to the real Bee++.
    pub robot_scale: f32,
    /// Trail length, s.
    pub trail_s: f64,
    /// The camera frames the flight volume (until the operator moves it).
    pub framing: bool,
    ready: bool,
}

struct Lines(Vec<Vertex>);

impl Lines {
    fn seg(&mut self, a: impl Into<[f32; 3]>, b: impl Into<[f32; 3]>, c: [f32; 4]) {
        self.0.push(Vertex { p: a.into(), c });
        self.0.push(Vertex { p: b.into(), c });
    }
}

#[expect(clippy::cast_possible_truncation, reason = "drawing precision")]
fn v3(v: &controller::math::Vec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// Points along `trajectory` for one period (or its whole duration), m.
fn path_of(trajectory: &Trajectory) -> Vec<[f32; 3]> {
    trajectory.path_points_m(160).iter().map(v3).collect()
}

impl Viewer {
    /// Creates the pipelines once, in the renderer's callback resources.
    #[must_use]
    pub fn new(rs: Option<&egui_wgpu::RenderState>) -> Self {
        let ready = rs.is_some_and(|rs| {
            super::viewer_gpu::install(rs);
            true
        });
        Self {
            camera: Camera::default(),
            robot_scale: 3.0,
            trail_s: TRAIL_S,
            framing: true,
            ready,
        }
    }

    /// The row above the scene: trail length, robot size, follow, and framing again.
    pub fn controls(&mut self, ui: &mut egui::Ui) {
        ui.horizontal(|ui| {
            ui.label(egui::RichText::new("3D").small().strong());
            ui.add(
                egui::Slider::new(&mut self.trail_s, 0.0..=MAX_TRAIL_S)
                    .suffix(" s")
                    .text("trail"),
            );
            ui.add(egui::Slider::new(&mut self.robot_scale, 1.0..=10.0).text("robot ×"));
            ui.checkbox(&mut self.camera.follow, "follow the robot");
            if ui.button("frame the flight").clicked() {
                self.framing = true;
            }
        });
    }

    /// Draws the scene into `ui`'s remaining space; `stale` greys the robot (motion capture
    /// is lost: it is drawn where it was last seen).
    #[expect(
        clippy::too_many_arguments,
        reason = "what one frame of the scene shows"
    )]
    pub fn show(
        &mut self,
        ui: &mut egui::Ui,
        samples: &Ring<TelemetrySample>,
        trajectory: Option<&Trajectory>,
        geofence: ([f32; 3], [f32; 3]),
        weight_n: f32,
        stale: bool,
        reference_followed: bool,
    ) {
        let (rect, response) =
            ui.allocate_exact_size(ui.available_size(), egui::Sense::click_and_drag());
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 4.0, egui::Color32::from_rgb(14, 17, 22));
        if !self.ready {
            painter.text(
                rect.center(),
                egui::Align2::CENTER_CENTER,
                "3D viewer needs wgpu",
                egui::FontId::proportional(14.0),
                egui::Color32::LIGHT_RED,
            );
            return;
        }
        self.handle_input(ui, &response, samples.last());
        if self.framing
            && let Some(t) = trajectory
        {
            self.camera.frame(&path_of(t));
        }
        let aspect = (rect.width() / rect.height().max(1.0)).max(0.1);
        let view_proj = self.camera.view_proj(aspect);

        let mut back = Lines(Vec::with_capacity(4096));
        arena(&mut back, geofence);
        if let Some(t) = trajectory.filter(|_| reference_followed) {
            let path = path_of(t);
            for w in path.windows(2) {
                back.seg(w[0], w[1], [0.35, 0.75, 1.0, 0.55]);
            }
        }
        let latest = samples.last().copied();
        if let Some(s) = latest {
            let t_end = s.time_s;
            let trail_s = self.trail_s.max(1e-3);
            let trail: Vec<&TelemetrySample> =
                samples.since(|x| x.time_s >= t_end - trail_s).collect();
            for w in trail.windows(2) {
                #[expect(clippy::cast_possible_truncation, reason = "drawing precision")]
                let age = ((t_end - w[1].time_s) / trail_s) as f32;
                back.seg(
                    w[0].position_m,
                    w[1].position_m,
                    [1.0, 0.8, 0.2, 0.9 * (1.0 - age)],
                );
            }
            let d = 0.008;
            let r = s.reference_m;
            for axis in (0..3).filter(|_| reference_followed) {
                let mut a = r;
                let mut b = r;
                a[axis] -= d;
                b[axis] += d;
                back.seg(a, b, [0.3, 1.0, 0.5, 1.0]);
            }
            // The heading: body x, 3 cm (×scale/3) ahead.
            let from = V3::from(s.position_m);
            let ahead = rotate(s.attitude_wxyz, V3::x()) * (0.01 * self.robot_scale);
            back.seg(from, from + ahead, [1.0, 1.0, 1.0, 0.9]);
        }
        let mut tris = Vec::new();
        let mut front = Lines(Vec::new());
        if let Some(s) = latest {
            robot(&mut tris, &s, self.robot_scale, &self.camera.eye(), stale);
            arrows(&mut front, &s, weight_n);
        }
        let mut vertices = back.0;
        let n_back = vertices.len();
        vertices.extend_from_slice(&tris);
        let n_tris = vertices.len();
        vertices.extend_from_slice(&front.0);
        let n_all = vertices.len();
        let as_u32 = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
        ui.painter().add(egui_wgpu::Callback::new_paint_callback(
            rect,
            Frame {
                view_proj,
                vertices: Arc::new(vertices),
                back: 0..as_u32(n_back),
                tris: as_u32(n_back)..as_u32(n_tris),
                front: as_u32(n_tris)..as_u32(n_all),
            },
        ));
        labels(&painter, rect, &view_proj, geofence);
    }

    fn handle_input(
        &mut self,
        ui: &egui::Ui,
        response: &egui::Response,
        latest: Option<&TelemetrySample>,
    ) {
        let c = &mut self.camera;
        if response.dragged()
            || (response.hovered() && ui.input(|i| i.smooth_scroll_delta.y != 0.0))
        {
            // The operator frames the view now.
            self.framing = false;
        }
        if response.dragged_by(egui::PointerButton::Primary) && !ui.input(|i| i.modifiers.shift) {
            let d = response.drag_delta();
            c.yaw -= d.x * 0.01;
            c.pitch = (c.pitch + d.y * 0.01).clamp(-1.5, 1.5);
        } else if response.dragged() {
            let d = response.drag_delta();
            let right = V3::new(-c.yaw.sin(), c.yaw.cos(), 0.0);
            let k = c.distance_m * 0.002;
            let moved = V3::from(c.target) - right * (d.x * k) + V3::z() * (d.y * k);
            c.target = moved.into();
            c.follow = false;
        }
        if response.hovered() {
            let scroll = ui.input(|i| i.smooth_scroll_delta.y);
            c.distance_m = (c.distance_m * (-scroll * 0.002).exp()).clamp(0.05, 5.0);
        }
        if c.follow
            && let Some(s) = latest
        {
            c.target = s.position_m;
        }
    }
}

fn labels(
    painter: &egui::Painter,
    rect: egui::Rect,
    view_proj: &Mat4,
    (lo, hi): ([f32; 3], [f32; 3]),
) {
    let to_screen = |p: [f32; 3]| {
        project(view_proj, V3::from(p)).map(|n| {
            egui::pos2(
                rect.left() + (n[0] + 1.0) * 0.5 * rect.width(),
                rect.top() + (1.0 - n[1]) * 0.5 * rect.height(),
            )
        })
    };
    let font = egui::FontId::proportional(12.0);
    // The axes stand in the geofence's corner, where they hide nothing that flies.
    let o = [lo[0], lo[1], 0.0];
    for (p, text, color) in [
        (
            [o[0] + 0.1, o[1], 0.0],
            "x 10 cm",
            egui::Color32::from_rgb(240, 90, 90),
        ),
        (
            [o[0], o[1] + 0.1, 0.0],
            "y 10 cm",
            egui::Color32::from_rgb(90, 220, 90),
        ),
        (
            [o[0], o[1], 0.1],
            "z 10 cm",
            egui::Color32::from_rgb(110, 150, 255),
        ),
        (
            [hi[0], hi[1], hi[2]],
            "geofence",
            egui::Color32::from_rgb(255, 120, 80),
        ),
    ] {
        if let Some(pos) = to_screen(p) {
            painter.text(pos, egui::Align2::LEFT_BOTTOM, text, font.clone(), color);
        }
    }
    painter.text(
        rect.left_bottom() + egui::vec2(8.0, -8.0),
        egui::Align2::LEFT_BOTTOM,
        "grid 5 cm · drag: orbit · shift/right-drag: pan · scroll: zoom",
        egui::FontId::proportional(11.0),
        egui::Color32::GRAY,
    );
}

fn arena(l: &mut Lines, (lo, hi): ([f32; 3], [f32; 3])) {
    let grid = [0.5, 0.5, 0.55, 0.35];
    let step = 0.05_f32;
    #[expect(clippy::cast_possible_truncation, reason = "a few dozen grid lines")]
    let n = ((hi[0] - lo[0]) / step).round() as i32;
    for i in 0..=n {
        #[expect(clippy::cast_precision_loss, reason = "small integers")]
        let x = lo[0] + step * i as f32;
        l.seg([x, lo[1], 0.0], [x, hi[1], 0.0], grid);
    }
    #[expect(clippy::cast_possible_truncation, reason = "a few dozen grid lines")]
    let n = ((hi[1] - lo[1]) / step).round() as i32;
    for i in 0..=n {
        #[expect(clippy::cast_precision_loss, reason = "small integers")]
        let y = lo[1] + step * i as f32;
        l.seg([lo[0], y, 0.0], [hi[0], y, 0.0], grid);
    }
    let o = [lo[0], lo[1], 0.0];
    l.seg(o, [o[0] + 0.1, o[1], 0.0], [0.95, 0.35, 0.35, 1.0]);
    l.seg(o, [o[0], o[1] + 0.1, 0.0], [0.35, 0.9, 0.35, 1.0]);
    l.seg(o, [o[0], o[1], 0.1], [0.45, 0.6, 1.0, 1.0]);
    let fence = [1.0, 0.35, 0.2, 0.5];
    let corner = |i: usize| {
        [
            if i & 1 == 0 { lo[0] } else { hi[0] },
            if i & 2 == 0 { lo[1] } else { hi[1] },
            if i & 4 == 0 { lo[2].max(0.0) } else { hi[2] },
        ]
    };
    for i in 0..8 {
        for bit in [1, 2, 4] {
            if i & bit == 0 {
                l.seg(corner(i), corner(i | bit), fence);
            }
        }
    }
}

/// The robot: a four-sided body along b3 and four wings, sorted back to front.
fn robot(tris: &mut Vec<Vertex>, s: &TelemetrySample, scale: f32, eye: &V3, stale: bool) {
    let q = s.attitude_wxyz;
    let h = BODY_M * scale;
    let w = 0.25 * h;
    let at = |v: [f32; 3]| <[f32; 3]>::from(V3::from(s.position_m) + rotate(q, V3::from(v)));
    let top = at([0.0, 0.0, 0.5 * h]);
    let bottom = at([0.0, 0.0, -0.5 * h]);
    let ring = [[w, 0.0, 0.0], [0.0, w, 0.0], [-w, 0.0, 0.0], [0.0, -w, 0.0]].map(at);
    let mut faces: Vec<([[f32; 3]; 3], [f32; 4])> = Vec::new();
    for i in 0..4 {
        let (a, b) = (ring[i], ring[(i + 1) % 4]);
        let shade = 0.55 + 0.1 * i as f32;
        faces.push(([top, a, b], [0.85 * shade, 0.65 * shade, 0.2 * shade, 1.0]));
        faces.push((
            [bottom, b, a],
            [0.6 * shade, 0.45 * shade, 0.15 * shade, 1.0],
        ));
    }
    // Four wings in the stroke plane near the top, in the ±b1/±b2 diagonals.
    let span = 0.7 * h;
    for k in 0..4 {
        let angle = std::f32::consts::FRAC_PI_4 + std::f32::consts::FRAC_PI_2 * k as f32;
        let (c, sn) = (angle.cos(), angle.sin());
        let root = at([0.0, 0.0, 0.3 * h]);
        let tip_a = at([
            span * c - 0.15 * span * sn,
            span * sn + 0.15 * span * c,
            0.3 * h,
        ]);
        let tip_b = at([
            span * c + 0.15 * span * sn,
            span * sn - 0.15 * span * c,
            0.1 * h,
        ]);
        faces.push(([root, tip_a, tip_b], [0.75, 0.88, 1.0, 0.55]));
    }
    let depth = |f: &([[f32; 3]; 3], [f32; 4])| {
        let c = (V3::from(f.0[0]) + V3::from(f.0[1]) + V3::from(f.0[2])) / 3.0;
        (c - eye).norm_squared()
    };
    faces.sort_by(|a, b| depth(b).total_cmp(&depth(a)));
    for (corners, mut c) in faces {
        if stale {
            // Where it was last seen, greyed.
            let grey = 0.3 * c[0] + 0.5 * c[1] + 0.2 * c[2];
            c = [grey, grey, grey, 0.5 * c[3]];
        }
        for p in corners {
            tris.push(Vertex { p, c });
        }
    }
}

/// Thrust along b3 (5 cm per weight) and f_ad in 𝒩 (5 cm per 10 % of the weight).
fn arrows(l: &mut Lines, s: &TelemetrySample, weight_n: f32) {
    let weight = weight_n.max(1e-9);
    let b3 = rotate(s.attitude_wxyz, V3::z());
    let from = V3::from(s.position_m);
    arrow(
        l,
        from,
        b3 * (0.05 * s.thrust_n / weight),
        [1.0, 0.55, 0.1, 1.0],
    );
    let fad = V3::from(s.adaptive_force_n) * (0.5 / weight);
    arrow(l, from, fad, [0.85, 0.3, 1.0, 1.0]);
}

fn arrow(l: &mut Lines, from: V3, v: V3, c: [f32; 4]) {
    let len = v.norm();
    if len < 1e-5 {
        return;
    }
    let to = from + v;
    l.seg(from, to, c);
    let dir = v / len;
    let side = dir
        .cross(&if dir.z.abs() < 0.9 { V3::z() } else { V3::x() })
        .normalize();
    let head = 0.25 * len.min(0.04);
    for sgn in [-1.0, 1.0] {
        l.seg(to, to - dir * head + side * (sgn * 0.5 * head), c);
    }
}

/// A vector in the viewer's single precision.
type V3 = Vector3<f32>;

/// Right-handed perspective with wgpu's 0..1 depth range (nalgebra's own maps depth to −1..1).
fn perspective(fov_y: f32, aspect: f32, near: f32, far: f32) -> Mat4 {
    let f = 1.0 / (fov_y / 2.0).tan();
    let depth = far / (near - far);
    #[rustfmt::skip]
    let m = Matrix4::new(
        f / aspect, 0.0, 0.0, 0.0,
        0.0, f, 0.0, 0.0,
        0.0, 0.0, depth, near * depth,
        0.0, 0.0, -1.0, 0.0,
    );
    m
}

/// Normalised device coordinates of `p`; `None` behind the camera.
fn project(m: &Mat4, p: V3) -> Option<V3> {
    let o = m * Vector4::new(p.x, p.y, p.z, 1.0);
    (o.w > 1e-6).then(|| o.xyz() / o.w)
}

/// Rotates `v` by the unit quaternion `q` (w, x, y, z).
fn rotate(q: [f32; 4], v: V3) -> V3 {
    UnitQuaternion::new_unchecked(Quaternion::new(q[0], q[1], q[2], q[3])) * v
}
