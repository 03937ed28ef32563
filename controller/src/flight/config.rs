//! The typed, validated configuration of the flight step, built from a [`ParamSet`] (DESIGN §4).
//!
//! Building it is where the cross-parameter checks happen: the position gain set is certified
//! (A Hurwitz, Lyapunov P ≻ 0; SPEC §3.4) and the estimator and filter parameters validated. It
//! runs off the flight loop; the loop only ever receives a finished [`FlightConfig`].

use serde::{Deserialize, Serialize};

use crate::control::attitude::AttitudeParams;
use crate::control::mixer::MixerParams;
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
use crate::trajectory::{BlendDuration, TrajectoryLimits};
use crate::validate::FieldError;
use crate::vehicle::VehicleParams;

/// Which position law flies (paper: "MRAC" vs the non-adaptive "benchmark").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum PositionController {
    /// Eq. 4 with f_ad from the MRAC.
    Mrac,
    /// Eq. 4 with f_ad = 0.
    Benchmark,
}

/// Which estimates of ω and ω_d feed the attitude law (SPEC §2.3 "rate sources").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum RateEstimator {
    /// The hybrid MEKF for (q, ω) and the constant-rate filter for (q_d, ω_d).
    Ekf,
    /// The benchmark low-pass derivative D(s) on q and q_d, with q straight from mocap.
    Lpf,
}

/// The controller/estimator combination in use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Mode {
    /// Position law.
    pub controller: PositionController,
    /// Rate estimator.
    pub estimator: RateEstimator,
}

impl Mode {
    /// The paper's method: MRAC with EKF rates.
    pub const PAPER: Self = Self {
        controller: PositionController::Mrac,
        estimator: RateEstimator::Ekf,
    };

    /// The key used in reports, e.g. `mrac+ekf`.
    #[must_use]
    pub fn key(&self) -> &'static str {
        match (self.controller, self.estimator) {
            (PositionController::Mrac, RateEstimator::Ekf) => "mrac+ekf",
            (PositionController::Mrac, RateEstimator::Lpf) => "mrac+lpf",
            (PositionController::Benchmark, RateEstimator::Ekf) => "benchmark+ekf",
            (PositionController::Benchmark, RateEstimator::Lpf) => "benchmark+lpf",
        }
    }
}

/// What a failsafe does (`failsafe.action_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailsafeAction {
    /// Controlled descent (position-controlled if mocap is alive, else a level thrust ramp-down).
    Descend,
    /// Cut the actuators at once.
    Kill,
}

/// Failsafe limits (DESIGN §3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FailsafeParams {
    /// Longest acceptable gap between mocap frames in flight, s.
    pub mocap_stale_s: f64,
    /// Largest tilt of b3 from n3, rad.
    pub tilt_limit_rad: f64,
    /// Geofence box, minimum corner in 𝒩, m.
    pub geofence_min_m: Vec3,
    /// Geofence box, maximum corner in 𝒩, m.
    pub geofence_max_m: Vec3,
    /// What the stale-mocap failsafe does.
    pub action_mocap_stale: FailsafeAction,
    /// What the geofence failsafe does.
    pub action_geofence: FailsafeAction,
    /// What the tilt failsafe does.
    pub action_tilt: FailsafeAction,
    /// Largest yaw error (estimate against the reference) before the yaw-lost failsafe's
    /// timer runs, rad.
    pub yaw_error_limit_rad: f64,
    /// How long the yaw error must stay beyond its limit, s.
    pub yaw_lost_s: f64,
    /// What the yaw-lost failsafe does.
    pub action_yaw_lost: FailsafeAction,
    /// Longest time between two ticks of the control loop before the loop-stalled failsafe
    /// fires, s (a stall under 20 periods is caught up tick by tick and shows no gap).
    pub loop_stall_s: f64,
    /// What the loop-stalled failsafe does.
    pub action_loop_stalled: FailsafeAction,
    /// Vertical speed of the failsafe descent, m/s.
    pub descent_rate_m_s: f64,
    /// Largest tilt from level at which the vehicle may be armed, rad.
    pub prearm_tilt_limit_rad: f64,
}

