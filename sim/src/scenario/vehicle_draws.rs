//! Sections of a [`super::Scenario`] that perturb the true vehicle, drawn per flight by the plant:
//! D3 bias, D4 actuator map, D5 mass properties, D6 vibration, D9 actuator dynamics (SPEC §1.3,
//! §1.4, §5) and the D11 drifting torque (Beeline's addition to SPEC §5).

use serde::{Deserialize, Serialize};

use controller::math::Vec3;

use controller::validate::{FieldError, check, check3};

/// D3: wing misalignment / CoM offset, drawn per flight (SPEC §5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BiasConfig {
    /// Whether the bias acts.
    pub enabled: bool,
    /// Std of the body torque bias τ_bias per body axis at hover thrust, N·m (0.15, 0.15, 0.05 µN·m).
    pub torque_std_nm: Vec3,
    /// Half-width of the uniform per-wing lift offset, fraction of the hover lift per wing (0.05).
    pub lift_offset_rel: f64,
}

impl Default for BiasConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            torque_std_nm: Vec3::new(0.15e-6, 0.15e-6, 0.05e-6),
            lift_offset_rel: 0.05,
        }
    }
}

/// D11: a drifting body torque at hover thrust, per body axis an Ornstein–Uhlenbeck process
/// (scaled by thrust/weight like D3): the part of the misalignment torque that changes during a
/// flight — actuator creep, piezo heating, a tether whose pull changes — and that a trim made
/// before the flight cannot remove.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TorqueDriftConfig {
    /// Whether the drift acts.
    pub enabled: bool,
    /// Stationary standard deviation per body axis at hover thrust, N·m
    /// (0.3, 0.3, 0.1 µN·m: a sixth of the ≈ 2 µN·m roll/pitch authority).
    pub std_nm: Vec3,
    /// Correlation time τ_c, s (5: seconds to tens of seconds).
    pub correlation_time_s: f64,
}

impl Default for TorqueDriftConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            std_nm: Vec3::new(0.3e-6, 0.3e-6, 0.1e-6),
            correlation_time_s: 5.0,
        }
    }
}

impl TorqueDriftConfig {
    /// Rejects non-finite or out-of-range values (field paths `torque_drift.*`).
    ///
    /// # Errors
    /// [`FieldError`] for the first offending field.
    pub fn validate(&self) -> Result<(), FieldError> {
        check3("torque_drift.std_nm", &self.std_nm, 0.0, 1e-4)?;
        check(
            "torque_drift.correlation_time_s",
            self.correlation_time_s,
            1e-3,
            1e4,
        )
    }
}

/// D4: actuator-map uncertainty, `M_true = S (I + E) S⁻¹ M` and per-wing k_L (SPEC §1.3, §5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActuatorMapConfig {
    /// Whether the true map differs from the nominal one.
    pub enabled: bool,
    /// Std ε of each entry of E in normalised units (m g, 1 µN·m), dimensionless (0.03).
    pub cross_coupling_std: f64,
    /// Std of the per-wing lift-gain error, fraction of k_L (0.1).
    pub lift_gain_rel_std: f64,
    /// The per-wing lift-gain error is clipped to ±this fraction of k_L (0.2: SPEC §1.3's
    /// 10–20 % gain error; a wing 30 % weak cannot lift its share of the hover at 250 V, and a
    /// lab would replace it).
    pub lift_gain_rel_max: f64,
    /// Std of each wing's linear k_L drift, fraction per s (1e-3 = 1 %/10 s).
    pub lift_gain_drift_rel_per_s: f64,
    /// Clap-and-fling: relative change of the roll-torque row of M_true (e.g. +0.13).
    pub roll_authority_rel: f64,
    /// Clap-and-fling: relative change of the pitch-torque row of M_true (e.g. −0.13).
    pub pitch_authority_rel: f64,
}

impl Default for ActuatorMapConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            cross_coupling_std: 0.03,
            lift_gain_rel_std: 0.1,
            lift_gain_rel_max: 0.2,
            lift_gain_drift_rel_per_s: 1e-3,
            roll_authority_rel: 0.0,
            pitch_authority_rel: 0.0,
        }
    }
}

/// D5: inertia and mass uncertainty, drawn per flight (SPEC §5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MassPropertiesConfig {
    /// Whether the true mass properties differ from the nominal ones.
    pub enabled: bool,
    /// Std of the relative error of each principal moment (0.2; clipped at ±2.5 std).
    pub inertia_rel_std: f64,
    /// Half-width of the uniform products of inertia, fraction of Jxx (0.05).
    pub inertia_off_diagonal_rel: f64,
    /// Half-width of the uniform relative mass error (0.05).
    pub mass_rel: f64,
}

impl Default for MassPropertiesConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            inertia_rel_std: 0.2,
            inertia_off_diagonal_rel: 0.05,
            mass_rel: 0.05,
        }
    }
}

