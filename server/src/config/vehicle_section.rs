//! `[vehicle]`: which vehicle flies, the simulator's scenario and seed, the initial trajectory,
//! controller and estimator, and the hover trim.

use controller::flight::{FlightConfig, PositionController, RateEstimator};
use serde::{Deserialize, Serialize};
use sim::scenario::Scenario;
use sim::trim::{HoverTrim, calibrate_hover};

use crate::flight_setup::TrimArg;

use super::ConfigError;

impl VehicleSection {
    /// The trim `trim` asks for, flown on this section's simulated vehicle (scenario and seed).
    pub(super) fn calibrated_trim(
        &self,
        config: &FlightConfig,
        scenario: &Scenario,
    ) -> Result<Option<HoverTrim>, ConfigError> {
        let Some(plan) = self.trim.plan() else {
            return Ok(None);
        };
        calibrate_hover(config, scenario, self.seed, &plan)
            .map(Some)
            .map_err(|e| ConfigError::Invalid {
                key: "vehicle.trim",
                value: "hover".to_owned(),
                reason: e.to_string(),
            })
    }
}

/// Which vehicle the loop flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum VehicleKind {
    /// The simulated Bee++.
    #[default]
    Sim,
    /// A real vehicle: VRPN motion capture in, the drive link out (`[arena]`).
    Arena,
}

/// `[vehicle]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleSection {
    /// The vehicle.
    pub kind: VehicleKind,
    /// Scenario name or file (simulator).
    pub scenario: String,
    /// Seed of the simulator's disturbance realisation.
    pub seed: u64,
    /// The initial mission trajectory: name or file.
    pub trajectory: String,
    /// Initial position law.
    pub controller: PositionController,
    /// Initial rate estimator.
    pub estimator: RateEstimator,
    /// Hover trim of the simulated vehicle before the station starts (`hover` or `none`).
    pub trim: TrimArg,
    /// The simulated vehicle flies on through a stalled loop on its last command, as a real
    /// one does (`false`: the simulation waits for the loop, and nothing in it sees a stall).
    pub sim_keeps_wall_time: bool,
}

impl Default for VehicleSection {
    fn default() -> Self {
        Self {
            kind: VehicleKind::Sim,
            scenario: "nominal".to_owned(),
            seed: 1,
            trajectory: "hover".to_owned(),
            controller: PositionController::Mrac,
            estimator: RateEstimator::Ekf,
            trim: TrimArg::Hover,
            sim_keeps_wall_time: false,
        }
    }
}
