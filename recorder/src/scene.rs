//! The 3D scene of a flight as Foxglove's `SceneUpdate` (ROS 2 form,
//! `foxglove_msgs/msg/SceneUpdate`): the vehicle — the body and its four wings, drawn in the
//! `body` frame and locked to it, so the `/tf` transform carries them, each wing's colour its
//! drive amplitude —, the geofence box and the mission's reference path in `world`.
//!
//! The vehicle changes with every message; the geofence and the path change rarely, so they go
//! in the first message a reader gets, after every change and once every
//! [`WORLD_EVERY_TICKS`] (a recording opened anywhere, or a viewer that joins late, has them
//! within a second). Entities never expire: each update replaces the entities of the same id.
//!
//! The schema text is the `foxglove_msgs` ROS 2 definitions (`foxglove/foxglove-sdk`,
//! `ros/src/foxglove_msgs/ros2/`), field for field, with the standard types they use.

use controller::trajectory::Trajectory;
use protocol::TelemetrySample;
use protocol::record::ros2::CdrWriter;

use crate::channels::{
    BODY_FRAME, POINT, POSE, QUATERNION, TIME, VECTOR3, WORLD_FRAME, time, with_nested, xyz,
};

/// The scene's topic.
pub const SCENE_TOPIC: &str = "/beeline/scene";
/// Foxglove's scene schema (ROS 2 form).
pub const SCENE_SCHEMA: &str = "foxglove_msgs/msg/SceneUpdate";
/// The scene goes every this many ticks (10 Hz at the loop's 2 kHz).
pub const SCENE_EVERY_TICKS: u64 = 200;
/// The geofence and the path go again at least every this many ticks (1 s).
pub const WORLD_EVERY_TICKS: u64 = 2000;
/// Points along the reference path.
const PATH_POINTS: u32 = 160;

/// The body: a box along b3, m (Bee++: 33 mm wingspan, the actuators stacked along b3).
const BODY_SIZE_M: [f64; 3] = [0.005, 0.005, 0.014];
/// A wing: span (radial), chord, thickness, m.
const WING_SIZE_M: [f64; 3] = [0.016, 0.005, 0.0003];
/// The wings' centres from the body axis (SPEC: the centre of pressure at 11 mm), m.
const WING_RADIUS_M: f64 = 0.011;
/// The wings' height above the centre of mass, m.
const WING_HEIGHT_M: f64 = 0.004;

const DURATION: &str = "MSG: builtin_interfaces/Duration\nint32 sec\nuint32 nanosec\n";
const COLOR: &str = "MSG: foxglove_msgs/Color\nfloat64 r\nfloat64 g\nfloat64 b\nfloat64 a\n";
const KEY_VALUE: &str = "MSG: foxglove_msgs/KeyValuePair\nstring key\nstring value\n";
const DELETION: &str = "MSG: foxglove_msgs/SceneEntityDeletion\n\
builtin_interfaces/Time timestamp\nuint8 MATCHING_ID=0\nuint8 ALL=1\nuint8 type\nstring id\n";
const ENTITY: &str = "MSG: foxglove_msgs/SceneEntity\n\
builtin_interfaces/Time timestamp\nstring frame_id\nstring id\n\
builtin_interfaces/Duration lifetime\nbool frame_locked\n\
foxglove_msgs/KeyValuePair[] metadata\nfoxglove_msgs/ArrowPrimitive[] arrows\n\
foxglove_msgs/CubePrimitive[] cubes\nfoxglove_msgs/SpherePrimitive[] spheres\n\
foxglove_msgs/CylinderPrimitive[] cylinders\nfoxglove_msgs/LinePrimitive[] lines\n\
foxglove_msgs/TriangleListPrimitive[] triangles\nfoxglove_msgs/TextPrimitive[] texts\n\
foxglove_msgs/ModelPrimitive[] models\n";
const ARROW: &str = "MSG: foxglove_msgs/ArrowPrimitive\ngeometry_msgs/Pose pose\n\
float64 shaft_length\nfloat64 shaft_diameter\nfloat64 head_length\nfloat64 head_diameter\n\
foxglove_msgs/Color color\n";
const CUBE: &str = "MSG: foxglove_msgs/CubePrimitive\ngeometry_msgs/Pose pose\n\
geometry_msgs/Vector3 size\nfoxglove_msgs/Color color\n";
const SPHERE: &str = "MSG: foxglove_msgs/SpherePrimitive\ngeometry_msgs/Pose pose\n\
geometry_msgs/Vector3 size\nfoxglove_msgs/Color color\n";
const CYLINDER: &str = "MSG: foxglove_msgs/CylinderPrimitive\ngeometry_msgs/Pose pose\n\
geometry_msgs/Vector3 size\nfloat64 bottom_scale\nfloat64 top_scale\nfoxglove_msgs/Color color\n";
const LINE: &str = "MSG: foxglove_msgs/LinePrimitive\nuint8 LINE_STRIP=0\nuint8 LINE_LOOP=1\n\
uint8 LINE_LIST=2\nuint8 type\ngeometry_msgs/Pose pose\nfloat64 thickness\nbool scale_invariant\n\
geometry_msgs/Point[] points\nfoxglove_msgs/Color color\nfoxglove_msgs/Color[] colors\n\
uint32[] indices\n";
const TRIANGLES: &str = "MSG: foxglove_msgs/TriangleListPrimitive\ngeometry_msgs/Pose pose\n\
geometry_msgs/Point[] points\nfoxglove_msgs/Color color\nfoxglove_msgs/Color[] colors\n\
uint32[] indices\n";
const TEXT: &str = "MSG: foxglove_msgs/TextPrimitive\ngeometry_msgs/Pose pose\nbool billboard\n\
float64 font_size\nbool scale_invariant\nfoxglove_msgs/Color color\nstring text\n";
const MODEL: &str = "MSG: foxglove_msgs/ModelPrimitive\ngeometry_msgs/Pose pose\n\
geometry_msgs/Vector3 scale\nfoxglove_msgs/Color color\nbool override_color\nstring url\n\
string media_type\nuint8[] data\n";

