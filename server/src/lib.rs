//! # Beeline ground station
//!
//! The part of Beeline that owns time and I/O: the `beeline` command line (the headless flight
//! runner, and the files of the `experiment` crate's study), the real-time flight loop, the hub between the loop and the clients,
//! and the REST/WebSocket API. It never re-implements the mathematics: every flight is
//! `controller::flight::FlightController::step` on `sim::simulation::Simulation`.

pub mod api;
pub mod arena;
pub mod cli;
pub mod config;
pub mod doctor;
pub mod flight_csv;
pub mod flight_loop;
pub mod flight_setup;
mod flight_tally;
pub mod hub;
pub mod lock;
pub mod recording;
pub mod replay;
pub mod run_marker;
pub mod serve;
pub mod wall_clock;
