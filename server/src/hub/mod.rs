//! The hub between the flight loop and the clients (DESIGN §1): it validates and certifies
//! what clients ask for (`operations`), hands it to the loop through the lock-free queue as a
//! typed request, mirrors and audits what the loop applied (`requests`), shows the status and
//! the mirror without asking the loop (`view`), and fans telemetry and events out to every
//! client (`pump`).
//!
//! REST and WebSocket call the same operations here, so they share validation and semantics.
//! Writes are serialised (one at a time, each settled by the loop's reply or withdrawn at its
//! deadline); reads never wait for the loop; kill never waits for anything.

mod control;
mod operations;
mod pump;
mod requests;
mod view;

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use crate::lock::lock;
use crate::wall_clock::unix_ns;

use controller::flight::{FlightConfig, Mode};
use controller::params::{ParamError, ParamSet};
use controller::trajectory::Trajectory;
use controller::vehicle::VehicleParams;
use protocol::api::{ErrorBody, ErrorCode, LoopTiming};
use protocol::{Event, EventKind, TelemetrySample};
use sim::trim::{HoverTrim, trimmed};
use tokio::sync::broadcast;

use crate::flight_loop::LoopChannels;
use requests::Pending;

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
    flight: crate::flight_tally::FlightTally,
}

/// Fixed facts about the station.
#[derive(Debug, Clone)]
pub struct StationInfo {
    /// `sim` or `arena`.
    pub vehicle: String,
    /// Scenario name or file.
    pub scenario: String,
    /// The nominal vehicle (for certifying new parameter sets).
    pub nominal_vehicle: VehicleParams,
    /// The hover trim the vehicle flies with, applied to every new parameter set.
    pub trim: Option<HoverTrim>,
    /// A real vehicle's links (`None`: the simulation).
    pub links: Option<crate::arena::links::ArenaLinks>,
    /// The flight recorder's queue (`None`: recording is off).
    pub recorder: Option<Arc<crate::recording::RecorderLink>>,
    /// The recording this station replays (`beeline replay FILE`): it then flies nothing,
    /// refuses every flight command and change, and every WebSocket connection replays it.
    pub replay: Option<std::path::PathBuf>,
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
    /// WebSocket clients that hold the operator token.
    operators: AtomicUsize,
    /// Who has control.
    control: Mutex<Option<control::Lease>>,
    next_client: AtomicU64,
    /// Replay connections open.
    replays: AtomicUsize,
    /// The flight so far for clients that join late: every [`HISTORY_EVERY_TICKS`]th tick of
    /// the last [`HISTORY_LEN`] of them.
    history: Mutex<std::collections::VecDeque<protocol::TelemetrySample>>,
    /// The newest events, for the hello of a client that joins late.
    recent_events: Mutex<std::collections::VecDeque<Arc<Event>>>,
    /// This station's run, for clients that reconnect (Foxglove's `sessionId`): the wall clock
    /// when the hub was made, ns.
    session_id: String,
}

/// Replay connections a station serves at once (each holds a decoded chunk of its file, a few
/// MB).
pub const MAX_REPLAYS: usize = 8;

/// A late joiner's history holds every this many ticks (100 Hz at the loop's 2 kHz: the
/// dashboard's plot resolution).
pub const HISTORY_EVERY_TICKS: u64 = 20;
/// A late joiner's history holds this many samples (60 s at 100 Hz).
pub const HISTORY_LEN: usize = 6000;

