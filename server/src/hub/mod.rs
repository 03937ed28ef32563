//! The hub between the flight loop and the clients (DESIGN §1): it validates and certifies
//! what clients ask for, hands it to the loop through the lock-free queue, mirrors and audits
//! what the loop applied (`requests`), and fans telemetry and events out to every client.
//!
//! REST and WebSocket call the same operations here, so they share validation and semantics.
//! Writes are serialised (one at a time, each settled by the loop's reply or withdrawn at its
//! deadline); reads never wait for the loop; kill never waits for anything.

mod pump;
mod requests;

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use controller::flight::{CommandError, FlightConfig, FlightState, Mode, StateCommand};
use controller::params::{ParamError, ParamSet, ParamValue};
use controller::trajectory::Trajectory;
use controller::vehicle::VehicleParams;
use protocol::api::{
    ErrorBody, ErrorCode, FlightCommandReply, Geofence, LOOP_STALL_S, LoopHealth, LoopTiming,
    MocapBlock, ParamSchemaEntry, ParamsApplied, Status,
};
use protocol::{Event, EventKind, TelemetrySample};
use sim::trim::{HoverTrim, trimmed};
use tokio::sync::broadcast;

use crate::flight_loop::{LoopChannels, LoopLife};
use requests::{ConfigSwap, Pending};

pub use pump::run_pump;
pub use requests::COMMAND_TTL;
/// Telemetry batches (about one per millisecond) a client may fall behind before it skips.
const TELEMETRY_BACKLOG: usize = 512;
/// Events a client may fall behind (events are rare; this is seconds of a busy session).
const EVENT_BACKLOG: usize = 4096;

/// A batch of consecutive telemetry samples, shared by every client.
pub type TelemetryBatch = Arc<[TelemetrySample]>;

/// What the hub knows about the flight beyond the latest sample.
#[derive(Debug, Clone)]
struct Settings {
    params: ParamSet,
    config: FlightConfig,
    trajectory: Trajectory,
    mode: Mode,
    mocap_blocked: bool,
}

/// The newest figures from the loop.
#[derive(Debug, Clone, Default)]
struct Latest {
    sample: Option<TelemetrySample>,
    timing: LoopTiming,
    takeoff_time_s: Option<f64>,
}

/// Fixed facts about the station.
#[derive(Debug, Clone)]
pub struct StationInfo {
    /// `sim`.
    pub vehicle: String,
    /// Scenario name or file.
    pub scenario: String,
    /// The nominal vehicle (for certifying new parameter sets).
    pub nominal_vehicle: VehicleParams,
    /// The hover trim the vehicle flies with, applied to every new parameter set.
    pub trim: Option<HoverTrim>,
}

impl StationInfo {
    /// The configuration a parameter set flies on this station: certified for the nominal
    /// vehicle, with the station's trim applied.
    ///
    /// # Errors
    /// Every parameter problem, as [`FlightConfig::from_params`].
    pub fn flight_config(
        &self,
        params: &ParamSet,
        dt_s: f64,
    ) -> Result<FlightConfig, Vec<ParamError>> {
        FlightConfig::from_params(params, &self.nominal_vehicle, dt_s)
            .map(|c| trimmed(c, self.trim.as_ref()))
    }
}

/// The hub (shared by every request handler as `Arc<Hub>`).
#[derive(Debug)]
pub struct Hub {
    channels: Arc<LoopChannels>,
    token: String,
    info: StationInfo,
    settings: Mutex<Settings>,
    latest: Mutex<Latest>,
    /// Held from a write's validation until the loop's reply settles it.
    write_lock: Arc<tokio::sync::Mutex<()>>,
    /// The command with the loop, if any.
    pending: Mutex<Option<Pending>>,
    /// Who asked for the newest kill.
    kill_who: Mutex<String>,
    /// The next command id (from 1).
    next_id: AtomicU64,
    event_seq: Mutex<u64>,
    events: broadcast::Sender<Arc<Event>>,
    telemetry: broadcast::Sender<TelemetryBatch>,
    clients: AtomicUsize,
    next_client: AtomicU64,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

fn invalid(message: &str, details: Vec<ParamError>) -> ErrorBody {
    ErrorBody {
        details,
        ..ErrorBody::new(ErrorCode::Invalid, message)
    }
}

fn unix_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

fn unix_ms() -> u64 {
    unix_ns() / 1_000_000
}

/// Initial values for [`Hub::new`].
#[derive(Debug, Clone)]
pub struct HubInit {
    /// Operator token.
    pub token: String,
    /// Station facts.
    pub info: StationInfo,
    /// Parameters in force.
    pub params: ParamSet,
    /// The configuration built from them (what the loop flies).
    pub config: FlightConfig,
    /// Mission trajectory.
    pub trajectory: Trajectory,
    /// Mode.
    pub mode: Mode,
}

impl Hub {
    /// A hub for the loop behind `channels`, starting from `init` (what the loop was built with).
    #[must_use]
    pub fn new(channels: Arc<LoopChannels>, init: HubInit) -> Self {
        Self {
            channels,
            token: init.token,
            info: init.info,
            settings: Mutex::new(Settings {
                params: init.params,
                config: init.config,
                trajectory: init.trajectory,
                mode: init.mode,
                mocap_blocked: false,
            }),
            latest: Mutex::new(Latest::default()),
            write_lock: Arc::new(tokio::sync::Mutex::new(())),
            pending: Mutex::new(None),
            kill_who: Mutex::new(String::new()),
            next_id: AtomicU64::new(1),
            event_seq: Mutex::new(0),
            events: broadcast::channel(EVENT_BACKLOG).0,
            telemetry: broadcast::channel(TELEMETRY_BACKLOG).0,
            clients: AtomicUsize::new(0),
            next_client: AtomicU64::new(1),
        }
    }

