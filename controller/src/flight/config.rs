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
use crate::control::rbf::{RbfLayout, RbfParams};
use crate::estimate::{
    ConstantRate, DerivativeParams, Discretisation, Dynamic, LatencyMode, Params,
    ValidDerivativeParams, ValidParams,
};
use crate::math::Vec3;
use crate::params::{ParamError, ParamSet};
use crate::trajectory::{BlendDuration, TrajectoryLimits};
use crate::vehicle::VehicleParams;

/// Which position law flies (paper: "MRAC" vs the non-adaptive "benchmark").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PositionController {
    /// Eq. 4 with f_ad from the MRAC.
    Mrac,
    /// Eq. 4 with f_ad = 0.
    Benchmark,
}

/// Which estimates of ω and ω_d feed the attitude law (SPEC §2.3 "rate sources").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RateEstimator {
    /// The hybrid MEKF for (q, ω) and the constant-rate filter for (q_d, ω_d).
    Ekf,
    /// The benchmark low-pass derivative D(s) on q and q_d, with q straight from mocap.
    Lpf,
}

/// The controller/estimator combination in use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
    /// Vertical speed of the failsafe descent, m/s.
    pub descent_rate_m_s: f64,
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

fn certification_keys(err: &CertificationError) -> &'static [&'static str] {
    match err {
        CertificationError::NotHurwitz { axis: "z", .. } => {
            &["position.kp_z", "position.ki_z", "position.kd_z"]
        }
        CertificationError::NotHurwitz { .. } => {
            &["position.kp_xy", "position.ki_xy", "position.kd_xy"]
        }
        CertificationError::NotPositiveDefinite { .. } | CertificationError::Lyapunov(_) => &[
            "mrac.q_integral",
            "mrac.q_position_xy",
            "mrac.q_position_z",
            "mrac.q_velocity_xy",
            "mrac.q_velocity_z",
        ],
        CertificationError::InvalidInput { what, .. } => match *what {
            "K_p" => &["position.kp_xy", "position.kp_z"],
            "K_i" => &["position.ki_xy", "position.ki_z"],
            "K_d" => &["position.kd_xy", "position.kd_z"],
            "mass_kg" => &["vehicle.mass_kg"],
            "dt_s" => &["dt_s"],
            _ => &[
                "mrac.q_integral",
                "mrac.q_position_xy",
                "mrac.q_position_z",
                "mrac.q_velocity_xy",
                "mrac.q_velocity_z",
            ],
        },
    }
}

/// Reads typed values out of a parameter set and collects every error on the way.
struct Builder<'a> {
    p: &'a ParamSet,
    errors: Vec<ParamError>,
}

