//! Resolving command-line names and files into validated scenarios, trajectories and modes.
//! Everything from outside is checked here: a bad name or file gets an error that says what was
//! wrong, and nothing is clamped.

use std::path::Path;

use controller::flight::{CONTROL_PERIOD_S, FlightConfig};
use controller::math::Vec3;
use controller::params::{ParamError, ParamSet, ParamValue};
use controller::trajectory::{Trajectory, TrajectoryError, TrajectoryLimits};
use controller::validate::FieldError;
use controller::vehicle::VehicleParams;
use sim::scenario::Scenario;
use sim::trim::TrimPlan;

/// The paper-like scenario as shipped in `assets/scenarios/paper.toml` (SPEC §5; calibrated
/// for issue 3). `--scenario paper` means this file.
pub const PAPER_SCENARIO_TOML: &str = include_str!("../../assets/scenarios/paper.toml");

/// Why an input could not be used.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A file does not parse.
    #[error("{path}: {message}")]
    Parse {
        /// The file (or built-in name).
        path: String,
        /// What the parser said.
        message: String,
    },
    /// A scenario is out of range.
    #[error("scenario {name}: {source}")]
    Scenario {
        /// Name or file.
        name: String,
        /// The first bad field.
        source: FieldError,
    },
    /// A trajectory is invalid or leaves the limits.
    #[error("trajectory {name}: {source}")]
    Trajectory {
        /// Name or file.
        name: String,
        /// The first bad field.
        source: TrajectoryError,
    },
    /// A `--param` is not `key=value`, or the parameters do not make a certifiable configuration.
    #[error("--param: {}", .0.iter().map(ToString::to_string).collect::<Vec<_>>().join("; "))]
    Params(Vec<ParamError>),
    /// Neither a known name nor an existing file.
    #[error("{what} {value:?} is neither one of {known} nor a file")]
    Unknown {
        /// What kind of input.
        what: &'static str,
        /// What was given.
        value: String,
        /// The names accepted.
        known: &'static str,
    },
}

fn read(path: &Path) -> Result<String, InputError> {
    std::fs::read_to_string(path).map_err(|source| InputError::Read {
        path: path.display().to_string(),
        source,
    })
}

fn parse<T: serde::de::DeserializeOwned>(name: &str, text: &str) -> Result<T, InputError> {
    let is_json = Path::new(name)
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let parsed = if is_json {
        protocol::json::from_str_unique(text).map_err(|e| e.to_string())
    } else {
        toml::from_str(text).map_err(|e| e.to_string())
    };
    parsed.map_err(|message| InputError::Parse {
        path: name.to_owned(),
        message,
    })
}

/// The flight configuration: the registry's defaults with `overrides` (`key=value`, the value a
/// number, `true`/`false` or a choice's name), certified.
///
/// # Errors
/// A malformed pair, an unknown key, a value out of range or of the wrong type, or gains that do
/// not certify; every problem is named.
pub fn flight_config(overrides: &[String]) -> Result<FlightConfig, InputError> {
    certified_flags(overrides).map(|(_, config)| config)
}

/// The parameter set `key=value` flags give over the defaults, and the flight configuration
/// certified from it.
///
/// # Errors
/// As [`flight_config`].
pub fn certified_flags(overrides: &[String]) -> Result<(ParamSet, FlightConfig), InputError> {
    let mut changes = Vec::new();
    let mut errors = Vec::new();
    for pair in overrides {
        let Some((key, text)) = pair.split_once('=') else {
            errors.push(ParamError::new(pair, pair, "expected key=value"));
            continue;
        };
        let text = text.trim();
        let value = match text {
            "true" => ParamValue::Bool(true),
            "false" => ParamValue::Bool(false),
            _ => text
                .parse::<f64>()
                .map_or_else(|_| ParamValue::Text(text.to_owned()), ParamValue::Number),
        };
        changes.push((key.trim().to_owned(), value));
    }
    if !errors.is_empty() {
        return Err(InputError::Params(errors));
    }
    certified(&changes).map_err(InputError::Params)
}

/// The registry's defaults with `changes`, and the flight configuration they make for the
/// nominal Bee++ at 2 kHz, certified.
///
/// # Errors
/// Every unknown key, bad value or uncertifiable gain set, each named.
pub fn certified(
    changes: &[(String, ParamValue)],
) -> Result<(ParamSet, FlightConfig), Vec<ParamError>> {
    let (params, _) = ParamSet::defaults().with_changes(changes, false)?;
    let config =
        FlightConfig::from_params(&params, &VehicleParams::bee_plus_plus(), CONTROL_PERIOD_S)?;
    Ok((params, config))
}

/// A scenario by built-in name (`calm`, `nominal`, `paper`) or from a TOML/JSON file, validated.
///
/// # Errors
/// Unknown name, unreadable or unparsable file (unknown keys are errors), or an out-of-range
/// value.
pub fn scenario(spec: &str) -> Result<Scenario, InputError> {
    let scenario = match spec {
        "calm" => Scenario::calm(),
        "nominal" => Scenario::nominal(),
        "paper" => return scenario_from_text("assets/scenarios/paper.toml", PAPER_SCENARIO_TOML),
        path if Path::new(path).is_file() => {
            return scenario_from_text(path, &read(Path::new(path))?);
        }
        other => {
            return Err(InputError::Unknown {
                what: "scenario",
                value: other.to_owned(),
                known: "calm, nominal, paper",
            });
        }
    };
    scenario.validate().map_err(|source| InputError::Scenario {
        name: spec.to_owned(),
        source,
    })?;
    Ok(scenario)
}