impl FailsafeParams {
    /// The configured action for `reason`; a non-finite estimate or command always kills (a
    /// descent needs finite numbers).
    #[must_use]
    pub fn action(&self, reason: super::FailsafeReason) -> FailsafeAction {
        use super::FailsafeReason as R;
        match reason {
            R::MocapStale => self.action_mocap_stale,
            R::Geofence => self.action_geofence,
            R::Tilt => self.action_tilt,
            R::YawLost => self.action_yaw_lost,
            R::LoopStalled => self.action_loop_stalled,
            R::NonFinite => FailsafeAction::Kill,
        }
    }
}

/// Durations of the automatic flight phases.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PhaseParams {
    /// Take-off ramp, s.
    pub takeoff_duration_s: f64,
    /// Landing descent, s.
    pub landing_duration_s: f64,
    /// Blend when the trajectory changes, s.
    pub transfer: BlendDuration,
}

/// Everything the flight step needs, validated.
#[derive(Debug, Clone)]
pub struct FlightConfig {
    /// Control period T_s, s.
    pub dt_s: f64,
    /// The nominal vehicle the controller believes in.
    pub vehicle: VehicleParams,
    /// Certified position gains with P, P·B and Φ.
    pub position: CertifiedPositionGains,
    /// Freeze ξ while saturated.
    pub anti_windup: bool,
    /// MRAC parameters and RBF network.
    pub mrac: MracConfig,
    /// Forget Ŵ at each take-off.
    pub reset_weights_between_flights: bool,
    /// Attitude law.
    pub attitude: AttitudeParams,
    /// Mixer.
    pub mixer: MixerParams,
    /// Body-rate MEKF in flight.
    pub ekf: ValidParams<Dynamic>,
    /// Body-rate MEKF before lift-off: no torque input, the rate random walk raised to
    /// `ekf.ground_sigma_alpha` (the legs' contact torques are not in the model), no latency
    /// compensation.
    pub ekf_ground: ValidParams<Dynamic>,
    /// Desired-rate filter.
    pub ekf_desired: ValidParams<ConstantRate>,
    /// Assumed mocap latency added to each frame's age, s.
    pub assumed_latency_s: f64,
    /// Time constant of the actuator lag applied to τ_cmd before it drives the MEKF, s (0 = raw).
    pub ekf_actuator_lag_s: f64,
    /// Add the nominal still-air drag torque to the MEKF's torque input (off in the paper).
    pub ekf_drag_torque_input: bool,
    /// Time constant of the running mean of the MEKF's torque input that is removed from it as
    /// the standing torque, s (0 = off: the input of SPEC §4.2).
    pub ekf_standing_torque_time_constant_s: f64,
    /// D(s) position → velocity.
    pub velocity_filter: ValidDerivativeParams,
    /// D(s) q → ω.
    pub rate_filter: ValidDerivativeParams,
    /// D(s) q_d → ω_d.
    pub desired_rate_filter: ValidDerivativeParams,
    /// Flight phases.
    pub phases: PhaseParams,
    /// Failsafes.
    pub failsafe: FailsafeParams,
    /// Limits every trajectory is validated against.
    pub trajectory_limits: TrajectoryLimits,
}

