//! What a recording's summary is computed from: every tick it holds, the flying ticks' errors
//! and the failsafes in order ([`Tally`]), and the summary as MCAP metadata.

use std::collections::BTreeMap;

use controller::flight::{FailsafeReason, FlightState};
use protocol::TelemetrySample;
use protocol::recordings::FlightSummary;

/// What the summary of a file is computed from.
#[derive(Debug, Default)]
pub struct Tally {
    pub(crate) started_unix_ms: u64,
    first_time_s: Option<f64>,
    last_time_s: f64,
    ticks: u64,
    pub(crate) events: u64,
    flying_ticks: u64,
    /// Flying stretches begun (each counts one period; a stretch's later ticks count the
    /// time since the tick before, so a stall flown through is counted whole).
    flying_stretches: u64,
    /// Time between consecutive flying ticks, summed, s.
    flying_between_s: f64,
    /// The previous tick's time when it was flying.
    last_flying_s: Option<f64>,
    sum_e2: [f64; 3],
    failsafes: Vec<FailsafeReason>,
    last_failsafe: Option<FailsafeReason>,
    dropped_at_start: u64,
}

impl Tally {
    /// A tally for a file started when the recorder had dropped `dropped` ticks already.
    #[must_use]
    pub fn dropped_before(dropped: u64) -> Self {
        Self {
            dropped_at_start: dropped,
            ..Self::default()
        }
    }

    /// Counts one tick.
    pub fn add(&mut self, s: &TelemetrySample) {
        if self.first_time_s.is_none() {
            self.first_time_s = Some(s.time_s);
            self.started_unix_ms = s.unix_time_ns / 1_000_000;
        }
        self.last_time_s = s.time_s;
        self.ticks += 1;
        if s.state == FlightState::Flying {
            self.flying_ticks += 1;
            match self.last_flying_s {
                Some(previous) => self.flying_between_s += s.time_s - previous,
                None => self.flying_stretches += 1,
            }
            self.last_flying_s = Some(s.time_s);
            for (sum, e) in self.sum_e2.iter_mut().zip(s.position_error_m) {
                *sum += f64::from(e).powi(2);
            }
        } else {
            self.last_flying_s = None;
        }
        if s.failsafe != self.last_failsafe {
            if let Some(r) = s.failsafe {
                self.failsafes.push(r);
            }
            self.last_failsafe = s.failsafe;
        }
    }

    /// The summary so far; `dropped_now` is the recorder's drop count now, `dt_s` the tick.
    #[must_use]
    pub fn summary(&self, dropped_now: u64, dt_s: f64) -> FlightSummary {
        #[expect(clippy::cast_precision_loss, reason = "tick counts")]
        let n = self.flying_ticks.max(1) as f64;
        FlightSummary {
            started_unix_ms: self.started_unix_ms,
            duration_s: self.last_time_s - self.first_time_s.unwrap_or(self.last_time_s),
            ticks: self.ticks,
            events: self.events,
            dropped_samples: dropped_now - self.dropped_at_start,
            #[expect(clippy::cast_precision_loss, reason = "tick counts")]
            flying_s: self.flying_stretches as f64 * dt_s + self.flying_between_s,
            rms_m: if self.flying_ticks == 0 {
                [0.0; 3]
            } else {
                self.sum_e2.map(|s| (s / n).sqrt())
            },
            failsafes: self.failsafes.clone(),
        }
    }
}

/// `summary` as the metadata record `beeline.summary` holds it: each field's JSON by name.
#[must_use]
pub fn summary_metadata(summary: &FlightSummary) -> BTreeMap<String, String> {
    let mut meta = BTreeMap::new();
    if let Ok(serde_json::Value::Object(map)) = serde_json::to_value(summary) {
        for (k, v) in map {
            meta.insert(k, v.to_string());
        }
    }
    meta
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flying_time_counts_a_stall_flown_through_and_not_the_time_on_the_ground() {
        let dt = 5e-4;
        let mut tally = Tally::default();
        // 100 ticks on the ground, 1000 flying with a 30-ms stall on the flight clock after
        // the 500th, 100 landed.
        let mut time_s = 0.0;
        for tick in 0..1200_u64 {
            let state = match tick {
                0..100 => FlightState::Armed,
                100..1100 => FlightState::Flying,
                _ => FlightState::Landed,
            };
            tally.add(&TelemetrySample::resting(tick, time_s, state));
            time_s += if tick == 600 { dt + 0.03 } else { dt };
        }
        let summary = tally.summary(0, dt);
        assert_eq!(summary.ticks, 1200);
        assert!(
            (summary.flying_s - (1000.0 * dt + 0.03)).abs() < 1e-9,
            "{}",
            summary.flying_s
        );
    }
}
