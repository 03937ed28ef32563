//! `beeline serve`: the ground station — the flight loop thread, the hub and the HTTP server —
//! as one [`Station`] that the CLI runs until Ctrl-C and tests start in-process.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::Context;
use controller::flight::{FlightController, FlightLoop, StateCommand};
use crossbeam_queue::ArrayQueue;
use sim::simulation::Simulation;
use tokio::task::JoinHandle;

use crate::api;
use crate::arena::links::{self, AckHealth, ArenaLinks};
use crate::arena::vehicle::ArenaVehicle;
use crate::arena::vrpn_client::{self, LinkHealth, ReceivedPose, VrpnClientConfig};
use crate::config::{Overrides, Resolved, ServerConfig};
use crate::flight_loop::{self, LoopChannels, LoopCore, LoopHandle, RealtimeOutcome};
use crate::hub::{self, Hub, HubInit, StationInfo};
use crate::recording::{self, RecorderLink};

/// A running ground station.
#[derive(Debug)]
pub struct Station {
    /// The address it listens on.
    pub addr: SocketAddr,
    /// The hub (for in-process tests and tools).
    pub hub: Arc<Hub>,
    flight_loop: Option<LoopHandle>,
    /// The hub's pump (`None` on a replay station, which has no loop).
    pump: Option<JoinHandle<()>>,
    server: JoinHandle<()>,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    /// The VRPN client and the acknowledgement reader, for the arena's vehicle.
    arena_tasks: Option<ArenaTasks>,
    /// The flight recorder's thread.
    recorder: Option<(Arc<RecorderLink>, std::thread::JoinHandle<()>)>,
    /// This run's marker, removed when the station stops cleanly (when it is dropped).
    #[expect(dead_code, reason = "held for its Drop, which removes the marker")]
    run_marker: Option<crate::run_marker::RunMarker>,
}

fn log_realtime(r: &RealtimeOutcome) {
    match &r.priority {
        Some(Ok(p)) => tracing::info!("flight loop runs with real-time priority ({p})"),
        Some(Err(e)) => tracing::warn!("flight loop runs without real-time priority: {e}"),
        None => tracing::info!("flight loop: real-time priority not requested"),
    }
    match &r.pinning {
        Some(Ok(c)) => tracing::info!("flight loop pinned to core {c}"),
        Some(Err(e)) => tracing::warn!("flight loop not pinned: {e}"),
        None => tracing::info!("flight loop: core pinning not requested"),
    }
}