/// `foxglove_msgs/msg/SceneUpdate` with every type it uses.
#[must_use]
pub fn scene_definition() -> String {
    with_nested(
        "foxglove_msgs/SceneEntityDeletion[] deletions\nfoxglove_msgs/SceneEntity[] entities\n",
        &[
            DELETION, TIME, ENTITY, DURATION, KEY_VALUE, ARROW, POSE, POINT, QUATERNION, COLOR,
            CUBE, VECTOR3, SPHERE, CYLINDER, LINE, TRIANGLES, TEXT, MODEL,
        ],
    )
}

/// Whether event `e` can change a station's [`SceneWorld`] (parameters: the geofence; the
/// mission).
#[must_use]
pub fn changes_world(e: &protocol::Event) -> bool {
    matches!(
        e.kind,
        protocol::EventKind::ParamsChanged { .. } | protocol::EventKind::TrajectoryChanged { .. }
    )
}

/// What the scene draws besides the vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneWorld {
    /// The geofence box in force, m, 𝒩 (min, max).
    pub geofence_m: ([f64; 3], [f64; 3]),
    /// Points along the mission's reference path, m, 𝒩.
    pub path_m: Vec<[f64; 3]>,
}

impl SceneWorld {
    /// The scene of the geofence `min_m`–`max_m` and the mission `trajectory`.
    #[must_use]
    pub fn new(min_m: [f64; 3], max_m: [f64; 3], trajectory: &Trajectory) -> Self {
        Self {
            geofence_m: (min_m, max_m),
            path_m: trajectory
                .path_points_m(PATH_POINTS)
                .iter()
                .map(|p| [p.x, p.y, p.z])
                .collect(),
        }
    }
}

/// The scene of one flight: the world part and the drive limit the wings' colours scale to.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    world: Option<SceneWorld>,
    voltage_max_v: f64,
    version: u64,
}

impl Default for Scene {
    /// The vehicle alone, its wings' colours scaled to the Bee++'s 250 V.
    fn default() -> Self {
        Self::new(None, 250.0)
    }
}

/// Where one reader of the scene (a recording, a subscription) stands: what it last got of the
/// world part.
#[derive(Debug, Clone, Copy, Default)]
pub struct SceneCursor {
    /// The world version and the tick it was sent at.
    sent: Option<(u64, u64)>,
}

impl Scene {
    /// A scene of `world` (none: the vehicle alone), the wings' colours scaled to
    /// `voltage_max_v`.
    #[must_use]
    pub fn new(world: Option<SceneWorld>, voltage_max_v: f64) -> Self {
        Self {
            world,
            voltage_max_v,
            version: 0,
        }
    }

