//! `beeline serve`: the ground station — the flight loop thread, the hub and the HTTP server —
//! as one [`Station`] that the CLI runs until Ctrl-C and tests start in-process.

use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use tokio::task::JoinHandle;

use crate::api;
use crate::arena::links;
use crate::arena::vrpn_client;
use crate::config::Resolved;
use crate::flight_loop::{self, LoopHandle, RealtimeOutcome};
use crate::hub::{self, Hub};
use crate::recording::{self, RecorderLink};

mod assemble;
mod run;

use assemble::station_info;
pub use assemble::{Assembled, MocapLink, assemble};
pub use run::{ReplayArgs, ServeArgs, run_replay, run_serve};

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
