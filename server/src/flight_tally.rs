//! The station's account of the current (or last) flight, kept from every tick the loop
//! publishes: when it took off, when it ended, and its RMS position error. Every viewer shows
//! these figures from the status, so a dashboard that joined late shows the same numbers as the
//! one that watched the take-off.

use controller::flight::FlightState;
use controller::math::Vec3;
use controller::metrics::RmsAccumulator;
use protocol::TelemetrySample;

/// The flight so far.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct FlightTally {
    /// The state of the newest sample.
    state: Option<FlightState>,
    /// Take-off commanded (the first `taking_off` tick), flight clock, s.
    takeoff_time_s: Option<f64>,
    /// Landed, killed, failed safe or disarmed after that take-off, s.
    end_time_s: Option<f64>,
    /// The position error of every `flying` tick since the take-off.
    rms: RmsAccumulator,
}

impl FlightTally {
    /// Counts one tick.
    pub(crate) fn push(&mut self, s: &TelemetrySample) {
        if s.state == FlightState::TakingOff && self.state != Some(FlightState::TakingOff) {
            *self = Self {
                takeoff_time_s: Some(s.time_s),
                ..Self::default()
            };
        }
        if s.state == FlightState::Flying {
            let e = s.position_error_m.map(f64::from);
            self.rms.push(s.time_s, &Vec3::new(e[0], e[1], e[2]));
        }
        let over = matches!(
            s.state,
            FlightState::Landed
                | FlightState::Killed
                | FlightState::Failsafe
                | FlightState::Disarmed
        );
        if over && self.takeoff_time_s.is_some() && self.end_time_s.is_none() {
            self.end_time_s = Some(s.time_s);
        }
        self.state = Some(s.state);
    }

    /// Time from the take-off to the flight's end (to `now_s` while it lasts), s; 0 before
    /// the first take-off.
    pub(crate) fn flight_time_s(&self, now_s: f64) -> f64 {
        self.takeoff_time_s
            .map_or(0.0, |t0| self.end_time_s.unwrap_or(now_s) - t0)
    }

    /// Per-axis RMS of the position error while flying, m (0 before the first flying tick).
    pub(crate) fn rms_m(&self) -> [f64; 3] {
        self.rms.rms().map_or([0.0; 3], |r| [r.x, r.y, r.z])
    }
}

#[cfg(test)]
#[expect(
    clippy::float_cmp,
    reason = "times that are sums of exact binary fractions, and exact zeros"
)]
mod tests {
    use super::*;

    fn tick(k: u64, state: FlightState, error_x_m: f32) -> TelemetrySample {
        let mut s = TelemetrySample::resting(k, k as f64 * 0.5, state);
        s.position_error_m = [error_x_m, 0.0, 0.0];
        s
    }

    #[test]
    fn the_timer_stops_at_the_landing_and_the_rms_counts_only_flying_ticks() {
        let mut t = FlightTally::default();
        assert_eq!(t.flight_time_s(3.0), 0.0);
        for (k, state, e) in [
            (0, FlightState::Armed, 9.0),
            (1, FlightState::TakingOff, 9.0),
            (2, FlightState::Flying, 0.03),
            (3, FlightState::Flying, -0.04),
            (4, FlightState::Landing, 9.0),
            (5, FlightState::Landed, 9.0),
            (6, FlightState::Landed, 9.0),
        ] {
            t.push(&tick(k, state, e));
        }
        assert_eq!(
            t.flight_time_s(100.0),
            2.0,
            "from 0.5 s to the landing at 2.5 s"
        );
        let expected = (0.5_f64 * (0.03_f64.powi(2) + 0.04_f64.powi(2))).sqrt();
        assert!((t.rms_m()[0] - expected).abs() < 1e-7, "{:?}", t.rms_m());
        t.push(&tick(7, FlightState::TakingOff, 0.0));
        assert_eq!(t.rms_m(), [0.0; 3], "a new take-off starts afresh");
        assert_eq!(t.flight_time_s(3.5), 0.0);
    }

    #[test]
    fn a_failsafe_or_a_kill_stops_the_timer() {
        for end in [FlightState::Failsafe, FlightState::Killed] {
            let mut t = FlightTally::default();
            t.push(&tick(0, FlightState::TakingOff, 0.0));
            t.push(&tick(2, FlightState::Flying, 0.0));
            t.push(&tick(4, end, 0.0));
            t.push(&tick(6, end, 0.0));
            assert_eq!(t.flight_time_s(50.0), 2.0, "{end:?}");
        }
    }
}