/// A scenario from the text of a file called `name` (JSON when it ends in `.json`, else TOML),
/// validated.
///
/// # Errors
/// Unparsable text (unknown keys are errors) or an out-of-range value, named.
pub fn scenario_from_text(name: &str, text: &str) -> Result<Scenario, InputError> {
    let scenario: Scenario = parse(name, text)?;
    scenario.validate().map_err(|source| InputError::Scenario {
        name: name.to_owned(),
        source,
    })?;
    Ok(scenario)
}

/// A trajectory from the text of a file called `name` (JSON or TOML), validated against
/// `limits`.
///
/// # Errors
/// Unparsable text or a trajectory outside the limits, named.
pub fn trajectory_from_text(
    name: &str,
    text: &str,
    limits: &TrajectoryLimits,
) -> Result<Trajectory, InputError> {
    let trajectory: Trajectory = parse(name, text)?;
    trajectory
        .validate(limits)
        .map_err(|source| InputError::Trajectory {
            name: name.to_owned(),
            source,
        })?;
    Ok(trajectory)
}

/// The figure-eight flown by `--trajectory figure8`: 10 cm × 5 cm around the hover point,
/// 0.5 rad/s (a 12.6-s lap).
#[must_use]
pub fn figure_eight() -> Trajectory {
    Trajectory::FigureEight {
        center_m: Vec3::new(0.0, 0.0, 0.1),
        amplitude_x_m: 0.1,
        amplitude_y_m: 0.05,
        rate_rad_s: 0.5,
        yaw_rad: 0.0,
    }
}

/// A trajectory by name (`hover`, `circle`, `figure8`: the paper's hover and circle, and
/// [`figure_eight`]) or from a TOML/JSON file, validated against `limits`.
///
/// # Errors
/// Unknown name, unreadable or unparsable file, or a trajectory outside the limits.
pub fn trajectory(spec: &str, limits: &TrajectoryLimits) -> Result<Trajectory, InputError> {
    let trajectory = match spec {
        "hover" => Trajectory::paper_hover(),
        "circle" => Trajectory::paper_circle(),
        "figure8" => figure_eight(),
        path if Path::new(path).is_file() => {
            return trajectory_from_text(path, &read(Path::new(path))?, limits);
        }
        other => {
            return Err(InputError::Unknown {
                what: "trajectory",
                value: other.to_owned(),
                known: "hover, circle, figure8",
            });
        }
    };
    trajectory
        .validate(limits)
        .map_err(|source| InputError::Trajectory {
            name: spec.to_owned(),
            source,
        })?;
    Ok(trajectory)
}

/// Hover trim before flying (SPEC §1.3 step 5): `--trim` of `fly` and `experiment`, and
/// `[vehicle] trim` of the station's configuration.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    clap::ValueEnum,
    serde::Deserialize,
    serde::Serialize,
)]
#[serde(rename_all = "snake_case")]
pub enum TrimArg {
    /// Fly a calibration hover on the same vehicle (seed) first and give the mixer the per-wing
    /// lift gains it found, as a lab trims a prototype.
    #[default]
    Hover,
    /// Fly the untrimmed vehicle with the nominal lift gains.
    None,
}

impl TrimArg {
    /// The calibration to fly, if any.
    #[must_use]
    pub fn plan(self) -> Option<TrimPlan> {
        match self {
            Self::Hover => Some(TrimPlan::default()),
            Self::None => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_paper_scenario_file_equals_the_built_in_one() {
        assert_eq!(scenario("paper").unwrap(), Scenario::paper());
    }

    #[test]
    fn unknown_scenario_name_is_refused_with_the_known_names() {
        let e = scenario("windy").unwrap_err().to_string();
        assert!(
            e.contains("windy") && e.contains("calm, nominal, paper"),
            "{e}"
        );
    }

    #[test]
    fn scenario_file_with_an_unknown_key_is_refused_naming_it() {
        let dir = std::env::temp_dir().join(format!("beeline-inputs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.toml");
        std::fs::write(&path, "[wind]\nenabled = true\ngustiness = 3\n").unwrap();
        let e = scenario(path.to_str().unwrap()).unwrap_err().to_string();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(e.contains("gustiness"), "{e}");
    }

    #[test]
    fn circle_outside_the_arena_is_refused() {
        let dir = std::env::temp_dir().join(format!("beeline-inputs-traj-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("big.json");
        std::fs::write(
            &path,
            r#"{"kind":"circle","center_m":[0,0,0.1],"radius_m":2.0,"rate_rad_s":0.1,"phase_rad":0,"yaw_rad":0}"#,
        )
        .unwrap();
        let e = trajectory(path.to_str().unwrap(), &TrajectoryLimits::default())
            .unwrap_err()
            .to_string();
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(
            e.contains("radius") || e.contains("geofence") || e.contains("outside"),
            "{e}"
        );
    }
}