    /// True when `token` is the operator token (compared in constant time).
    #[must_use]
    pub fn is_operator_token(&self, token: &str) -> bool {
        let (a, b) = (self.token.as_bytes(), token.as_bytes());
        a.len() == b.len() && a.iter().zip(b).fold(0_u8, |acc, (x, y)| acc | (x ^ y)) == 0
    }

    /// New telemetry batches.
    #[must_use]
    pub fn subscribe_telemetry(&self) -> broadcast::Receiver<TelemetryBatch> {
        self.telemetry.subscribe()
    }

    /// New events.
    #[must_use]
    pub fn subscribe_events(&self) -> broadcast::Receiver<Arc<Event>> {
        self.events.subscribe()
    }

    /// Registers a WebSocket client; the guard unregisters it. Returns its number too.
    #[must_use]
    pub fn client_connected(self: &Arc<Self>) -> (u64, ClientGuard) {
        self.clients.fetch_add(1, Ordering::Relaxed);
        let n = self.next_client.fetch_add(1, Ordering::Relaxed);
        (n, ClientGuard(Arc::clone(self)))
    }

    /// The status document.
    #[must_use]
    pub fn status(&self) -> Status {
        let latest = lock(&self.latest).clone();
        let settings = lock(&self.settings);
        let s = latest.sample;
        let f64s = |v: [f32; 3]| v.map(f64::from);
        Status {
            state: s.map_or(FlightState::Disarmed, |s| s.state),
            failsafe: s.and_then(|s| s.failsafe),
            mode: settings.mode,
            tick: s.map_or(0, |s| s.tick),
            time_s: s.map_or(0.0, |s| s.time_s),
            flight_time_s: match (s, latest.takeoff_time_s) {
                (Some(s), Some(t0)) => s.time_s - t0,
                _ => 0.0,
            },
            position_m: s.map_or([0.0; 3], |s| f64s(s.position_m)),
            reference_m: s.map_or([0.0; 3], |s| f64s(s.reference_m)),
            attitude_rpy_rad: s.map_or([0.0; 3], |s| f64s(s.attitude_rpy_rad)),
            trajectory: settings.trajectory.kind().to_owned(),
            mocap_blocked: settings.mocap_blocked,
            timing: latest.timing,
            clients: self.clients.load(Ordering::Relaxed),
            vehicle: self.info.vehicle.clone(),
            scenario: self.info.scenario.clone(),
            sample_age_s: s.map(|s| unix_ns().saturating_sub(s.unix_time_ns) as f64 * 1e-9),
            flight_loop: self.loop_health(),
            geofence: Geofence {
                min_m: settings.config.failsafe.geofence_min_m.into(),
                max_m: settings.config.failsafe.geofence_max_m.into(),
            },
        }
    }

    /// Whether the loop ticks, read from the loop's own heartbeat and thread state.
    #[must_use]
    pub fn loop_health(&self) -> LoopHealth {
        match self.channels.life() {
            LoopLife::Stopped => LoopHealth::Stopped,
            LoopLife::Panicked => LoopHealth::Panicked,
            LoopLife::Running => {
                // A loop paced slower than real time ticks less often.
                let stall_s = LOOP_STALL_S.max(4.0 * self.channels.wall_period_s());
                if self.loop_silence_s() > stall_s {
                    LoopHealth::Stalled
                } else {
                    LoopHealth::Running
                }
            }
        }
    }

