//! Inverse actuator map (SPEC §1.3, "controller side"): from the commanded thrust and torques
//! to four drive-voltage amplitudes, with the saturation priorities roll/pitch > yaw > thrust.
//!
//! `L* = M̂⁻¹ u`. When some `L_i*` leaves `[0, L_max,i]`, the mixer first gives up thrust in
//! excess of the hover thrust (SPEC §1.3: yaw torque before thrust excess) to keep the whole
//! torque, then scales the yaw torque down (as little as possible), then moves the thrust to the
//! nearest feasible value, then scales roll/pitch; only if nothing else helps does it clip per
//! wing. Voltages follow from
//! `V_i = √(L_i/k̂_L,i)` plus an optional per-wing trim, bounded by `V_max`.

use nalgebra::{Matrix4, Vector4};
use serde::{Deserialize, Serialize};

use crate::math::Vec3;
use crate::vehicle::{VehicleParams, WING_COUNT};

/// Precomputed, flight-constant mixer data.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MixerParams {
    /// Nominal actuator map M̂ (per-wing lift → f_t, τ1, τ2, τ3).
    pub map: Matrix4<f64>,
    /// Nominal M̂⁻¹ (columns: f_t, τ1, τ2, τ3 → per-wing lift).
    pub inverse_map: Matrix4<f64>,
    /// Nominal lift gain k̂_L per wing, N/V².
    pub lift_gain_n_per_v2: [f64; WING_COUNT],
    /// Largest drive amplitude, V.
    pub voltage_max_v: f64,
    /// Per-wing voltage trim added after the square root, V (hover calibration; 0 by default).
    pub voltage_trim_v: [f64; WING_COUNT],
    /// The nominal vehicle's weight, N: thrust commanded above it is the excess the mixer may
    /// give up for the torques (0: none may be given up).
    #[serde(default)]
    pub hover_thrust_n: f64,
}

/// Why the mixer cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MixerError {
    /// The nominal actuator map is singular.
    #[error("the nominal actuator map M̂ is singular")]
    SingularMap,
}

impl MixerParams {
    /// Builds the mixer of a nominal vehicle.
    ///
    /// # Errors
    /// [`MixerError::SingularMap`] when `M̂` cannot be inverted.
    pub fn for_vehicle(vehicle: &VehicleParams) -> Result<Self, MixerError> {
        let map = vehicle.wings.mixing_matrix();
        let inverse_map = map.try_inverse().ok_or(MixerError::SingularMap)?;
        Ok(Self {
            map,
            inverse_map,
            lift_gain_n_per_v2: vehicle.lift_gain_n_per_v2,
            voltage_max_v: vehicle.voltage_max_v,
            voltage_trim_v: [0.0; WING_COUNT],
            hover_thrust_n: vehicle.weight_n(),
        })
    }

    fn lift_max_n(&self, wing: usize) -> f64 {
        self.lift_gain_n_per_v2[wing] * self.voltage_max_v * self.voltage_max_v
    }
}

/// What the mixer had to give up to stay within the actuator limits.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct MixerSaturation {
    /// Fraction of the commanded yaw torque that was kept, in [0, 1].
    pub yaw_scale: f64,
    /// Thrust actually mixed minus thrust commanded, N.
    pub thrust_change_n: f64,
    /// Fraction of the commanded roll/pitch torque that was kept, in [0, 1].
    pub roll_pitch_scale: f64,
    /// A per-wing clip was needed after all re-solves.
    pub clipped: bool,
}

impl MixerSaturation {
    /// True when the command was changed in any way.
    #[must_use]
    pub fn active(&self) -> bool {
        self.yaw_scale < 1.0
            || self.thrust_change_n != 0.0
            || self.roll_pitch_scale < 1.0
            || self.clipped
    }
}

/// The mixer's output.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MixerOutput {
    /// Per-wing lift actually requested, N.
    pub lifts_n: [f64; WING_COUNT],
    /// Per-wing drive amplitude, V, in [0, V_max].
    pub voltages_v: [f64; WING_COUNT],
    /// Thrust the nominal map gives for the mixed lifts, N (≠ the command when saturated).
    pub thrust_n: f64,
    /// Torque the nominal map gives for the mixed lifts, N·m.
    pub torque_nm: Vec3,
    /// Saturation report.
    pub saturation: MixerSaturation,
}

