//! The vehicle seam (DESIGN §5): the flight step flies whatever is on the other side of the
//! wires through [`Vehicle`] — each tick it asks for the newest motion-capture frame and hands
//! out the actuator command. The simulated Bee++ is one implementation, a real arena (VRPN in,
//! a drive link out) another, a scripted log a third; [`FlightLoop`] closes the loop over any of
//! them, and the flight step cannot tell which it flies.

use crate::mocap::MocapFrame;
use crate::vehicle::{RigidBodyState, WING_COUNT};

use super::{
    CommandError, FlightController, FlightSample, FlightState, PreArm, PreArmCheck, StateCommand,
    TickInput,
};

/// The vehicle as the flight loop sees it.
pub trait Vehicle: std::fmt::Debug {
    /// The newest motion-capture frame that arrived since the previous call, if any, with its
    /// capture time; `time_s` is the flight clock of the tick that asks.
    fn newest_frame(&mut self, time_s: f64) -> Option<MocapFrame>;

    /// Hands out this tick's actuator command: wing drive amplitudes, V, held for `dt_s` until
    /// the next tick.
    fn actuate(&mut self, voltages_v: &[f64; WING_COUNT], dt_s: f64);

    /// This tick's flight state, told before [`Vehicle::actuate`] (a real drive link says
    /// whether it is armed, and sends zeros on a kill); the simulation has no use for it.
    fn flight_state(&mut self, _tick: u64, _state: FlightState) {}

    /// The vehicle's true state, when something knows it (a simulator); `None` for a real
    /// vehicle.
    fn truth(&self) -> Option<RigidBodyState> {
        None
    }

    /// Whether the link to the actuators is up (a real drive acknowledged recently); the
    /// vehicle may not be armed while it is down. The simulation's is always up.
    fn drive_link_up(&self) -> bool {
        true
    }

    /// Whether the vehicle's world moves on while the loop stalls — a real vehicle's does. A
    /// simulation may instead wait for the loop, so that nothing in it sees the stall.
    fn keeps_wall_time(&self) -> bool {
        true
    }

    /// The loop stalled through `periods` ticks of `dt_s`, in which the vehicle's drive held
    /// its last command until its timeout and then zeroed the wings
    /// ([`crate::vehicle::DRIVE_TIMEOUT_S`]); a simulation that keeps wall time flies them.
    /// Called only when [`Vehicle::keeps_wall_time`]; a real vehicle has nothing to do.
    fn hold(&mut self, _periods: u64, _dt_s: f64) {}
}

impl<V: Vehicle + ?Sized> Vehicle for Box<V> {
    fn newest_frame(&mut self, time_s: f64) -> Option<MocapFrame> {
        (**self).newest_frame(time_s)
    }

    fn actuate(&mut self, voltages_v: &[f64; WING_COUNT], dt_s: f64) {
        (**self).actuate(voltages_v, dt_s);
    }

    fn flight_state(&mut self, tick: u64, state: FlightState) {
        (**self).flight_state(tick, state);
    }

    fn truth(&self) -> Option<RigidBodyState> {
        (**self).truth()
    }

    fn drive_link_up(&self) -> bool {
        (**self).drive_link_up()
    }

    fn keeps_wall_time(&self) -> bool {
        (**self).keeps_wall_time()
    }

    fn hold(&mut self, periods: u64, dt_s: f64) {
        (**self).hold(periods, dt_s);
    }
}

/// The flight step closed over one vehicle: tick `k` at `t_k = (k + s)·T_s` hands the newest
/// frame to [`FlightController::step`] and the resulting command to the vehicle, where `s`
/// counts the periods a stalled loop missed in a world that did not wait for it (0 for a
/// loop that never stalls, or a simulation that waits).
#[derive(Debug, Clone)]
pub struct FlightLoop<V> {
    flight: FlightController,
    vehicle: V,
    tick: u64,
    /// Periods the loop missed while the vehicle's world moved on.
    missed: u64,
    mocap_blocked: bool,
    loop_on_time: bool,
}

