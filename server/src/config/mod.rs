//! `beeline serve` configuration: `assets/beeline.toml` (built in as the default), then the
//! environment (`BEELINE_ADDR`, `BEELINE_TOKEN`), then command-line flags. Unknown keys are
//! rejected with their names; every value is validated before anything starts.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use controller::flight::{FlightConfig, Mode};
use controller::params::{ParamError, ParamSet, ParamValue};
use controller::trajectory::Trajectory;
use serde::{Deserialize, Serialize};
use sim::scenario::Scenario;
use sim::trim::{HoverTrim, trimmed};

use crate::flight_loop::{Pacing, Placement, last_core};
use crate::flight_setup::{self, InputError};

mod loop_section;
mod server_section;
mod token;
mod vehicle_section;

pub use loop_section::LoopSection;
pub use server_section::ServerSection;
use token::{operator_token, token_from_file};
pub use vehicle_section::{VehicleKind, VehicleSection};

/// The shipped configuration, also the default when no `--config` is given.
pub const BUILTIN_CONFIG_TOML: &str = include_str!("../../../assets/beeline.toml");

/// The configuration file.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ServerConfig {
    /// Network settings.
    #[serde(default)]
    pub server: ServerSection,
    /// Flight-loop settings.
    #[serde(default, rename = "loop")]
    pub flight_loop: LoopSection,
    /// Vehicle and scenario.
    #[serde(default)]
    pub vehicle: VehicleSection,
    /// The real vehicle's wires (read when `vehicle.kind = "arena"`).
    #[serde(default)]
    pub arena: crate::arena::config::ArenaSection,
    /// The flight recorder.
    #[serde(default)]
    pub recording: crate::recording::RecordingSection,
    /// Registry overrides by key.
    #[serde(default)]
    pub params: BTreeMap<String, ParamValue>,
}

/// What overrides the file: the environment, then the command line.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Overrides {
    /// `HOST:PORT`.
    pub addr: Option<String>,
    /// Operator token.
    pub token: Option<String>,
}

impl Overrides {
    /// `BEELINE_ADDR` and `BEELINE_TOKEN` (or the first line of the file `BEELINE_TOKEN_FILE`
    /// names, so that the token is in no process listing or environment dump), overridden in
    /// turn by `cli` where it gives a value.
    ///
    /// # Errors
    /// `BEELINE_TOKEN_FILE` names a file that cannot be read or holds no token.
    pub fn from_env_and(cli: &Self) -> Result<Self, ConfigError> {
        let env = |k: &str| std::env::var(k).ok().filter(|v| !v.is_empty());
        let token = match (cli.token.clone(), env("BEELINE_TOKEN")) {
            (Some(t), _) | (None, Some(t)) => Some(t),
            (None, None) => env("BEELINE_TOKEN_FILE")
                .map(|path| token_from_file(&path))
                .transpose()?,
        };
        Ok(Self {
            addr: cli.addr.clone().or_else(|| env("BEELINE_ADDR")),
            token,
        })
    }
}

/// A configuration that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// One setting is out of range.
    #[error("{key} = {value}: {reason}")]
    Invalid {
        /// The setting.
        key: &'static str,
        /// Its value.
        value: String,
        /// What is wrong.
        reason: String,
    },
    /// Registry overrides or the resulting gain set are invalid.
    #[error("[params]: {}", list(.0))]
    Params(Vec<ParamError>),
    /// The file cannot be read or parsed, or a scenario or trajectory input is bad.
    #[error(transparent)]
    Input(#[from] InputError),
}

fn list(errors: &[ParamError]) -> String {
    errors
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("; ")
}

/// Everything `serve` needs, validated.
#[derive(Debug, Clone)]
pub struct Resolved {
    /// Bind address.
    pub addr: SocketAddr,
    /// Operator token.
    pub token: String,
    /// True when the token was generated (and must be printed).
    pub token_generated: bool,
    /// What each client and all clients together may do (request bodies, WebSocket
    /// connections, message rate, failed authentications).
    pub limits: crate::api::limits::ConnectionLimits,
    /// The names and origins the station answers besides IP addresses and localhost.
    pub origins: crate::api::origins::AllowedOrigins,
    /// Where the dashboard comes from.
    pub dashboard: crate::api::DashboardSource,
    /// TLS for every connection (`None`: plain HTTP).
    pub tls: Option<std::sync::Arc<tokio_rustls::rustls::ServerConfig>>,
    /// Where each run is noted to tell whether the last one ended cleanly (`None`: not noted).
    pub state_dir: Option<PathBuf>,
    /// Loop pacing.
    pub pacing: Pacing,
    /// Loop thread placement.
    pub placement: Placement,
    /// Telemetry ring capacity.
    pub telemetry_ring: usize,
    /// Command queue capacity.
    pub command_queue: usize,
    /// Seconds of the real-time probe at start-up (0: none).
    pub preflight_s: f64,
    /// Parameter values in force at start.
    pub params: ParamSet,
    /// The flight configuration built from them, with the trim applied.
    pub flight_config: FlightConfig,
    /// The hover trim the simulated vehicle flies with (`None`: untrimmed).
    pub trim: Option<HoverTrim>,
    /// Scenario name or file.
    pub scenario_name: String,
    /// The scenario.
    pub scenario: Scenario,
    /// Simulator seed.
    pub seed: u64,
    /// The simulated vehicle flies on through a stalled loop (`vehicle.sim_keeps_wall_time`).
    pub sim_keeps_wall_time: bool,
    /// Initial mission.
    pub trajectory: Trajectory,
    /// Initial mode.
    pub mode: Mode,
    /// The real vehicle's wires, when `vehicle.kind = "arena"` (`None`: the simulation).
    pub arena: Option<crate::arena::config::ArenaSettings>,
    /// The flight recorder (`None`: off).
    pub recording: Option<crate::recording::RecordingSettings>,
    /// The recording a replay station plays (`beeline replay FILE`; `None`: a station that
    /// flies). Not part of the configuration file.
    pub replay: Option<std::path::PathBuf>,
    /// The configuration in force as a file would say it: every section and key with its
    /// value, defaults filled in, the address the station binds; the token is left out (what
    /// a recording keeps must not let its reader fly the station).
    pub configuration: serde_json::Value,
}

