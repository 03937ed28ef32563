//! `beeline serve` configuration: `assets/beeline.toml` (built in as the default), then the
//! environment (`BEELINE_ADDR`, `BEELINE_TOKEN`), then command-line flags. Unknown keys are
//! rejected with their names; every value is validated before anything starts.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

use controller::flight::{CONTROL_PERIOD_S, FlightConfig, Mode, PositionController, RateEstimator};
use controller::params::{ParamError, ParamSet, ParamValue};
use controller::trajectory::Trajectory;
use serde::{Deserialize, Serialize};
use sim::scenario::Scenario;
use sim::trim::{HoverTrim, calibrate_hover, trimmed};

use crate::flight_loop::{Pacing, PacingError, Placement, last_core};
use crate::flight_setup::{self, InputError, TrimArg};

/// The shipped configuration, also the default when no `--config` is given.
pub const BUILTIN_CONFIG_TOML: &str = include_str!("../../assets/beeline.toml");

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

/// `[server]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ServerSection {
    /// Bind address `HOST:PORT`.
    pub addr: String,
    /// Operator token; generated at start when absent.
    pub token: Option<String>,
    /// Largest request body, bytes.
    pub body_limit_bytes: usize,
    /// WebSocket connections open at once (live, replay and Foxglove together).
    pub max_ws_clients: usize,
    /// Messages a WebSocket client may send in one second before it is closed.
    pub max_ws_messages_per_s: u32,
    /// Wrong `auth` messages on one WebSocket before it is closed.
    pub max_failed_auth: u32,
    /// Wrong tokens in a row from one address over REST before a back-off (429).
    pub rest_auth_backoff_after: u32,
    /// Seconds a client may take to send a request's head.
    pub header_read_timeout_s: f64,
    /// Seconds a request may take from its head to its answer (408 after).
    pub request_timeout_s: f64,
    /// Seconds a WebSocket may stay silent (no message, no pong) before it is closed.
    pub ws_idle_timeout_s: f64,
    /// DNS names the station answers to besides IP addresses and `localhost` (`Host`).
    pub allowed_hosts: Vec<String>,
    /// Origins (`scheme://host[:port]`) whose pages may open `/api/ws` besides the station's own.
    pub allowed_origins: Vec<String>,
    /// Origins whose pages may open `/foxglove` besides those (Foxglove's web app).
    pub foxglove_origins: Vec<String>,
    /// Serve the dashboard from this folder instead of the embedded build.
    pub dashboard_dir: Option<PathBuf>,
    /// The server's certificate chain (PEM) for HTTPS and WSS; with `tls_key`.
    pub tls_cert: Option<PathBuf>,
    /// The certificate's private key (PEM); with `tls_cert`.
    pub tls_key: Option<PathBuf>,
    /// Note each run in `state_dir`, to tell at the next start whether it ended cleanly.
    pub track_runs: bool,
    /// Where the run's marker goes (default `$XDG_STATE_HOME/beeline`, else
    /// `~/.local/state/beeline`).
    pub state_dir: Option<PathBuf>,
}

impl ServerSection {
    /// The names and origins served, lower case.
    fn origins(&self) -> crate::api::origins::AllowedOrigins {
        crate::api::origins::AllowedOrigins {
            hosts: lower(&self.allowed_hosts),
            origins: lower(&self.allowed_origins),
            foxglove_origins: lower(&self.foxglove_origins),
        }
    }

