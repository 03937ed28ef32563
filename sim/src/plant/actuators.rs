//! The four wing actuators of SPEC §1.3 as the plant sees them (truth side).
//!
//! Per wing i, at time t:
//!
//! 1. the drive electronics clamp the commanded amplitude to [0, V_max] (their physical limit,
//!    not a controller feature; non-finite commands give 0 V) and, with D9, quantize it to the
//!    12-bit DAC grid;
//! 2. commanded lift `L_cmd,i = k_L,i (1 + d_i t) V_i²` with the true, drifting gain (D4);
//! 3. with D9 the lift envelope follows `L_cmd` through a first-order lag τ_act,i
//!    (`τ L̇ = L_cmd − L`, integrated exactly under the zero-order hold);
//! 4. the D3 misalignment offset `δ_i` is added, faded in over the first hover-lift's worth of
//!    lift so that a wing at rest produces nothing: `L_i = max(0, L + δ_i min(1, L/L_hover))`;
//! 5. the wrench is `u = M_true L` ([`controller::vehicle::wrench_from_lifts`]).

use nalgebra::{Matrix4, Vector4};
use serde::{Deserialize, Serialize};

use controller::vehicle::{WING_COUNT, wrench_from_lifts};

/// The envelope lag's factors over one interval (see [`ActuatorParams::lag_over`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagFactors {
    /// The interval, s.
    pub dt_s: f64,
    /// `e^{−dt/τ}` per wing.
    pub decay: [f64; WING_COUNT],
    /// `(1 − e^{−dt/τ})/(dt/τ)` per wing.
    pub average: [f64; WING_COUNT],
}

/// True actuator parameters of one flight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActuatorParams {
    /// Largest amplitude the drive electronics can produce, V.
    pub voltage_max_v: f64,
    /// DAC step, V (0: no quantization).
    pub dac_step_v: f64,
    /// True lift gain of each wing at t = 0, N/V².
    pub lift_gain_n_per_v2: [f64; WING_COUNT],
    /// Linear drift of each wing's gain, fraction of its initial value per s.
    pub lift_gain_drift_rel_per_s: [f64; WING_COUNT],
    /// Misalignment lift offset of each wing at full engagement, N.
    pub lift_offset_n: [f64; WING_COUNT],
    /// Lift above which the offset is fully engaged (the nominal hover lift per wing), N.
    pub offset_engaged_lift_n: f64,
    /// Envelope time constant τ_act of each wing, s (used only when `lag_enabled`).
    pub time_constant_s: [f64; WING_COUNT],
    /// Whether the envelope lag acts (D9).
    pub lag_enabled: bool,
    /// True mixing matrix M_true: lifts (N) → [f_t (N), τ1, τ2, τ3 (N·m)].
    pub mixing_matrix: Matrix4<f64>,
}

/// Actuator state: the drive voltages and the lift envelopes.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ActuatorState {
    /// Amplitudes actually applied (after clamp and quantization), V.
    pub applied_voltage_v: [f64; WING_COUNT],
    /// Lift envelope of each wing before the misalignment offset, N.
    pub envelope_lift_n: [f64; WING_COUNT],
}

impl ActuatorParams {
    /// The amplitude the electronics produce for a command, V: clamped to [0, V_max] (NaN → 0),
    /// then rounded to the DAC grid when quantization is on.
    #[must_use]
    pub fn drive_voltage_v(&self, command_v: f64) -> f64 {
        let v = if command_v.is_finite() {
            command_v.clamp(0.0, self.voltage_max_v)
        } else {
            0.0
        };
        if self.dac_step_v > 0.0 {
            ((v / self.dac_step_v).round() * self.dac_step_v).min(self.voltage_max_v)
        } else {
            v
        }
    }

    /// True gain of `wing` at `t_s`, N/V² (drift floored at 10 % of the initial gain).
    #[must_use]
    pub fn lift_gain_at(&self, wing: usize, t_s: f64) -> f64 {
        let drift = (1.0 + self.lift_gain_drift_rel_per_s[wing] * t_s).max(0.1);
        self.lift_gain_n_per_v2[wing] * drift
    }

    /// Lift delivered by `wing` for an envelope lift (N), with the misalignment offset, N ≥ 0.
    #[must_use]
    pub fn delivered_lift_n(&self, wing: usize, envelope_lift_n: f64) -> f64 {
        let engaged = if self.offset_engaged_lift_n > 0.0 {
            (envelope_lift_n / self.offset_engaged_lift_n).clamp(0.0, 1.0)
        } else {
            1.0
        };
        (envelope_lift_n + self.lift_offset_n[wing] * engaged).max(0.0)
    }

    /// Sets the applied voltages from the commands (clamp, NaN → 0, quantization).
    pub fn apply_voltages(&self, state: &mut ActuatorState, commands_v: &[f64; WING_COUNT]) {
        for (applied, cmd) in state.applied_voltage_v.iter_mut().zip(commands_v) {
            *applied = self.drive_voltage_v(*cmd);
        }
    }

