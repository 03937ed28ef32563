//! Motion-capture faults injected between the simulated Bee++ and the flight step, each with
//! its documented outcome (issue 17 §4): a 20-ms dropout is flown through; dropouts of 50 ms
//! and 500 ms fire the stale-mocap failsafe when the newest frame is 50 ms old; a burst of
//! out-of-order and repeated frames changes nothing; a frozen pose (the tracker repeating its
//! last pose) is no measurement, and fires the same failsafe.

use std::collections::VecDeque;

use controller::flight::{
    FailsafeReason, FlightConfig, FlightController, FlightLoop, FlightSample, FlightState, Mode,
    StateCommand, Vehicle,
};
use controller::mocap::MocapFrame;
use controller::trajectory::Trajectory;
use controller::vehicle::{RigidBodyState, WING_COUNT};
use sim::scenario::Scenario;
use sim::simulation::SimulatedBee;

/// When the fault starts, s after the vehicle reached the hover.
const FAULT_AFTER_S: f64 = 1.0;
/// The stale-mocap bound (`failsafe.mocap_stale_s`'s default), s.
const STALE_S: f64 = 0.05;
const DT_S: f64 = 5e-4;

/// What is done to the frames from `from_s` on (flight time).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    /// Nothing.
    None,
    /// No frame until `until_s`.
    Dropout { from_s: f64, until_s: f64 },
    /// Until `until_s`, each new frame is followed by one from ten frames before it and by
    /// itself again.
    Disorder { from_s: f64, until_s: f64 },
    /// From `from_s` on, every frame carries the pose of the first frame after it.
    Frozen { from_s: f64 },
}

/// The simulated Bee++ with a faulty tracker.
#[derive(Debug)]
struct FaultyTracker {
    bee: SimulatedBee,
    fault: Fault,
    history: VecDeque<MocapFrame>,
    /// Older and repeated frames, handed over on ticks without a new one.
    junk: VecDeque<MocapFrame>,
    frozen: Option<MocapFrame>,
}

impl Vehicle for FaultyTracker {
    fn newest_frame(&mut self, time_s: f64) -> Option<MocapFrame> {
        let frame = self.bee.newest_frame(time_s);
        match self.fault {
            Fault::None => frame,
            Fault::Dropout { from_s, until_s } => {
                frame.filter(|_| !(from_s..until_s).contains(&time_s))
            }
            Fault::Disorder { from_s, until_s } => {
                let inside = (from_s..until_s).contains(&time_s);
                if !inside {
                    self.junk.clear();
                }
                let Some(f) = frame else {
                    return self.junk.pop_front();
                };
                self.history.push_back(f);
                if self.history.len() > 10 {
                    self.history.pop_front();
                }
                if inside {
                    self.junk.push_back(self.history[0]);
                    self.junk.push_back(f);
                }
                Some(f)
            }
            Fault::Frozen { from_s } => {
                let f = frame?;
                if time_s < from_s {
                    return Some(f);
                }
                let held = *self.frozen.get_or_insert(f);
                Some(MocapFrame {
                    position_m: held.position_m,
                    attitude: held.attitude,
                    ..f
                })
            }
        }
    }

    fn actuate(&mut self, voltages_v: &[f64; WING_COUNT], dt_s: f64) {
        self.bee.actuate(voltages_v, dt_s);
    }

    fn truth(&self) -> Option<RigidBodyState> {
        self.bee.truth()
    }

    fn keeps_wall_time(&self) -> bool {
        self.bee.keeps_wall_time()
    }

    fn hold(&mut self, periods: u64, dt_s: f64) {
        self.bee.hold(periods, dt_s);
    }
}

/// A hovering vehicle (nominal scenario, seed 1) whose tracker will have `fault`, the fault's
/// times counted from the hover's start; and the flight time at which the hover started.
fn hovering(fault: impl Fn(f64) -> Fault) -> (FlightLoop<FaultyTracker>, f64) {
    let config = FlightConfig::paper();
    let bee = SimulatedBee::new(&config.vehicle, &Scenario::nominal(), 1).expect("the scenario");
    let flight = FlightController::new(config, Mode::PAPER, Trajectory::paper_hover());
    let mut lp = FlightLoop::new(
        flight,
        FaultyTracker {
            bee,
            fault: Fault::None,
            history: VecDeque::new(),
            junk: VecDeque::new(),
            frozen: None,
        },
    );
    while !lp.step().pre_arm.is_ready() {
        assert!(lp.time_s() < 30.0, "never ready");
    }
    lp.command(StateCommand::Arm).expect("arms");
    lp.command(StateCommand::Takeoff).expect("takes off");
    // Flying, and past the transfer blend.
    while lp.step().state != FlightState::Flying {
        assert!(lp.time_s() < 30.0, "never flying");
    }
    for _ in 0..6000 {
        lp.step();
    }
    let hover_s = lp.time_s();
    lp.vehicle_mut().fault = fault(hover_s);
    (lp, hover_s)
}

/// Flies `seconds` more; the samples.
fn fly_for(lp: &mut FlightLoop<FaultyTracker>, seconds: f64) -> Vec<FlightSample> {
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "a positive tick count"
    )]
    let ticks = (seconds / DT_S).round() as usize;
    (0..ticks).map(|_| lp.step()).collect()
}

