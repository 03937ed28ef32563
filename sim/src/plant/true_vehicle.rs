//! The true vehicle of one simulated flight: the nominal Bee++ (SPEC §1.1) perturbed by the
//! per-flight draws of SPEC §5 — D3 torque bias and lift offsets, D4 actuator map
//! (`M_true = S (I + E) S⁻¹ M`, SPEC §1.3), gains and drift, D5 mass and inertia, D6 vibration
//! axes and phases, D9 per-wing τ_act, D7 body-frame definition error, the take-off placement.
//!
//! Every disturbance draws from its own [`Rng::fork`] stream of the flight seed, so enabling,
//! disabling or resizing one disturbance never changes the draws of another. A disabled
//! disturbance leaves the nominal value.

use nalgebra::Matrix4;
use serde::{Deserialize, Serialize};

use crate::scenario::Scenario;
use controller::math::quat::exp_map;
use controller::math::rng::Rng;
use controller::math::{GRAVITY_M_S2, Mat3, Quat, Vec3};
use controller::vehicle::{VehicleParams, WING_COUNT};

/// Stream numbers of the per-flight draws (arguments of [`Rng::fork`] on the flight seed).
pub mod streams {
    /// D2 wind process.
    pub const WIND: u64 = 2;
    /// D3 torque bias and lift offsets.
    pub const BIAS: u64 = 3;
    /// D4 actuator map, gains and drift.
    pub const ACTUATOR_MAP: u64 = 4;
    /// D5 mass and inertia.
    pub const MASS_PROPERTIES: u64 = 5;
    /// D6 vibration axes and phases.
    pub const VIBRATION: u64 = 6;
    /// D7 mocap noise.
    pub const MOCAP_NOISE: u64 = 7;
    /// D8 mocap latency jitter, dropouts and outliers.
    pub const MOCAP_LINK: u64 = 8;
    /// D9 per-wing actuator time constants.
    pub const ACTUATOR_DYNAMICS: u64 = 9;
    /// Reported quaternion sign.
    pub const HEMISPHERE: u64 = 11;
    /// D11 drifting torque process.
    pub const TORQUE_DRIFT: u64 = 12;
    /// Take-off placement.
    pub const PLACEMENT: u64 = 13;
}

/// D6 flapping vibration of this flight, at hover thrust.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct VibrationTruth {
    /// Torque amplitude vector at the flapping frequency f, body frame, N·m.
    pub torque_at_f_nm: Vec3,
    /// Torque amplitude vector at 2f, body frame, N·m.
    pub torque_at_2f_nm: Vec3,
    /// Force amplitude along b3 at 2f, fraction of the thrust.
    pub force_at_2f_rel_thrust: f64,
    /// Phases of the f torque, the 2f torque and the 2f force, rad.
    pub phases_rad: [f64; 3],
}

/// The drawn true vehicle of one flight (for the plant and for analysis).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthParams {
    /// True mass, principal inertia (diagonal of `inertia_kg_m2`) and initial per-wing k_L;
    /// the other fields are the nominal ones.
    pub vehicle: VehicleParams,
    /// True inertia about the CoM including products of inertia, body frame, kg·m².
    pub inertia_kg_m2: Mat3,
    /// True actuator map: lifts (N) → [f_t (N), τ1, τ2, τ3 (N·m)].
    pub mixing_matrix: Matrix4<f64>,
    /// Linear drift of each wing's k_L, fraction per s.
    pub lift_gain_drift_rel_per_s: [f64; WING_COUNT],
    /// Misalignment lift offset of each wing at and above hover lift, N.
    pub lift_offset_n: [f64; WING_COUNT],
    /// Body torque bias at hover thrust (scales with thrust/weight), body frame, N·m.
    pub torque_bias_nm: Vec3,
    /// Envelope time constant of each wing, s.
    pub actuator_time_constant_s: [f64; WING_COUNT],
    /// Flapping vibration.
    pub vibration: VibrationTruth,
    /// Mocap body-frame definition error: reported `q = q_NB ⊗ q_err`.
    pub mocap_frame_error: Quat,
    /// Where the vehicle stands before take-off (CoM on the floor), 𝒩, m.
    pub placement_m: Vec3,
}

