//! Test support: telemetry samples built field by field.

use protocol::{FlightState, Mode, TelemetrySample};

/// A level, resting sample at `time_s` in `state` with x = `x_m` and reference x = `ref_x_m`.
pub fn sample(
    tick: u64,
    time_s: f64,
    state: FlightState,
    x_m: f32,
    ref_x_m: f32,
) -> TelemetrySample {
    let json = serde_json::json!({
        "tick": tick, "time_s": time_s, "unix_time_ns": 0, "state": state,
        "failsafe": null, "mode": Mode::PAPER, "flags": 0,
        "position_m": [x_m, 0.0, 0.1], "velocity_m_s": [0.0, 0.0, 0.0],
        "reference_m": [ref_x_m, 0.0, 0.1], "reference_velocity_m_s": [0.0, 0.0, 0.0],
        "reference_yaw_rad": 0.0, "attitude_wxyz": [1.0, 0.0, 0.0, 0.0],
        "attitude_rpy_rad": [0.0, 0.0, 0.0], "desired_attitude_wxyz": [1.0, 0.0, 0.0, 0.0],
        "rate_rad_s": [0.0, 0.0, 0.0], "desired_rate_rad_s": [0.0, 0.0, 0.0],
        "ekf_rate_rad_s": [0.0, 0.0, 0.0], "lpf_rate_rad_s": [0.0, 0.0, 0.0],
        "desired_force_n": [0.0, 0.0, 0.0], "adaptive_force_n": [0.0, 0.0, 0.0],
        "thrust_n": 0.0, "torque_nm": [0.0, 0.0, 0.0], "voltages_v": [0.0, 0.0, 0.0, 0.0],
        "mocap_age_s": 0.002, "true_position_m": null
    });
    serde_json::from_value(json).expect("a complete sample")
}
