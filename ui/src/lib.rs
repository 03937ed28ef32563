//! # Beeline web dashboard
//!
//! An eframe/egui app compiled to `wasm32-unknown-unknown` with the wgpu renderer (WebGPU where
//! the browser has it, WebGL2 otherwise), served by `beeline serve` at `/`. It talks to the
//! station over one WebSocket (`/api/ws`): telemetry at 500 Hz as binary frames, events, and the
//! operator's commands.
//!
//! The state handling — [`ring`], [`columns`], [`forms`], [`commands`], [`state`] — is plain
//! Rust, and the panels and plots ([`view`]) are egui drawing code; all are built and tested on
//! the host. The 3D viewer, the eframe runner and the browser link exist only on wasm32.

pub mod commands;
pub mod event_text;
pub mod forms;
pub mod hold;
pub mod plot_buckets;
pub mod ring;
pub mod state;
pub mod view;

#[cfg(test)]
mod testing;

#[cfg(target_arch = "wasm32")]
mod web;

/// The wire-protocol version this dashboard speaks.
pub const PROTOCOL_VERSION: u32 = protocol::PROTOCOL_VERSION;
