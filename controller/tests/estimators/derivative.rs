//! (f) The benchmark low-pass derivative D(s) = λs/(s + λ) (SPEC §4.1).

use controller::estimate::{
    DerivativeParams, Discretisation, QuaternionRate, SampleOutcome, ValidDerivativeParams,
    VectorDerivative,
};
use controller::math::quat::exp_map;
use controller::math::rng::Rng;
use controller::math::{Quat, Vec3};

/// Mocap sample interval, s (500 Hz).
const T_S: f64 = 2e-3;
const LAMBDA_RAD_S: f64 = 125.0;

fn params(discretisation: Discretisation) -> ValidDerivativeParams {
    DerivativeParams {
        lambda_rad_s: LAMBDA_RAD_S,
        discretisation,
    }
    .validate()
    .expect("λ > 0 is valid")
}

/// The ramp slope each discretisation reports, as a multiple of the true slope.
fn expected_ramp_gain(d: Discretisation) -> f64 {
    let lt = LAMBDA_RAD_S * T_S;
    match d {
        Discretisation::Zoh => lt / (1.0 - (-lt).exp()),
        _ => 1.0,
    }
}

const ALL: [Discretisation; 4] = [
    Discretisation::BackwardEuler,
    Discretisation::Tustin,
    Discretisation::Zoh,
    Discretisation::RampInvariant,
];

#[test]
fn derivative_of_a_ramp_converges_to_its_slope() {
    let slope = Vec3::new(0.1, -0.2, 0.05); // m/s
    for d in ALL {
        let p = params(d);
        let mut f = VectorDerivative::new();
        for k in 0..200 {
            let t = f64::from(k) * T_S;
            f.push(&p, &(Vec3::new(0.3, 0.1, 0.02) + slope * t), t);
        }
        let gain = expected_ramp_gain(d);
        let err = (f.output() - slope * gain).norm() / slope.norm();
        println!("{d:?}: ramp slope × {:.4}", f.output().x / slope.x);
        assert!(err < 1e-9, "{d:?}: {} vs {}", f.output(), slope * gain);
    }
    // The step-invariant form over-reads a sampled ramp by λT/(1 − e^{−λT}) − 1 ≈ 13 %.
    assert!(expected_ramp_gain(Discretisation::Zoh) > 1.12);
}

#[test]
fn step_response_area_is_the_dc_gain_of_the_derivative() {
    // ∫ D(step) dt = the step height for an exact derivative: Σ y_k T over the response.
    for d in ALL {
        let p = params(d);
        let mut f = VectorDerivative::new();
        f.push(&p, &Vec3::zeros(), -T_S);
        let mut area = 0.0;
        for k in 0..400 {
            f.push(&p, &Vec3::new(2.0, 0.0, 0.0), f64::from(k) * T_S);
            area += f.output().x * T_S;
        }
        let expected = 2.0 * expected_ramp_gain(d);
        assert!(
            (area - expected).abs() < 1e-9,
            "{d:?}: area {area} vs {expected}"
        );
    }
}

#[test]
fn quaternion_path_recovers_a_constant_body_rate() {
    let p = DerivativeParams::attitude_default().validate().unwrap();
    let q0 = exp_map(&Vec3::new(0.2, -0.4, 1.0));
    for w in [Vec3::new(1.5, -2.0, 0.7), Vec3::new(8.0, 3.0, -5.0)] {
        let mut f = QuaternionRate::new();
        for k in 0..150 {
            let t = f64::from(k) * T_S;
            f.push(&p, &(q0 * exp_map(&(w * t))), t);
        }
        let rel = (f.rate_rad_s() - w).norm() / w.norm();
        println!("|ω| = {:.2} rad/s: relative error {rel:.2e}", w.norm());
        // Lag 1/λ + T/2 rotates q̇_f against q by |ω|·6 ms: error ≈ (|ω|·6 ms)²/2 ≲ 0.4 %.
        assert!(rel < 5e-3, "{} vs {w}", f.rate_rad_s());
    }
}