/// D6: flapping vibration at f and 2f, scaled by thrust/weight (SPEC §1.4, §5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VibrationConfig {
    /// Whether the vibration acts.
    pub enabled: bool,
    /// Torque amplitude at the flapping frequency f at hover thrust, N·m (0.3 µN·m).
    pub torque_at_f_nm: f64,
    /// Torque amplitude at 2f at hover thrust, N·m (0.1 µN·m).
    pub torque_at_2f_nm: f64,
    /// Force amplitude along b3 at 2f, fraction of the current thrust (0.2).
    pub force_at_2f_rel_thrust: f64,
}

impl Default for VibrationConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            torque_at_f_nm: 0.3e-6,
            torque_at_2f_nm: 0.1e-6,
            force_at_2f_rel_thrust: 0.2,
        }
    }
}

/// D9: actuator envelope lag (τ_act of the vehicle) and DAC quantization (SPEC §1.3, §5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActuatorDynamicsConfig {
    /// Whether lift lags the command and voltages are quantized (off: instantaneous, exact).
    pub enabled: bool,
    /// DAC resolution over 0–V_max, bits (12; 0 = no quantization).
    pub dac_bits: u32,
    /// Std of the per-wing relative error of τ_act, drawn per flight (0; clipped at ±0.5).
    pub time_constant_rel_std: f64,
}

impl Default for ActuatorDynamicsConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            dac_bits: 12,
            time_constant_rel_std: 0.0,
        }
    }
}

impl BiasConfig {
    /// Rejects non-finite or out-of-range values (field paths `bias.*`).
    ///
    /// # Errors
    /// [`FieldError`] for the first offending field.
    pub fn validate(&self) -> Result<(), FieldError> {
        check3("bias.torque_std_nm", &self.torque_std_nm, 0.0, 1e-4)?;
        check("bias.lift_offset_rel", self.lift_offset_rel, 0.0, 0.5)
    }
}

impl ActuatorMapConfig {
    /// Rejects non-finite or out-of-range values (field paths `actuator_map.*`).
    ///
    /// # Errors
    /// [`FieldError`] for the first offending field.
    pub fn validate(&self) -> Result<(), FieldError> {
        check(
            "actuator_map.cross_coupling_std",
            self.cross_coupling_std,
            0.0,
            0.5,
        )?;
        check(
            "actuator_map.lift_gain_rel_std",
            self.lift_gain_rel_std,
            0.0,
            0.3,
        )?;
        check(
            "actuator_map.lift_gain_rel_max",
            self.lift_gain_rel_max,
            0.0,
            0.5,
        )?;
        let d = self.lift_gain_drift_rel_per_s;
        check("actuator_map.lift_gain_drift_rel_per_s", d, 0.0, 0.1)?;
        check(
            "actuator_map.roll_authority_rel",
            self.roll_authority_rel,
            -0.5,
            0.5,
        )?;
        check(
            "actuator_map.pitch_authority_rel",
            self.pitch_authority_rel,
            -0.5,
            0.5,
        )
    }
}

impl MassPropertiesConfig {
    /// Rejects non-finite or out-of-range values (field paths `mass_properties.*`).
    ///
    /// # Errors
    /// [`FieldError`] for the first offending field.
    pub fn validate(&self) -> Result<(), FieldError> {
        check(
            "mass_properties.inertia_rel_std",
            self.inertia_rel_std,
            0.0,
            0.25,
        )?;
        let od = self.inertia_off_diagonal_rel;
        check("mass_properties.inertia_off_diagonal_rel", od, 0.0, 0.2)?;
        check("mass_properties.mass_rel", self.mass_rel, 0.0, 0.5)
    }
}

impl VibrationConfig {
    /// Rejects non-finite or out-of-range values (field paths `vibration.*`).
    ///
    /// # Errors
    /// [`FieldError`] for the first offending field.
    pub fn validate(&self) -> Result<(), FieldError> {
        check("vibration.torque_at_f_nm", self.torque_at_f_nm, 0.0, 1e-4)?;
        check("vibration.torque_at_2f_nm", self.torque_at_2f_nm, 0.0, 1e-4)?;
        check(
            "vibration.force_at_2f_rel_thrust",
            self.force_at_2f_rel_thrust,
            0.0,
            2.0,
        )
    }
}

impl ActuatorDynamicsConfig {
    /// Rejects non-finite or out-of-range values (field paths `actuator_dynamics.*`).
    ///
    /// # Errors
    /// [`FieldError`] for the first offending field.
    pub fn validate(&self) -> Result<(), FieldError> {
        check(
            "actuator_dynamics.dac_bits",
            f64::from(self.dac_bits),
            0.0,
            24.0,
        )?;
        let ts = self.time_constant_rel_std;
        check("actuator_dynamics.time_constant_rel_std", ts, 0.0, 0.5)
    }
}
