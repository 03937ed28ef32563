//! Validation of a vehicle model: the nominal one the flight step believes in, and the true one a
//! simulator draws from it.

use crate::validate::{FieldError, check, check_positive, check3};

use super::VehicleParams;

/// Rejects a vehicle that cannot fly or be simulated (non-finite or non-physical fields); fields
/// are named `vehicle.*`.
///
/// # Errors
/// [`FieldError`] for the first non-finite or non-physical field.
pub fn validate(v: &VehicleParams) -> Result<(), FieldError> {
    check_positive("vehicle.mass_kg", v.mass_kg, 1.0)?;
    check3(
        "vehicle.inertia_diag_kg_m2",
        &v.inertia_diag_kg_m2,
        1e-15,
        1e-3,
    )?;
    let d = &v.inertia_diag_kg_m2;
    check("vehicle.inertia_diag_kg_m2[0]", d.x, 1e-15, d.y + d.z)?;
    check("vehicle.inertia_diag_kg_m2[1]", d.y, 1e-15, d.x + d.z)?;
    check("vehicle.inertia_diag_kg_m2[2]", d.z, 1e-15, d.x + d.y)?;
    check_positive("vehicle.voltage_max_v", v.voltage_max_v, 1e4)?;
    for (i, k) in v.lift_gain_n_per_v2.iter().enumerate() {
        // Positive: the mixer divides by k_L to find the voltage.
        check_positive(&format!("vehicle.lift_gain_n_per_v2[{i}]"), *k, 1e-3)?;
    }
    check_positive("vehicle.thrust_max_n", v.thrust_max_n, 1.0)?;
    check_positive(
        "vehicle.torque_max_roll_pitch_nm",
        v.torque_max_roll_pitch_nm,
        1e-2,
    )?;
    check_positive("vehicle.torque_max_yaw_nm", v.torque_max_yaw_nm, 1e-2)?;
    check(
        "vehicle.drag_coeff_n_s_per_m",
        v.drag_coeff_n_s_per_m,
        0.0,
        1.0,
    )?;
    check3("vehicle.drag_point_m", &v.drag_point_m, -0.1, 0.1)?;
    check_positive(
        "vehicle.actuator_time_constant_s",
        v.actuator_time_constant_s,
        1.0,
    )?;
    check_positive("vehicle.flapping_hz", v.flapping_hz, 1e4)?;
    check("vehicle.wings.cop_radius_m", v.wings.cop_radius_m, 0.0, 0.1)?;
    check(
        "vehicle.wings.cop_height_m",
        v.wings.cop_height_m,
        -0.1,
        0.1,
    )?;
    check(
        "vehicle.wings.stroke_tilt_rad",
        v.wings.stroke_tilt_rad,
        -1.5,
        1.5,
    )?;
    Ok(())
}
