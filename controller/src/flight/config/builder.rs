//! Reading a [`ParamSet`] into the typed parts of a [`super::FlightConfig`], collecting every
//! error on the way; the gain set's certification failures are reported against the keys of the
//! failing axis.

use crate::control::attitude::AttitudeParams;
use crate::control::mrac::{Modification, MracConfig, MracParams};
use crate::control::position::{
    CertificationError, CertifiedPositionGains, LyapunovWeights, PositionGains, certify,
};
use crate::control::rbf::RbfParams;
use crate::estimate::{
    ConstantRate, DerivativeParams, Dynamic, LatencyMode, Params, ValidDerivativeParams,
    ValidParams,
};
use crate::math::Vec3;
use crate::params::{ModificationKind, Param, ParamError, ParamSet, key};
use crate::trajectory::TrajectoryLimits;
use crate::validate::FieldError;
use crate::vehicle::VehicleParams;

use super::FailsafeParams;

/// The keys an uncertifiable gain set is reported against.
fn certification_keys(err: &CertificationError) -> &'static [&'static str] {
    use key::{mrac, position};
    const WEIGHTS: &[&str] = &[
        mrac::q_integral::KEY,
        mrac::q_position_xy::KEY,
        mrac::q_position_z::KEY,
        mrac::q_velocity_xy::KEY,
        mrac::q_velocity_z::KEY,
    ];
    match err {
        CertificationError::NotHurwitz { axis: "z", .. } => &[
            position::kp_z::KEY,
            position::ki_z::KEY,
            position::kd_z::KEY,
        ],
        CertificationError::NotHurwitz { .. } => &[
            position::kp_xy::KEY,
            position::ki_xy::KEY,
            position::kd_xy::KEY,
        ],
        CertificationError::NotPositiveDefinite { .. } | CertificationError::Lyapunov(_) => WEIGHTS,
        CertificationError::InvalidInput { what, .. } => match *what {
            "K_p" => &[position::kp_xy::KEY, position::kp_z::KEY],
            "K_i" => &[position::ki_xy::KEY, position::ki_z::KEY],
            "K_d" => &[position::kd_xy::KEY, position::kd_z::KEY],
            // Not parameters: the nominal vehicle's mass and the control period.
            "mass_kg" => &["vehicle.mass_kg"],
            "dt_s" => &["dt_s"],
            _ => WEIGHTS,
        },
    }
}

/// Reads typed values out of a parameter set and collects every error on the way.
pub(super) struct Builder<'a> {
    pub(super) p: &'a ParamSet,
    pub(super) errors: Vec<ParamError>,
}