impl Builder<'_> {
    fn real(&self, key: &str) -> f64 {
        self.p.real(key)
    }

    /// An x/y/z vector from a shared `…_xy` key and a `…_z` key.
    fn xyz(&self, xy: &str, z: &str) -> Vec3 {
        Vec3::new(self.real(xy), self.real(xy), self.real(z))
    }

    /// Keeps `result`'s value, or records its error against `key`.
    fn keep<T, E: std::fmt::Display>(&mut self, key: &str, result: Result<T, E>) -> Option<T> {
        match result {
            Ok(v) => Some(v),
            Err(e) => {
                let value = self.real(key);
                self.errors.push(ParamError::new(key, value, e.to_string()));
                None
            }
        }
    }

    fn position(&mut self, vehicle: &VehicleParams, dt_s: f64) -> Option<CertifiedPositionGains> {
        let gains = PositionGains {
            kp_n_per_m: self.xyz("position.kp_xy", "position.kp_z"),
            ki_n_per_m_s: self.xyz("position.ki_xy", "position.ki_z"),
            kd_n_s_per_m: self.xyz("position.kd_xy", "position.kd_z"),
        };
        let weights = LyapunovWeights {
            q_integral: Vec3::repeat(self.real("mrac.q_integral")),
            q_position: self.xyz("mrac.q_position_xy", "mrac.q_position_z"),
            q_velocity: self.xyz("mrac.q_velocity_xy", "mrac.q_velocity_z"),
        };
        match certify(&gains, vehicle.mass_kg, &weights, dt_s) {
            Ok(c) => Some(c),
            Err(e) => {
                for key in certification_keys(&e) {
                    // Keys outside the registry (the vehicle's mass, the period) have no value here.
                    let value = crate::params::spec(key).map_or(f64::NAN, |_| self.real(key));
                    self.errors.push(ParamError::new(key, value, e.to_string()));
                }
                None
            }
        }
    }

    fn mrac(&mut self) -> MracConfig {
        let p = self.p;
        let modification = match p.choice("mrac.modification") {
            1 => Modification::Sigma {
                sigma: p.real("mrac.sigma"),
            },
            2 => Modification::EMod {
                mu: p.real("mrac.emod_mu"),
            },
            3 => Modification::Projection {
                weight_max_n: p.real("mrac.projection_weight_max_n"),
                tolerance: p.real("mrac.projection_tolerance"),
            },
            _ => Modification::None,
        };
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "validated integers: count in [1, 64], seed in [0, 2³²)"
        )]
        let (count, seed) = (
            p.real("mrac.rbf_count") as usize,
            p.real("mrac.rbf_seed") as u64,
        );
        let rbf = RbfParams {
            count,
            layout: if p.choice("mrac.rbf_layout") == 1 {
                RbfLayout::Random
            } else {
                RbfLayout::Diagonal
            },
            center_min: p.real("mrac.rbf_center_min"),
            center_max: p.real("mrac.rbf_center_max"),
            sigma_min: p.real("mrac.rbf_sigma_min"),
            sigma_max: p.real("mrac.rbf_sigma_max"),
            seed,
        };
        if rbf.center_min > rbf.center_max {
            self.errors.push(ParamError::new(
                "mrac.rbf_center_min",
                rbf.center_min,
                "must not exceed mrac.rbf_center_max",
            ));
        }
        if rbf.sigma_min > rbf.sigma_max {
            self.errors.push(ParamError::new(
                "mrac.rbf_sigma_min",
                rbf.sigma_min,
                "must not exceed mrac.rbf_sigma_max",
            ));
        }
        MracConfig::new(MracParams {
            gamma: p.real("mrac.gamma"),
            rbf,
            modification,
            deadzone: self.xyz("mrac.deadzone_xy", "mrac.deadzone_z"),
            force_limit_n: p.real("mrac.force_limit_n"),
            freeze_on_saturation: p.flag("mrac.freeze_on_saturation"),
            resync_on_mode_change: p.flag("mrac.resync_on_mode_change"),
            engage_height_m: p.real("mrac.engage_height_m"),
            engage_thrust_fraction: p.real("mrac.engage_thrust_fraction"),
            engage_hold_s: p.real("mrac.engage_hold_s"),
            landing_freeze_height_m: p.real("mrac.landing_freeze_height_m"),
        })
    }

    fn attitude(&self, vehicle: &VehicleParams) -> AttitudeParams {
        let p = self.p;
        AttitudeParams {
            kq_nm: self.xyz("attitude.kq_roll_pitch", "attitude.kq_yaw"),
            kw_nm_s: self.xyz("attitude.kw_roll_pitch", "attitude.kw_yaw"),
            ki_nm_per_s: self.xyz("attitude.ki_roll_pitch", "attitude.ki_yaw"),
            tilt_max_rad: p.real("attitude.tilt_max_rad"),
            thrust_min_fraction: p.real("attitude.thrust_min_fraction"),
            sign_hysteresis: p.real("attitude.sign_hysteresis"),
            gyroscopic_compensation: p.flag("attitude.gyroscopic_compensation"),
            ..AttitudeParams::for_vehicle(vehicle)
        }
    }

    /// The in-flight and the on-ground body-rate filters.
    fn body_rate_filters(
        &mut self,
        vehicle: &VehicleParams,
    ) -> Option<(ValidParams<Dynamic>, ValidParams<Dynamic>)> {
        let p = self.p;
        let latency = match p.choice("ekf.latency_mode") {
            0 => LatencyMode::None,
            1 => LatencyMode::Extrapolate,
            _ => LatencyMode::Replay,
        };
        // The registry holds σ_α; the model takes σ_τ = σ_α·J with the mean roll/pitch inertia.
        let j = vehicle.inertia_diag_kg_m2;
        let torque_density = |sigma_alpha: f64| sigma_alpha * 0.5 * (j.x + j.y);
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "validated integer in [1, 1000]"
        )]
        let reinit_after_rejections = p.real("ekf.reinit_after_rejections") as u32;
        let air = Params {
            model: Dynamic::from_vehicle(vehicle, torque_density(p.real("ekf.sigma_alpha"))),
            sigma_meas_rad: p.real("ekf.sigma_meas_rad"),
            sigma_theta_w_rad_sqrt_s: p.real("ekf.sigma_theta_w"),
            gate_chi2: p.real("ekf.gate_chi2"),
            latency,
            reinit_after_rejections,
            ..Params::<Dynamic>::default()
        };
        // On the ground the body barely moves, so latency needs no compensation; and with this
        // large σ_α, extrapolating q_m by ω̂·L (option b) would feed the rate estimate back into
        // its own measurement and make the filter unstable.
        let ground = Params {
            model: Dynamic::from_vehicle(vehicle, torque_density(p.real("ekf.ground_sigma_alpha"))),
            latency: LatencyMode::None,
            ..air
        };
        let air = self.keep("ekf.sigma_alpha", air.validate());
        let ground = self.keep("ekf.ground_sigma_alpha", ground.validate());
        air.zip(ground)
    }

    fn desired_rate_filter(&mut self) -> Option<ValidParams<ConstantRate>> {
        let params = Params {
            model: ConstantRate {
                sigma_alpha_rad_s15: self.real("ekf_desired.sigma_alpha"),
            },
            sigma_meas_rad: self.real("ekf_desired.sigma_meas_rad"),
            ..Params::<ConstantRate>::default()
        };
        self.keep("ekf_desired.sigma_alpha", params.validate())
    }

    fn derivative(&mut self, key: &str) -> Option<ValidDerivativeParams> {
        let discretisation = match self.p.choice("lpf.discretisation") {
            1 => Discretisation::Tustin,
            2 => Discretisation::Zoh,
            _ => Discretisation::BackwardEuler,
        };
        let params = DerivativeParams {
            lambda_rad_s: self.real(key),
            discretisation,
        };
        self.keep(key, params.validate())
    }

    fn failsafe(&self) -> (FailsafeParams, TrajectoryLimits) {
        let p = self.p;
        let half_xy = p.real("failsafe.geofence_xy_m");
        let z_max = p.real("failsafe.geofence_z_max_m");
        let action = |key| {
            if p.choice(key) == 1 {
                FailsafeAction::Kill
            } else {
                FailsafeAction::Descend
            }
        };
        let failsafe = FailsafeParams {
            mocap_stale_s: p.real("failsafe.mocap_stale_s"),
            tilt_limit_rad: p.real("failsafe.tilt_limit_rad"),
            geofence_min_m: Vec3::new(-half_xy, -half_xy, -0.05),
            geofence_max_m: Vec3::new(half_xy, half_xy, z_max),
            action_mocap_stale: action("failsafe.action_mocap_stale"),
            action_geofence: action("failsafe.action_geofence"),
            action_tilt: action("failsafe.action_tilt"),
            descent_rate_m_s: p.real("failsafe.descent_rate_m_s"),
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
        let tilt_max = p.real("attitude.tilt_max_rad");
        let tilt_limit = p.real("failsafe.tilt_limit_rad");
        if tilt_max >= tilt_limit {
            b.errors.push(ParamError::new(
                "attitude.tilt_max_rad",
                tilt_max,
                format!("must stay below failsafe.tilt_limit_rad = {tilt_limit}, or the controller commands its own failsafe"),
            ));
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
        let velocity_filter = b.derivative("lpf.position_lambda_rad_s");
        let rate_filter = b.derivative("lpf.attitude_lambda_rad_s");
        let desired_rate_filter = b.derivative("lpf.desired_lambda_rad_s");
        let transfer = BlendDuration::new(p.real("flight.transfer_duration_s"));
        let transfer = b.keep("flight.transfer_duration_s", transfer);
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
            anti_windup: p.flag("position.anti_windup"),
            mrac,
            reset_weights_between_flights: p.flag("mrac.reset_between_flights"),
            attitude,
            mixer,
            ekf,
            ekf_ground,
            ekf_desired,
            assumed_latency_s: p.real("ekf.latency_s"),
            ekf_actuator_lag_s: p.real("ekf.actuator_lag_s"),
            ekf_drag_torque_input: p.flag("ekf.drag_torque_input"),
            velocity_filter,
            rate_filter,
            desired_rate_filter,
            phases: PhaseParams {
                takeoff_duration_s: p.real("flight.takeoff_duration_s"),
                landing_duration_s: p.real("flight.landing_duration_s"),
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