/// The flight loop's state and the hub over it, built from `resolved` and not yet running: the
/// station spawns the loop thread over the core and the pump over the hub; a test may tick the
/// core itself.
///
/// # Errors
/// An invalid scenario.
pub fn assemble(resolved: &Resolved) -> anyhow::Result<Assembled> {
    // The loop flies the simulated Bee++ or the arena's vehicle through the same seam.
    let (flight, mocap) = match &resolved.arena {
        None => {
            let mut flight = Simulation::new(
                resolved.flight_config.clone(),
                resolved.mode,
                resolved.trajectory.clone(),
                &resolved.scenario,
                resolved.seed,
            )
            .with_context(|| format!("scenario {}", resolved.scenario_name))?
            .into_loop();
            flight
                .vehicle_mut()
                .set_keeps_wall_time(resolved.sim_keeps_wall_time);
            (flight.boxed(), None)
        }
        Some(arena) => {
            let poses = Arc::new(ArrayQueue::new(MOCAP_QUEUE));
            let vehicle = ArenaVehicle::new(
                Arc::clone(&poses),
                arena.drive,
                resolved.flight_config.vehicle.voltage_max_v,
            )
            .with_context(|| format!("drive link to {}", arena.drive))?
            .with_capture_from_sender(arena.capture_from_sender);
            let controller = FlightController::new(
                resolved.flight_config.clone(),
                resolved.mode,
                resolved.trajectory.clone(),
            );
            let ack_socket = vehicle
                .ack_socket()
                .with_context(|| format!("drive link to {}", arena.drive))?;
            let health = Arc::new(Mutex::new(LinkHealth::default()));
            let link = MocapLink {
                links: ArenaLinks {
                    mocap_address: arena.mocap.to_string(),
                    mocap: Arc::clone(&health),
                    drive_address: format!("udp://{}", arena.drive),
                    drive: vehicle.counters(),
                    acks: Arc::new(Mutex::new(AckHealth::default())),
                },
                ack_socket,
                config: VrpnClientConfig {
                    address: arena.mocap.clone(),
                    convention: arena.convention,
                    gate: arena.gate,
                    backoff_min: Duration::from_millis(100),
                    backoff_max: Duration::from_secs(2),
                },
                poses,
                health,
            };
            (FlightLoop::new(controller, vehicle).boxed(), Some(link))
        }
    };
    let channels = Arc::new(LoopChannels::new(
        resolved.command_queue,
        resolved.telemetry_ring,
    ));
    let core = LoopCore::new(flight, Arc::clone(&channels));
    let recorder = resolved.recording.clone().map(RecorderLink::new);
    if let Some(t) = &resolved.trim {
        let ratios: Vec<String> = t
            .gain_ratio(&resolved.flight_config.vehicle.lift_gain_n_per_v2)
            .iter()
            .map(|r| format!("{r:.3}"))
            .collect();
        tracing::info!(
            "vehicle trimmed by a hover calibration: lift gain / nominal {} (FL, BL, BR, FR)",
            ratios.join(", ")
        );
    }
    let hub = Arc::new(Hub::new(
        channels,
        HubInit {
            token: resolved.token.clone(),
            info: StationInfo {
                vehicle: vehicle_kind(resolved).to_owned(),
                scenario: resolved.scenario_name.clone(),
                nominal_vehicle: resolved.flight_config.vehicle,
                trim: resolved.trim,
                links: mocap.as_ref().map(|m: &MocapLink| m.links.clone()),
                recorder: recorder.as_ref().map(|(link, _)| Arc::clone(link)),
                replay: resolved.replay.clone(),
            },
            params: resolved.params.clone(),
            config: resolved.flight_config.clone(),
            trajectory: resolved.trajectory.clone(),
            mode: resolved.mode,
        },
    ));
    Ok(Assembled {
        core,
        hub,
        mocap,
        recorder,
    })
}

/// What the station flies: `sim`, `arena`, or `replay` (nothing).
fn vehicle_kind(resolved: &Resolved) -> &'static str {
    if resolved.replay.is_some() {
        "replay"
    } else if resolved.arena.is_some() {
        "arena"
    } else {
        "sim"
    }
}

/// What every recording of this station says about it: software version and commit, vehicle,
/// scenario, seed, and as attachments the configuration in force (every key of every section
/// with its value, the resolved scenario, the parameters and the nominal vehicle) and the
/// parameter schema.
fn station_info(resolved: &Resolved, hub: &Hub) -> recorder::FlightInfo {
    let vehicle = if resolved.arena.is_some() {
        "arena"
    } else {
        "sim"
    };
    let mut info = recording::flight_info(
        "beeline",
        [
            ("vehicle", vehicle.to_owned()),
            ("scenario", resolved.scenario_name.clone()),
            ("seed", resolved.seed.to_string()),
            ("trimmed", resolved.trim.is_some().to_string()),
        ],
    );
    if let Some(arena) = &resolved.arena {
        // A real vehicle is known by its rigid body's name in the tracker.
        info.fields
            .insert("vehicle_id".to_owned(), arena.mocap.tracker.clone());
    }
    let configuration = serde_json::json!({
        "addr": resolved.addr.to_string(),
        "paced": resolved.pacing.paced,
        "speed": resolved.pacing.speed,
        "scenario": resolved.scenario,
        "seed": resolved.seed,
        "trim": resolved.trim,
        "trajectory": resolved.trajectory,
        "mode": resolved.mode,
        "params": hub.params(),
        "vehicle": hub.vehicle(),
        "arena": resolved.arena.as_ref().map(|a| serde_json::json!({
            "mocap": a.mocap.to_string(),
            "drive": a.drive.to_string(),
        })),
        "configuration": &resolved.configuration,
    });
    info.attachments.push((
        "configuration.json".to_owned(),
        "application/json".to_owned(),
        serde_json::to_vec_pretty(&configuration).unwrap_or_default(),
    ));
    info.attachments.push((
        "parameter_schema.json".to_owned(),
        "application/json".to_owned(),
        serde_json::to_vec_pretty(&hub.schema()).unwrap_or_default(),
    ));
    info
}

