//! Unit tests of the MEKF's lifecycle, input rejection, replay and snapshots.

use super::*;
use crate::estimate::model::{ConstantRate, Dynamic};
use crate::estimate::params::Params;
use crate::math::quat::from_euler_zyx;

const DT_S: f64 = 5e-4;
/// Control ticks per mocap sample (2 kHz / 500 Hz).
const TICKS_PER_SAMPLE: usize = 4;

fn params(latency: LatencyMode) -> ValidParams<Dynamic> {
    Params {
        latency,
        ..Params::<Dynamic>::default()
    }
    .validate()
    .unwrap()
}

fn q0() -> Quat {
    from_euler_zyx(0.1, -0.2, 0.3)
}

fn flipped(q: &Quat) -> Quat {
    q * exp_map(&Vec3::new(std::f64::consts::PI, 0.0, 0.0))
}

/// A filter fed noise-free samples of a stationary body at `q0` until it is running.
fn running(vp: &ValidParams<Dynamic>) -> BodyRateFilter {
    let mut f = BodyRateFilter::new();
    while !f.is_running() {
        f.update(vp, &q0(), 0.0);
        for _ in 0..TICKS_PER_SAMPLE {
            f.predict(vp, &Vec3::zeros(), DT_S);
        }
    }
    f
}

fn same_estimate(a: &BodyRateFilter, b: &BodyRateFilter) -> bool {
    a.estimate == b.estimate && a.history == b.history && a.status == b.status
}

#[test]
fn first_sample_seeds_and_running_needs_ten_consistent_samples() {
    let vp = params(LatencyMode::None);
    let mut f = BodyRateFilter::new();
    assert_eq!(
        f.predict(&vp, &Vec3::zeros(), DT_S),
        PredictOutcome::NotInitialised
    );
    assert!(f.health().not_initialised);
    assert_eq!(
        f.update(&vp, &q0(), 0.0),
        UpdateOutcome::Initialising { valid_samples: 1 }
    );
    assert!((f.attitude().coords - q0().coords).amax() < 1e-15);
    assert_eq!(f.rate_rad_s(), Vec3::zeros());
    assert_eq!(f.covariance(), vp.initial_cov());
    for n in 2..=10 {
        f.predict(&vp, &Vec3::zeros(), DT_S);
        let outcome = f.update(&vp, &q0(), 0.0);
        if n < 10 {
            assert_eq!(outcome, UpdateOutcome::Initialising { valid_samples: n });
            assert!(!f.is_running());
        } else {
            assert!(
                matches!(outcome, UpdateOutcome::Accepted { .. }),
                "{outcome:?}"
            );
        }
    }
    assert_eq!(f.status(), Status::Running);
    assert!(!f.health().not_initialised);
    assert_eq!(f.health().accepted_updates, 9);
}

#[test]
fn seed_takes_the_non_negative_scalar_representative() {
    let vp = params(LatencyMode::None);
    let mut f = BodyRateFilter::new();
    f.update(&vp, &negate(&q0()), 0.0);
    assert!(f.attitude().w > 0.0);
    assert!((f.attitude().coords - q0().coords).amax() < 1e-15);
}

#[test]
fn warmup_gate_rejection_reseeds_from_the_rejected_sample() {
    let vp = params(LatencyMode::None);
    let mut f = BodyRateFilter::new();
    f.update(&vp, &flipped(&q0()), 0.0); // a bad seed
    f.predict(&vp, &Vec3::zeros(), DT_S);
    assert_eq!(
        f.update(&vp, &q0(), 0.0),
        UpdateOutcome::Initialising { valid_samples: 1 }
    );
    assert!(f.attitude().angle_to(&q0()) < 1e-12);
    assert_eq!(f.health().warmup_restarts, 1);
    for n in 2..=vp.params().warmup_samples {
        f.predict(&vp, &Vec3::zeros(), DT_S);
        f.update(&vp, &q0(), 0.0);
        assert_eq!(f.is_running(), n == vp.params().warmup_samples);
    }
    assert!(f.attitude().angle_to(&q0()) < 1e-9);
}

