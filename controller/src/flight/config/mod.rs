//! The typed, validated configuration of the flight step, built from a [`ParamSet`] (DESIGN §4).
//!
//! Building it is where the cross-parameter checks happen: the position gain set is certified
//! (A Hurwitz, Lyapunov P ≻ 0; SPEC §3.4) and the estimator and filter parameters validated. It
//! runs off the flight loop; the loop only ever receives a finished [`FlightConfig`].

use serde::{Deserialize, Serialize};

use crate::control::attitude::AttitudeParams;
use crate::control::mixer::MixerParams;
use crate::control::mrac::MracConfig;
use crate::control::position::CertifiedPositionGains;
use crate::estimate::{ConstantRate, Dynamic, ValidDerivativeParams, ValidParams};
use crate::math::Vec3;
use crate::params::{Param, ParamError, ParamSet, key};
use crate::trajectory::{BlendDuration, TrajectoryLimits};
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

mod builder;

use builder::Builder;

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
mod tests;