    /// The TLS configuration `tls_cert` and `tls_key` give, if any.
    ///
    /// # Errors
    /// One of the two without the other, a file that cannot be read or holds no certificate or
    /// key, or a key that does not fit the certificate.
    fn tls(
        &self,
    ) -> Result<Option<std::sync::Arc<tokio_rustls::rustls::ServerConfig>>, ConfigError> {
        use tokio_rustls::rustls;
        use tokio_rustls::rustls::pki_types::pem::PemObject;
        use tokio_rustls::rustls::pki_types::{CertificateDer, PrivateKeyDer};
        let invalid = |key, path: &Path, reason: String| ConfigError::Invalid {
            key,
            value: path.display().to_string(),
            reason,
        };
        let (cert, key) = match (&self.tls_cert, &self.tls_key) {
            (None, None) => return Ok(None),
            (Some(cert), Some(key)) => (cert, key),
            (Some(cert), None) => {
                return Err(invalid(
                    "server.tls_key",
                    cert,
                    "missing: tls_cert needs its key".to_owned(),
                ));
            }
            (None, Some(key)) => {
                return Err(invalid(
                    "server.tls_cert",
                    key,
                    "missing: tls_key needs its certificate".to_owned(),
                ));
            }
        };
        let chain: Vec<CertificateDer<'static>> = CertificateDer::pem_file_iter(cert)
            .and_then(Iterator::collect)
            .map_err(|e| {
                invalid(
                    "server.tls_cert",
                    cert,
                    format!("not a PEM certificate chain: {e}"),
                )
            })?;
        if chain.is_empty() {
            return Err(invalid(
                "server.tls_cert",
                cert,
                "holds no certificate".to_owned(),
            ));
        }
        let private = PrivateKeyDer::from_pem_file(key)
            .map_err(|e| invalid("server.tls_key", key, format!("not a PEM private key: {e}")))?;
        #[expect(
            deprecated,
            reason = "ring has no post-quantum key exchange; aws-lc-rs, which has, needs a C \
                      build with cmake that this workspace avoids"
        )]
        let provider = std::sync::Arc::new(rustls::crypto::ring::default_provider());
        let mut config = rustls::ServerConfig::builder_with_provider(provider)
            .with_safe_default_protocol_versions()
            .and_then(|b| b.with_no_client_auth().with_single_cert(chain, private))
            .map_err(|e| {
                invalid(
                    "server.tls_key",
                    key,
                    format!("does not serve the certificate: {e}"),
                )
            })?;
        config.alpn_protocols = vec![b"http/1.1".to_vec()];
        Ok(Some(std::sync::Arc::new(config)))
    }

    /// Where runs are noted, when they are.
    fn run_state_dir(&self) -> Option<PathBuf> {
        self.track_runs.then(|| {
            self.state_dir
                .clone()
                .unwrap_or_else(crate::run_marker::default_state_dir)
        })
    }

    /// The connection limits, each checked against its range.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming the first limit out of its range.
    fn limits(&self) -> Result<crate::api::limits::ConnectionLimits, ConfigError> {
        let within = |key, value: u64, range: std::ops::RangeInclusive<u64>| {
            if range.contains(&value) {
                Ok(())
            } else {
                Err(ConfigError::Invalid {
                    key,
                    value: value.to_string(),
                    reason: format!("must be in [{}, {}]", range.start(), range.end()),
                })
            }
        };
        let wide = |n: usize| u64::try_from(n).unwrap_or(u64::MAX);
        within(
            "server.body_limit_bytes",
            wide(self.body_limit_bytes),
            1024..=16 * 1024 * 1024,
        )?;
        within(
            "server.max_ws_clients",
            wide(self.max_ws_clients),
            1..=10_000,
        )?;
        within(
            "server.max_ws_messages_per_s",
            u64::from(self.max_ws_messages_per_s),
            1..=100_000,
        )?;
        within(
            "server.max_failed_auth",
            u64::from(self.max_failed_auth),
            1..=1000,
        )?;
        within(
            "server.rest_auth_backoff_after",
            u64::from(self.rest_auth_backoff_after),
            1..=1000,
        )?;
        let seconds = |key, s: f64| {
            if s.is_finite() && s > 0.0 && s <= 600.0 {
                Ok(Duration::from_secs_f64(s))
            } else {
                Err(ConfigError::Invalid {
                    key,
                    value: s.to_string(),
                    reason: "must be in (0, 600] s".to_owned(),
                })
            }
        };
        Ok(crate::api::limits::ConnectionLimits {
            body_limit_bytes: self.body_limit_bytes,
            max_ws_clients: self.max_ws_clients,
            max_ws_messages_per_s: self.max_ws_messages_per_s,
            max_failed_auth: self.max_failed_auth,
            rest_auth_backoff_after: self.rest_auth_backoff_after,
            header_read_timeout: seconds(
                "server.header_read_timeout_s",
                self.header_read_timeout_s,
            )?,
            request_timeout: seconds("server.request_timeout_s", self.request_timeout_s)?,
            ws_idle_timeout: seconds("server.ws_idle_timeout_s", self.ws_idle_timeout_s)?,
        })
    }
}