#[test]
fn invalid_measurements_are_rejected_without_touching_the_state() {
    let vp = params(LatencyMode::Replay);
    let mut f = running(&vp);
    let before = f.clone();
    let nan = Quat::new_unchecked(nalgebra::Quaternion::new(f64::NAN, 0.0, 0.0, 0.0));
    assert_eq!(f.update(&vp, &nan, 0.0), UpdateOutcome::RejectedNonFinite);
    assert_eq!(
        f.update(&vp, &q0(), f64::INFINITY),
        UpdateOutcome::RejectedNonFinite
    );
    let long = Quat::new_unchecked(q0().into_inner() * 1.01);
    assert_eq!(f.update(&vp, &long, 0.0), UpdateOutcome::RejectedInvalid);
    assert_eq!(f.update(&vp, &q0(), -1e-3), UpdateOutcome::RejectedInvalid);
    assert!(same_estimate(&f, &before));
    assert!(f.health().input_rejected);
    assert_eq!(f.health().input_rejections, 4);
}

#[test]
fn non_finite_torque_propagates_with_zero_torque_and_is_flagged() {
    let vp = params(LatencyMode::Replay);
    let (mut a, mut b) = (running(&vp), running(&vp));
    let nan_torque = Vec3::new(f64::NAN, 0.0, 0.0);
    assert_eq!(
        a.predict(&vp, &nan_torque, DT_S),
        PredictOutcome::PropagatedWithoutInput
    );
    assert_eq!(
        b.predict(&vp, &Vec3::zeros(), DT_S),
        PredictOutcome::Propagated
    );
    assert!(same_estimate(&a, &b));
    assert!(a.health().input_rejected && !b.health().input_rejected);
}

#[test]
fn invalid_dt_changes_nothing() {
    let vp = params(LatencyMode::Replay);
    let mut f = running(&vp);
    let before = f.clone();
    for dt in [0.0, -DT_S, f64::NAN, f64::INFINITY] {
        assert_eq!(
            f.predict(&vp, &Vec3::zeros(), dt),
            PredictOutcome::RejectedInvalidDt
        );
    }
    assert!(same_estimate(&f, &before));
}

#[test]
fn a_duplicate_capture_is_not_fused_twice() {
    let vp = params(LatencyMode::Replay);
    let mut f = running(&vp);
    assert!(matches!(
        f.update(&vp, &q0(), 1e-3),
        UpdateOutcome::Accepted { .. }
    ));
    assert_eq!(
        f.update(&vp, &q0(), 1e-3),
        UpdateOutcome::RejectedOutOfOrder
    );
    assert_eq!(
        f.update(&vp, &q0(), 2e-3),
        UpdateOutcome::RejectedOutOfOrder
    );
    f.predict(&vp, &Vec3::zeros(), DT_S);
    assert!(matches!(
        f.update(&vp, &q0(), 1e-3),
        UpdateOutcome::Accepted { .. }
    ));
    assert_eq!(f.health().out_of_order_rejections, 2);
}

#[test]
fn replaying_a_late_sample_equals_fusing_it_on_time() {
    let (vp_none, vp_replay) = (params(LatencyMode::None), params(LatencyMode::Replay));
    let mut on_time = running(&vp_none);
    let mut late = running(&vp_replay);
    let torque = |k: usize| Vec3::new(3e-8, -2e-8, 1e-8) * (k as f64 * 0.7).sin();
    let q_m = q0() * exp_map(&Vec3::new(4e-3, -3e-3, 2e-3));
    assert!(matches!(
        on_time.update(&vp_none, &q_m, 0.0),
        UpdateOutcome::Accepted { .. }
    ));
    for k in 0..8 {
        on_time.predict(&vp_none, &torque(k), DT_S);
        late.predict(&vp_replay, &torque(k), DT_S);
    }
    assert!(matches!(
        late.update(&vp_replay, &q_m, 8.0 * DT_S),
        UpdateOutcome::Accepted { .. }
    ));
    assert!(late.attitude().angle_to(&on_time.attitude()) < 1e-12);
    assert!((late.rate_rad_s() - on_time.rate_rad_s()).norm() < 1e-10);
    let dp = (late.covariance() - on_time.covariance()).amax();
    assert!(dp < 1e-12 * on_time.covariance().amax(), "ΔP = {dp}");
    assert!(!late.health().latency_beyond_buffer);
}