fn invalid(message: &str, details: Vec<ParamError>) -> ErrorBody {
    ErrorBody {
        details,
        ..ErrorBody::new(ErrorCode::Invalid, message)
    }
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
            operators: AtomicUsize::new(0),
            control: Mutex::new(None),
            next_client: AtomicU64::new(1),
            replays: AtomicUsize::new(0),
            history: Mutex::new(std::collections::VecDeque::with_capacity(HISTORY_LEN)),
            recent_events: Mutex::new(std::collections::VecDeque::new()),
            session_id: crate::wall_clock::unix_ns().to_string(),
        }
    }

    /// This station's run: the same for every connection to it, new when the station restarts.
    #[must_use]
    pub fn session_id(&self) -> &str {
        &self.session_id
    }

    /// Keeps the history's samples of a new telemetry batch (the pump calls it).
    pub(crate) fn remember(&self, batch: &[protocol::TelemetrySample]) {
        let mut h = lock(&self.history);
        for s in batch
            .iter()
            .filter(|s| s.tick.is_multiple_of(HISTORY_EVERY_TICKS))
        {
            if h.len() == HISTORY_LEN {
                h.pop_front();
            }
            h.push_back(*s);
        }
    }

    /// The flight so far, oldest first: every [`HISTORY_EVERY_TICKS`]th tick of the last
    /// [`HISTORY_LEN`], for a client that joins late.
    #[must_use]
    pub fn history(&self) -> Vec<protocol::TelemetrySample> {
        lock(&self.history).iter().copied().collect()
    }

    /// The newest events (at most [`protocol::ws::RECENT_EVENTS`]), oldest first.
    #[must_use]
    pub fn recent_events(&self) -> Vec<Event> {
        lock(&self.recent_events)
            .iter()
            .map(|e| (**e).clone())
            .collect()
    }

    /// True when `token` is the operator token (compared in constant time).
    #[must_use]
    pub fn is_operator_token(&self, token: &str) -> bool {
        tokens_equal(self.token.as_bytes(), token.as_bytes())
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

    /// WebSocket clients connected now (live, replay and Foxglove).
    #[must_use]
    pub fn client_count(&self) -> usize {
        self.clients.load(Ordering::Relaxed)
    }

    /// Registers a WebSocket client; the guard unregisters it. Returns its number too.
    #[must_use]
    pub fn client_connected(self: &Arc<Self>) -> (u64, ClientGuard) {
        self.clients.fetch_add(1, Ordering::Relaxed);
        let n = self.next_client.fetch_add(1, Ordering::Relaxed);
        (n, ClientGuard(Arc::clone(self)))
    }

    /// Counts a WebSocket connection that holds the operator token; the guard counts it out.
    #[must_use]
    pub fn operator_connected(self: &Arc<Self>) -> OperatorGuard {
        self.operators.fetch_add(1, Ordering::Relaxed);
        OperatorGuard(Arc::clone(self))
    }

    /// Counts a replay connection in, unless [`MAX_REPLAYS`] are open; the guard counts it
    /// out.
    #[must_use]
    pub fn replay_started(self: &Arc<Self>) -> Option<ReplayGuard> {
        self.replays
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
                (n < MAX_REPLAYS).then_some(n + 1)
            })
            .ok()
            .map(|_| ReplayGuard(Arc::clone(self)))
    }

    /// The recording this station replays, on `beeline replay FILE`.
    #[must_use]
    pub fn replay_source(&self) -> Option<&std::path::Path> {
        self.info.replay.as_deref()
    }

    /// Fault injection for tests: the loop's next tick is held `d` (see
    /// [`LoopChannels::stall_next_tick`]).
    pub fn stall_loop_once(&self, d: std::time::Duration) {
        self.channels.stall_next_tick(d);
    }

    /// An event from the station's own side (the recorder, say), stamped with the newest
    /// tick.
    pub fn emit_now(&self, who: &str, kind: EventKind) {
        let (tick, time_s) = lock(&self.latest)
            .sample
            .map_or((0, 0.0), |s| (s.tick, s.time_s));
        self.emit(tick, time_s, who, kind);
    }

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
            // Sent under the lock so that clients (and the recorder) see the numbers in order;
            // neither send waits. No receiver is not an error: nobody is watching.
            let _ = self.events.send(Arc::clone(&event));
            {
                let mut recent = lock(&self.recent_events);
                if recent.len() == protocol::ws::RECENT_EVENTS {
                    recent.pop_front();
                }
                recent.push_back(Arc::clone(&event));
            }
            if let Some(recorder) = &self.info.recorder {
                recorder.offer_event(&event);
            }
            event
        };
        // Logged after the lock: a slow log never holds anyone up (and it drops when full).
        tracing::info!(target: "beeline::events", seq = event.seq, who, "{:?}", event.kind);
    }
}

/// Counts an operator connection out when dropped.
#[derive(Debug)]
pub struct OperatorGuard(Arc<Hub>);

impl Drop for OperatorGuard {
    fn drop(&mut self) {
        self.0.operators.fetch_sub(1, Ordering::Relaxed);
    }
}

/// Counts a replay connection out when dropped.
#[derive(Debug)]
pub struct ReplayGuard(Arc<Hub>);

impl Drop for ReplayGuard {
    fn drop(&mut self) {
        self.0.replays.fetch_sub(1, Ordering::AcqRel);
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

/// `a == b` in a time that depends on the longer length only, not on where the two differ or on
/// whether their lengths do (an early return on a length mismatch would tell a prober the
/// token's length).
#[must_use]
pub fn tokens_equal(a: &[u8], b: &[u8]) -> bool {
    let n = a.len().max(b.len());
    let mut diff = u8::from(a.len() != b.len());
    for i in 0..n {
        let x = a.get(i).copied().unwrap_or(0);
        let y = b.get(i).copied().unwrap_or(0);
        diff |= x ^ y;
    }
    std::hint::black_box(diff) == 0
}

#[cfg(test)]
mod token_tests {
    use super::tokens_equal;

    #[test]
    fn tokens_are_equal_only_when_every_byte_and_the_length_are() {
        assert!(tokens_equal(b"secret-token", b"secret-token"));
        assert!(!tokens_equal(b"secret-token", b"secret-tokex"));
        assert!(!tokens_equal(b"secret-token", b"secret-token\0"));
        assert!(!tokens_equal(b"secret-token", b"secret"));
        assert!(!tokens_equal(b"", b"x"));
        assert!(tokens_equal(b"", b""));
    }
}
