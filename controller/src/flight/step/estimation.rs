//! Stages 1–2 of the flight step: the newest mocap frame into both rate estimators (the MEKF and
//! D(s), so that either can be selected mid-flight), and the estimate the laws use.

use super::{FlightController, FlightState, RateEstimator, TickInput, UpdateOutcome};
use crate::math::quat::same_hemisphere;
use crate::math::{Quat, Vec3};
use crate::vehicle::aero::drag;

/// The standing-torque mean follows the torque input only while the newest frame is younger
/// than this, s (two 500-Hz frames and the latency): in a mocap gap it holds.
const STANDING_TORQUE_FRESH_S: f64 = 6e-3;

/// What the estimators made of one tick.
#[derive(Debug, Clone, Copy)]
pub(super) struct Estimate {
    /// A new mocap frame was consumed.
    pub new_frame: bool,
    /// The MEKF's gate rejected it.
    pub ekf_rejected: bool,
    /// Measured position (newest frame), 𝒩, m.
    pub position_m: Vec3,
    /// D(s) velocity, 𝒩, m/s.
    pub velocity_m_s: Vec3,
    /// Attitude the laws use, q_NB.
    pub attitude: Quat,
    /// Body rate the laws use, rad/s.
    pub rate_rad_s: Vec3,
    /// The rates come from the MEKF (else from D(s), or none while blind).
    pub use_ekf: bool,
}

impl FlightController {
    pub(super) fn estimate(&mut self, input: &TickInput) -> Estimate {
        let t = input.time_s;
        // The estimators follow the time that passed: a tick's period, or the whole gap after
        // the loop stalled while the vehicle flew on (the laws integrate one period: they did
        // not act in the gap).
        let dt = self.tick_gap_s;
        let new_frame = self.ingest(input.mocap);
        let cfg = &self.config;
        // The MEKF's torque input: τ_cmd through the nominal actuator lag (SPEC §1.1 τ_act), so
        // that the filter does not believe in torque the wings have not produced yet — and zero
        // until lift-off, while the legs' ground reaction (which the model lacks) cancels it.
        let lag = cfg.ekf_actuator_lag_s;
        self.realised_torque_nm = if !self.airborne {
            Vec3::zeros()
        } else if lag > 0.0 {
            let blend = self
                .lag_blend
                .get([dt, lag], |[dt, lag]| 1.0 - (-dt / lag).exp());
            self.realised_torque_nm + (self.last_torque_nm - self.realised_torque_nm) * blend
        } else {
            self.last_torque_nm
        };
        let ekf_params = if self.airborne {
            &cfg.ekf
        } else {
            &cfg.ekf_ground
        };
        let drag_torque_nm = if cfg.ekf_drag_torque_input && self.airborne && self.ekf.is_running()
        {
            // The pendulum coupling of SPEC §1.2 from the nominal drag model in still air: the
            // torque the body feels from its own motion, which τ_cmd alone does not explain.
            let v = &cfg.vehicle;
            drag(
                v.drag_coeff_n_s_per_m,
                &v.drag_point_m,
                &self.ekf.attitude().to_rotation_matrix().into_inner(),
                &self.velocity_lpf.output(),
                &Vec3::zeros(),
                &self.ekf.rate_rad_s(),
            )
            .torque_body_nm
        } else {
            Vec3::zeros()
        };
        let torque_input_nm = self.realised_torque_nm + drag_torque_nm;
        let standing_tc = cfg.ekf_standing_torque_time_constant_s;
        if !self.airborne || standing_tc <= 0.0 {
            self.standing_torque_nm = Vec3::zeros();
        } else if self.mocap_age_s(t) < STANDING_TORQUE_FRESH_S {
            // A hovering body's mean angular acceleration is nil, so the mean torque the loop
            // commands is the one it holds against a disturbance the model lacks (a bias, a
            // drifting misalignment). Fed to the model, that torque would spin the prediction
            // up at τ/J whenever the measurements stop; frozen during a gap.
            let blend = self
                .standing_blend
                .get([dt, standing_tc], |[dt, tc]| 1.0 - (-dt / tc).exp());
            self.standing_torque_nm += (torque_input_nm - self.standing_torque_nm) * blend;
        }
        // The outcome is in the filter's health, which the sample carries.
        let _ = self
            .ekf
            .predict(ekf_params, &(torque_input_nm - self.standing_torque_nm), dt);
        let mut ekf_rejected = false;
        if let Some(f) = new_frame {
            let age = (t - f.arrival_time_s).max(0.0) + cfg.assumed_latency_s;
            ekf_rejected = matches!(
                self.ekf.update(ekf_params, &f.attitude, age),
                UpdateOutcome::RejectedByGate { .. }
            );
            let _ = self
                .rate_lpf
                .push(&cfg.rate_filter, &f.attitude, f.capture_time_s);
            let _ = self
                .velocity_lpf
                .push(&cfg.velocity_filter, &f.position_m, f.capture_time_s);
        }
        let frame = self.last_frame;
        let measured_q = frame.map_or(Quat::identity(), |f| {
            same_hemisphere(&f.attitude, &self.attitude.last_desired)
        });
        // Without mocap (blind descent) the held D(s) output would be a constant false rate: the
        // MEKF's prediction flies then whatever the mode, or, lacking it, no rate feedback.
        let blind_now = self.state == FlightState::Failsafe && self.failsafe_blind;
        let use_ekf =
            (self.mode.estimator == RateEstimator::Ekf || blind_now) && self.ekf.is_running();
        let (attitude, rate_rad_s) = if use_ekf {
            (self.ekf.attitude(), self.ekf.rate_rad_s())
        } else if blind_now {
            (measured_q, Vec3::zeros())
        } else {
            (measured_q, self.rate_lpf.rate_rad_s())
        };
        Estimate {
            new_frame: new_frame.is_some(),
            ekf_rejected,
            position_m: frame.map_or(Vec3::zeros(), |f| f.position_m),
            velocity_m_s: self.velocity_lpf.output(),
            attitude,
            rate_rad_s,
            use_ekf,
        }
    }
}
