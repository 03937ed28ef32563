//! Beeline wire types shared by the server and the dashboard (telemetry frames, commands,
//! events, error bodies). The ground-station issue fills this crate; today it holds only the
//! protocol version so that both ends can already agree on it.

/// Version of the Beeline wire protocol; bumped on any incompatible change.
pub const PROTOCOL_VERSION: u32 = 0;