/// Poses queued for the loop: a few ticks' worth at 500 Hz (the loop takes the newest).
const MOCAP_QUEUE: usize = 64;

/// What [`assemble`] builds.
pub struct Assembled {
    /// The loop's state, not yet running.
    pub core: LoopCore,
    /// The hub over it.
    pub hub: Arc<Hub>,
    /// The motion-capture client to run beside the loop, for the arena's vehicle.
    pub mocap: Option<MocapLink>,
    /// The flight recorder's queue and its receiving end, when recording is on.
    pub recorder: Option<(
        Arc<RecorderLink>,
        std::sync::mpsc::Receiver<recording::Input>,
    )>,
}

/// The VRPN client's settings and what it shares with the loop and the station.
pub struct MocapLink {
    /// The client's settings.
    pub config: VrpnClientConfig,
    /// Its poses, for the arena vehicle.
    pub poses: Arc<ArrayQueue<ReceivedPose>>,
    /// Its health.
    pub health: Arc<Mutex<LinkHealth>>,
    /// The links' health, as the hub shows it.
    pub links: ArenaLinks,
    /// The vehicle's drive socket, for the drive side's acknowledgements.
    pub ack_socket: std::net::UdpSocket,
}

/// What a station flying a real vehicle runs beside the loop: the VRPN client and the reader of
/// the drive side's acknowledgements, with the sender that stops both.
type ArenaTasks = (tokio::sync::watch::Sender<bool>, [JoinHandle<()>; 2]);

/// Starts the VRPN client and the acknowledgement reader of `link`.
fn spawn_arena_tasks(link: MocapLink, hub: &Arc<Hub>) -> anyhow::Result<ArenaTasks> {
    let (stop, stopped) = tokio::sync::watch::channel(false);
    tracing::info!(
        "motion capture from {} (VRPN); drive packets to {}",
        link.config.address,
        link.links.drive_address
    );
    let acks = tokio::net::UdpSocket::from_std(link.ack_socket)
        .context("cannot read the drive link's acknowledgements")?;
    let client = tokio::spawn(vrpn_client::run(
        link.config,
        link.poses,
        link.health,
        hub.recorder().cloned(),
        stopped.clone(),
    ));
    let acks = tokio::spawn(links::read_acks(
        acks,
        link.links.acks,
        link.links.drive,
        stopped,
    ));
    Ok((stop, [client, acks]))
}

/// A file that cannot be replayed fails here, by name, before anything listens.
async fn check_replayable(path: &std::path::Path) -> anyhow::Result<()> {
    let (file, shown) = (path.to_path_buf(), path.display().to_string());
    let opened =
        tokio::task::spawn_blocking(move || crate::replay::Player::open(&file, &shown)).await?;
    opened.with_context(|| format!("{} cannot be replayed", path.display()))?;
    Ok(())
}