impl Default for ServerSection {
    fn default() -> Self {
        let limits = crate::api::limits::ConnectionLimits::default();
        Self {
            addr: "127.0.0.1:8080".to_owned(),
            token: None,
            body_limit_bytes: limits.body_limit_bytes,
            max_ws_clients: limits.max_ws_clients,
            max_ws_messages_per_s: limits.max_ws_messages_per_s,
            max_failed_auth: limits.max_failed_auth,
            rest_auth_backoff_after: limits.rest_auth_backoff_after,
            header_read_timeout_s: limits.header_read_timeout.as_secs_f64(),
            request_timeout_s: limits.request_timeout.as_secs_f64(),
            ws_idle_timeout_s: limits.ws_idle_timeout.as_secs_f64(),
            allowed_hosts: Vec::new(),
            allowed_origins: Vec::new(),
            foxglove_origins: vec!["https://app.foxglove.dev".to_owned()],
            dashboard_dir: None,
            tls_cert: None,
            tls_key: None,
            track_runs: true,
            state_dir: None,
        }
    }
}

/// `[loop]`.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopSection {
    /// Pace against the wall clock.
    pub paced: bool,
    /// Flight seconds per wall second when paced.
    pub speed: f64,
    /// Spin window before each deadline, µs.
    pub spin_window_us: f64,
    /// Ask for SCHED_FIFO.
    pub realtime_priority: bool,
    /// Pin the loop thread.
    pub pin_core: bool,
    /// The core to pin to (default: the last).
    pub core: Option<usize>,
    /// Telemetry ring capacity, samples.
    pub telemetry_ring: usize,
    /// Command queue capacity.
    pub command_queue: usize,
    /// Seconds of `beeline doctor`'s probe at start-up, before the loop starts (0: none).
    pub preflight_s: f64,
}

impl LoopSection {
    /// The start-up probe's seconds, checked.
    fn preflight_s(&self) -> Result<f64, ConfigError> {
        if self.preflight_s.is_finite() && (0.0..=60.0).contains(&self.preflight_s) {
            Ok(self.preflight_s)
        } else {
            Err(ConfigError::Invalid {
                key: "loop.preflight_s",
                value: self.preflight_s.to_string(),
                reason: "must be in [0, 60] s".to_owned(),
            })
        }
    }

    /// The pacing these settings ask for.
    ///
    /// # Errors
    /// A speed outside (0, 100] or a spin window outside [0, the wall-clock tick), by key.
    fn pacing(&self) -> Result<Pacing, ConfigError> {
        let invalid = |key, value: f64, reason: String| ConfigError::Invalid {
            key,
            value: value.to_string(),
            reason,
        };
        // Checked: NaN, negative and huge values are refused, not a panic.
        let spin_window =
            Duration::try_from_secs_f64(self.spin_window_us * 1e-6).map_err(|_| {
                invalid(
                    "loop.spin_window_us",
                    self.spin_window_us,
                    "must be a duration of at least 0 µs".to_owned(),
                )
            })?;
        let pacing = Pacing {
            paced: self.paced,
            speed: self.speed,
            period_s: CONTROL_PERIOD_S,
            spin_window,
        };
        pacing.validate().map_err(|e| match e {
            PacingError::Speed(speed) => {
                invalid("loop.speed", speed, "must be in (0, 100]".to_owned())
            }
            PacingError::SpinWindow { spin_us, period_us } => invalid(
                "loop.spin_window_us",
                spin_us,
                format!("must be shorter than the wall-clock tick of {period_us} µs"),
            ),
        })?;
        Ok(pacing)
    }
}

impl Default for LoopSection {
    fn default() -> Self {
        Self {
            paced: true,
            speed: 1.0,
            spin_window_us: 150.0,
            realtime_priority: true,
            pin_core: true,
            core: None,
            telemetry_ring: 8192,
            command_queue: 64,
            preflight_s: 1.0,
        }
    }
}