#[test]
fn output_is_held_between_mocap_samples_at_the_2khz_loop() {
    let p = DerivativeParams::attitude_default().validate().unwrap();
    let w = Vec3::new(0.0, 3.0, 0.0);
    let (mut at_500_hz, mut at_2_khz, mut naive) = (
        QuaternionRate::new(),
        QuaternionRate::new(),
        QuaternionRate::new(),
    );
    let (mut held_range, mut naive_range) = ((f64::MAX, f64::MIN), (f64::MAX, f64::MIN));
    let widen = |r: &mut (f64, f64), x: f64| *r = (r.0.min(x), r.1.max(x));
    for tick in 0..800_u32 {
        let capture = f64::from(tick / 4) * T_S; // the latest mocap frame's capture time
        let q = exp_map(&(w * capture));
        if tick % 4 == 0 {
            at_500_hz.push(&p, &q, capture);
        }
        let outcome = at_2_khz.push(&p, &q, capture);
        let expected = match tick {
            0 => SampleOutcome::First,
            _ if tick % 4 == 0 => SampleOutcome::Updated,
            _ => SampleOutcome::Held,
        };
        assert_eq!(outcome, expected, "tick {tick}");
        assert_eq!(at_2_khz.rate_rad_s(), at_500_hz.rate_rad_s(), "tick {tick}");
        // The pitfall: the same staircase differentiated with the 2 kHz tick time.
        naive.push(&p, &q, f64::from(tick) * 0.5e-3);
        if tick >= 400 {
            widen(&mut held_range, at_2_khz.rate_rad_s().y);
            widen(&mut naive_range, naive.rate_rad_s().y);
        }
    }
    let (held_ripple, naive_ripple) = (held_range.1 - held_range.0, naive_range.1 - naive_range.0);
    println!(
        "2 kHz loop: held ripple {held_ripple:.2e} rad/s, naive ripple {naive_ripple:.3} rad/s"
    );
    assert!((at_2_khz.rate_rad_s() - w).norm() < 0.01 * w.norm());
    assert!(held_ripple < 1e-6, "held output still moves: {held_ripple}");
    assert!(
        naive_ripple > 0.1 * w.norm(),
        "the staircase ripples: {naive_ripple}"
    );
}

#[test]
fn position_noise_gives_the_spec_velocity_noise() {
    // SPEC §4.1: 0.1 mm white position noise at 500 Hz through λ = 125 rad/s gives ≈ 1.1 cm/s.
    // Backward Euler exactly: σ_v = σ λ c √(2/(1 + c)), c = 1/(1 + λT).
    let p = DerivativeParams::position_default().validate().unwrap();
    let mut f = VectorDerivative::new();
    let mut rng = Rng::new(11);
    let (mut sum_sq, mut n) = (0.0, 0.0);
    for k in 0..40_000 {
        f.push(&p, &rng.normal3(1e-4), f64::from(k) * T_S);
        if k > 100 {
            sum_sq += f.output().norm_squared() / 3.0;
            n += 1.0;
        }
    }
    let sigma_v = (sum_sq / n).sqrt();
    let c = 1.0 / (1.0 + LAMBDA_RAD_S * T_S);
    let expected = 1e-4 * LAMBDA_RAD_S * c * (2.0 / (1.0 + c)).sqrt();
    println!(
        "σ_v = {:.3} cm/s (analytic {:.3} cm/s)",
        sigma_v * 100.0,
        expected * 100.0
    );
    assert!(
        (sigma_v / expected - 1.0).abs() < 0.02,
        "{sigma_v} vs {expected}"
    );
    assert!((sigma_v - 0.011).abs() < 0.001);
}

#[test]
fn rate_filter_snapshot_resumes_identically() {
    // The held state survives serde and continues identically.
    let p = DerivativeParams::attitude_default().validate().unwrap();
    let mut f = QuaternionRate::new();
    let w = Vec3::new(1.0, 0.0, -1.0);
    for k in 0..10 {
        f.push(
            &p,
            &exp_map(&(w * (f64::from(k) * T_S))),
            f64::from(k) * T_S,
        );
    }
    let mut g: QuaternionRate = serde_json::from_value(serde_json::to_value(f).unwrap()).unwrap();
    let q: Quat = exp_map(&(w * (10.0 * T_S)));
    assert_eq!(f.push(&p, &q, 10.0 * T_S), g.push(&p, &q, 10.0 * T_S));
    assert_eq!(f.rate_rad_s(), g.rate_rad_s());
}