/// Notes this run in `[server] state_dir` and says in an event when the last one on this port
/// ended uncleanly (the station starts disarmed either way).
fn mark_run(
    resolved: &Resolved,
    addr: SocketAddr,
    hub: &Hub,
) -> Option<crate::run_marker::RunMarker> {
    use crate::run_marker::{PreviousRun, RunMarker};
    let dir = resolved.state_dir.as_ref()?;
    let (marker, previous) = match RunMarker::start(dir, addr.port()) {
        Ok(m) => m,
        Err(e) => {
            tracing::warn!(
                "cannot note this run in {} ({e}); an unclean end will not be reported",
                dir.display()
            );
            return None;
        }
    };
    let started = |r: &crate::run_marker::RunRecord| {
        crate::recording::files::stamp(r.started_unix_ms.saturating_mul(1_000_000))
    };
    let message = match previous {
        PreviousRun::Clean => return Some(marker),
        PreviousRun::Unclean(r) => format!(
            "the last run of this station (pid {}, started {}) ended uncleanly: it was killed, \
             crashed or lost power; this one starts disarmed",
            r.pid,
            started(&r)
        ),
        PreviousRun::Running(r) => format!(
            "another station (pid {}, started {}) notes its runs in {} for port {}: the end of \
             either may be misreported",
            r.pid,
            started(&r),
            dir.display(),
            addr.port()
        ),
    };
    tracing::warn!("{message}");
    hub.emit_now("station", protocol::EventKind::Warning { message });
    Some(marker)
}

/// `beeline doctor`'s probe for `[loop] preflight_s` before the loop starts, with the loop's
/// placement: for a machine that cannot hold 2 kHz, the warning (logged; the caller makes it
/// an event).
async fn preflight(resolved: &Resolved) -> Option<String> {
    if resolved.preflight_s <= 0.0 || !resolved.pacing.paced {
        return None;
    }
    let (seconds, placement, spin) = (
        resolved.preflight_s,
        resolved.placement,
        resolved.pacing.spin_window,
    );
    let probe = tokio::task::spawn_blocking(move || crate::doctor::probe(seconds, placement, spin))
        .await
        .ok()?;
    let facts = crate::doctor::SystemFacts::read();
    let verdict = crate::doctor::verdict(&probe, &facts);
    if verdict.fit {
        tracing::info!(
            "preflight: fit to fly at 2 kHz (wake-ups p99.9 {:.0} µs, max {:.0} µs over {seconds} s)",
            probe.p999_us,
            probe.max_us
        );
        return None;
    }
    let message = format!(
        "this machine did not hold 2 kHz in a {seconds}-s preflight (wake-ups p99.9 {:.0} µs, \
         max {:.0} µs late; {} of {} ticks missed): expect overruns; `beeline doctor` says why",
        probe.p999_us, probe.max_us, probe.missed, probe.wakeups
    );
    tracing::warn!("{message}");
    Some(message)
}

/// `https` with TLS, else `http`.
fn scheme(resolved: &Resolved) -> &'static str {
    if resolved.tls.is_some() {
        "https"
    } else {
        "http"
    }
}

fn log_started(resolved: &Resolved, addr: SocketAddr) {
    let scheme = scheme(resolved);
    if let Some(file) = &resolved.replay {
        tracing::info!(
            "Beeline replay of {} on {scheme}://{addr}/ (no flight loop)",
            file.display()
        );
    } else {
        tracing::info!(
            "Beeline ground station on {scheme}://{addr}/ (paced: {}, speed {}×, scenario {})",
            resolved.pacing.paced,
            resolved.pacing.speed,
            resolved.scenario_name
        );
    }
}