    /// Time since the loop's newest tick started (since the channels were made, before the
    /// first tick), s.
    fn loop_silence_s(&self) -> f64 {
        let now = self.channels.mono_ns();
        now.saturating_sub(self.channels.heartbeat_ns().unwrap_or(0)) as f64 * 1e-9
    }

    /// Current parameter values by key.
    #[must_use]
    pub fn params(&self) -> BTreeMap<String, ParamValue> {
        lock(&self.settings)
            .params
            .iter()
            .map(|(k, v)| (k.to_owned(), v))
            .collect()
    }

    /// The parameter schema.
    #[must_use]
    pub fn schema(&self) -> Vec<ParamSchemaEntry> {
        ParamSchemaEntry::all()
    }

    /// The mission trajectory.
    #[must_use]
    pub fn trajectory(&self) -> Trajectory {
        lock(&self.settings).trajectory.clone()
    }

    /// The nominal vehicle the flight step flies with.
    #[must_use]
    pub fn vehicle(&self) -> VehicleParams {
        self.info.nominal_vehicle
    }

    /// The mode in use.
    #[must_use]
    pub fn mode(&self) -> Mode {
        lock(&self.settings).mode
    }

    /// Whether the simulated mocap is blocked.
    #[must_use]
    pub fn mocap_blocked(&self) -> bool {
        lock(&self.settings).mocap_blocked
    }

    fn flight_state(&self) -> FlightState {
        lock(&self.latest)
            .sample
            .map_or(FlightState::Disarmed, |s| s.state)
    }

    /// Records and broadcasts an event.
    fn emit(&self, tick: u64, time_s: f64, who: &str, kind: EventKind) {
        let event = {
            let mut seq = lock(&self.event_seq);
            *seq += 1;
            let event = Arc::new(Event {
                seq: *seq,
                tick,
                time_s,
                unix_ms: unix_ms(),
                who: who.to_owned(),
                kind,
            });
            // Sent under the lock so that clients see the numbers in order; a broadcast send
            // never waits. No receiver is not an error: nobody is watching.
            let _ = self.events.send(Arc::clone(&event));
            event
        };
        // Logged after the lock: a slow log never holds anyone up (and it drops when full).
        tracing::info!(target: "beeline::events", seq = event.seq, who, "{:?}", event.kind);
    }

    /// A flight command (`kill` takes its own path and never waits behind other commands).
    ///
    /// # Errors
    /// 409 for an invalid transition, a vehicle that is not ready, or a command a kill
    /// overtook; 503 when the loop did not take it in time (it was not applied) or has ended.
    pub async fn flight_command(
        &self,
        command: StateCommand,
        who: &str,
    ) -> Result<FlightCommandReply, ErrorBody> {
        if command == StateCommand::Kill {
            return self.kill(who).await;
        }
        let writer = self.writer().await?;
        let who = who.to_owned();
        self.submit(writer, command, move |hub, reply| {
            let (from, result) = reply.answer;
            match result {
                Ok(to) => {
                    if to != from {
                        hub.emit(
                            reply.tick,
                            reply.time_s,
                            &who,
                            EventKind::StateChanged { from, to },
                        );
                    }
                    Ok(FlightCommandReply { state: to })
                }
                Err(e) => {
                    let code = match e {
                        CommandError::Transition(_) => ErrorCode::InvalidTransition,
                        CommandError::NotReady(_) => ErrorCode::NotReady,
                    };
                    Err(ErrorBody {
                        state: Some(from),
                        ..ErrorBody::new(code, e.to_string())
                    })
                }
            }
        })
        .await
    }

