//! What a recording holds, channel by channel: each topic with its schema (`ros2msg` text, the
//! form rosbag2 writes, so that Foxglove, Lichtblick and `mcap-ros2-support` decode every
//! message) and the CDR encoder of its messages.
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/beeline/record` | `beeline_msgs/msg/Record` | the full per-tick record at the loop rate (`protocol/RECORD.md`) |
//! | `/beeline/pose` | `foxglove_msgs/msg/PoseInFrame` | the measured pose in `world` |
//! | `/beeline/reference` | `foxglove_msgs/msg/PoseInFrame` | the reference position and yaw in `world` |
//! | `/tf` | `foxglove_msgs/msg/FrameTransform` | `world` → `body`, so the 3D panel follows the robot |
//! | `/beeline/events` | `foxglove_msgs/msg/Log` | every event, its JSON as the message, who made it as the name |
//! | `/beeline/mocap` | `beeline_msgs/msg/MocapReport` | every motion-capture report as received (a real vehicle's VRPN client): both times, the pose as reported and as mapped, the gate's verdict |
//!
//! The pose, reference and transform go at [`VIEWER_EVERY_TICKS`]-tick intervals (200 Hz): a
//! viewer needs no more, and the record has every tick.

use protocol::Event;
use protocol::TelemetrySample;
use protocol::record::ros2::{self, CdrWriter, SEPARATOR};

/// The record's topic.
pub const RECORD_TOPIC: &str = "/beeline/record";
/// The measured pose's topic.
pub const POSE_TOPIC: &str = "/beeline/pose";
/// The reference pose's topic.
pub const REFERENCE_TOPIC: &str = "/beeline/reference";
/// The world → body transform's topic.
pub const TF_TOPIC: &str = "/tf";
/// The events' topic.
pub const EVENTS_TOPIC: &str = "/beeline/events";
/// The motion-capture reports' topic.
pub const MOCAP_TOPIC: &str = "/beeline/mocap";
/// The motion-capture reports' schema name.
pub const MOCAP_SCHEMA: &str = "beeline_msgs/msg/MocapReport";

/// The record's schema name.
pub const RECORD_SCHEMA: &str = "beeline_msgs/msg/Record";
/// Foxglove's pose schema (ROS 2 form).
pub const POSE_SCHEMA: &str = "foxglove_msgs/msg/PoseInFrame";
/// Foxglove's transform schema (ROS 2 form).
pub const TF_SCHEMA: &str = "foxglove_msgs/msg/FrameTransform";
/// Foxglove's log schema (ROS 2 form).
pub const LOG_SCHEMA: &str = "foxglove_msgs/msg/Log";

/// The world frame (𝒩: n1, n2 horizontal, n3 up).
pub const WORLD_FRAME: &str = "world";
/// The body frame (ℬ).
pub const BODY_FRAME: &str = "body";

/// The viewer channels carry every this many ticks (200 Hz at the loop's 2 kHz).
pub const VIEWER_EVERY_TICKS: u64 = 10;

/// The schema encoding of every channel.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// The message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "cdr";

pub(crate) const TIME: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
pub(crate) const POINT: &str = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";
pub(crate) const VECTOR3: &str = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n";
/// As `geometry_msgs` defines it, with its defaults (the identity).
pub(crate) const QUATERNION: &str =
    "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n";
pub(crate) const POSE: &str =
    "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n";

/// `root` followed by the `nested` type sections, as rosbag2 writes them.
pub(crate) fn with_nested(root: &str, nested: &[&str]) -> String {
    let mut out = root.to_owned();
    for n in nested {
        out.push_str(SEPARATOR);
        out.push('\n');
        out.push_str(n);
    }
    out
}

/// `foxglove_msgs/msg/PoseInFrame` with its nested types.
#[must_use]
pub fn pose_definition() -> String {
    with_nested(
        "builtin_interfaces/Time timestamp\nstring frame_id\ngeometry_msgs/Pose pose\n",
        &[TIME, POSE, POINT, QUATERNION],
    )
}

/// `foxglove_msgs/msg/FrameTransform` with its nested types.
#[must_use]
pub fn tf_definition() -> String {
    with_nested(
        "builtin_interfaces/Time timestamp\nstring parent_frame_id\nstring child_frame_id\n\
         geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
        &[TIME, VECTOR3, QUATERNION],
    )
}

/// `foxglove_msgs/msg/Log` with its nested type.
#[must_use]
pub fn log_definition() -> String {
    with_nested(
        "builtin_interfaces/Time timestamp\nuint8 UNKNOWN=0\nuint8 DEBUG=1\nuint8 INFO=2\n\
         uint8 WARNING=3\nuint8 ERROR=4\nuint8 FATAL=5\nuint8 level\nstring message\n\
         string name\nstring file\nuint32 line\n",
        &[TIME],
    )
}

/// One motion-capture report as the station received it.
#[derive(Debug, Clone, PartialEq)]
pub struct MocapReport {
    /// When the station received it (its wall clock), ns since the Unix epoch.
    pub received_unix_ns: u64,
    /// The sender's time stamp, ns since the Unix epoch (the tracker's clock).
    pub sender_unix_ns: u64,
    /// The tracker's name.
    pub tracker: String,
    /// Position as reported, tracker units and axes.
    pub reported_position: [f64; 3],
    /// Orientation as reported, x, y, z, w.
    pub reported_quaternion_xyzw: [f64; 4],
    /// Position mapped into 𝒩, m.
    pub position_m: [f64; 3],
    /// Attitude mapped into 𝒩 (`q_NB`), w, x, y, z.
    pub attitude_wxyz: [f64; 4],
    /// `accepted`, or why the gate refused it (`non_finite`, `attitude_jump`, …).
    pub verdict: String,
}

/// `beeline_msgs/msg/MocapReport`.
#[must_use]
pub fn mocap_definition() -> String {
    with_nested(
        "# One motion-capture report as the station received it, before the flight loop.\n\
         # Station wall clock at receipt\n\
         builtin_interfaces/Time received\n\
         # The tracker's own time stamp\n\
         builtin_interfaces/Time sent\n\
         string tracker\n\
         # As reported: the tracker's units and axes, quaternion x y z w\n\
         float64[3] reported_position\n\
         float64[4] reported_quaternion_xyzw\n\
         # Mapped into the world frame by the configured convention: m, and q_NB w x y z\n\
         geometry_msgs/Point position\n\
         float64[4] attitude_wxyz\n\
         # accepted, or the plausibility gate's reason for refusing it\n\
         string verdict\n",
        &[TIME, POINT],
    )
}

/// The message of a motion-capture report.
#[must_use]
pub fn mocap_message(m: &MocapReport) -> Vec<u8> {
    let mut w = CdrWriter::new();
    time(&mut w, m.received_unix_ns);
    time(&mut w, m.sender_unix_ns);
    w.string(&m.tracker);
    for x in m.reported_position {
        w.f64(x);
    }
    for x in m.reported_quaternion_xyzw {
        w.f64(x);
    }
    xyz(&mut w, m.position_m);
    for x in m.attitude_wxyz {
        w.f64(x);
    }
    w.string(&m.verdict);
    w.finish()
}

/// `beeline_msgs/msg/Record`: the per-tick record's fields, from its declaration.
#[must_use]
pub fn record_definition() -> String {
    ros2::definition(
        TelemetrySample::FIELDS,
        "Beeline's per-tick record of the 2-kHz flight loop (protocol/RECORD.md): one message per\n\
         tick, SI units, codes as in RECORD.md.",
    )
}

/// A `builtin_interfaces/Time` of `unix_ns`.
pub(crate) fn time(w: &mut CdrWriter, unix_ns: u64) {
    let sec = i32::try_from(unix_ns / 1_000_000_000).unwrap_or(i32::MAX);
    // Below 1e9: fits.
    let nanosec = u32::try_from(unix_ns % 1_000_000_000).unwrap_or(0);
    w.i32(sec);
    w.u32(nanosec);
}

/// A `Point` or `Vector3`.
pub(crate) fn xyz(w: &mut CdrWriter, v: [f64; 3]) {
    for x in v {
        w.f64(x);
    }
}

fn quaternion_xyzw(w: &mut CdrWriter, wxyz: [f32; 4]) {
    let [qw, qx, qy, qz] = wxyz.map(f64::from);
    for x in [qx, qy, qz, qw] {
        w.f64(x);
    }
}

/// The record message of `s`.
#[must_use]
pub fn record_message(s: &TelemetrySample) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(TelemetrySample::BYTES);
    s.write_record(&mut bytes);
    ros2::cdr_from_record(TelemetrySample::FIELDS, &bytes)
}

/// The measured pose of `s` (position of the newest frame, attitude estimate), stamped
/// `stamp_unix_ns`: its log time (a headless flight, without a wall clock, stamps its flight
/// time, as it logs it).
#[must_use]
pub fn pose_message(s: &TelemetrySample, stamp_unix_ns: u64) -> Vec<u8> {
    let mut w = CdrWriter::new();
    time(&mut w, stamp_unix_ns);
    w.string(WORLD_FRAME);
    xyz(&mut w, s.position_m.map(f64::from));
    quaternion_xyzw(&mut w, s.attitude_wxyz);
    w.finish()
}

/// The reference pose of `s`: the reference position, level, at the reference yaw; stamped
/// `stamp_unix_ns` as [`pose_message`].
#[must_use]
pub fn reference_message(s: &TelemetrySample, stamp_unix_ns: u64) -> Vec<u8> {
    let mut w = CdrWriter::new();
    time(&mut w, stamp_unix_ns);
    w.string(WORLD_FRAME);
    xyz(&mut w, s.reference_m.map(f64::from));
    let half = f64::from(s.reference_yaw_rad) / 2.0;
    for x in [0.0, 0.0, half.sin(), half.cos()] {
        w.f64(x);
    }
    w.finish()
}

/// The `world` → `body` transform of `s`, stamped `stamp_unix_ns` as [`pose_message`] (viewers
/// look transforms up by this stamp).
#[must_use]
pub fn tf_message(s: &TelemetrySample, stamp_unix_ns: u64) -> Vec<u8> {
    let mut w = CdrWriter::new();
    time(&mut w, stamp_unix_ns);
    w.string(WORLD_FRAME);
    w.string(BODY_FRAME);
    xyz(&mut w, s.position_m.map(f64::from));
    quaternion_xyzw(&mut w, s.attitude_wxyz);
    w.finish()
}

/// The log level of an event: errors for failsafes and kills, warnings for what an operator
/// must look at, information for the rest.
#[must_use]
pub fn log_level(e: &Event) -> u8 {
    use controller::flight::FlightState;
    use protocol::EventKind;
    match &e.kind {
        EventKind::Failsafe { .. }
        | EventKind::LoopEnded { .. }
        | EventKind::StateChanged {
            to: FlightState::Killed,
            ..
        } => 4,
        EventKind::Warning { .. }
        | EventKind::EventsLost { .. }
        | EventKind::LoopStalled { .. }
        | EventKind::LinkChanged { up: false, .. } => 3,
        _ => 2,
    }
}

/// The log message of `e`, stamped `unix_ns`: its JSON as the message, who made it as the name.
#[must_use]
pub fn log_message(e: &Event, unix_ns: u64) -> Vec<u8> {
    let mut w = CdrWriter::new();
    time(&mut w, unix_ns);
    w.u8(log_level(e));
    w.string(&serde_json::to_string(e).unwrap_or_default());
    w.string(&e.who);
    w.string("");
    w.u32(0);
    w.finish()
}

/// The level, message and name of a log message (the inverse of [`log_message`]); `None` for
/// bytes that are not one.
#[must_use]
pub fn log_from_cdr(data: &[u8]) -> Option<(u8, String, String)> {
    // After the 4-byte header: sec (i32), nanosec (u32), level (u8), then strings aligned to 4.
    let body = data.get(ros2::CDR_LE.len()..)?;
    let level = *body.get(8)?;
    let mut at = 12;
    let mut string = || {
        let len = u32::from_le_bytes(body.get(at..at + 4)?.try_into().ok()?) as usize;
        let text = body.get(at + 4..at + 4 + len.checked_sub(1)?)?;
        at = (at + 4 + len).div_ceil(4) * 4;
        String::from_utf8(text.to_vec()).ok()
    };
    let message = string()?;
    let name = string()?;
    Some((level, message, name))
}

#[cfg(test)]
mod tests {
    use super::{
        log_definition, mocap_definition, pose_definition, record_definition, tf_definition,
    };
    use crate::scene::scene_definition;

    /// A `.msg` line starts with its type, a comment or a section's `MSG:` header: rosidl's
    /// parser (behind the official Python decoder) splits it at the first space, so an indented
    /// line has an empty type and the whole schema fails to parse.
    #[test]
    fn every_schema_line_starts_at_the_first_column() {
        for (name, text) in [
            ("pose", pose_definition()),
            ("tf", tf_definition()),
            ("log", log_definition()),
            ("mocap", mocap_definition()),
            ("record", record_definition()),
            ("scene", scene_definition()),
        ] {
            for line in text.lines().filter(|l| !l.is_empty()) {
                assert!(
                    !line.starts_with(char::is_whitespace),
                    "{name}: an indented line: {line:?}"
                );
            }
        }
    }
}