fn worst_error_m(samples: &[FlightSample]) -> f64 {
    samples
        .iter()
        .map(|s| (s.setpoint.position_m - s.position_m).norm())
        .fold(0.0, f64::max)
}

#[test]
fn a_20_ms_dropout_is_flown_through_without_a_failsafe() {
    let (mut lp, hover_s) = hovering(|t| Fault::Dropout {
        from_s: t + FAULT_AFTER_S,
        until_s: t + FAULT_AFTER_S + 0.02,
    });
    let samples = fly_for(&mut lp, 3.0);
    assert!(
        samples
            .iter()
            .all(|s| s.failsafe.is_none() && s.state == FlightState::Flying)
    );
    let worst_age = samples.iter().map(|s| s.mocap_age_s).fold(0.0, f64::max);
    assert!(
        worst_age > 0.02 && worst_age < STALE_S,
        "the gap was seen: {worst_age} s"
    );
    assert!(
        worst_error_m(&samples) < 0.005,
        "{} m",
        worst_error_m(&samples)
    );
    assert!(hover_s > 0.0);
}

/// Flies through a dropout of `gap_s` and returns the first failsafe sample and the sample
/// before it.
fn failsafe_after_dropout(gap_s: f64) -> (FlightSample, FlightSample, f64) {
    let (mut lp, hover_s) = hovering(|t| Fault::Dropout {
        from_s: t + FAULT_AFTER_S,
        until_s: t + FAULT_AFTER_S + gap_s,
    });
    let samples = fly_for(&mut lp, FAULT_AFTER_S + gap_s + 1.0);
    let first = samples
        .iter()
        .position(|s| s.failsafe.is_some())
        .expect("a failsafe");
    (samples[first], samples[first - 1], hover_s + FAULT_AFTER_S)
}

#[test]
fn dropouts_of_50_and_500_ms_fire_the_stale_mocap_failsafe_when_the_newest_frame_is_50_ms_old() {
    for gap_s in [0.05, 0.5] {
        let (fired, before, fault_s) = failsafe_after_dropout(gap_s);
        assert_eq!(
            fired.failsafe,
            Some(FailsafeReason::MocapStale),
            "{gap_s} s"
        );
        assert_eq!(fired.state, FlightState::Failsafe, "{gap_s} s: the descent");
        assert!(
            fired.mocap_age_s > STALE_S && fired.mocap_age_s <= STALE_S + DT_S + 1e-9,
            "{gap_s} s: fired at a frame age of {} s",
            fired.mocap_age_s
        );
        assert!(before.failsafe.is_none() && before.mocap_age_s <= STALE_S + 1e-9);
        assert!(fired.time_s > fault_s && fired.time_s < fault_s + STALE_S + 0.01);
    }
}

#[test]
#[expect(
    clippy::float_cmp,
    reason = "the flight with the refused frames is the clean one bit for bit"
)]
fn a_burst_of_out_of_order_and_repeated_frames_changes_nothing() {
    let disorder = |t: f64| Fault::Disorder {
        from_s: t + FAULT_AFTER_S,
        until_s: t + FAULT_AFTER_S + 0.5,
    };
    let (mut faulty, _) = hovering(disorder);
    let (mut clean, _) = hovering(|_| Fault::None);
    let with = fly_for(&mut faulty, 2.0);
    let without = fly_for(&mut clean, 2.0);
    assert!(
        with.iter()
            .all(|s| s.failsafe.is_none() && s.state == FlightState::Flying)
    );
    // The older and repeated frames are refused: the flight is the clean one, bit for bit.
    for (a, b) in with.iter().zip(&without) {
        assert_eq!(a.position_m, b.position_m, "tick {}", a.tick);
        assert_eq!(a.voltages_v, b.voltages_v, "tick {}", a.tick);
    }
}

#[test]
fn a_frozen_pose_is_no_measurement_and_fires_the_stale_mocap_failsafe_50_ms_after_it_froze() {
    let (mut lp, hover_s) = hovering(|t| Fault::Frozen {
        from_s: t + FAULT_AFTER_S,
    });
    let samples = fly_for(&mut lp, FAULT_AFTER_S + 1.0);
    let first = samples
        .iter()
        .position(|s| s.failsafe.is_some())
        .expect("a failsafe");
    let fired = &samples[first];
    assert_eq!(fired.failsafe, Some(FailsafeReason::MocapStale));
    let froze_s = hover_s + FAULT_AFTER_S;
    assert!(
        fired.mocap_age_s > STALE_S && fired.mocap_age_s <= STALE_S + DT_S + 1e-9,
        "fired at a frame age of {} s",
        fired.mocap_age_s
    );
    assert!(
        fired.time_s > froze_s && fired.time_s <= froze_s + STALE_S + 0.005,
        "froze at {froze_s} s, failsafe at {} s",
        fired.time_s
    );
    assert!(
        lp.flight().frozen_rejected() > 10,
        "{}",
        lp.flight().frozen_rejected()
    );
    // Before it froze, nothing was refused as frozen: a live tracker never repeats.
    let (mut clean, _) = hovering(|_| Fault::None);
    let _ = fly_for(&mut clean, 2.0);
    assert_eq!(clean.flight().frozen_rejected(), 0);
}
