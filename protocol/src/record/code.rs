//! The record's enum codes: each wire enum's values in code order, with their serde names.

use controller::flight::{FailsafeReason, FlightState, PositionController, RateEstimator};

use super::BadCode;

/// A wire enum: its codes are the indices in [`Code::TABLE`], its CSV cell the serde name.
pub trait Code: Copy + PartialEq + 'static {
    /// Every value with its serde name; a value's code is its index.
    const TABLE: &'static [(Self, &'static str)];
    /// What a code names, for errors.
    const WHAT: &'static str;

    /// The value's code.
    fn code(self) -> u8 {
        let i = Self::TABLE.iter().position(|(v, _)| *v == self);
        // Every value is in its table (a test checks each table against serde).
        u8::try_from(i.unwrap_or(0)).unwrap_or(0)
    }

    /// The value's name.
    fn name(self) -> &'static str {
        Self::TABLE[usize::from(self.code())].1
    }

    /// The value of a code.
    ///
    /// # Errors
    /// [`BadCode`] at offset 0 when the code names nothing.
    fn from_code(c: u8) -> Result<Self, BadCode> {
        Self::TABLE
            .get(usize::from(c))
            .map(|(v, _)| *v)
            .ok_or(BadCode {
                offset: 0,
                value: c,
                what: Self::WHAT,
            })
    }
}

impl Code for FlightState {
    const TABLE: &'static [(Self, &'static str)] = &[
        (Self::Disarmed, "disarmed"),
        (Self::Armed, "armed"),
        (Self::TakingOff, "taking_off"),
        (Self::Flying, "flying"),
        (Self::Landing, "landing"),
        (Self::Landed, "landed"),
        (Self::Failsafe, "failsafe"),
        (Self::Killed, "killed"),
    ];
    const WHAT: &'static str = "flight state";
}

impl Code for FailsafeReason {
    const TABLE: &'static [(Self, &'static str)] = &[
        (Self::MocapStale, "mocap_stale"),
        (Self::Geofence, "geofence"),
        (Self::Tilt, "tilt"),
        (Self::NonFinite, "non_finite"),
        (Self::YawLost, "yaw_lost"),
        (Self::LoopStalled, "loop_stalled"),
    ];
    const WHAT: &'static str = "failsafe reason";
}

impl Code for PositionController {
    const TABLE: &'static [(Self, &'static str)] =
        &[(Self::Mrac, "mrac"), (Self::Benchmark, "benchmark")];
    const WHAT: &'static str = "controller";
}

impl Code for RateEstimator {
    const TABLE: &'static [(Self, &'static str)] = &[(Self::Ekf, "ekf"), (Self::Lpf, "lpf")];
    const WHAT: &'static str = "estimator";
}

#[cfg(test)]
mod tests {
    use super::*;

    fn serde_name<T: serde::Serialize>(v: T) -> String {
        serde_json::to_value(v)
            .ok()
            .and_then(|j| j.as_str().map(str::to_owned))
            .unwrap_or_default()
    }

    fn names_agree<T: Code + serde::Serialize + std::fmt::Debug>() {
        for (i, (v, name)) in T::TABLE.iter().enumerate() {
            assert_eq!(serde_name(*v), *name, "{}", T::WHAT);
            assert_eq!(usize::from(v.code()), i);
            assert_eq!(T::from_code(v.code()), Ok(*v));
        }
        let past = u8::try_from(T::TABLE.len()).unwrap();
        assert!(T::from_code(past).is_err());
    }

    #[test]
    fn every_code_table_names_each_value_as_serde_does() {
        names_agree::<FlightState>();
        assert_eq!(FlightState::TABLE.len(), FlightState::ALL.len());
        names_agree::<FailsafeReason>();
        names_agree::<PositionController>();
        names_agree::<RateEstimator>();
    }
}
