//! The vehicle population of the robustness study (`beeline experiment robustness`): each seed
//! is another Bee++ as a lab would build it, drawn from SPEC §1.1's Monte-Carlo ranges, flown
//! in the scenario's disturbances.
//!
//! The scenario's own per-seed draws already cover part of §1.1 — D4 (the actuator map and the
//! per-wing lift gains, ±20 %), D3 (the misalignment torque and lift offsets), D11 — and the
//! population switches on and widens the rest that the plant models per vehicle: D5 (mass ±5 %,
//! principal moments 20 % std, products ±5 % of J_xx), D9 (each wing's envelope time constant,
//! 8 ms × (1 ± 25 % std, clipped at ±50 %): 4–12 ms of SPEC's 4–15 ms) and the motion capture
//! each lab has (D7 noise σ_p 0.02–0.3 mm and σ_m 0.1–1°, D8 latency 2–8 ms, drawn uniformly).
//! Not drawn (the plant takes them from the nominal vehicle): the wing geometry (R, h, β), the
//! drag coefficient and point, the thrust and voltage limits and the flapping frequency.

use serde::{Deserialize, Serialize};

use controller::math::Vec3;
use controller::math::rng::Rng;
use controller::vehicle::{VehicleParams, WING_COUNT};
use sim::plant::TruthParams;
use sim::scenario::Scenario;

/// The stream of [`Rng::fork`] on the seed that the population draws from (distinct from the
/// plant's streams 2–13).
const POPULATION_STREAM: u64 = 101;

/// The ranges each vehicle is drawn from; see the module documentation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Population {
    /// Mocap position noise σ_p, uniform in [lo, hi], m.
    pub mocap_position_std_m: [f64; 2],
    /// Mocap attitude noise σ_m, uniform in [lo, hi], rad.
    pub mocap_attitude_std_rad: [f64; 2],
    /// Mocap latency, uniform in [lo, hi], s.
    pub mocap_latency_s: [f64; 2],
    /// Standard deviation of each wing's relative τ_act error (clipped at ±0.5 by the plant).
    pub actuator_time_constant_rel_std: f64,
}

impl Default for Population {
    fn default() -> Self {
        Self {
            mocap_position_std_m: [0.02e-3, 0.3e-3],
            mocap_attitude_std_rad: [0.1f64.to_radians(), 1.0f64.to_radians()],
            mocap_latency_s: [2e-3, 8e-3],
            actuator_time_constant_rel_std: 0.25,
        }
    }
}

impl Population {
    /// The scenario vehicle `seed` flies in: `base` with this vehicle's sensing and actuation.
    #[must_use]
    pub fn scenario_for(&self, base: &Scenario, seed: u64) -> Scenario {
        let mut rng = Rng::new(seed).fork(POPULATION_STREAM);
        let mut s = *base;
        s.mass_properties.enabled = true;
        s.actuator_map.enabled = true;
        s.actuator_dynamics.enabled = true;
        s.actuator_dynamics.time_constant_rel_std = self.actuator_time_constant_rel_std;
        s.mocap_noise.enabled = true;
        let [lo, hi] = self.mocap_position_std_m;
        s.mocap_noise.position_std_m = rng.uniform(lo, hi);
        let [lo, hi] = self.mocap_attitude_std_rad;
        s.mocap_noise.attitude_std_rad = rng.uniform(lo, hi);
        s.mocap_link.enabled = true;
        let [lo, hi] = self.mocap_latency_s;
        s.mocap_link.latency_s = rng.uniform(lo, hi);
        s.mocap_link.jitter_s = s.mocap_link.jitter_s.min(s.mocap_link.latency_s);
        s
    }

    /// What vehicle `seed` is, for the report's list of the worst vehicles.
    #[must_use]
    pub fn describe(&self, nominal: &VehicleParams, base: &Scenario, seed: u64) -> VehicleSummary {
        let scenario = self.scenario_for(base, seed);
        let truth = TruthParams::draw(nominal, &scenario, &Rng::new(seed));
        let tau = truth.actuator_time_constant_s;
        VehicleSummary {
            seed,
            mass_mg: truth.vehicle.mass_kg * 1e6,
            inertia_diag_kg_m2: truth.vehicle.inertia_diag_kg_m2,
            lift_gain_rel: std::array::from_fn(|i| {
                truth.vehicle.lift_gain_n_per_v2[i] / nominal.lift_gain_n_per_v2[i]
            }),
            actuator_time_constant_ms: std::array::from_fn(|i| tau[i] * 1e3),
            torque_bias_nm: truth.torque_bias_nm,
            mocap_latency_ms: scenario.mocap_link.latency_s * 1e3,
            mocap_position_std_mm: scenario.mocap_noise.position_std_m * 1e3,
            mocap_attitude_std_deg: scenario.mocap_noise.attitude_std_rad.to_degrees(),
        }
    }
}

/// One drawn vehicle, in the units a lab reads.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VehicleSummary {
    /// The vehicle's seed.
    pub seed: u64,
    /// Mass, mg.
    pub mass_mg: f64,
    /// Principal moments of inertia, kg·m².
    pub inertia_diag_kg_m2: Vec3,
    /// Each wing's lift gain over the nominal (FL, BL, BR, FR).
    pub lift_gain_rel: [f64; WING_COUNT],
    /// Each wing's envelope time constant, ms.
    pub actuator_time_constant_ms: [f64; WING_COUNT],
    /// D3 misalignment torque at hover thrust, body frame, N·m.
    pub torque_bias_nm: Vec3,
    /// Mocap latency, ms.
    pub mocap_latency_ms: f64,
    /// Mocap position noise σ_p, mm.
    pub mocap_position_std_mm: f64,
    /// Mocap attitude noise σ_m, degrees.
    pub mocap_attitude_std_deg: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_vehicle_is_valid_and_within_its_ranges_and_the_draws_differ_by_seed() {
        let p = Population::default();
        let base = Scenario::paper();
        let mut latencies = Vec::new();
        for seed in 0..200 {
            let s = p.scenario_for(&base, seed);
            s.validate().expect("a drawn vehicle's scenario is valid");
            let l = s.mocap_link.latency_s;
            assert!((p.mocap_latency_s[0]..=p.mocap_latency_s[1]).contains(&l));
            let n = s.mocap_noise.position_std_m;
            assert!((p.mocap_position_std_m[0]..=p.mocap_position_std_m[1]).contains(&n));
            assert!(s.mass_properties.enabled && s.actuator_dynamics.enabled);
            latencies.push(l);
        }
        let spread = latencies.iter().copied().fold(0.0, f64::max)
            - latencies.iter().copied().fold(1.0, f64::min);
        assert!(spread > 0.8 * (p.mocap_latency_s[1] - p.mocap_latency_s[0]));
        assert_eq!(p.scenario_for(&base, 7), p.scenario_for(&base, 7));
    }

    #[test]
    fn a_described_vehicle_is_the_one_the_plant_draws() {
        let p = Population::default();
        let base = Scenario::paper();
        let nominal = VehicleParams::bee_plus_plus();
        let d = p.describe(&nominal, &base, 42);
        let plant =
            sim::plant::Plant::new(&nominal, &p.scenario_for(&base, 42), 42).expect("valid");
        assert!((d.mass_mg - plant.truth().vehicle.mass_kg * 1e6).abs() < 1e-9);
        assert_eq!(d.torque_bias_nm, plant.truth().torque_bias_nm);
        assert!(d.lift_gain_rel.iter().all(|r| (0.79..=1.21).contains(r)));
    }
}
