//! What the station shows without asking the loop: the status document, the loop's health and
//! the mirror of the settings in force.

use std::collections::BTreeMap;
use std::sync::atomic::Ordering;

use controller::flight::PreArmCheck;
use controller::flight::{FlightState, Mode};
use controller::params::ParamValue;
use controller::trajectory::Trajectory;
use controller::vehicle::VehicleParams;
use protocol::api::{Geofence, LOOP_STALL_S, LoopHealth, ParamSchemaEntry, Status};

use super::{Hub, lock, unix_ns};
use crate::arena::links::ArenaLinks;
use crate::flight_loop::LoopLife;

impl Hub {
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
            flight_time_s: latest.flight.flight_time_s(s.map_or(0.0, |s| s.time_s)),
            flight_rms_m: latest.flight.rms_m(),
            pre_arm: s.map_or_else(
                || PreArmCheck::ALL.to_vec(),
                |s| s.pre_arm().iter().collect(),
            ),
            position_m: s.map_or([0.0; 3], |s| f64s(s.position_m)),
            reference_m: s.map_or([0.0; 3], |s| f64s(s.reference_m)),
            attitude_rpy_rad: s.map_or([0.0; 3], |s| f64s(s.attitude_rpy_rad)),
            trajectory: settings.trajectory.kind().to_owned(),
            mocap_blocked: settings.mocap_blocked,
            timing: latest.timing,
            clients: self.clients.load(Ordering::Relaxed),
            operators: self.operators.load(Ordering::Relaxed),
            control: self.control_holder(),
            vehicle: self.info.vehicle.clone(),
            scenario: self.info.scenario.clone(),
            sample_age_s: s.map(|s| unix_ns().saturating_sub(s.unix_time_ns) as f64 * 1e-9),
            flight_loop: self.loop_health(),
            geofence: Geofence {
                min_m: settings.config.failsafe.geofence_min_m.into(),
                max_m: settings.config.failsafe.geofence_max_m.into(),
            },
            links: self.info.links.as_ref().map(ArenaLinks::status),
            recording: self
                .info
                .recorder
                .as_ref()
                .map_or_else(crate::recording::off_status, |r| r.status()),
        }
    }

    /// Whether the loop ticks, read from the loop's own heartbeat and thread state.
    #[must_use]
    pub fn loop_health(&self) -> LoopHealth {
        if self.info.replay.is_some() {
            // A replay station has no loop.
            return LoopHealth::Stopped;
        }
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

    /// What the 3D scene draws besides the vehicle: the geofence in force and the mission's
    /// path.
    #[must_use]
    pub fn scene_world(&self) -> recorder::scene::SceneWorld {
        let (fence, trajectory) = {
            let s = lock(&self.settings);
            let f = &s.config.failsafe;
            (
                (f.geofence_min_m.into(), f.geofence_max_m.into()),
                s.trajectory.clone(),
            )
        };
        recorder::scene::SceneWorld::new(fence.0, fence.1, &trajectory)
    }

    /// The 3D scene of the station's flight (the wings' colours scaled to the vehicle's drive
    /// limit).
    #[must_use]
    pub fn scene(&self) -> recorder::scene::Scene {
        recorder::scene::Scene::new(
            Some(self.scene_world()),
            self.info.nominal_vehicle.voltage_max_v,
        )
    }

    /// The nominal vehicle the flight step flies with.
    #[must_use]
    pub fn vehicle(&self) -> VehicleParams {
        self.info.nominal_vehicle
    }

    /// A real vehicle's links (`None`: the simulation).
    #[must_use]
    pub fn links(&self) -> Option<&crate::arena::links::ArenaLinks> {
        self.info.links.as_ref()
    }

    /// The flight recorder's queue, when recording is on.
    #[must_use]
    pub fn recorder(&self) -> Option<&std::sync::Arc<crate::recording::RecorderLink>> {
        self.info.recorder.as_ref()
    }

    /// The loop's tick period, s.
    #[must_use]
    pub fn dt_s(&self) -> f64 {
        lock(&self.settings).config.dt_s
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

    pub(super) fn flight_state(&self) -> FlightState {
        lock(&self.latest)
            .sample
            .map_or(FlightState::Disarmed, |s| s.state)
    }
}
