//! # `beeline-arena`: the lab on the other side of the wires
//!
//! A process that stands in for the arena, the tracking system and the vehicle, so that the
//! station's real-I/O path — VRPN in, the drive link out — is flown end to end without a robot:
//!
//! * the simulated Bee++ (the same plant, scenario files and seed as the station's embedded
//!   simulation), stepped at the loop's 2 kHz and paced at real time ([`world`]);
//! * its pose published as a VRPN tracker at the scenario's mocap rate, with the scenario's
//!   noise, latency and dropouts, in both VRPN modes ([`vrpn_server`]);
//! * the drive packets received, checked and applied to the plant's actuators, with the drive
//!   side's timeout (outputs zeroed when no valid packet arrived for 20 ms, counted and logged)
//!   and acknowledgements back to the station ([`drive_input`]).
//!
//! [`Arena::start`] runs it on its own thread; the `beeline-arena` binary is its command line.

pub mod drive_input;
pub mod vrpn_server;
pub mod world;

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;

use controller::vehicle::VehicleParams;
use sim::plant::Plant;
use sim::scenario::Scenario;

pub use world::ArenaStats;

/// What the arena runs.
#[derive(Debug, Clone)]
pub struct ArenaConfig {
    /// The tracker's name (the reports' sender), as the station's `Bee@…` address names it.
    pub tracker: String,
    /// Where the VRPN server listens (TCP and UDP).
    pub mocap: SocketAddr,
    /// Where the drive packets arrive (UDP).
    pub drive: SocketAddr,
    /// The nominal vehicle the plant's truth is drawn from.
    pub vehicle: VehicleParams,
    /// The scenario.
    pub scenario: Scenario,
    /// The seed of the disturbance realisation.
    pub seed: u64,
    /// Outputs off after this long without a valid drive packet, s.
    pub drive_timeout_s: f64,
}

impl ArenaConfig {
    /// The arena for `scenario` and `seed` with the station's nominal vehicle, the drive link's
    /// documented timeout, and the tracker `Bee`.
    #[must_use]
    pub fn new(mocap: SocketAddr, drive: SocketAddr, scenario: Scenario, seed: u64) -> Self {
        Self {
            tracker: "Bee".to_owned(),
            mocap,
            drive,
            vehicle: VehicleParams::bee_plus_plus(),
            scenario,
            seed,
            drive_timeout_s: protocol::drive::DRIVE_TIMEOUT_S,
        }
    }
}

/// A running arena.
#[derive(Debug)]
pub struct Arena {
    stop: Arc<AtomicBool>,
    mocap_paused: Arc<AtomicBool>,
    stats: Arc<Mutex<ArenaStats>>,
    thread: Option<JoinHandle<()>>,
    /// The VRPN server's bound address.
    pub mocap_addr: SocketAddr,
    /// The drive socket's bound address.
    pub drive_addr: SocketAddr,
}

/// Why the arena could not start.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// The scenario or the vehicle is invalid.
    #[error(transparent)]
    Plant(#[from] controller::validate::FieldError),
    /// A socket could not be bound.
    #[error("cannot bind {what} {addr}: {source}")]
    Bind {
        /// Which socket.
        what: &'static str,
        /// Where.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// The thread could not be started.
    #[error("cannot start the arena thread: {0}")]
    Thread(std::io::Error),
}

impl Arena {
    /// Binds the sockets, draws the plant and starts the paced loop.
    ///
    /// # Errors
    /// [`StartError`].
    pub fn start(config: &ArenaConfig) -> Result<Self, StartError> {
        let plant = Plant::new(&config.vehicle, &config.scenario, config.seed)?;
        let bind = |what, addr, source| StartError::Bind { what, addr, source };
        let server = vrpn_server::VrpnServer::bind(&config.tracker, config.mocap)
            .map_err(|e| bind("the VRPN server at", config.mocap, e))?;
        let drive = std::net::UdpSocket::bind(config.drive)
            .and_then(|s| s.set_nonblocking(true).map(|()| s))
            .map_err(|e| bind("the drive socket at", config.drive, e))?;
        let mocap_addr = server
            .local_addr()
            .map_err(|e| bind("the VRPN server at", config.mocap, e))?;
        let drive_addr = drive
            .local_addr()
            .map_err(|e| bind("the drive socket at", config.drive, e))?;
        let stop = Arc::new(AtomicBool::new(false));
        let mocap_paused = Arc::new(AtomicBool::new(false));
        let stats = Arc::new(Mutex::new(ArenaStats::default()));
        let world = world::World::new(
            plant,
            server,
            drive,
            drive_input::DriveInput::new(
                config.drive_timeout_s,
                config.vehicle.voltage_max_v,
                config.vehicle.voltage_max_v,
            ),
        );
        let shared = world::Shared {
            stop: Arc::clone(&stop),
            mocap_paused: Arc::clone(&mocap_paused),
            stats: Arc::clone(&stats),
        };
        let thread = std::thread::Builder::new()
            .name("beeline-arena".to_owned())
            .spawn(move || world.run(&shared))
            .map_err(StartError::Thread)?;
        Ok(Self {
            stop,
            mocap_paused,
            stats,
            thread: Some(thread),
            mocap_addr,
            drive_addr,
        })
    }

    /// What the arena has done so far.
    #[must_use]
    pub fn stats(&self) -> ArenaStats {
        *self.stats.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Stops (or resumes) publishing poses, as when the cameras lose the vehicle.
    pub fn pause_mocap(&self, paused: bool) {
        self.mocap_paused.store(paused, Ordering::Relaxed);
    }

    /// Whether the loop is still running (it ends only when stopped, or on a panic).
    #[must_use]
    pub fn is_running(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| !t.is_finished())
    }

    /// Stops the loop and waits for it; the sockets close.
    pub fn stop(mut self) {
        self.halt();
    }

    fn halt(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

impl Drop for Arena {
    fn drop(&mut self) {
        self.halt();
    }
}
