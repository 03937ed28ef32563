//! D11, the drifting body torque: a long run of the process has the configured variance and
//! correlation time, and the plant applies it scaled by thrust/weight like the D3 bias.

use controller::math::Vec3;
use controller::math::rng::Rng;
use controller::vehicle::VehicleParams;
use sim::plant::Plant;
use sim::plant::torque_drift::TorqueDriftModel;
use sim::scenario::{Scenario, TorqueDriftConfig};

/// Sample variance per axis and the autocorrelation of axis `axis` at lags of 1 and 2 τ_c, from
/// `steps` ticks of `dt_s` (the exact discretisation makes the statistics independent of dt).
fn statistics(config: &TorqueDriftConfig, dt_s: f64, steps: usize) -> (Vec3, [f64; 3], [f64; 3]) {
    let mut model = TorqueDriftModel::new(config, Rng::new(11));
    let mut xs: Vec<Vec3> = Vec::with_capacity(steps);
    for _ in 0..steps {
        model.advance(dt_s);
        xs.push(model.torque_nm());
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<Vec3>() / n;
    let var = xs
        .iter()
        .map(|x| (x - mean).component_mul(&(x - mean)))
        .sum::<Vec3>()
        / (n - 1.0);
    let lag = |k: usize, axis: usize| {
        let m = xs.len() - k;
        let c: f64 = (0..m)
            .map(|i| (xs[i][axis] - mean[axis]) * (xs[i + k][axis] - mean[axis]))
            .sum::<f64>()
            / m as f64;
        c / var[axis]
    };
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "a positive number of ticks far below usize::MAX"
    )]
    let tau_ticks = (config.correlation_time_s / dt_s).round() as usize;
    let r1 = [lag(tau_ticks, 0), lag(tau_ticks, 1), lag(tau_ticks, 2)];
    let r2 = [
        lag(2 * tau_ticks, 0),
        lag(2 * tau_ticks, 1),
        lag(2 * tau_ticks, 2),
    ];
    (var, r1, r2)
}

#[test]
fn a_long_run_has_the_configured_variance_and_correlation_time() {
    let config = TorqueDriftConfig {
        enabled: true,
        ..TorqueDriftConfig::default()
    };
    // 20 000 s = 4 000 correlation times of 5 s: the variance estimate's relative standard
    // error is √(2 τ_c / T) ≈ 2.2 %, the lag-τ_c autocorrelation's about 1.5 %.
    let (var, r1, r2) = statistics(&config, 5e-3, 4_000_000);
    for axis in 0..3 {
        let expected = config.std_nm[axis] * config.std_nm[axis];
        let rel = var[axis] / expected - 1.0;
        assert!(rel.abs() < 0.08, "axis {axis}: variance off by {rel}");
        // OU: ρ(τ_c) = e⁻¹ = 0.368, ρ(2 τ_c) = e⁻² = 0.135.
        assert!(
            (r1[axis] - (-1.0f64).exp()).abs() < 0.04,
            "axis {axis}: ρ(τ_c) = {}",
            r1[axis]
        );
        assert!(
            (r2[axis] - (-2.0f64).exp()).abs() < 0.04,
            "axis {axis}: ρ(2τ_c) = {}",
            r2[axis]
        );
    }
}

#[test]
fn a_disabled_drift_is_zero_and_the_plant_applies_it_scaled_by_thrust() {
    let model = TorqueDriftModel::new(&TorqueDriftConfig::default(), Rng::new(3));
    assert!(model.torque_nm().norm() < 1e-30);

    let mut scenario = Scenario::calm();
    scenario.torque_drift.enabled = true;
    let vehicle = VehicleParams::bee_plus_plus();
    let mut plant = Plant::new(&vehicle, &scenario, 5).expect("valid");
    let drift = plant.drift_torque_nm();
    assert!(
        drift.norm() > 1e-9,
        "the stationary start draws a torque: {drift}"
    );
    // On the ground with the wings off there is no thrust, so no misalignment torque.
    plant.step(&[0.0; 4], 5e-4);
    assert!(plant.wrench().disturbance_torque_nm.norm() < 1e-15);
    // At the nominal hover drive the torque is the drift times thrust/weight.
    let v = sim::plant::nominal_hover_voltage_v(&vehicle);
    for _ in 0..400 {
        plant.step(&[v; 4], 5e-4);
    }
    let w = plant.wrench();
    // Calm: no ground effect, so the thrust is the actuators'.
    let scale = w.thrust_n / plant.truth().weight_n();
    assert!((scale - 1.0).abs() < 0.2, "near hover thrust: {scale}");
    let expected = plant.drift_torque_nm() * scale;
    let got = w.disturbance_torque_nm;
    assert!(
        (got - expected).norm() < 1e-3 * expected.norm(),
        "got {got}, expected {expected}"
    );
}

#[test]
fn the_take_off_placement_is_drawn_per_seed_within_its_clip() {
    let mut scenario = Scenario::calm();
    scenario.takeoff.enabled = true;
    let vehicle = VehicleParams::bee_plus_plus();
    let limit = 2.5 * scenario.takeoff.placement_std_m;
    let mut spread = 0.0_f64;
    for seed in 0..50 {
        let p = Plant::new(&vehicle, &scenario, seed).expect("valid");
        let r = p.state().position_m;
        assert!(
            r.x.abs() <= limit && r.y.abs() <= limit && r.z.abs() < 1e-15,
            "{r}"
        );
        assert_eq!(r, p.truth().placement_m);
        spread = spread.max(r.x.abs());
    }
    assert!(
        spread > scenario.takeoff.placement_std_m,
        "the draws spread: {spread}"
    );
}