/// The paper's control period, s (2 kHz).
pub const CONTROL_PERIOD_S: f64 = 5e-4;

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
struct Builder<'a> {
    p: &'a ParamSet,
    errors: Vec<ParamError>,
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
    fn blame(&mut self, key: &str, reason: impl Into<String>) {
        let value = self.p.get(key).map_or_else(String::new, |v| v.to_string());
        self.errors.push(ParamError::new(key, value, reason));
    }

    /// Keeps `result`'s value, or records its error against `P`.
    fn keep<T, E: std::fmt::Display, P: Param>(
        &mut self,
        _key: P,
        result: Result<T, E>,
    ) -> Option<T> {
        result.map_err(|e| self.blame(P::KEY, e.to_string())).ok()
    }

    /// Keeps an estimator's validated parameters, or records the error against the parameter
    /// its failing field comes from (`fields`: the library field and its key).
    fn keep_estimator<T>(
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

    fn position(&mut self, vehicle: &VehicleParams, dt_s: f64) -> Option<CertifiedPositionGains> {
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

    fn mrac(&mut self) -> MracConfig {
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

    fn attitude(&self, vehicle: &VehicleParams) -> AttitudeParams {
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
    fn body_rate_filters(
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

    fn desired_rate_filter(&mut self) -> Option<ValidParams<ConstantRate>> {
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

    fn derivative<P: Param<Value = f64>>(&mut self, lambda: P) -> Option<ValidDerivativeParams> {
        let params = DerivativeParams {
            lambda_rad_s: self.value(lambda),
            discretisation: self.value(key::lpf::discretisation),
        };
        self.keep(lambda, params.validate())
    }

    fn failsafe(&self) -> (FailsafeParams, TrajectoryLimits) {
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

impl FlightConfig {
    /// The defaults of the registry for the nominal Bee++ at 2 kHz.
    ///
    /// # Panics
    /// Never for the shipped registry (a test pins that the defaults certify).
    #[must_use]
    pub fn paper() -> Self {
        match Self::from_params(
            &ParamSet::defaults(),
            &VehicleParams::bee_plus_plus(),
            CONTROL_PERIOD_S,
        ) {
            Ok(c) => c,
            Err(e) => panic!("the registry defaults must certify: {e:?}"),
        }
    }

    /// Builds and certifies the configuration.
    ///
    /// # Errors
    /// Every problem found, each naming the parameter key(s) involved; an uncertifiable gain set
    /// is reported against the keys of the failing axis with the certification's reason.
    pub fn from_params(
        p: &ParamSet,
        vehicle: &VehicleParams,
        dt_s: f64,
    ) -> Result<Self, Vec<ParamError>> {
        let mut b = Builder {
            p,
            errors: Vec::new(),
        };
        if let Err(e) = crate::vehicle::validate(vehicle) {
            return Err(vec![ParamError::new(
                e.field(),
                "nominal vehicle",
                e.to_string(),
            )]);
        }
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(vec![ParamError::new(
                "dt_s",
                dt_s,
                "the control period must be positive",
            )]);
        }
        let tilt_max = p.value(key::attitude::tilt_max_rad);
        let tilt_limit = p.value(key::failsafe::tilt_limit_rad);
        if tilt_max >= tilt_limit {
            b.blame(
                key::attitude::tilt_max_rad::KEY,
                format!(
                    "must stay below {} = {tilt_limit}, or the controller commands its own failsafe",
                    key::failsafe::tilt_limit_rad::KEY
                ),
            );
        }
        let position = b.position(vehicle, dt_s);
        let mrac = b.mrac();
        let attitude = b.attitude(vehicle);
        let mixer = MixerParams::for_vehicle(vehicle)
            .map_err(|e| {
                b.errors
                    .push(ParamError::new("vehicle.wings", 0.0, e.to_string()));
            })
            .ok();
        let body_rate = b.body_rate_filters(vehicle);
        let ekf_desired = b.desired_rate_filter();
        let velocity_filter = b.derivative(key::lpf::position_lambda_rad_s);
        let rate_filter = b.derivative(key::lpf::attitude_lambda_rad_s);
        let desired_rate_filter = b.derivative(key::lpf::desired_lambda_rad_s);
        let transfer = BlendDuration::new(p.value(key::flight::transfer_duration_s));
        let transfer = b.keep(key::flight::transfer_duration_s, transfer);
        let (failsafe, trajectory_limits) = b.failsafe();
        let (
            Some(position),
            Some(mixer),
            Some((ekf, ekf_ground)),
            Some(ekf_desired),
            Some(velocity_filter),
            Some(rate_filter),
            Some(desired_rate_filter),
            Some(transfer),
            true,
        ) = (
            position,
            mixer,
            body_rate,
            ekf_desired,
            velocity_filter,
            rate_filter,
            desired_rate_filter,
            transfer,
            b.errors.is_empty(),
        )
        else {
            return Err(b.errors);
        };
        Ok(Self {
            dt_s,
            vehicle: *vehicle,
            position,
            anti_windup: p.value(key::position::anti_windup),
            mrac,
            reset_weights_between_flights: p.value(key::mrac::reset_between_flights),
            attitude,
            mixer,
            ekf,
            ekf_ground,
            ekf_desired,
            assumed_latency_s: p.value(key::ekf::latency_s),
            ekf_actuator_lag_s: p.value(key::ekf::actuator_lag_s),
            ekf_drag_torque_input: p.value(key::ekf::drag_torque_input),
            ekf_standing_torque_time_constant_s: p.value(key::ekf::standing_torque_time_constant_s),
            velocity_filter,
            rate_filter,
            desired_rate_filter,
            phases: PhaseParams {
                takeoff_duration_s: p.value(key::flight::takeoff_duration_s),
                landing_duration_s: p.value(key::flight::landing_duration_s),
                transfer,
            },
            failsafe,
            trajectory_limits,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::ParamValue;

    #[test]
    fn registry_defaults_build_a_certified_configuration() {
        let c = FlightConfig::paper();
        assert_eq!(c.position.gains, PositionGains::paper());
        assert_eq!(c.mrac.network.count(), 40);
        assert!((c.attitude.kq_nm.x - 7.04e-6).abs() < 1e-12);
    }

    #[test]
    fn uncertifiable_gains_are_reported_against_the_failing_axis_keys() {
        let p = ParamSet::defaults()
            .with("position.kd_z", ParamValue::Number(5e-5))
            .unwrap();
        let errors = FlightConfig::from_params(&p, &VehicleParams::bee_plus_plus(), 5e-4)
            .err()
            .unwrap();
        let keys: Vec<&str> = errors.iter().map(|e| e.key.as_str()).collect();
        assert_eq!(keys, ["position.kp_z", "position.ki_z", "position.kd_z"]);
        assert!(errors[1].reason.contains("Hurwitz"), "{}", errors[1].reason);
    }

    #[test]
    fn a_vehicle_without_lift_gain_is_rejected_naming_the_field() {
        let mut v = VehicleParams::bee_plus_plus();
        v.lift_gain_n_per_v2[2] = 0.0;
        let errors = FlightConfig::from_params(&ParamSet::defaults(), &v, 5e-4)
            .err()
            .unwrap();
        assert!(
            errors[0].reason.contains("lift_gain_n_per_v2[2]"),
            "{}",
            errors[0].reason
        );
    }

    #[test]
    fn a_commanded_tilt_beyond_the_failsafe_tilt_is_rejected() {
        let p = ParamSet::defaults()
            .with("attitude.tilt_max_rad", ParamValue::Number(1.1))
            .unwrap();
        let errors = FlightConfig::from_params(&p, &VehicleParams::bee_plus_plus(), 5e-4)
            .err()
            .unwrap();
        assert_eq!(errors[0].key, "attitude.tilt_max_rad");
    }

    #[test]
    fn an_estimator_failure_is_reported_against_the_parameter_of_its_field() {
        let p = ParamSet::defaults();
        let mut b = Builder {
            p: &p,
            errors: Vec::new(),
        };
        let bad = Params {
            gate_chi2: -1.0,
            ..Params::<Dynamic>::default()
        };
        let fields = [
            ("sigma_torque_nm_sqrt_s", key::ekf::sigma_alpha::KEY),
            ("gate_chi2", key::ekf::gate_chi2::KEY),
        ];
        assert!(b.keep_estimator(bad.validate(), &fields).is_none());
        assert_eq!(b.errors.len(), 1);
        assert_eq!(b.errors[0].key, "ekf.gate_chi2");
        assert!(
            b.errors[0].reason.contains("gate_chi2"),
            "{}",
            b.errors[0].reason
        );
    }

    #[test]
    fn inverted_rbf_width_range_is_rejected() {
        let p = ParamSet::defaults()
            .with("mrac.rbf_sigma_min", ParamValue::Number(6.0))
            .unwrap();
        let errors = FlightConfig::from_params(&p, &VehicleParams::bee_plus_plus(), 5e-4)
            .err()
            .unwrap();
        assert_eq!(errors[0].key, "mrac.rbf_sigma_min");
    }
}
