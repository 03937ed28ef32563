//! # Beeline ground station
//!
//! The part of Beeline that owns time and I/O: the `beeline` command line, the headless flight
//! and experiment runners, and (with the ground-station issue) the real-time loop, the mocap and
//! actuator adapters and the REST/WebSocket API. It never re-implements the mathematics: every
//! flight is `controller::flight::FlightController::step` on `controller::sim::Simulation`.

pub mod cli;
pub mod experiment;
pub mod flight_log;
pub mod inputs;
