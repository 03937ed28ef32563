//! The channels the Foxglove endpoint advertises: the recorder's own topics and schemas
//! (`recorder::channels`), so that a layout made on a live flight opens its recording too. Every
//! channel is CDR with a `ros2msg` schema.

use protocol::{Event, TelemetrySample};
use recorder::channels as rec;
use recorder::scene;
use serde::Serialize;

/// One advertised channel, as the `advertise` op lists it.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "camelCase")]
pub struct Advertised {
    /// The channel's id.
    pub id: u32,
    /// Its topic.
    pub topic: &'static str,
    /// `cdr`.
    pub encoding: &'static str,
    /// The ROS 2 type name.
    pub schema_name: &'static str,
    /// The `ros2msg` definition.
    pub schema: String,
    /// `ros2msg`.
    pub schema_encoding: &'static str,
}

/// What a channel carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The per-tick record.
    Record,
    /// The measured pose.
    Pose,
    /// The reference pose.
    Reference,
    /// The `world` → `body` transform.
    Transform,
    /// The events.
    Events,
    /// The 3D scene (`recorder::scene`).
    Scene,
}

impl Source {
    /// Every channel, in id order (ids from 1).
    pub const ALL: [Self; 6] = [
        Self::Record,
        Self::Pose,
        Self::Reference,
        Self::Transform,
        Self::Events,
        Self::Scene,
    ];

    /// The channel's id.
    #[must_use]
    pub fn id(self) -> u32 {
        match self {
            Self::Record => 1,
            Self::Pose => 2,
            Self::Reference => 3,
            Self::Transform => 4,
            Self::Events => 5,
            Self::Scene => 6,
        }
    }

    /// The channel of `id`.
    #[must_use]
    pub fn of(id: u32) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.id() == id)
    }

    /// The rate a subscription gets when it asks for none, Hz: the record at the dashboard's
    /// plot resolution, the viewer channels and the scene at the recorder's 200 and 10 Hz;
    /// events all.
    #[must_use]
    pub fn default_rate_hz(self) -> f64 {
        match self {
            Self::Record => 100.0,
            Self::Pose | Self::Reference | Self::Transform => 200.0,
            Self::Scene => 10.0,
            Self::Events => f64::INFINITY,
        }
    }

    /// The channel as advertised.
    #[must_use]
    pub fn advertised(self) -> Advertised {
        let (topic, schema_name, schema) = match self {
            Self::Record => (
                rec::RECORD_TOPIC,
                rec::RECORD_SCHEMA,
                rec::record_definition(),
            ),
            Self::Pose => (rec::POSE_TOPIC, rec::POSE_SCHEMA, rec::pose_definition()),
            Self::Reference => (
                rec::REFERENCE_TOPIC,
                rec::POSE_SCHEMA,
                rec::pose_definition(),
            ),
            Self::Transform => (rec::TF_TOPIC, rec::TF_SCHEMA, rec::tf_definition()),
            Self::Events => (rec::EVENTS_TOPIC, rec::LOG_SCHEMA, rec::log_definition()),
            Self::Scene => (
                scene::SCENE_TOPIC,
                scene::SCENE_SCHEMA,
                scene::scene_definition(),
            ),
        };
        Advertised {
            id: self.id(),
            topic,
            encoding: rec::MESSAGE_ENCODING,
            schema_name,
            schema,
            schema_encoding: rec::SCHEMA_ENCODING,
        }
    }

    /// The message of sample `s` on this channel (`None` for the events and the scene, which
    /// have their own).
    #[must_use]
    pub fn sample_message(self, s: &TelemetrySample) -> Option<Vec<u8>> {
        match self {
            Self::Record => Some(rec::record_message(s)),
            Self::Pose => Some(rec::pose_message(s, s.unix_time_ns)),
            Self::Reference => Some(rec::reference_message(s, s.unix_time_ns)),
            Self::Transform => Some(rec::tf_message(s, s.unix_time_ns)),
            Self::Events | Self::Scene => None,
        }
    }

    /// The message of event `e` (the events channel's).
    #[must_use]
    pub fn event_message(e: &Event) -> Vec<u8> {
        rec::log_message(e, e.unix_ms.saturating_mul(1_000_000))
    }
}
