//! Stages 5–7 of the flight step, while powered: the position law (eq. 4) with the MRAC
//! (eqs. 8–13), the desired attitude and its rate ω_d, then the attitude law and the mixer.

use super::{
    BLIND_DESCENT_DURATION_S, BLIND_DESCENT_THRUST_FRACTION, DESIRED_FILTER_MAX_GAP_S, Estimate,
    FlightController, FlightState, PositionController, SaturationFlags, Setpoint, WING_COUNT,
    desired_attitude, mix, rbf_input, reference_of,
};
use crate::control::attitude::AttitudeInput;
use crate::control::position::PositionInput;
use crate::math::{Quat, Vec3};

/// What the position law asks for (stage 5).
#[derive(Debug, Clone, Copy)]
pub(super) struct ForceCommand {
    /// Desired force f_d of eq. 4, 𝒩, N.
    pub desired_force_n: Vec3,
    /// Adaptive force f_ad applied, 𝒩, N (0 with the benchmark).
    pub adaptive_force_n: Vec3,
}

/// The attitude the vehicle is to take (stage 6).
#[derive(Debug, Clone, Copy)]
pub(super) struct AttitudeCommand {
    /// The force the attitude law realises: f_d, or the blind descent's vertical ramp, N.
    pub force_n: Vec3,
    /// Desired attitude q_d.
    pub attitude: Quat,
    /// Desired body rate ω_d, rad/s.
    pub rate_rad_s: Vec3,
    /// The desired force was tilt-limited.
    pub tilt_limited: bool,
}

/// What goes to the wings (stage 7).
#[derive(Debug, Clone, Copy)]
pub(super) struct Actuation {
    /// Commanded thrust, N.
    pub thrust_n: f64,
    /// Commanded body torque, N·m.
    pub torque_nm: Vec3,
    /// Per-wing drive amplitudes, V.
    pub voltages_v: [f64; WING_COUNT],
    /// What saturated.
    pub saturation: SaturationFlags,
}

impl FlightController {
    /// Stage 5: eq. 4 with f_ad from the MRAC, bumpless re-bases, lift-off detection and the
    /// adaptation.
    pub(super) fn position_law(&mut self, est: &Estimate, setpoint: &Setpoint) -> ForceCommand {
        let cfg = &self.config;
        let dt = cfg.dt_s;
        let (position, velocity) = (&est.position_m, &est.velocity_m_s);
        let reference = reference_of(setpoint);
        // x = [r; ṙ] only changes when a frame arrives: evaluate the 40 Gaussians at 500 Hz.
        if est.new_frame || !self.features_ready {
            cfg.mrac
                .network
                .evaluate(&rbf_input(position, velocity), &mut self.features);
            self.features_ready = true;
        }
        let mrac_on = self.mode.controller == PositionController::Mrac;
        // Ŵᵀφ is evaluated in every mode (and kept in `last_force_n`), so that a switch to the
        // MRAC can absorb it into ξ bumplessly; the benchmark applies none of it.
        let f_ad_model = self.mrac.force(&cfg.mrac, &self.features);
        let f_ad = if mrac_on { f_ad_model } else { Vec3::zeros() };
        // Bumpless changes (DESIGN §4): re-base ξ so that this tick's f_d is what the old gains
        // or the old controller would have commanded.
        if let Some(old) = self.pending_gain_rebase.take() {
            let (r_e, v_e) = reference.errors(position, velocity);
            self.position
                .rebase_for_new_gains(&old, &cfg.position.gains, &r_e, &v_e);
        }
        if let Some(now_mrac) = self.pending_mrac_toggle.take() {
            let delta = if now_mrac { f_ad_model } else { -f_ad_model };
            self.position.integral_m_s += delta.component_div(&cfg.position.gains.ki_n_per_m_s);
        }
        let frozen = cfg.anti_windup && self.last_saturated;
        let out = self.position.step(
            &cfg.position,
            &PositionInput {
                reference,
                position_m: *position,
                velocity_m_s: *velocity,
                adaptive_force_n: f_ad,
                integrate: self.airborne && !frozen,
            },
            dt,
        );
        let weight = cfg.vehicle.weight_n();
        let thrust_estimate = out.desired_force_n.dot(&(est.attitude * Vec3::z()));
        let mp = &cfg.mrac.params;
        if !self.mrac.engaged
            && self.mrac.detect_liftoff(
                &cfg.mrac,
                position.z,
                thrust_estimate,
                weight,
                &out.error_state,
                dt,
            )
        {
            self.airborne = true;
        }
        // The reference model runs in every mode (SPEC §3.3 rule 4); only the MRAC adapts, and
        // never near the ground (contact forces are not a disturbance to learn).
        let landing_low =
            self.state == FlightState::Landing && position.z < mp.landing_freeze_height_m;
        let near_ground = position.z < mp.engage_height_m;
        let saturated = mp.freeze_on_saturation && self.last_saturated;
        let allow = mrac_on
            && self.airborne
            && !landing_low
            && !near_ground
            && !saturated
            && self.state != FlightState::Failsafe;
        self.mrac.adapt(
            &cfg.mrac,
            &cfg.position,
            &self.features,
            &out.error_state,
            allow,
            dt,
        );
        if allow {
            self.weight_norms_n = None;
        }
        ForceCommand {
            desired_force_n: out.desired_force_n,
            adaptive_force_n: f_ad,
        }
    }