    /// Replaces the world part (the geofence or the mission changed); every reader gets it with
    /// its next message.
    pub fn set_world(&mut self, world: SceneWorld) {
        if self.world.as_ref() != Some(&world) {
            self.world = Some(world);
            self.version += 1;
        }
    }

    /// The scene message of sample `s` for the reader at `cursor`, its entities stamped
    /// `stamp_unix_ns` (as [`crate::channels::pose_message`]): the vehicle, and the world part
    /// when this reader lacks it or got it [`WORLD_EVERY_TICKS`] ago.
    #[must_use]
    pub fn message(
        &self,
        s: &TelemetrySample,
        stamp_unix_ns: u64,
        cursor: &mut SceneCursor,
    ) -> Vec<u8> {
        let world = self.world.as_ref().filter(|_| match cursor.sent {
            None => true,
            Some((version, tick)) => {
                version != self.version || s.tick >= tick.saturating_add(WORLD_EVERY_TICKS)
            }
        });
        if world.is_some() {
            cursor.sent = Some((self.version, s.tick));
        }
        let mut w = CdrWriter::new();
        w.u32(0); // deletions
        w.u32(if world.is_some() { 3 } else { 1 });
        self.vehicle(&mut w, s, stamp_unix_ns);
        if let Some(world) = world {
            geofence(&mut w, stamp_unix_ns, world.geofence_m);
            path(&mut w, stamp_unix_ns, &world.path_m);
        }
        w.finish()
    }

    fn vehicle(&self, w: &mut CdrWriter, s: &TelemetrySample, stamp_unix_ns: u64) {
        entity_header(w, stamp_unix_ns, BODY_FRAME, "vehicle");
        let metadata: Vec<(String, String)> = ["FL", "BL", "BR", "FR"]
            .iter()
            .zip(s.voltages_v)
            .map(|(wing, v)| (format!("drive_{wing}_v"), format!("{v:.1}")))
            .collect();
        w.u32(u32::try_from(metadata.len()).unwrap_or(0));
        for (k, v) in &metadata {
            w.string(k);
            w.string(v);
        }
        w.u32(0); // arrows
        w.u32(5); // cubes: the body, four wings
        cube(w, [0.0; 3], 0.0, BODY_SIZE_M, [0.85, 0.62, 0.18, 1.0]);
        for (k, v) in s.voltages_v.iter().enumerate() {
            // SPEC: FL, BL, BR, FR at 45°, 135°, 225°, 315° about b3.
            #[expect(clippy::cast_precision_loss, reason = "k < 4")]
            let azimuth = std::f64::consts::FRAC_PI_4 + std::f64::consts::FRAC_PI_2 * k as f64;
            let drive = (f64::from(*v) / self.voltage_max_v).clamp(0.0, 1.0);
            cube(
                w,
                [
                    WING_RADIUS_M * azimuth.cos(),
                    WING_RADIUS_M * azimuth.sin(),
                    WING_HEIGHT_M,
                ],
                azimuth,
                WING_SIZE_M,
                // Pale blue at rest, deep blue at full drive.
                [
                    0.75 - 0.6 * drive,
                    0.88 - 0.4 * drive,
                    1.0,
                    0.45 + 0.45 * drive,
                ],
            );
        }
        for _ in 0..6 {
            w.u32(0); // spheres, cylinders, lines, triangles, texts, models
        }
    }
}

/// An entity's fields up to its metadata: stamped, in `frame`, never expiring, locked to its
/// frame.
fn entity_header(w: &mut CdrWriter, unix_ns: u64, frame: &str, id: &str) {
    time(w, unix_ns);
    w.string(frame);
    w.string(id);
    w.i32(0); // lifetime: forever
    w.u32(0);
    w.u8(1); // frame_locked
}

/// A pose at `at`, turned by `yaw_rad` about its frame's z axis.
fn pose(w: &mut CdrWriter, at: [f64; 3], yaw_rad: f64) {
    xyz(w, at);
    let half = yaw_rad / 2.0;
    for x in [0.0, 0.0, half.sin(), half.cos()] {
        w.f64(x);
    }
}

fn color(w: &mut CdrWriter, rgba: [f64; 4]) {
    for x in rgba {
        w.f64(x);
    }
}

fn cube(w: &mut CdrWriter, at: [f64; 3], yaw_rad: f64, size: [f64; 3], rgba: [f64; 4]) {
    pose(w, at, yaw_rad);
    xyz(w, size);
    color(w, rgba);
}

