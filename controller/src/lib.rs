//! # Beeline flight core
//!
//! The physics and the mathematics of the Beeline ground station, nothing else: pure,
//! deterministic, seeded, no clock, no I/O, no threads, no logging. Everything that flies — in
//! the real-time loop, in a batch experiment, in a test or in the browser — is this crate.
//!
//! It implements the control system of Gonçalves, Trygstad & Pérez-Arancibia, "Model-Reference
//! Adaptive Flight Control of a 95-mg Insect-Scale Flapping-Wing Aerial Robot" (the reference
//! paper) as restated in `SPEC.md`:
//!
//! * [`math`]: quaternion maps, Lyapunov and Riccati solvers, a seeded RNG;
//! * [`vehicle`]: the Bee++ parameters and its four-wing actuator map;
//! * [`plant`] and [`scenario`]: the simulated Bee++ and the disturbances of SPEC §5;
//! * [`estimate`]: the hybrid multiplicative EKF for ω and ω_d and the benchmark D(s) filter;
//! * [`control`]: the position law of eq. 4 with the MRAC of eqs. 8–13, the quaternion attitude
//!   law and the mixer;
//! * [`trajectory`]: take-off, hover, the paper's circle, figure-eight, waypoints, landing;
//! * [`params`]: the parameter registry, validation and gain certification;
//! * [`metrics`]: RMS, experimental standard deviation and the vibration metric ν;
//! * [`flight`]: the one flight step that the server loop, batch runs and tests all call;
//! * [`sim`] and [`trim`]: the closed loop of a simulated flight, and the hover trim calibration
//!   a lab flies before its experiments.
//!
//! Units are SI throughout; frames and quaternions follow SPEC §0 (n3 up, Hamilton, scalar first,
//! `q = q_NB`).

pub mod control;
pub mod estimate;
pub mod flight;
pub mod math;
pub mod metrics;
pub mod mocap;
pub mod params;
pub mod plant;
pub mod scenario;
pub mod sim;
pub mod trajectory;
pub mod trim;
pub mod validate;
pub mod vehicle;