    /// Stage 6: q_d from the force to realise and the reference yaw, and ω_d from the
    /// desired-rate filter (MEKF modes) or D(s).
    pub(super) fn desired_attitude(
        &mut self,
        t: f64,
        est: &Estimate,
        force: &ForceCommand,
        yaw_rad: f64,
    ) -> AttitudeCommand {
        let cfg = &self.config;
        let (blind, f_d) = if self.state == FlightState::Failsafe && self.failsafe_blind {
            let left = 1.0 - (t - self.failsafe_started_s) / BLIND_DESCENT_DURATION_S;
            let weight = cfg.vehicle.weight_n();
            (
                true,
                Vec3::new(
                    0.0,
                    0.0,
                    BLIND_DESCENT_THRUST_FRACTION * weight * left.max(0.0),
                ),
            )
        } else {
            (false, force.desired_force_n)
        };
        let desired = desired_attitude(&cfg.attitude, &f_d, yaw_rad, &self.attitude.last_desired);
        if est.new_frame {
            // The constant-rate model keeps ω̂_d constant between its 500-Hz updates, so one
            // prediction per frame over the whole interval is the same as four at 2 kHz.
            match self.desired_filter_time_s.map(|t0| t - t0) {
                Some(gap_s) if gap_s > 0.0 && gap_s <= DESIRED_FILTER_MAX_GAP_S => {
                    let _ = self.ekf_desired.predict(&cfg.ekf_desired, &(), gap_s);
                }
                Some(_) => self.ekf_desired.reset(),
                None => {}
            }
            let _ = self
                .ekf_desired
                .update(&cfg.ekf_desired, &desired.attitude, 0.0);
            self.desired_filter_time_s = Some(t);
            let _ = self
                .desired_lpf
                .push(&cfg.desired_rate_filter, &desired.attitude, t);
        }
        let rate_rad_s = if blind {
            Vec3::zeros()
        } else if est.use_ekf && self.ekf_desired.is_running() {
            self.ekf_desired.rate_rad_s()
        } else {
            self.desired_lpf.rate_rad_s()
        };
        AttitudeCommand {
            force_n: f_d,
            attitude: desired.attitude,
            rate_rad_s,
            tilt_limited: desired.tilt_limited,
        }
    }

    /// Stage 7: the attitude law and the mixer; `None` (and the vehicle killed) when the mixer
    /// produced a voltage that is not finite.
    pub(super) fn attitude_and_mix(
        &mut self,
        est: &Estimate,
        desired: &AttitudeCommand,
    ) -> Option<Actuation> {
        let cfg = &self.config;
        let att = self.attitude.step(
            &cfg.attitude,
            &AttitudeInput {
                desired_force_n: desired.force_n,
                attitude: est.attitude,
                rate_rad_s: est.rate_rad_s,
                desired_attitude: desired.attitude,
                desired_rate_rad_s: desired.rate_rad_s,
                integrate: self.airborne,
            },
            cfg.dt_s,
        );
        let mixed = mix(&cfg.mixer, att.thrust_n, &att.torque_nm);
        let saturation = SaturationFlags {
            thrust: att.thrust_saturated,
            torque: att.torque_saturated,
            tilt: desired.tilt_limited,
            mixer: mixed.saturation.active(),
        };
        self.last_saturated = saturation.any();
        if mixed.voltages_v.iter().any(|v| !v.is_finite()) {
            self.state = FlightState::Killed;
            self.last_torque_nm = Vec3::zeros();
            return None;
        }
        // The MEKF is driven by the torque the mixer could actually realise.
        self.last_torque_nm = mixed.torque_nm;
        Some(Actuation {
            thrust_n: att.thrust_n,
            torque_nm: att.torque_nm,
            voltages_v: mixed.voltages_v,
            saturation,
        })
    }
}