/// A line primitive of `kind` (0 strip, 2 list) through `points`, 2 px wide.
fn line(w: &mut CdrWriter, kind: u8, points: &[[f64; 3]], rgba: [f64; 4]) {
    w.u8(kind);
    pose(w, [0.0; 3], 0.0);
    w.f64(2.0); // thickness, px
    w.u8(1); // scale_invariant
    w.u32(u32::try_from(points.len()).unwrap_or(0));
    for p in points {
        xyz(w, *p);
    }
    color(w, rgba);
    w.u32(0); // colors
    w.u32(0); // indices
}

/// An entity in `world` holding one line.
fn world_lines(
    w: &mut CdrWriter,
    unix_ns: u64,
    id: &str,
    kind: u8,
    points: &[[f64; 3]],
    rgba: [f64; 4],
) {
    entity_header(w, unix_ns, WORLD_FRAME, id);
    w.u32(0); // metadata
    w.u32(0); // arrows
    w.u32(0); // cubes
    w.u32(0); // spheres
    w.u32(0); // cylinders
    w.u32(1);
    line(w, kind, points, rgba);
    w.u32(0); // triangles
    w.u32(0); // texts
    w.u32(0); // models
}

/// The geofence's twelve edges (a line list).
fn geofence(w: &mut CdrWriter, unix_ns: u64, (lo, hi): ([f64; 3], [f64; 3])) {
    let corner = |i: usize| {
        [
            if i & 1 == 0 { lo[0] } else { hi[0] },
            if i & 2 == 0 { lo[1] } else { hi[1] },
            if i & 4 == 0 { lo[2] } else { hi[2] },
        ]
    };
    let mut points = Vec::with_capacity(24);
    for i in 0..8 {
        for bit in [1, 2, 4] {
            if i & bit == 0 {
                points.push(corner(i));
                points.push(corner(i | bit));
            }
        }
    }
    world_lines(w, unix_ns, "geofence", 2, &points, [0.9, 0.25, 0.2, 0.8]);
}

/// The mission's path (a line strip).
fn path(w: &mut CdrWriter, unix_ns: u64, points: &[[f64; 3]]) {
    world_lines(
        w,
        unix_ns,
        "reference_path",
        0,
        points,
        [0.2, 0.8, 0.35, 0.9],
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(tick: u64) -> TelemetrySample {
        let mut s = TelemetrySample::resting(tick, 0.0, controller::flight::FlightState::Flying);
        s.voltages_v = [250.0, 0.0, 125.0, 200.0];
        s
    }

    fn world() -> SceneWorld {
        SceneWorld::new([-0.5; 3], [0.5, 0.5, 0.6], &Trajectory::paper_circle())
    }

    #[test]
    fn a_reader_gets_the_world_first_after_each_change_and_once_a_second() {
        let mut scene = Scene::new(Some(world()), 250.0);
        let mut cursor = SceneCursor::default();
        let len = |m: Vec<u8>| m.len();
        let first = len(scene.message(&sample(0), 0, &mut cursor));
        let vehicle_only = len(scene.message(&sample(200), 0, &mut cursor));
        assert!(first > vehicle_only + 160 * 24, "{first} vs {vehicle_only}");
        assert_eq!(
            len(scene.message(&sample(1800), 0, &mut cursor)),
            vehicle_only
        );
        assert_eq!(len(scene.message(&sample(2000), 0, &mut cursor)), first);
        let mut moved = world();
        moved.geofence_m.1[2] = 0.8;
        scene.set_world(moved);
        assert_eq!(len(scene.message(&sample(2200), 0, &mut cursor)), first);
        // Another reader has its own cursor.
        let mut late = SceneCursor::default();
        assert_eq!(len(scene.message(&sample(2400), 0, &mut late)), first);
        assert_eq!(
            len(scene.message(&sample(2400), 0, &mut cursor)),
            vehicle_only
        );
    }

    #[test]
    fn a_scene_without_a_world_draws_the_vehicle_alone() {
        let scene = Scene::default();
        let mut cursor = SceneCursor::default();
        let m = scene.message(&sample(0), 0, &mut cursor);
        // Header, no deletions, one entity.
        assert_eq!(&m[4..12], &[0, 0, 0, 0, 1, 0, 0, 0]);
    }
}