impl Station {
    /// Starts the loop, the hub and the server on `resolved.addr` (port 0 picks a free port).
    ///
    /// # Errors
    /// An invalid scenario, a thread that cannot start, an address that cannot be bound.
    pub async fn start(resolved: &Resolved) -> anyhow::Result<Self> {
        if let Some(path) = &resolved.replay {
            check_replayable(path).await?;
        }
        // Bind first: a taken port must fail before any thread or task starts.
        let listener = tokio::net::TcpListener::bind(resolved.addr)
            .await
            .with_context(|| format!("cannot listen on {}", resolved.addr))?;
        // Before the loop's state exists (it is large, and no await should hold it).
        let unfit = if resolved.replay.is_none() {
            preflight(resolved).await
        } else {
            None
        };
        let Assembled {
            core,
            hub,
            mocap,
            recorder,
        } = assemble(resolved)?;
        let recorder = match recorder {
            None => None,
            Some((link, rx)) => {
                tracing::info!(
                    "recording every flight into {}",
                    link.settings.dir.display()
                );
                let thread = recording::spawn(
                    Arc::clone(&link),
                    rx,
                    Arc::clone(&hub),
                    station_info(resolved, &hub),
                )
                .context("cannot start the recorder thread")?;
                Some((link, thread))
            }
        };
        if let Some(message) = unfit {
            hub.emit_now("preflight", protocol::EventKind::Warning { message });
        }
        let arena_tasks = match mocap {
            None => None,
            Some(link) => Some(spawn_arena_tasks(link, &hub)?),
        };
        let (flight_loop, pump) = if resolved.replay.is_some() {
            // A replay station flies nothing: no loop, no pump.
            (None, None)
        } else {
            let handle = flight_loop::spawn(core, resolved.pacing, resolved.placement)
                .context("cannot start the flight-loop thread")?;
            log_realtime(&handle.realtime);
            (
                Some(handle),
                Some(tokio::spawn(hub::run_pump(Arc::clone(&hub)))),
            )
        };
        let addr = listener.local_addr()?;
        let run_marker = if resolved.replay.is_none() {
            mark_run(resolved, addr, &hub)
        } else {
            None
        };
        let router = api::app(
            Arc::clone(&hub),
            resolved.dashboard.clone(),
            resolved.limits,
            resolved.origins.clone(),
        );
        let (tx, rx) = tokio::sync::oneshot::channel::<()>();
        let timeouts = api::http_server::HttpTimeouts {
            header_read: resolved.limits.header_read_timeout,
            request: resolved.limits.request_timeout,
        };
        let tls = resolved.tls.clone().map(tokio_rustls::TlsAcceptor::from);
        let server = tokio::spawn(api::http_server::serve(
            listener,
            router,
            (timeouts, tls),
            rx,
        ));
        log_started(resolved, addr);
        Ok(Self {
            addr,
            hub,
            flight_loop,
            pump,
            server,
            shutdown: Some(tx),
            arena_tasks,
            recorder,
            run_marker,
        })
    }

    /// Stops the server (open connections get a second to close), the pump and the loop.
    pub async fn stop(mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        let server = &mut self.server;
        if tokio::time::timeout(Duration::from_secs(1), &mut *server)
            .await
            .is_err()
        {
            server.abort();
        }
        if let Some(pump) = &self.pump {
            pump.abort();
        }
        if let Some((stop, tasks)) = self.arena_tasks.take() {
            let _ = stop.send(true);
            for task in tasks {
                let _ = task.await;
            }
        }
        if let Some(h) = self.flight_loop.take() {
            // Joining a thread blocks: do it off the runtime's workers.
            let _ = tokio::task::spawn_blocking(move || h.stop()).await;
        }
        // After the loop: the recorder writes what the loop's last ticks were, then finishes.
        if let Some((link, thread)) = self.recorder.take() {
            link.stop();
            let _ = tokio::task::spawn_blocking(move || thread.join()).await;
        }
    }
}

/// `beeline serve` flags.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ServeArgs {
    /// Bind address HOST:PORT (overrides the configuration and BEELINE_ADDR).
    #[arg(long)]
    pub addr: Option<String>,
    /// Operator token (overrides the configuration and BEELINE_TOKEN).
    #[arg(long)]
    pub token: Option<String>,
    /// Configuration file (default: the built-in assets/beeline.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// `beeline replay` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// The recording to replay (a complete `.mcap`; a cut one needs `beeline recordings
    /// recover` first).
    pub file: PathBuf,
    /// The station's flags (its address, token and configuration; it flies nothing).
    #[command(flatten)]
    pub station: ServeArgs,
}

/// Runs the station until Ctrl-C.
///
/// # Errors
/// Bad configuration, or a station that cannot start.
pub fn run_serve(args: &ServeArgs) -> anyhow::Result<()> {
    run_station(args, None)
}

