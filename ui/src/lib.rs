//! Beeline web dashboard. The dashboard issue turns this crate into the eframe/wgpu app;
//! until then it only re-exports the protocol version it was built against.

/// The wire-protocol version this dashboard speaks.
pub const PROTOCOL_VERSION: u32 = protocol::PROTOCOL_VERSION;