    /// The first-order lag's factors over an interval of `dt_s` per wing: the envelope's decay
    /// `e^{−dt/τ}` and the interval-average weight `(1 − e^{−dt/τ})/(dt/τ)`. They depend only on
    /// the interval, so the plant computes them once per control tick for all its substeps.
    #[must_use]
    pub fn lag_over(&self, dt_s: f64) -> LagFactors {
        let mut f = LagFactors {
            dt_s,
            decay: [1.0; WING_COUNT],
            average: [1.0; WING_COUNT],
        };
        if self.lag_enabled {
            for i in 0..WING_COUNT {
                let x = dt_s / self.time_constant_s[i];
                f.decay[i] = (-x).exp();
                f.average[i] = -(-x).exp_m1() / x;
            }
        }
        f
    }

    /// Advances the envelopes over `[t_s, t_s + lag.dt_s]` under the held voltages and returns
    /// the delivered lift averaged over the interval (exact for the first-order lag), N. `lag`
    /// holds the interval's factors from [`Self::lag_over`].
    pub fn advance(
        &self,
        state: &mut ActuatorState,
        t_s: f64,
        lag: &LagFactors,
    ) -> [f64; WING_COUNT] {
        let mut mean = [0.0; WING_COUNT];
        for (i, m) in mean.iter_mut().enumerate() {
            let v = state.applied_voltage_v[i];
            let target = self.lift_gain_at(i, t_s + 0.5 * lag.dt_s) * v * v;
            let start = state.envelope_lift_n[i];
            let average = if self.lag_enabled {
                state.envelope_lift_n[i] = target + (start - target) * lag.decay[i];
                // ∫ of the exponential approach over the interval, divided by dt.
                target + (start - target) * lag.average[i]
            } else {
                state.envelope_lift_n[i] = target;
                target
            };
            *m = self.delivered_lift_n(i, average);
        }
        mean
    }

    /// Delivered lifts at the current envelope, N.
    #[must_use]
    pub fn delivered_lifts_n(&self, state: &ActuatorState) -> [f64; WING_COUNT] {
        let mut out = [0.0; WING_COUNT];
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.delivered_lift_n(i, state.envelope_lift_n[i]);
        }
        out
    }

    /// Stroke-averaged wrench `[f_t (N), τ1, τ2, τ3 (N·m)]` (body frame) of the lifts (N).
    #[must_use]
    pub fn wrench(&self, lifts_n: &[f64; WING_COUNT]) -> Vector4<f64> {
        wrench_from_lifts(&self.mixing_matrix, &Vector4::from_column_slice(lifts_n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use controller::vehicle::VehicleParams;

    fn params(lag: bool) -> ActuatorParams {
        let v = VehicleParams::bee_plus_plus();
        ActuatorParams {
            voltage_max_v: v.voltage_max_v,
            dac_step_v: v.voltage_max_v / 4095.0,
            lift_gain_n_per_v2: v.lift_gain_n_per_v2,
            lift_gain_drift_rel_per_s: [0.0; WING_COUNT],
            lift_offset_n: [1e-5, -1e-5, 0.0, 0.0],
            offset_engaged_lift_n: 2.5e-4,
            time_constant_s: [8e-3; WING_COUNT],
            lag_enabled: lag,
            mixing_matrix: v.wings.mixing_matrix(),
        }
    }

    #[test]
    fn drive_clamps_and_quantizes() {
        let p = params(true);
        assert!(p.drive_voltage_v(-5.0).abs() < 1e-15);
        assert!(p.drive_voltage_v(f64::NAN).abs() < 1e-15);
        assert!((p.drive_voltage_v(400.0) - 250.0).abs() < 1e-12);
        let q = p.drive_voltage_v(100.01);
        assert!((q / p.dac_step_v - (q / p.dac_step_v).round()).abs() < 1e-9);
        assert!((q - 100.01).abs() <= 0.5 * p.dac_step_v + 1e-12);
    }

    #[test]
    fn resting_wing_produces_no_lift_despite_offset() {
        let p = params(false);
        assert!(p.delivered_lift_n(0, 0.0).abs() < 1e-20);
        assert!((p.delivered_lift_n(0, 5e-4) - 5.1e-4).abs() < 1e-15);
        assert!(p.delivered_lift_n(1, 1e-6) >= 0.0);
    }

    #[test]
    fn mean_lift_over_an_interval_matches_fine_integration() {
        let p = params(true);
        let mut coarse = ActuatorState::default();
        p.apply_voltages(&mut coarse, &[200.0; WING_COUNT]);
        let mut fine = coarse;
        let mean = p.advance(&mut coarse, 0.0, &p.lag_over(4e-3))[2];
        let mut sum = 0.0;
        let step = p.lag_over(1e-6);
        for k in 0..4000 {
            sum += p.advance(&mut fine, f64::from(k) * 1e-6, &step)[2];
        }
        assert!(
            (mean - sum / 4000.0).abs() < 1e-9 * mean,
            "{mean} {}",
            sum / 4000.0
        );
    }
}
