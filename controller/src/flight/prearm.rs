//! Pre-arm checks: what must be true before the vehicle may be armed or take off. The flight
//! step evaluates its own (motion capture fresh, estimator converged, vehicle level) every tick;
//! the caller adds what only it can see (the vehicle's drive link, the loop's timing) with
//! [`FlightController::set_external_checks`](super::FlightController::set_external_checks).
//! Arm and take-off are refused while any check fails, with every failing check named.

use serde::{Deserialize, Serialize};

/// One pre-arm check.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum PreArmCheck {
    /// A motion-capture frame younger than `failsafe.mocap_stale_s` has arrived.
    MocapFresh,
    /// The attitude estimator has warmed up.
    EstimatorRunning,
    /// The attitude estimator's attitude agrees with the newest measured one within 0.1 rad.
    EstimatorConverged,
    /// The measured attitude is within `failsafe.prearm_tilt_limit_rad` of level.
    Level,
    /// The vehicle's drive link is up (a real vehicle: the drive acknowledged recently).
    DriveLink,
    /// The flight loop kept time over the last second (no tick later than 50 ms).
    LoopOnTime,
}

impl PreArmCheck {
    /// Every check, in the order a checklist shows them.
    pub const ALL: [Self; 6] = [
        Self::MocapFresh,
        Self::EstimatorRunning,
        Self::EstimatorConverged,
        Self::Level,
        Self::DriveLink,
        Self::LoopOnTime,
    ];

    /// The check's bit in a [`PreArm`] set.
    #[must_use]
    pub const fn bit(self) -> u16 {
        1 << self as u16
    }

    /// Stable lower-case name (the serde name).
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            Self::MocapFresh => "mocap_fresh",
            Self::EstimatorRunning => "estimator_running",
            Self::EstimatorConverged => "estimator_converged",
            Self::Level => "level",
            Self::DriveLink => "drive_link",
            Self::LoopOnTime => "loop_on_time",
        }
    }

    /// What the check asks, as a checklist line.
    #[must_use]
    pub const fn label(self) -> &'static str {
        match self {
            Self::MocapFresh => "motion capture fresh",
            Self::EstimatorRunning => "attitude estimator running",
            Self::EstimatorConverged => "attitude estimator converged",
            Self::Level => "vehicle level",
            Self::DriveLink => "drive link up",
            Self::LoopOnTime => "flight loop on time",
        }
    }

    /// Why it fails, as a sentence for a refusal.
    #[must_use]
    pub const fn failure(self) -> &'static str {
        match self {
            Self::MocapFresh => "no fresh motion-capture frame",
            Self::EstimatorRunning => "the attitude estimator is still initialising",
            Self::EstimatorConverged => {
                "the attitude estimator has not converged (its attitude is more than 0.1 rad from the measured one)"
            }
            Self::Level => "the vehicle is not level (failsafe.prearm_tilt_limit_rad)",
            Self::DriveLink => "the drive link is down (no acknowledgement from the drive)",
            Self::LoopOnTime => {
                "the flight loop was late by more than 50 ms within the last second"
            }
        }
    }
}

/// The set of pre-arm checks that fail (empty: ready to arm).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct PreArm(u16);

impl PreArm {
    /// Every check passes.
    pub const READY: Self = Self(0);

    /// The set of the given failing checks.
    #[must_use]
    pub fn failing(checks: &[PreArmCheck]) -> Self {
        Self(checks.iter().fold(0, |b, c| b | c.bit()))
    }

    /// The set from its bits (bits that name no check are dropped).
    #[must_use]
    pub fn from_bits(bits: u16) -> Self {
        let all = PreArmCheck::ALL.iter().fold(0, |b, c| b | c.bit());
        Self(bits & all)
    }

    /// The bits (bit `i` is the `i`th of [`PreArmCheck::ALL`]).
    #[must_use]
    pub const fn bits(self) -> u16 {
        self.0
    }

    /// True when no check fails.
    #[must_use]
    pub const fn is_ready(self) -> bool {
        self.0 == 0
    }

    /// True when `check` fails.
    #[must_use]
    pub const fn fails(self, check: PreArmCheck) -> bool {
        self.0 & check.bit() != 0
    }

    /// The set with `check` failing too when `fails` holds.
    #[must_use]
    pub const fn with(self, check: PreArmCheck, fails: bool) -> Self {
        if fails {
            Self(self.0 | check.bit())
        } else {
            self
        }
    }

    /// Both sets' failures.
    #[must_use]
    pub const fn union(self, other: Self) -> Self {
        Self(self.0 | other.0)
    }

    /// The failing checks, in checklist order.
    pub fn iter(self) -> impl Iterator<Item = PreArmCheck> {
        PreArmCheck::ALL.into_iter().filter(move |c| self.fails(*c))
    }
}

impl std::fmt::Display for PreArm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_ready() {
            return f.write_str("every pre-arm check passes");
        }
        for (i, c) in self.iter().enumerate() {
            if i > 0 {
                f.write_str("; ")?;
            }
            f.write_str(c.failure())?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_set_names_every_failing_check_in_checklist_order() {
        let p = PreArm::failing(&[PreArmCheck::Level, PreArmCheck::MocapFresh]);
        assert_eq!(
            p.iter().collect::<Vec<_>>(),
            [PreArmCheck::MocapFresh, PreArmCheck::Level]
        );
        assert_eq!(
            p.to_string(),
            "no fresh motion-capture frame; the vehicle is not level (failsafe.prearm_tilt_limit_rad)"
        );
        assert!(!p.is_ready());
        assert!(PreArm::READY.is_ready());
        assert_eq!(PreArm::from_bits(p.bits()), p);
        assert_eq!(
            PreArm::from_bits(0xffc0),
            PreArm::READY,
            "unknown bits dropped"
        );
    }

    #[test]
    fn every_check_has_its_own_bit_and_name() {
        let mut seen = 0_u16;
        for c in PreArmCheck::ALL {
            assert_eq!(seen & c.bit(), 0, "{c:?}");
            seen |= c.bit();
            let json = serde_json::to_string(&c).unwrap();
            assert_eq!(json, format!("\"{}\"", c.name()));
        }
    }
}
