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

/// A station's status document in `state`, the flight `flight_time_s` long with the RMS
/// `rms_m`, every pre-arm check passing, `clients` connected.
pub fn status(
    state: FlightState,
    flight_time_s: f64,
    rms_m: [f64; 3],
    clients: usize,
) -> protocol::api::Status {
    use protocol::api::{Geofence, LoopHealth, LoopTiming, Status};
    use protocol::recordings::{RecorderState, RecordingStatus};
    Status {
        state,
        failsafe: None,
        mode: protocol::Mode::PAPER,
        tick: 0,
        time_s: flight_time_s,
        flight_time_s,
        flight_rms_m: rms_m,
        pre_arm: Vec::new(),
        position_m: [0.0; 3],
        reference_m: [0.0; 3],
        attitude_rpy_rad: [0.0; 3],
        trajectory: "hover".to_owned(),
        mocap_blocked: false,
        timing: LoopTiming::default(),
        clients,
        operators: 0,
        control: None,
        vehicle: "sim".to_owned(),
        scenario: "nominal".to_owned(),
        sample_age_s: None,
        flight_loop: LoopHealth::Running,
        geofence: Geofence {
            min_m: [-0.5, -0.5, -0.05],
            max_m: [0.5, 0.5, 0.6],
        },
        links: None,
        recording: RecordingStatus {
            state: RecorderState::Off,
            file: None,
            bytes: 0,
            dropped_samples: 0,
            error: None,
        },
    }
}
