//! # Beeline flight core
//!
//! What flies: the mathematics of the Beeline ground station, nothing else: pure,
//! deterministic, seeded, no clock, no I/O, no threads, no logging. Everything that flies — in
//! the real-time loop, in a batch experiment, in a test or in the browser — is this crate. What
//! is flown (the simulated Bee++) is the `sim` crate, on the other side of [`flight::seam`].
//!
//! It implements the control system of Gonçalves, Trygstad & Pérez-Arancibia, "Model-Reference
//! Adaptive Flight Control of a 95-mg Insect-Scale Flapping-Wing Aerial Robot" (the reference
//! paper) as restated in `SPEC.md`:
//!
//! * [`math`]: quaternion maps, Lyapunov and Riccati solvers, a seeded RNG;
//! * [`vehicle`]: the nominal Bee++ model: parameters, the four-wing actuator map, drag, and
//!   their validation;
//! * [`estimate`]: the hybrid multiplicative EKF for ω and ω_d and the benchmark D(s) filter;
//! * [`control`]: the position law of eq. 4 with the MRAC of eqs. 8–13, the quaternion attitude
//!   law and the mixer;
//! * [`trajectory`]: take-off, hover, the paper's circle, figure-eight, waypoints, landing;
//! * [`params`]: the parameter registry, validation and gain certification;
//! * [`metrics`]: RMS, experimental standard deviation and the vibration metric ν;
//! * [`flight`]: the one flight step that the server loop, batch runs and tests all call, and
//!   the vehicle seam it flies through;
//! * [`mocap`]: the motion-capture frame, whatever produced it;
//! * [`validate`]: the one bound and field-error type of the model's validation.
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
pub mod trajectory;
pub mod validate;
pub mod vehicle;