impl ServerConfig {
    /// Parses a configuration text; `name` names it in errors.
    ///
    /// # Errors
    /// [`InputError::Parse`] with the parser's message (unknown keys by name).
    pub fn parse(name: &str, text: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| {
            ConfigError::Input(InputError::Parse {
                path: name.to_owned(),
                message: e.to_string(),
            })
        })
    }

    /// The built-in configuration (`assets/beeline.toml`).
    ///
    /// # Panics
    /// Never: a test pins that the shipped file parses.
    #[must_use]
    pub fn builtin() -> Self {
        match Self::parse("assets/beeline.toml", BUILTIN_CONFIG_TOML) {
            Ok(c) => c,
            Err(e) => panic!("the shipped configuration must parse: {e}"),
        }
    }

    /// Reads a configuration file.
    ///
    /// # Errors
    /// Unreadable or unparsable.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| {
            ConfigError::Input(InputError::Read {
                path: path.display().to_string(),
                source,
            })
        })?;
        Self::parse(&path.display().to_string(), &text)
    }

    /// The `[params]` table as a change list.
    fn param_changes(&self) -> Vec<(String, ParamValue)> {
        self.params
            .iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect()
    }

    /// Validates everything and applies `overrides`.
    ///
    /// # Errors
    /// The first bad setting, or every bad parameter.
    pub fn resolve(&self, overrides: &Overrides) -> Result<Resolved, ConfigError> {
        let invalid = |key, value: &dyn std::fmt::Display, reason: &str| ConfigError::Invalid {
            key,
            value: value.to_string(),
            reason: reason.to_owned(),
        };
        let addr_text = overrides.addr.as_ref().unwrap_or(&self.server.addr);
        let addr: SocketAddr = addr_text
            .parse()
            .map_err(|e| invalid("server.addr", addr_text, &format!("not HOST:PORT ({e})")))?;
        let (token, token_generated) =
            operator_token(overrides.token.as_ref().or(self.server.token.as_ref()))?;
        let within = |key, value: usize, range: std::ops::RangeInclusive<usize>| {
            if range.contains(&value) {
                Ok(())
            } else {
                Err(invalid(
                    key,
                    &value,
                    &format!("must be in [{}, {}]", range.start(), range.end()),
                ))
            }
        };
        let limits = self.server.limits()?;
        let l = &self.flight_loop;
        let pacing = l.pacing()?;
        within("loop.telemetry_ring", l.telemetry_ring, 16..=1 << 20)?;
        within("loop.command_queue", l.command_queue, 1..=4096)?;
        let placement = Placement {
            realtime_priority: l.realtime_priority,
            core: if l.pin_core {
                l.core.or_else(last_core)
            } else {
                None
            },
        };
        let (params, flight_config) =
            flight_setup::certified(&self.param_changes()).map_err(ConfigError::Params)?;
        let scenario = flight_setup::scenario(&self.vehicle.scenario)?;
        let trajectory =
            flight_setup::trajectory(&self.vehicle.trajectory, &flight_config.trajectory_limits)?;
        // The trim is the simulated vehicle's; a real one is trimmed on its own bench.
        let trim = match self.vehicle.kind {
            VehicleKind::Sim => self.vehicle.calibrated_trim(&flight_config, &scenario)?,
            VehicleKind::Arena => None,
        };
        let flight_config = trimmed(flight_config, trim.as_ref());
        Ok(Resolved {
            addr,
            token,
            token_generated,
            limits,
            origins: self.server.origins(),
            tls: self.server.tls()?,
            state_dir: self.server.run_state_dir(),
            dashboard: self.server.dashboard_dir.clone().map_or(
                crate::api::DashboardSource::Embedded,
                crate::api::DashboardSource::Dir,
            ),
            pacing,
            placement,
            telemetry_ring: l.telemetry_ring,
            command_queue: l.command_queue,
            preflight_s: l.preflight_s()?,
            params,
            flight_config,
            trim,
            scenario_name: self.vehicle.scenario.clone(),
            scenario,
            seed: self.vehicle.seed,
            sim_keeps_wall_time: self.vehicle.sim_keeps_wall_time,
            trajectory,
            mode: Mode {
                controller: self.vehicle.controller,
                estimator: self.vehicle.estimator,
            },
            arena: match self.vehicle.kind {
                VehicleKind::Sim => None,
                VehicleKind::Arena => Some(self.arena.resolve()?),
            },
            recording: self.recording.resolve()?,
            replay: None,
            configuration: self.in_force(addr),
        })
    }

    /// This configuration as [`Resolved::configuration`] keeps it.
    fn in_force(&self, addr: SocketAddr) -> serde_json::Value {
        let mut c = self.clone();
        c.server.addr = addr.to_string();
        c.server.token = None;
        serde_json::to_value(&c).unwrap_or(serde_json::Value::Null)
    }
}

#[cfg(test)]
mod tests;
