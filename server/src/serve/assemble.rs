//! Building a station's parts from its resolved configuration, before anything runs: the flight
//! loop's core over the simulated or the arena's vehicle, the hub, the motion-capture link and
//! the recorder's queue.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::Context;
use controller::flight::{FlightController, FlightLoop};
use crossbeam_queue::ArrayQueue;
use sim::simulation::Simulation;

use crate::arena::links::{AckHealth, ArenaLinks};
use crate::arena::vehicle::ArenaVehicle;
use crate::arena::vrpn_client::{LinkHealth, ReceivedPose, VrpnClientConfig};
use crate::config::Resolved;
use crate::flight_loop::{LoopChannels, LoopCore};
use crate::hub::{Hub, HubInit, StationInfo};
use crate::recording::{self, RecorderLink};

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
                    sensor: arena.mocap_sensor,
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
pub(super) fn station_info(resolved: &Resolved, hub: &Hub) -> recorder::FlightInfo {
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