/// Largest `s ∈ [0, 1]` with `lo_i ≤ base_i + s·dir_i ≤ hi_i` for every wing, if `s = 0` is feasible.
fn largest_feasible_scale(
    base: &Vector4<f64>,
    dir: &Vector4<f64>,
    hi: &[f64; WING_COUNT],
) -> Option<f64> {
    let mut s_max: f64 = 1.0;
    for i in 0..WING_COUNT {
        if base[i] < -1e-18 || base[i] > hi[i] * (1.0 + 1e-12) {
            return None;
        }
        if dir[i] > 0.0 {
            s_max = s_max.min((hi[i] - base[i]) / dir[i]);
        } else if dir[i] < 0.0 {
            s_max = s_max.min(-base[i] / dir[i]);
        }
    }
    Some(s_max.clamp(0.0, 1.0))
}

/// The feasible interval of a scalar `t` in `base + t·dir ∈ [0, hi]`, nearest to `target`.
fn nearest_feasible(
    base: &Vector4<f64>,
    dir: &Vector4<f64>,
    hi: &[f64; WING_COUNT],
    target: f64,
) -> Option<f64> {
    let (mut lo_t, mut hi_t) = (f64::NEG_INFINITY, f64::INFINITY);
    for i in 0..WING_COUNT {
        if dir[i] == 0.0 {
            if base[i] < 0.0 || base[i] > hi[i] {
                return None;
            }
            continue;
        }
        let (a, b) = ((0.0 - base[i]) / dir[i], (hi[i] - base[i]) / dir[i]);
        lo_t = lo_t.max(a.min(b));
        hi_t = hi_t.min(a.max(b));
    }
    (lo_t <= hi_t).then(|| target.clamp(lo_t, hi_t))
}

fn within(l: &Vector4<f64>, hi: &[f64; WING_COUNT]) -> bool {
    (0..WING_COUNT).all(|i| l[i] >= 0.0 && l[i] <= hi[i])
}

