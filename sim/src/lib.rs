//! # Beeline's simulated Bee++
//!
//! What is flown when no robot is attached, on the other side of the flight core's vehicle seam
//! (`controller::flight::seam`): pure, deterministic, seeded, no clock, no I/O. The flight core
//! (`controller`) never depends on this crate; the simulator uses the flight core's nominal
//! vehicle model and frame types.
//!
//! * [`plant`]: the 6-DOF rigid body (RK4 substeps), the actuators with envelope lag and the
//!   true (perturbed) actuator map, drag, ground contact, the disturbances D1–D10 and the mocap
//!   model (noise, latency, dropouts, 180° flips) of SPEC §1 and §5;
//! * [`scenario`]: which disturbances act and how strongly, with validation by field;
//! * [`simulation`]: [`simulation::SimulatedBee`] (the plant behind the seam), the closed loop
//!   of a simulated flight, and scripted flights for batch runs;
//! * [`trim`]: the hover trim a lab flies before its experiments (SPEC §1.3 step 5).

pub mod plant;
pub mod scenario;
pub mod simulation;
pub mod trim;