impl VehicleSection {
    /// The trim `trim` asks for, flown on this section's simulated vehicle (scenario and seed).
    fn calibrated_trim(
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

fn lower(names: &[String]) -> Vec<String> {
    names
        .iter()
        .map(|n| n.trim().to_ascii_lowercase())
        .collect()
}

/// The token in the first line of `path`, trimmed.
fn token_from_file(path: &str) -> Result<String, ConfigError> {
    let invalid = |reason: String| ConfigError::Invalid {
        key: "BEELINE_TOKEN_FILE",
        value: path.to_owned(),
        reason,
    };
    let text =
        std::fs::read_to_string(path).map_err(|e| invalid(format!("cannot be read ({e})")))?;
    let token = text.lines().next().unwrap_or_default().trim();
    if token.is_empty() {
        return Err(invalid("holds no token on its first line".to_owned()));
    }
    Ok(token.to_owned())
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

/// The operator token: the one given (at least 8 characters, no spaces), or a fresh one from
/// the OS (`true`: generated).
fn operator_token(given: Option<&String>) -> Result<(String, bool), ConfigError> {
    let invalid = |value: &str, reason: String| ConfigError::Invalid {
        key: "server.token",
        value: value.to_owned(),
        reason,
    };
    match given {
        Some(t) if t.len() < 8 || t.chars().any(char::is_whitespace) => Err(invalid(
            "(hidden)",
            "must be at least 8 characters without spaces".to_owned(),
        )),
        Some(t) => Ok((t.clone(), false)),
        None => generate_token().map(|t| (t, true)).map_err(|e| {
            invalid(
                "(none)",
                format!("cannot draw one from the OS ({e}); set BEELINE_TOKEN"),
            )
        }),
    }
}

/// A 128-bit token from the operating system's random source, as 32 hex digits.
fn generate_token() -> Result<String, getrandom::Error> {
    let mut bytes = [0_u8; 16];
    getrandom::fill(&mut bytes)?;
    Ok(format!("{:032x}", u128::from_be_bytes(bytes)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_configuration_parses_and_resolves() {
        let r = ServerConfig::builtin()
            .resolve(&Overrides::default())
            .unwrap();
        assert_eq!(r.addr.to_string(), "127.0.0.1:8080");
        assert!(r.token_generated && r.token.len() == 32);
        assert!(r.pacing.paced);
        assert_eq!(r.mode, Mode::PAPER);
        assert!(
            (r.params
                .value(controller::params::key::failsafe::mocap_stale_s)
                - 0.05)
                .abs()
                < 1e-15
        );
    }

    #[test]
    fn a_generated_token_is_128_random_bits_in_hex_and_never_repeats() {
        let tokens: Vec<String> = (0..64)
            .map(|_| generate_token().expect("the OS has randomness"))
            .collect();
        for t in &tokens {
            assert!(
                t.len() == 32 && t.chars().all(|c| c.is_ascii_hexdigit()),
                "{t}"
            );
        }
        let distinct: std::collections::BTreeSet<&String> = tokens.iter().collect();
        assert_eq!(distinct.len(), tokens.len());
    }

    #[test]
    fn unknown_keys_are_rejected_by_name() {
        let e = ServerConfig::parse("x.toml", "[loop]\nspeeed = 2.0\n").unwrap_err();
        assert!(e.to_string().contains("speeed"), "{e}");
        let e = ServerConfig::parse("x.toml", "[serverr]\n").unwrap_err();
        assert!(e.to_string().contains("serverr"), "{e}");
    }

    #[test]
    fn overrides_beat_the_file_and_bad_values_name_their_key() {
        let c = ServerConfig::parse(
            "x.toml",
            "[server]\naddr = \"127.0.0.1:1\"\ntoken = \"from-file-token\"\n",
        )
        .unwrap();
        let r = c
            .resolve(&Overrides {
                addr: Some("0.0.0.0:9000".to_owned()),
                token: None,
            })
            .unwrap();
        assert_eq!(r.addr.to_string(), "0.0.0.0:9000");
        assert_eq!(
            (r.token.as_str(), r.token_generated),
            ("from-file-token", false)
        );
        let e = c
            .resolve(&Overrides {
                addr: Some("nowhere".to_owned()),
                token: None,
            })
            .unwrap_err();
        assert!(e.to_string().starts_with("server.addr = nowhere"), "{e}");
        let e = ServerConfig::parse("x.toml", "[loop]\nspeed = 0.0\n")
            .unwrap()
            .resolve(&Overrides::default())
            .unwrap_err();
        assert!(e.to_string().contains("loop.speed"), "{e}");
    }

    #[test]
    fn a_token_file_gives_its_first_line_and_a_bad_one_is_refused_by_name() {
        let dir = std::env::temp_dir().join(format!("beeline-token-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("token");
        std::fs::write(&good, "  s3cret-operator-token \nignored\n").unwrap();
        assert_eq!(
            token_from_file(good.to_str().unwrap()).unwrap(),
            "s3cret-operator-token"
        );
        let empty = dir.join("empty");
        std::fs::write(&empty, "\n").unwrap();
        let e = token_from_file(empty.to_str().unwrap())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("BEELINE_TOKEN_FILE") && e.contains("no token"),
            "{e}"
        );
        let e = token_from_file(dir.join("absent").to_str().unwrap())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("BEELINE_TOKEN_FILE") && e.contains("cannot be read"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_connection_limit_out_of_its_range_is_refused_by_name() {
        for (key, value) in [
            ("max_ws_clients", "0"),
            ("max_ws_messages_per_s", "0"),
            ("max_failed_auth", "100000"),
        ] {
            let text = format!("[server]\n{key} = {value}\n");
            let e = ServerConfig::parse("x.toml", &text)
                .unwrap()
                .resolve(&Overrides::default())
                .unwrap_err();
            assert!(e.to_string().starts_with(&format!("server.{key}")), "{e}");
        }
        let e = ServerConfig::parse("x.toml", "[server]\nmax_ws_clients = -1\n").unwrap_err();
        assert!(e.to_string().contains("max_ws_clients"), "{e}");
    }

    #[test]
    fn a_spin_window_not_shorter_than_the_tick_is_refused_by_name_without_a_panic() {
        for spin in ["1e30", "500", "-1", "nan", "inf"] {
            let text = format!("[loop]\nspin_window_us = {spin}\n");
            let e = ServerConfig::parse("x.toml", &text)
                .unwrap()
                .resolve(&Overrides::default())
                .unwrap_err();
            assert!(e.to_string().starts_with("loop.spin_window_us"), "{e}");
        }
        // At 4× real time the wall tick is 125 µs: 150 µs no longer fits.
        let e = ServerConfig::parse("x.toml", "[loop]\nspeed = 4.0\nspin_window_us = 150\n")
            .unwrap()
            .resolve(&Overrides::default())
            .unwrap_err();
        assert!(e.to_string().contains("125"), "{e}");
        assert!(
            ServerConfig::parse("x.toml", "[loop]\nspin_window_us = 499\n")
                .unwrap()
                .resolve(&Overrides::default())
                .is_ok()
        );
    }

    #[test]
    fn the_shipped_arena_configuration_resolves_and_a_bad_key_is_named() {
        let text = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../assets/arena.toml"),
        )
        .unwrap();
        let r = resolved(&text);
        let arena = r.arena.expect("an arena vehicle");
        assert_eq!(arena.mocap.to_string(), "Bee@127.0.0.1:3883");
        assert_eq!(arena.drive.port(), 9000);
        assert!(
            r.trim.is_none(),
            "a real vehicle is not trimmed in simulation"
        );
        assert!(resolved("").arena.is_none(), "the simulation by default");
        for (bad, key) in [
            ("mocap = \"127.0.0.1:3883\"", "arena.mocap"),
            ("drive = \"127.0.0.1:9000\"", "arena.drive"),
            ("axes = [\"x\", \"z\", \"y\"]", "arena.axes"),
            ("axes = [\"x\", \"w\", \"z\"]", "arena.axes"),
            ("gate_max_speed_m_s = -1.0", "arena.gate"),
        ] {
            let e = ServerConfig::parse(
                "x.toml",
                &format!("[vehicle]\nkind = \"arena\"\n[arena]\n{bad}\n"),
            )
            .unwrap()
            .resolve(&Overrides::default())
            .unwrap_err();
            assert!(e.to_string().starts_with(key), "{bad}: {e}");
        }
        assert!(ServerConfig::parse("x.toml", "[arena]\nmocapp = \"x\"\n").is_err());
    }

    #[test]
    fn the_configuration_in_force_has_every_section_with_its_defaults_and_never_the_token() {
        let r = ServerConfig::parse(
            "x.toml",
            "[server]\ntoken = \"secret-token-123\"\n[vehicle]\nseed = 9\n[params]\n\"position.kp_xy\" = 0.02\n",
        )
        .unwrap()
        .resolve(&Overrides {
            addr: Some("127.0.0.1:9001".to_owned()),
            token: None,
        })
        .unwrap();
        let c = &r.configuration;
        for section in ["server", "loop", "vehicle", "arena", "recording", "params"] {
            assert!(c.get(section).is_some(), "{section} missing: {c}");
        }
        assert_eq!(c["server"]["addr"], "127.0.0.1:9001", "the override");
        assert_eq!(c["vehicle"]["seed"], 9);
        assert_eq!(c["loop"]["telemetry_ring"], 8192, "a default");
        assert_eq!(c["recording"]["queue"], 4096, "a default");
        assert_eq!(c["params"]["position.kp_xy"], 0.02);
        assert!(c["server"]["token"].is_null(), "{c}");
        assert!(!c.to_string().contains("secret-token-123"));
    }

    fn resolved(text: &str) -> Resolved {
        ServerConfig::parse("x.toml", text)
            .unwrap()
            .resolve(&Overrides::default())
            .unwrap()
    }

    #[test]
    // The mixer's gains are copied from the trim, not recomputed: equality is exact.
    #[allow(clippy::float_cmp)]
    fn the_simulated_vehicle_is_trimmed_unless_told_not_to_and_patches_keep_the_trim() {
        let nominal = controller::vehicle::VehicleParams::bee_plus_plus().lift_gain_n_per_v2;
        let r = resolved("[vehicle]\nscenario = \"paper\"\nseed = 1003\n");
        let trim = r.trim.expect("trimmed by default");
        assert_eq!(
            r.flight_config.mixer.lift_gain_n_per_v2,
            trim.lift_gain_n_per_v2
        );
        // Seed 1003's back-left wing is weak: its calibrated gain is well below nominal.
        assert!(trim.lift_gain_n_per_v2[1] < 0.9 * nominal[1], "{trim:?}");
        // A parameter set certified later (a PATCH) flies with the same trim.
        let info = crate::hub::StationInfo {
            vehicle: "sim".to_owned(),
            scenario: "paper".to_owned(),
            nominal_vehicle: controller::vehicle::VehicleParams::bee_plus_plus(),
            trim: r.trim,
            links: None,
            recorder: None,
            replay: None,
        };
        let (patched, _) = r
            .params
            .with_changes(
                &[("position.kp_xy".to_owned(), ParamValue::Number(0.02))],
                false,
            )
            .unwrap();
        let config = info.flight_config(&patched, CONTROL_PERIOD_S).unwrap();
        assert_eq!(config.mixer.lift_gain_n_per_v2, trim.lift_gain_n_per_v2);

        let r = resolved("[vehicle]\nscenario = \"paper\"\nseed = 1003\ntrim = \"none\"\n");
        assert!(r.trim.is_none());
        assert_eq!(r.flight_config.mixer.lift_gain_n_per_v2, nominal);
        let e = ServerConfig::parse("x.toml", "[vehicle]\ntrim = \"sometimes\"\n").unwrap_err();
        assert!(e.to_string().contains("sometimes"), "{e}");
    }

    #[test]
    fn bad_parameter_overrides_are_reported_with_their_keys() {
        let c = ServerConfig::parse(
            "x.toml",
            "[params]\n\"failsafe.mocap_stale_s\" = -1.0\n\"no.such\" = 1.0\n",
        )
        .unwrap();
        let e = c.resolve(&Overrides::default()).unwrap_err().to_string();
        assert!(
            e.contains("failsafe.mocap_stale_s") && e.contains("no.such"),
            "{e}"
        );
    }
}