impl Builder<'_> {
    fn value<P: Param>(&self, key: P) -> P::Value {
        self.p.value(key)
    }

    /// An x/y/z vector from a shared `…_xy` key and a `…_z` key.
    fn xyz<XY, Z>(&self, xy: XY, z: Z) -> Vec3
    where
        XY: Param<Value = f64>,
        Z: Param<Value = f64>,
    {
        let xy = self.value(xy);
        Vec3::new(xy, xy, self.value(z))
    }

    /// Records an error against the parameter `key`, quoting its value.
    pub(super) fn blame(&mut self, key: &str, reason: impl Into<String>) {
        let value = self.p.get(key).map_or_else(String::new, |v| v.to_string());
        self.errors.push(ParamError::new(key, value, reason));
    }

    /// Keeps `result`'s value, or records its error against `P`.
    pub(super) fn keep<T, E: std::fmt::Display, P: Param>(
        &mut self,
        _key: P,
        result: Result<T, E>,
    ) -> Option<T> {
        result.map_err(|e| self.blame(P::KEY, e.to_string())).ok()
    }

    /// Keeps an estimator's validated parameters, or records the error against the parameter
    /// its failing field comes from (`fields`: the library field and its key).
    pub(super) fn keep_estimator<T>(
        &mut self,
        result: Result<T, FieldError>,
        fields: &[(&str, &'static str)],
    ) -> Option<T> {
        result
            .map_err(|e| {
                let field = e.field();
                match fields.iter().find(|(f, _)| *f == field) {
                    Some((_, key)) => self.blame(key, e.to_string()),
                    // A field no parameter sets: the library's own default is at fault.
                    None => self.blame(fields[0].1, format!("{e} (a built-in default)")),
                }
            })
            .ok()
    }

    pub(super) fn position(
        &mut self,
        vehicle: &VehicleParams,
        dt_s: f64,
    ) -> Option<CertifiedPositionGains> {
        use key::{mrac, position};
        let gains = PositionGains {
            kp_n_per_m: self.xyz(position::kp_xy, position::kp_z),
            ki_n_per_m_s: self.xyz(position::ki_xy, position::ki_z),
            kd_n_s_per_m: self.xyz(position::kd_xy, position::kd_z),
        };
        let weights = LyapunovWeights {
            q_integral: Vec3::repeat(self.value(mrac::q_integral)),
            q_position: self.xyz(mrac::q_position_xy, mrac::q_position_z),
            q_velocity: self.xyz(mrac::q_velocity_xy, mrac::q_velocity_z),
        };
        match certify(&gains, vehicle.mass_kg, &weights, dt_s) {
            Ok(c) => Some(c),
            Err(e) => {
                for key in certification_keys(&e) {
                    self.blame(key, e.to_string());
                }
                None
            }
        }
    }

    pub(super) fn mrac(&mut self) -> MracConfig {
        use key::mrac;
        let modification = match self.value(mrac::modification) {
            ModificationKind::None => Modification::None,
            ModificationKind::Sigma => Modification::Sigma {
                sigma: self.value(mrac::sigma),
            },
            ModificationKind::EMod => Modification::EMod {
                mu: self.value(mrac::emod_mu),
            },
            ModificationKind::Projection => Modification::Projection {
                weight_max_n: self.value(mrac::projection_weight_max_n),
                tolerance: self.value(mrac::projection_tolerance),
            },
        };
        let rbf = RbfParams {
            count: self.value(mrac::rbf_count) as usize,
            layout: self.value(mrac::rbf_layout),
            center_min: self.value(mrac::rbf_center_min),
            center_max: self.value(mrac::rbf_center_max),
            sigma_min: self.value(mrac::rbf_sigma_min),
            sigma_max: self.value(mrac::rbf_sigma_max),
            seed: u64::from(self.value(mrac::rbf_seed)),
        };
        if rbf.center_min > rbf.center_max {
            self.blame(
                mrac::rbf_center_min::KEY,
                format!("must not exceed {}", mrac::rbf_center_max::KEY),
            );
        }
        if rbf.sigma_min > rbf.sigma_max {
            self.blame(
                mrac::rbf_sigma_min::KEY,
                format!("must not exceed {}", mrac::rbf_sigma_max::KEY),
            );
        }
        MracConfig::new(MracParams {
            gamma: self.value(mrac::gamma),
            rbf,
            modification,
            deadzone: self.xyz(mrac::deadzone_xy, mrac::deadzone_z),
            force_limit_n: self.value(mrac::force_limit_n),
            freeze_on_saturation: self.value(mrac::freeze_on_saturation),
            resync_on_mode_change: self.value(mrac::resync_on_mode_change),
            engage_height_m: self.value(mrac::engage_height_m),
            engage_thrust_fraction: self.value(mrac::engage_thrust_fraction),
            engage_hold_s: self.value(mrac::engage_hold_s),
            landing_freeze_height_m: self.value(mrac::landing_freeze_height_m),
        })
    }

    pub(super) fn attitude(&self, vehicle: &VehicleParams) -> AttitudeParams {
        use key::attitude;
        AttitudeParams {
            kq_nm: self.xyz(attitude::kq_roll_pitch, attitude::kq_yaw),
            kw_nm_s: self.xyz(attitude::kw_roll_pitch, attitude::kw_yaw),
            ki_nm_per_s: self.xyz(attitude::ki_roll_pitch, attitude::ki_yaw),
            tilt_max_rad: self.value(attitude::tilt_max_rad),
            thrust_min_fraction: self.value(attitude::thrust_min_fraction),
            sign_hysteresis: self.value(attitude::sign_hysteresis),
            gyroscopic_compensation: self.value(attitude::gyroscopic_compensation),
            ..AttitudeParams::for_vehicle(vehicle)
        }
    }

    /// The in-flight and the on-ground body-rate filters.
    pub(super) fn body_rate_filters(
        &mut self,
        vehicle: &VehicleParams,
    ) -> Option<(ValidParams<Dynamic>, ValidParams<Dynamic>)> {
        use key::ekf;
        // The registry holds σ_α; the model takes σ_τ = σ_α·J with the mean roll/pitch inertia.
        let j = vehicle.inertia_diag_kg_m2;
        let torque_density = |sigma_alpha: f64| sigma_alpha * 0.5 * (j.x + j.y);
        let air = Params {
            model: Dynamic::from_vehicle(vehicle, torque_density(self.value(ekf::sigma_alpha))),
            sigma_meas_rad: self.value(ekf::sigma_meas_rad),
            sigma_theta_w_rad_sqrt_s: self.value(ekf::sigma_theta_w),
            gate_chi2: self.value(ekf::gate_chi2),
            latency: self.value(ekf::latency_mode),
            reinit_after_rejections: self.value(ekf::reinit_after_rejections),
            ..Params::<Dynamic>::default()
        };
        // On the ground the body barely moves, so latency needs no compensation; and with this
        // large σ_α, extrapolating q_m by ω̂·L (option b) would feed the rate estimate back into
        // its own measurement and make the filter unstable.
        let ground = Params {
            model: Dynamic::from_vehicle(
                vehicle,
                torque_density(self.value(ekf::ground_sigma_alpha)),
            ),
            latency: LatencyMode::None,
            ..air
        };
        let shared = [
            ("sigma_meas_rad", ekf::sigma_meas_rad::KEY),
            ("sigma_theta_w_rad_sqrt_s", ekf::sigma_theta_w::KEY),
            ("gate_chi2", ekf::gate_chi2::KEY),
            ("reinit_after_rejections", ekf::reinit_after_rejections::KEY),
        ];
        let with_model = |key| {
            let mut fields = vec![("sigma_torque_nm_sqrt_s", key)];
            fields.extend(shared);
            fields
        };
        let air = self.keep_estimator(air.validate(), &with_model(ekf::sigma_alpha::KEY));
        let ground =
            self.keep_estimator(ground.validate(), &with_model(ekf::ground_sigma_alpha::KEY));
        air.zip(ground)
    }

    pub(super) fn desired_rate_filter(&mut self) -> Option<ValidParams<ConstantRate>> {
        use key::ekf_desired;
        let params = Params {
            model: ConstantRate {
                sigma_alpha_rad_s15: self.value(ekf_desired::sigma_alpha),
            },
            sigma_meas_rad: self.value(ekf_desired::sigma_meas_rad),
            ..Params::<ConstantRate>::default()
        };
        self.keep_estimator(
            params.validate(),
            &[
                ("sigma_alpha_rad_s15", ekf_desired::sigma_alpha::KEY),
                ("sigma_meas_rad", ekf_desired::sigma_meas_rad::KEY),
            ],
        )
    }

    pub(super) fn derivative<P: Param<Value = f64>>(
        &mut self,
        lambda: P,
    ) -> Option<ValidDerivativeParams> {
        let params = DerivativeParams {
            lambda_rad_s: self.value(lambda),
            discretisation: self.value(key::lpf::discretisation),
        };
        self.keep(lambda, params.validate())
    }

    pub(super) fn failsafe(&self) -> (FailsafeParams, TrajectoryLimits) {
        use key::failsafe;
        let half_xy = self.value(failsafe::geofence_xy_m);
        let z_max = self.value(failsafe::geofence_z_max_m);
        let failsafe = FailsafeParams {
            mocap_stale_s: self.value(failsafe::mocap_stale_s),
            tilt_limit_rad: self.value(failsafe::tilt_limit_rad),
            geofence_min_m: Vec3::new(-half_xy, -half_xy, -0.05),
            geofence_max_m: Vec3::new(half_xy, half_xy, z_max),
            action_mocap_stale: self.value(failsafe::action_mocap_stale),
            action_geofence: self.value(failsafe::action_geofence),
            action_tilt: self.value(failsafe::action_tilt),
            yaw_error_limit_rad: self.value(failsafe::yaw_error_limit_rad),
            yaw_lost_s: self.value(failsafe::yaw_lost_s),
            action_yaw_lost: self.value(failsafe::action_yaw_lost),
            loop_stall_s: self.value(failsafe::loop_stall_s),
            action_loop_stalled: self.value(failsafe::action_loop_stalled),
            descent_rate_m_s: self.value(failsafe::descent_rate_m_s),
            prearm_tilt_limit_rad: self.value(failsafe::prearm_tilt_limit_rad),
        };
        // Trajectories keep 2 cm inside the failsafe box (and may sink 2 cm when landing).
        let limits = TrajectoryLimits {
            geofence_min_m: Vec3::new(-half_xy + 0.02, -half_xy + 0.02, -0.02),
            geofence_max_m: Vec3::new(half_xy - 0.02, half_xy - 0.02, z_max - 0.02),
            ..TrajectoryLimits::default()
        };
        (failsafe, limits)
    }
}