/// A standard normal draw clipped to ±`clip`.
fn clipped_gaussian(rng: &mut Rng, clip: f64) -> f64 {
    rng.gaussian().clamp(-clip, clip)
}

/// One wing's lift-gain error, a fraction of k_L: Gaussian, clipped to the scenario's bound.
fn lift_gain_error(rng: &mut Rng, am: &crate::scenario::ActuatorMapConfig) -> f64 {
    (am.lift_gain_rel_std * clipped_gaussian(rng, 3.0))
        .clamp(-am.lift_gain_rel_max, am.lift_gain_rel_max)
}

/// A uniformly distributed unit vector.
fn random_unit(rng: &mut Rng) -> Vec3 {
    loop {
        let v = rng.normal3(1.0);
        let n = v.norm();
        if n > 1e-6 {
            return v / n;
        }
    }
}

/// Where the vehicle stands before take-off: Gaussian per horizontal axis, clipped at ±2.5 std.
fn placement(scenario: &Scenario, root: &Rng) -> Vec3 {
    let to = &scenario.takeoff;
    if !to.enabled {
        return Vec3::zeros();
    }
    let mut rng = root.fork(streams::PLACEMENT);
    let x = to.placement_std_m * clipped_gaussian(&mut rng, 2.5);
    let y = to.placement_std_m * clipped_gaussian(&mut rng, 2.5);
    Vec3::new(x, y, 0.0)
}