#[test]
fn age_beyond_the_buffer_falls_back_to_extrapolation_and_is_flagged() {
    let vp = params(LatencyMode::Replay);
    let coasted = || {
        let mut f = running(&vp);
        for _ in 0..200 {
            f.predict(&vp, &Vec3::zeros(), DT_S);
        }
        f
    };
    let buffer_s = crate::estimate::HISTORY_CAPACITY as f64 * DT_S;
    let mut f = coasted();
    assert!(matches!(
        f.update(&vp, &q0(), buffer_s - DT_S),
        UpdateOutcome::Accepted { .. }
    ));
    assert!(!f.health().latency_beyond_buffer);
    let mut g = coasted();
    assert!(matches!(
        g.update(&vp, &q0(), buffer_s + 2e-3),
        UpdateOutcome::Accepted { .. }
    ));
    assert!(g.health().latency_beyond_buffer);
    assert_eq!(g.health().latency_fallbacks, 1);
}

#[test]
fn persistent_gate_rejections_reseed_after_the_limit() {
    let vp = params(LatencyMode::None);
    let mut f = running(&vp);
    let bad = flipped(&q0());
    for k in 1..vp.params().reinit_after_rejections {
        assert!(
            matches!(
                f.update(&vp, &bad, 0.0),
                UpdateOutcome::RejectedByGate { .. }
            ),
            "{k}"
        );
        f.predict(&vp, &Vec3::zeros(), DT_S);
    }
    assert_eq!(
        f.update(&vp, &bad, 0.0),
        UpdateOutcome::Initialising { valid_samples: 1 }
    );
    assert!(f.health().reinitialised);
    assert_eq!(f.health().reinitialisations, 1);
    assert!(f.attitude().angle_to(&bad) < 1e-12);
}

#[test]
fn flags_last_one_tick_and_counters_accumulate() {
    let vp = params(LatencyMode::None);
    let mut f = running(&vp);
    assert!(matches!(
        f.update(&vp, &flipped(&q0()), 0.0),
        UpdateOutcome::RejectedByGate { .. }
    ));
    assert!(f.health().innovation_rejected);
    f.predict(&vp, &Vec3::zeros(), DT_S);
    assert!(!f.health().innovation_rejected);
    assert_eq!(f.health().gate_rejections, 1);
    assert_eq!(f.health().consecutive_gate_rejections, 1);
    f.update(&vp, &q0(), 0.0);
    assert_eq!(f.health().consecutive_gate_rejections, 0);
    f.reset();
    assert_eq!(f.status(), Status::Uninitialised);
    assert_eq!(f.health().gate_rejections, 1);
}

#[test]
fn a_json_snapshot_resumes_bit_for_bit() {
    let vp = params(LatencyMode::Replay);
    let mut f = running(&vp);
    let torque = |k: usize| Vec3::new(2e-8, 1e-8, -1e-8) * (k as f64 * 0.3).cos();
    for k in 0..40 {
        f.predict(&vp, &torque(k), DT_S);
    }
    // Through a JSON value, not text: serde_json's text parser may round floats by one ulp
    // unless its `float_roundtrip` feature is enabled.
    let mut g: BodyRateFilter = serde_json::from_value(serde_json::to_value(&f).unwrap()).unwrap();
    for k in 40..80 {
        if k % TICKS_PER_SAMPLE == 0 {
            let q = q0() * exp_map(&Vec3::new(1e-3, 0.0, -1e-3));
            assert_eq!(f.update(&vp, &q, 4e-3), g.update(&vp, &q, 4e-3));
        }
        f.predict(&vp, &torque(k), DT_S);
        g.predict(&vp, &torque(k), DT_S);
    }
    assert!(same_estimate(&f, &g));
    assert_eq!(f.health(), g.health());
}

#[test]
fn desired_rate_filter_locks_onto_a_constant_rate() {
    let vp = Params::<ConstantRate>::default().validate().unwrap();
    let mut f = DesiredRateFilter::new();
    let w = Vec3::new(1.5, -2.0, 0.7);
    for k in 0..1000 {
        let t = k as f64 * DT_S;
        if k % TICKS_PER_SAMPLE == 0 {
            f.update(&vp, &(q0() * exp_map(&(w * t))), 0.0);
        }
        f.predict(&vp, &(), DT_S);
    }
    assert!(f.is_running());
    assert!((f.rate_rad_s() - w).norm() < 1e-3, "{}", f.rate_rad_s());
}
