//! The robustness study (`beeline experiment robustness --vehicles N`): N vehicles drawn from
//! SPEC §1.1's ranges ([`Population`]) in the scenario's disturbances, each trimmed and flown
//! through the paper's hover and circle with MRAC+EKF and benchmark+EKF. Per protocol and
//! controller: the failure probability with its Wilson interval, the distribution of the RMS
//! errors over the vehicles that completed (median, 90th percentile, worst), and the worst
//! vehicles with their parameters — the question a lab asks before it builds the next
//! prototype.

use std::collections::BTreeMap;

use controller::flight::{Mode, PositionController, RateEstimator};
use serde::{Deserialize, Serialize};
use sim::scenario::Scenario;

use crate::Experiment;
use crate::paired::FailureRate;
use crate::population::{Population, VehicleSummary};
use crate::results::Results;

/// The benchmark with the MEKF's rates, the paper's same-prototype benchmark.
const BENCHMARK_EKF: Mode = Mode {
    controller: PositionController::Benchmark,
    estimator: RateEstimator::Ekf,
};

/// How many of the worst vehicles the summary lists.
const WORST_LISTED: usize = 10;

/// The study of `vehicles` vehicles from `seed` on (vehicle i is seed + i in both protocols).
#[must_use]
pub fn experiment(
    scenario_name: &str,
    scenario: Scenario,
    seed: u64,
    vehicles: usize,
) -> Experiment {
    let mut e = Experiment::paper(scenario_name, scenario, seed);
    e.modes = vec![Mode::PAPER, BENCHMARK_EKF];
    for p in &mut e.protocols {
        p.runs = vehicles;
        p.seed_offset = 0;
    }
    e.population = Some(Population::default());
    e
}

/// A distribution over vehicles: median, 90th percentile (nearest rank) and worst.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Distribution {
    /// The median (the mean of the two middle values for an even count).
    pub median: f64,
    /// The 90th percentile, nearest rank: the ⌈0.9 n⌉-th smallest value.
    pub p90: f64,
    /// The largest value.
    pub worst: f64,
}

impl Distribution {
    /// The distribution of `values` (`None` when empty).
    #[must_use]
    pub fn of(values: &[f64]) -> Option<Self> {
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let worst = *v.last()?;
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        let rank = (9 * n).div_ceil(10).max(1);
        Some(Self {
            median,
            p90: v[rank - 1],
            worst,
        })
    }
}

/// One controller in one protocol.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerSummary {
    /// Flights that did not complete, with Wilson's 95 % interval.
    pub failure_rate: Option<FailureRate>,
    /// Lateral RMS error √(RMS_n1² + RMS_n2²) over the completed flights, cm.
    pub lateral_rms_cm: Option<Distribution>,
    /// Vertical RMS error over the completed flights, cm.
    pub vertical_rms_cm: Option<Distribution>,
    /// Every completed flight's lateral RMS, cm, ascending (the CDF figure's data).
    pub lateral_rms_sorted_cm: Vec<f64>,
}

/// A vehicle among the worst, with why.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorstVehicle {
    /// What the vehicle is.
    pub vehicle: VehicleSummary,
    /// Flights of it that did not complete.
    pub failed_flights: usize,
    /// Its largest lateral RMS over the flights it completed, cm (0 when it completed none).
    pub worst_lateral_rms_cm: f64,
    /// What went wrong, flight by flight.
    pub notes: Vec<String>,
}

/// One vehicle's flights, counted.
#[derive(Default)]
struct Tally {
    failed: usize,
    worst_lateral_cm: f64,
    notes: Vec<String>,
}

/// The robustness study's summary in `results.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Summary {
    /// Vehicles drawn.
    pub vehicles: usize,
    /// The ranges they were drawn from.
    pub population: Population,
    /// Protocol → configuration key → summary.
    pub protocols: BTreeMap<String, BTreeMap<String, ControllerSummary>>,
    /// The worst vehicles: most failed flights first, then the largest lateral RMS.
    pub worst: Vec<WorstVehicle>,
}

/// The summary of a robustness study from its tabulated `results` (so that a merged study
/// summarises exactly as the whole one).
#[must_use]
pub fn summarize(experiment: &Experiment, population: &Population, results: &Results) -> Summary {
    let mut protocols = BTreeMap::new();
    let mut by_vehicle: BTreeMap<u64, Tally> = BTreeMap::new();
    for (name, table) in &results.protocols {
        let mut summaries = BTreeMap::new();
        for (key, r) in table {
            let mut lateral: Vec<f64> = r
                .runs
                .iter()
                .map(|run| run.rms_cm[0].hypot(run.rms_cm[1]))
                .collect();
            let vertical: Vec<f64> = r.runs.iter().map(|run| run.rms_cm[2]).collect();
            for (run, l) in r.runs.iter().zip(&lateral) {
                let v = by_vehicle.entry(run.seed).or_default();
                v.worst_lateral_cm = v.worst_lateral_cm.max(*l);
            }
            for f in &r.failures {
                let v = by_vehicle.entry(f.seed).or_default();
                v.failed += 1;
                v.notes.push(format!("{name} {key}: {}", f.reason));
            }
            lateral.sort_by(f64::total_cmp);
            summaries.insert(
                key.clone(),
                ControllerSummary {
                    failure_rate: r.failure_rate,
                    lateral_rms_cm: Distribution::of(&lateral),
                    vertical_rms_cm: Distribution::of(&vertical),
                    lateral_rms_sorted_cm: lateral,
                },
            );
        }
        protocols.insert(name.clone(), summaries);
    }
    let mut ranked: Vec<(u64, Tally)> = by_vehicle.into_iter().collect();
    ranked.sort_by(|(sa, a), (sb, b)| {
        b.failed
            .cmp(&a.failed)
            .then(b.worst_lateral_cm.total_cmp(&a.worst_lateral_cm))
            .then(sa.cmp(sb))
    });
    let worst = ranked
        .into_iter()
        .take(WORST_LISTED)
        .map(|(seed, t)| WorstVehicle {
            vehicle: population.describe(&experiment.config.vehicle, &experiment.scenario, seed),
            failed_flights: t.failed,
            worst_lateral_rms_cm: t.worst_lateral_cm,
            notes: t.notes,
        })
        .collect();
    Summary {
        vehicles: experiment.protocols.first().map_or(0, |p| p.runs),
        population: *population,
        protocols,
        worst,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distributions_are_hand_computed_order_statistics() {
        let d = Distribution::of(&[5.0, 1.0, 4.0, 2.0, 3.0]).expect("values");
        assert_eq!((d.median, d.p90, d.worst), (3.0, 5.0, 5.0));
        // Ten values: median between the 5th and 6th, p90 the 9th (⌈0.9·10⌉).
        let ten: Vec<f64> = (1..=10).map(f64::from).collect();
        let d = Distribution::of(&ten).expect("values");
        assert_eq!((d.median, d.p90, d.worst), (5.5, 9.0, 10.0));
        assert!(Distribution::of(&[]).is_none());
    }
}