/// Runs a replay station for `args.file` until Ctrl-C: the dashboard and the WebSocket API
/// play the recording; nothing flies.
///
/// # Errors
/// Bad configuration, a file that cannot be replayed, or a station that cannot start.
pub fn run_replay(args: &ReplayArgs) -> anyhow::Result<()> {
    run_station(&args.station, Some(args.file.clone()))
}

fn run_station(args: &ServeArgs, replay: Option<PathBuf>) -> anyhow::Result<()> {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    // Lossy: when stdout is not read, lines are dropped instead of holding up whoever logs.
    let (log_writer, _log_guard) = tracing_appender::non_blocking(std::io::stdout());
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(log_writer)
        .try_init();
    let config = match &args.config {
        Some(path) => ServerConfig::load(path)?,
        None => ServerConfig::builtin(),
    };
    let overrides = Overrides::from_env_and(&Overrides {
        addr: args.addr.clone(),
        token: args.token.clone(),
    })?;
    let mut resolved = config.resolve(&overrides)?;
    if replay.is_some() {
        // A replay station records nothing and drives nothing.
        resolved.replay = replay;
        resolved.recording = None;
        resolved.arena = None;
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("beeline-io")
        .build()
        .context("cannot start the async runtime")?;
    runtime.block_on(async {
        let station = Station::start(&resolved).await?;
        let scheme = scheme(&resolved);
        if let Some(file) = &resolved.replay {
            println!(
                "\n    Beeline replay of {} — open the dashboard:\n        {scheme}://{}/\n",
                file.display(),
                station.addr
            );
        } else if resolved.token_generated {
            println!(
                "\n    Beeline ground station — open the dashboard as the operator:\n        {scheme}://{}/?token={}\n    (the operator token is printed once; set BEELINE_TOKEN to choose it)\n",
                station.addr, resolved.token
            );
        }
        let signalled = kill_on_signal(Arc::clone(&station.hub))?;
        let signal = signalled.await.unwrap_or("signal");
        if resolved.replay.is_some() {
            tracing::info!("{signal}: shutting down");
        } else {
            // The signal thread has killed already; disarm, then stop.
            let who = format!("signal {signal}");
            // The station's own terminal outranks every client's lease.
            station.hub.take_control(&who);
            let disarm = station.hub.flight_command(StateCommand::Reset, &who).await;
            tracing::info!(
                "{signal}: killed{}; shutting down",
                if disarm.is_ok() { " and disarmed" } else { "" }
            );
        }
        station.stop().await;
        Ok(())
    })
}

/// On the first SIGINT or SIGTERM, kills from a plain thread (no async runtime needed) and
/// tells the returned receiver; a second signal exits at once.
fn kill_on_signal(hub: Arc<Hub>) -> anyhow::Result<tokio::sync::oneshot::Receiver<&'static str>> {
    use signal_hook::consts::signal::{SIGINT, SIGTERM, SIGXFSZ};
    // SIGXFSZ (a file past the process's size limit) would end the station in mid-flight by
    // default; caught, the write fails with EFBIG instead and the recorder stops with an event.
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGXFSZ])
        .context("cannot handle SIGINT/SIGTERM/SIGXFSZ")?;
    let (tx, rx) = tokio::sync::oneshot::channel();
    std::thread::Builder::new()
        .name("beeline-signals".to_owned())
        .spawn(move || {
            let mut tx = Some(tx);
            for signal in signals.forever() {
                if signal == SIGXFSZ {
                    continue;
                }
                let name = if signal == SIGTERM {
                    "SIGTERM"
                } else {
                    "SIGINT"
                };
                let Some(tx) = tx.take() else {
                    std::process::exit(130);
                };
                let _ = hub.request_kill(&format!("signal {name}"));
                let _ = tx.send(name);
            }
        })
        .context("cannot start the signal thread")?;
    Ok(rx)
}