impl<V: Vehicle> FlightLoop<V> {
    /// `flight` flying `vehicle`, from tick 0.
    #[must_use]
    pub fn new(flight: FlightController, vehicle: V) -> Self {
        Self {
            flight,
            vehicle,
            tick: 0,
            missed: 0,
            mocap_blocked: false,
            loop_on_time: true,
        }
    }

    /// The same loop with its vehicle behind a trait object, for a caller that flies any vehicle.
    #[must_use]
    pub fn boxed(self) -> FlightLoop<Box<dyn Vehicle + Send>>
    where
        V: Send + 'static,
    {
        FlightLoop {
            flight: self.flight,
            vehicle: Box::new(self.vehicle),
            tick: self.tick,
            missed: self.missed,
            mocap_blocked: self.mocap_blocked,
            loop_on_time: self.loop_on_time,
        }
    }

    /// Index of the next tick.
    #[must_use]
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Flight-clock time of the next tick, s.
    #[must_use]
    pub fn time_s(&self) -> f64 {
        (self.tick + self.missed) as f64 * self.flight.config().dt_s
    }

    /// The loop could not run for `periods` control periods (it stalled). A vehicle that keeps
    /// wall time flew on through them (its drive holding the last command until its timeout,
    /// then the wings off): the flight clock moves on by as much,
    /// the next tick's estimators propagate over the whole gap, and a gap past
    /// `failsafe.loop_stall_s` fires the loop-stalled failsafe. A vehicle that waits for the
    /// loop (a simulation) saw nothing: the clock stays. Returns whether the clock moved.
    pub fn stalled_for(&mut self, periods: u64) -> bool {
        if periods == 0 || !self.vehicle.keeps_wall_time() {
            return false;
        }
        self.vehicle.hold(periods, self.flight.config().dt_s);
        self.missed = self.missed.saturating_add(periods);
        true
    }

    /// The flight controller.
    #[must_use]
    pub fn flight(&self) -> &FlightController {
        &self.flight
    }

    /// The flight controller, for operator commands between ticks.
    pub fn flight_mut(&mut self) -> &mut FlightController {
        &mut self.flight
    }

    /// The vehicle.
    #[must_use]
    pub fn vehicle(&self) -> &V {
        &self.vehicle
    }

    /// The vehicle, to change it between ticks (a test's fault injection, say).
    pub fn vehicle_mut(&mut self) -> &mut V {
        &mut self.vehicle
    }

    /// Stops (or restores) the delivery of mocap frames to the flight step, as when the
    /// tracking system loses the vehicle (a dropout drill; the vehicle still produces them).
    pub fn set_mocap_blocked(&mut self, blocked: bool) {
        self.mocap_blocked = blocked;
    }

    /// Tells whether the real-time loop around this one kept time lately (a pre-arm check; a
    /// loop that is not paced by a clock leaves it on time).
    pub fn set_loop_on_time(&mut self, on_time: bool) {
        self.loop_on_time = on_time;
    }

    fn refresh_external_checks(&mut self) {
        let failing = PreArm::READY
            .with(PreArmCheck::DriveLink, !self.vehicle.drive_link_up())
            .with(PreArmCheck::LoopOnTime, !self.loop_on_time);
        self.flight.set_external_checks(failing);
    }

    /// Applies an operator command before the next tick.
    ///
    /// # Errors
    /// As [`FlightController::command`].
    pub fn command(&mut self, command: StateCommand) -> Result<FlightState, CommandError> {
        let t = self.time_s();
        self.refresh_external_checks();
        self.flight.command(command, t)
    }

    /// Runs one control tick.
    pub fn step(&mut self) -> FlightSample {
        let time_s = self.time_s();
        let mocap = self
            .vehicle
            .newest_frame(time_s)
            .filter(|_| !self.mocap_blocked);
        self.refresh_external_checks();
        let sample = self.flight.step(&TickInput {
            tick: self.tick,
            time_s,
            mocap,
        });
        self.vehicle.flight_state(sample.tick, sample.state);
        self.vehicle
            .actuate(&sample.voltages_v, self.flight.config().dt_s);
        self.tick += 1;
        sample
    }
}
