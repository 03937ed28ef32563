//! Test support: telemetry samples.

use protocol::{FlightState, TelemetrySample};

/// A level, resting sample at `time_s` in `state` with x = `x_m` and reference x = `ref_x_m`,
/// both 10 cm up, and a fresh mocap frame.
pub fn sample(
    tick: u64,
    time_s: f64,
    state: FlightState,
    x_m: f32,
    ref_x_m: f32,
) -> TelemetrySample {
    let mut s = TelemetrySample::resting(tick, time_s, state);
    s.position_m = [x_m, 0.0, 0.1];
    s.reference_m = [ref_x_m, 0.0, 0.1];
    s.position_error_m = [ref_x_m - x_m, 0.0, 0.0];
    s.mocap_age_s = Some(0.002);
    s
}
