//! # Beeline's flight recorder
//!
//! Flights as MCAP files (<https://mcap.dev>), the format Foxglove, Lichtblick, ROS 2 bags and
//! the official `mcap` readers (Rust, Python, C++, Go) open. Every channel is CDR with a
//! `ros2msg` schema ([`channels`]): the per-tick record with every field plottable by name
//! (`beeline_msgs/msg/Record`, generated from the record's declaration), the pose, the
//! reference and the body frame in Foxglove's own schemas (`foxglove_msgs/msg/PoseInFrame`,
//! `FrameTransform`), the 3D scene as `foxglove_msgs/msg/SceneUpdate` ([`scene`]), the events as
//! `foxglove_msgs/msg/Log`, and a real vehicle's motion-capture reports as received.
//!
//! * [`writer`]: a recording being written — zstd chunks closed and the file synced at least
//!   once a second, so a station killed with SIGKILL leaves a file readable up to its last
//!   second; a clean finish writes MCAP's summary and indexes.
//! * [`read`]: the records of a file back (complete or cut), and [`read::recover`], a complete,
//!   indexed copy of a cut file.
//! * [`replay`]: a finished file read through its index, one chunk at a time, from any flight
//!   time on — for replays of hour-long flights in bounded memory.
//!
//! Written with the `mcap` crate (the format's reference Rust implementation, reader and
//! writer, small): the Foxglove SDK would bring protobuf schemas and its own WebSocket server
//! and runtime, which the station does not use, and CDR is what `mcap-ros2-support` and
//! rosbag2 readers decode without Beeline's help.

pub mod channels;
pub mod read;
pub mod replay;
pub mod scene;
pub mod writer;

pub use channels::MocapReport;
pub use read::{Contents, ReadError, read, recover};
pub use replay::{Cursor, ReplayError, ReplayFile};
pub use writer::{FlightInfo, RecordError, Recording, Storage, SyncFile};