/// Mixes `[f_t, τ]` into lifts and voltages.
#[must_use]
pub fn mix(params: &MixerParams, thrust_n: f64, torque_nm: &Vec3) -> MixerOutput {
    let m = &params.inverse_map;
    let hi: [f64; WING_COUNT] = std::array::from_fn(|i| params.lift_max_n(i));
    let col = |j: usize| -> Vector4<f64> { m.column(j).into_owned() };
    let thrust_dir = col(0);
    let rp = col(1) * torque_nm.x + col(2) * torque_nm.y;
    let yaw = col(3) * torque_nm.z;
    let mut sat = MixerSaturation {
        yaw_scale: 1.0,
        roll_pitch_scale: 1.0,
        ..MixerSaturation::default()
    };
    let full = thrust_dir * thrust_n + rp + yaw;
    // The whole torque at a thrust lowered towards the hover thrust, never below it.
    let floor_n = thrust_n.min(params.hover_thrust_n);
    let torque_kept = || {
        nearest_feasible(&(rp + yaw), &thrust_dir, &hi, thrust_n)
            .filter(|t| *t >= floor_n && *t <= thrust_n)
    };
    let lifts = if within(&full, &hi) {
        full
    } else if let Some(t) = torque_kept() {
        sat.thrust_change_n = t - thrust_n;
        thrust_dir * t + rp + yaw
    } else if let Some(s) = largest_feasible_scale(&(thrust_dir * thrust_n + rp), &yaw, &hi) {
        sat.yaw_scale = s;
        thrust_dir * thrust_n + rp + yaw * s
    } else {
        sat.yaw_scale = 0.0;
        if let Some(t) = nearest_feasible(&rp, &thrust_dir, &hi, thrust_n) {
            sat.thrust_change_n = t - thrust_n;
            thrust_dir * t + rp
        } else {
            // Roll/pitch alone is infeasible at any thrust: mix at the thrust that puts every
            // wing mid-range (the most roll/pitch authority) and scale roll/pitch to fit.
            let t = (0..WING_COUNT)
                .map(|i| 0.5 * hi[i] / thrust_dir[i])
                .sum::<f64>()
                / WING_COUNT as f64;
            let base = thrust_dir * t;
            if let Some(s) = largest_feasible_scale(&base, &rp, &hi) {
                sat.thrust_change_n = t - thrust_n;
                sat.roll_pitch_scale = s;
                base + rp * s
            } else {
                sat.clipped = true;
                full
            }
        }
    };
    let mut out = MixerOutput {
        saturation: sat,
        ..MixerOutput::default()
    };
    for i in 0..WING_COUNT {
        let l = lifts[i].clamp(0.0, hi[i]);
        if (l - lifts[i]).abs() > 1e-15 * hi[i].max(1.0) {
            out.saturation.clipped = true;
        }
        out.lifts_n[i] = l;
        let v = (l / params.lift_gain_n_per_v2[i]).sqrt() + params.voltage_trim_v[i];
        out.voltages_v[i] = v.clamp(0.0, params.voltage_max_v);
    }
    let wrench = params.map * Vector4::from(out.lifts_n);
    out.thrust_n = wrench[0];
    out.torque_nm = Vec3::new(wrench[1], wrench[2], wrench[3]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> (VehicleParams, MixerParams) {
        let v = VehicleParams::bee_plus_plus();
        let m = MixerParams::for_vehicle(&v).unwrap();
        (v, m)
    }

    #[test]
    fn map_times_inverse_reproduces_the_command() {
        let (v, m) = setup();
        let u = Vector4::new(1.0e-3, 3e-7, -2e-7, 1e-7);
        let out = mix(&m, u[0], &Vec3::new(u[1], u[2], u[3]));
        let back = v.wings.mixing_matrix() * Vector4::from(out.lifts_n);
        assert!((back - u).norm() < 1e-15, "{back:?}");
        assert!(!out.saturation.active());
    }

    #[test]
    fn pure_yaw_leaves_no_roll_pitch_torque_without_cop_height() {
        let mut v = VehicleParams::bee_plus_plus();
        v.wings.cop_height_m = 0.0;
        let m = MixerParams::for_vehicle(&v).unwrap();
        let out = mix(&m, v.weight_n(), &Vec3::new(0.0, 0.0, 2e-7));
        let l = Vector4::from(out.lifts_n);
        let u = v.wings.mixing_matrix() * l;
        assert!(u[1].abs() < 1e-18 && u[2].abs() < 1e-18);
        // net horizontal force Σ L_i s_i sin β t_i vanishes as well
        let mut f = Vec3::zeros();
        for i in 0..WING_COUNT {
            f += v.wings.force_direction(i) * l[i];
        }
        assert!(f.xy().norm() < 1e-18);
    }

    #[test]
    fn saturation_keeps_roll_pitch_and_scales_yaw_first() {
        let (v, m) = setup();
        let tau = Vec3::new(1.0e-6, -0.8e-6, 0.6e-6);
        let out = mix(&m, 1.2 * v.weight_n(), &tau);
        assert!(out.saturation.yaw_scale < 1.0);
        assert!((out.saturation.roll_pitch_scale - 1.0).abs() < 1e-12);
        let u = v.wings.mixing_matrix() * Vector4::from(out.lifts_n);
        assert!((u[1] - tau.x).abs() < 1e-12 && (u[2] - tau.y).abs() < 1e-12);
        for i in 0..WING_COUNT {
            assert!(out.voltages_v[i] <= v.voltage_max_v && out.voltages_v[i] >= 0.0);
        }
    }

    #[test]
    fn zero_thrust_gives_zero_voltage() {
        let (_, m) = setup();
        let out = mix(&m, 0.0, &Vec3::zeros());
        assert!(out.voltages_v.iter().all(|v| v.to_bits() == 0));
    }

    #[test]
    fn thrust_above_the_hover_is_given_up_before_the_yaw_torque() {
        let (v, m) = setup();
        let w = v.weight_n();
        // A strong yaw torque at 1.3 × the hover thrust does not fit: the excess thrust goes,
        // the whole torque stays.
        let tau = Vec3::new(0.0, 0.0, 1.4e-6);
        let out = mix(&m, 1.3 * w, &tau);
        assert!(out.saturation.thrust_change_n < 0.0, "{:?}", out.saturation);
        assert!(
            out.thrust_n >= w - 1e-12,
            "never below the hover: {}",
            out.thrust_n
        );
        assert!(
            (out.torque_nm.z - tau.z).abs() < 1e-12,
            "{:?}",
            out.torque_nm
        );
        assert!((out.saturation.yaw_scale - 1.0).abs() < f64::EPSILON);
        // At the hover thrust there is no excess to give: yaw is scaled instead.
        let out = mix(&m, w, &Vec3::new(0.0, 0.0, 3e-6));
        assert!(out.saturation.yaw_scale < 1.0 && out.saturation.thrust_change_n == 0.0);
        assert!((out.thrust_n - w).abs() < 1e-12);
    }
}