impl TruthParams {
    /// Draws the true vehicle of a flight from the independent streams of `root`.
    #[must_use]
    pub fn draw(nominal: &VehicleParams, scenario: &Scenario, root: &Rng) -> Self {
        let mut vehicle = *nominal;
        let mut inertia_kg_m2 = nominal.inertia_kg_m2();
        let weight_n = nominal.weight_n();
        let hover_lift_per_wing_n =
            weight_n / (WING_COUNT as f64 * nominal.wings.stroke_tilt_rad.cos());

        let mp = &scenario.mass_properties;
        if mp.enabled {
            let mut rng = root.fork(streams::MASS_PROPERTIES);
            vehicle.mass_kg = nominal.mass_kg * (1.0 + mp.mass_rel * rng.uniform(-1.0, 1.0));
            for axis in 0..3 {
                let e = mp.inertia_rel_std * clipped_gaussian(&mut rng, 2.5);
                vehicle.inertia_diag_kg_m2[axis] *= (1.0 + e).max(0.3);
            }
            let mut j = Mat3::from_diagonal(&vehicle.inertia_diag_kg_m2);
            let scale = mp.inertia_off_diagonal_rel * nominal.inertia_diag_kg_m2.x;
            for (a, b) in [(0, 1), (0, 2), (1, 2)] {
                let p = scale * rng.uniform(-1.0, 1.0);
                j[(a, b)] = p;
                j[(b, a)] = p;
            }
            // Products of inertia must keep J positive definite; drop them if they do not.
            inertia_kg_m2 = if j.cholesky().is_some() {
                j
            } else {
                Mat3::from_diagonal(&vehicle.inertia_diag_kg_m2)
            };
        }

        let mut mixing_matrix = nominal.wings.mixing_matrix();
        let mut lift_gain_drift_rel_per_s = [0.0; WING_COUNT];
        let am = &scenario.actuator_map;
        if am.enabled {
            let mut rng = root.fork(streams::ACTUATOR_MAP);
            let mut e = Matrix4::<f64>::identity();
            for v in e.iter_mut() {
                *v += am.cross_coupling_std * rng.gaussian();
            }
            let s = Matrix4::from_diagonal(&nalgebra::Vector4::new(weight_n, 1e-6, 1e-6, 1e-6));
            let s_inv =
                Matrix4::from_diagonal(&nalgebra::Vector4::new(1.0 / weight_n, 1e6, 1e6, 1e6));
            mixing_matrix = s * e * s_inv * mixing_matrix;
            for (k, nominal_k) in vehicle
                .lift_gain_n_per_v2
                .iter_mut()
                .zip(nominal.lift_gain_n_per_v2)
            {
                *k = nominal_k * (1.0 + lift_gain_error(&mut rng, am));
            }
            for d in &mut lift_gain_drift_rel_per_s {
                *d = am.lift_gain_drift_rel_per_s * rng.gaussian();
            }
            for c in 0..WING_COUNT {
                mixing_matrix[(1, c)] *= 1.0 + am.roll_authority_rel;
                mixing_matrix[(2, c)] *= 1.0 + am.pitch_authority_rel;
            }
        }

        let mut torque_bias_nm = Vec3::zeros();
        let mut lift_offset_n = [0.0; WING_COUNT];
        if scenario.bias.enabled {
            let mut rng = root.fork(streams::BIAS);
            let g = rng.normal3(1.0);
            torque_bias_nm = g.component_mul(&scenario.bias.torque_std_nm);
            for o in &mut lift_offset_n {
                *o = scenario.bias.lift_offset_rel * hover_lift_per_wing_n * rng.uniform(-1.0, 1.0);
            }
        }

        let mut actuator_time_constant_s = [nominal.actuator_time_constant_s; WING_COUNT];
        let ad = &scenario.actuator_dynamics;
        if ad.enabled && ad.time_constant_rel_std > 0.0 {
            let mut rng = root.fork(streams::ACTUATOR_DYNAMICS);
            for tau in &mut actuator_time_constant_s {
                let e = (ad.time_constant_rel_std * rng.gaussian()).clamp(-0.5, 0.5);
                *tau *= 1.0 + e;
            }
        }

        let mut vibration = VibrationTruth::default();
        let vc = &scenario.vibration;
        if vc.enabled {
            let mut rng = root.fork(streams::VIBRATION);
            vibration.torque_at_f_nm = random_unit(&mut rng) * vc.torque_at_f_nm;
            vibration.torque_at_2f_nm = random_unit(&mut rng) * vc.torque_at_2f_nm;
            vibration.force_at_2f_rel_thrust = vc.force_at_2f_rel_thrust;
            for p in &mut vibration.phases_rad {
                *p = rng.uniform(0.0, std::f64::consts::TAU);
            }
        }

        Self {
            vehicle,
            inertia_kg_m2,
            mixing_matrix,
            lift_gain_drift_rel_per_s,
            lift_offset_n,
            torque_bias_nm,
            actuator_time_constant_s,
            vibration,
            mocap_frame_error: if scenario.mocap_noise.enabled {
                exp_map(&scenario.mocap_noise.body_frame_error_rad)
            } else {
                Quat::identity()
            },
            placement_m: placement(scenario, root),
        }
    }

    /// True weight m g, N.
    #[must_use]
    pub fn weight_n(&self) -> f64 {
        self.vehicle.mass_kg * GRAVITY_M_S2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calm_truth_is_the_nominal_vehicle() {
        let nominal = VehicleParams::bee_plus_plus();
        let t = TruthParams::draw(&nominal, &Scenario::calm(), &Rng::new(9));
        assert_eq!(t.vehicle, nominal);
        assert_eq!(t.mixing_matrix, nominal.wings.mixing_matrix());
        assert_eq!(t.inertia_kg_m2, nominal.inertia_kg_m2());
        assert!(t.torque_bias_nm.norm() < 1e-30);
    }

    #[test]
    fn drawn_inertia_is_positive_definite() {
        let nominal = VehicleParams::bee_plus_plus();
        let mut s = Scenario::calm();
        s.mass_properties.enabled = true;
        s.mass_properties.inertia_off_diagonal_rel = 0.2;
        for seed in 0..200 {
            let t = TruthParams::draw(&nominal, &s, &Rng::new(seed));
            assert!(t.inertia_kg_m2.cholesky().is_some(), "seed {seed}");
            assert!((t.vehicle.mass_kg / nominal.mass_kg - 1.0).abs() <= 0.05);
        }
    }
}