    /// Applies a batch of parameter changes atomically, certifying the position gains.
    ///
    /// # Errors
    /// 422 with one detail per bad entry (unknown key, wrong type, out of bounds, ground-only in
    /// flight, uncertifiable gains); nothing changes then. 503 as [`Self::flight_command`].
    pub async fn patch_params(
        &self,
        changes: BTreeMap<String, ParamValue>,
        who: &str,
    ) -> Result<ParamsApplied, ErrorBody> {
        let writer = self.writer().await?;
        let list: Vec<(String, ParamValue)> = changes.into_iter().collect();
        let in_flight = self.flight_state().is_in_flight();
        let (current, dt_s) = {
            let s = lock(&self.settings);
            (s.params.clone(), s.config.dt_s)
        };
        let (next, applied) = current
            .with_changes(&list, in_flight)
            .map_err(|d| invalid("parameters refused; nothing was changed", d))?;
        let config = self.info.flight_config(&next, dt_s).map_err(|d| {
            invalid(
                "the new parameter set does not certify; nothing was changed",
                d,
            )
        })?;
        let answer = ParamsApplied {
            applied: list
                .iter()
                .filter_map(|(k, _)| next.get(k).map(|v| (k.clone(), v)))
                .collect(),
            changes: applied.clone(),
        };
        if applied.is_empty() {
            return Ok(answer);
        }
        let ground_only = applied
            .iter()
            .any(|c| controller::params::spec(&c.key).is_some_and(|(_, s)| !s.in_flight));
        let command = ConfigSwap {
            config: config.clone(),
            ground_only,
        };
        let who = who.to_owned();
        // Boxed: the configuration travels inline in the command and the closure (~15 kB).
        Box::pin(self.submit(writer, command, move |hub, reply| {
            match reply.answer {
                Ok(old) => {
                    drop(old);
                    {
                        let mut s = lock(&hub.settings);
                        s.params = next;
                        s.config = config;
                    }
                    hub.emit(
                        reply.tick,
                        reply.time_s,
                        &who,
                        EventKind::ParamsChanged { changes: applied },
                    );
                    Ok(answer)
                }
                Err(_refused) => Err(invalid(
                    "the vehicle took off meanwhile; ground-only parameters were not changed",
                    applied
                        .iter()
                        .map(|c| ParamError::new(&c.key, &c.new, "cannot be changed in flight"))
                        .collect(),
                )),
            }
        }))
        .await
    }

    /// Replaces the mission trajectory after validating it against the geofence and the
    /// vehicle's limits; mid-flight it blends in smoothly.
    ///
    /// # Errors
    /// 422 naming the offending field; 503 as [`Self::flight_command`].
    pub async fn set_trajectory(
        &self,
        trajectory: Trajectory,
        who: &str,
    ) -> Result<Trajectory, ErrorBody> {
        let writer = self.writer().await?;
        let limits = lock(&self.settings).config.trajectory_limits;
        trajectory.validate(&limits).map_err(|e| {
            invalid(
                "trajectory refused; nothing was changed",
                vec![ParamError::new(e.field(), trajectory.kind(), e.to_string())],
            )
        })?;
        let who = who.to_owned();
        self.submit(writer, trajectory.clone(), move |hub, reply| {
            drop(reply.answer);
            let old = std::mem::replace(&mut lock(&hub.settings).trajectory, trajectory.clone());
            hub.emit(
                reply.tick,
                reply.time_s,
                &who,
                EventKind::TrajectoryChanged {
                    old,
                    new: trajectory.clone(),
                },
            );
            Ok(trajectory)
        })
        .await
    }

    /// Switches controller and estimator, bumplessly.
    ///
    /// # Errors
    /// 503 as [`Self::flight_command`].
    pub async fn set_mode(&self, mode: Mode, who: &str) -> Result<Mode, ErrorBody> {
        let writer = self.writer().await?;
        let who = who.to_owned();
        self.submit(writer, mode, move |hub, reply| {
            let old = reply.answer;
            lock(&hub.settings).mode = mode;
            if old != mode {
                hub.emit(
                    reply.tick,
                    reply.time_s,
                    &who,
                    EventKind::ModeChanged { old, new: mode },
                );
            }
            Ok(mode)
        })
        .await
    }

    /// Blocks or restores the simulated mocap (a dropout drill).
    ///
    /// # Errors
    /// 503 as [`Self::flight_command`].
    pub async fn set_mocap_blocked(
        &self,
        block: MocapBlock,
        who: &str,
    ) -> Result<MocapBlock, ErrorBody> {
        let writer = self.writer().await?;
        let who = who.to_owned();
        self.submit(writer, block, move |hub, reply| {
            let blocked = reply.answer;
            let changed =
                std::mem::replace(&mut lock(&hub.settings).mocap_blocked, blocked) != blocked;
            if changed {
                hub.emit(
                    reply.tick,
                    reply.time_s,
                    &who,
                    EventKind::MocapBlocked { blocked },
                );
            }
            Ok(MocapBlock { blocked })
        })
        .await
    }
}

/// Unregisters a WebSocket client when dropped.
#[derive(Debug)]
pub struct ClientGuard(Arc<Hub>);

impl Drop for ClientGuard {
    fn drop(&mut self) {
        self.0.clients.fetch_sub(1, Ordering::Relaxed);
    }
}
