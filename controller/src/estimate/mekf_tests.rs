//! Unit tests of the MEKF's lifecycle, input rejection, replay and snapshots.

use std::collections::VecDeque;

use super::*;
use crate::estimate::kalman::propagated;
use crate::estimate::model::{ConstantRate, Dynamic};
use crate::estimate::params::Params;
use crate::math::quat::from_euler_zyx;
use crate::math::rng::Rng;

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
    a.attitude == b.attitude
        && a.rate_rad_s == b.rate_rad_s
        && a.horizon_covariance == b.horizon_covariance
        && a.horizon_back == b.horizon_back
        && a.history == b.history
        && a.status == b.status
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
    let at_capture = *on_time.covariance();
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
    let dp = (late.current_covariance(&vp_replay) - on_time.covariance()).amax();
    assert!(dp < 1e-12 * on_time.covariance().amax(), "ΔP = {dp}");
    // `covariance()` is P at the fusion horizon: the on-time posterior at the capture time.
    assert!((late.horizon_age_s() - 8.0 * DT_S).abs() < 1e-15);
    let dp = (late.covariance() - at_capture).amax();
    assert!(dp < 1e-12 * at_capture.amax(), "ΔP = {dp}");
    assert!(!late.health().latency_beyond_buffer);
}

/// The replay scheme this filter replaced, kept as the reference for its exactness: every
/// buffered tick holds the full estimate (nominal state and P); a frame is fused into the
/// buffered estimate nearest its capture time and state *and covariance* are re-propagated
/// through every later tick to now. Valid for a running filter fed frames in capture order.
struct FullReplay {
    vp: ValidParams<Dynamic>,
    now: Estimate,
    /// (estimate at the start of the step, torque, dt), newest last.
    ticks: VecDeque<(Estimate, Vec3, f64)>,
    last_fused_back: usize,
}

impl FullReplay {
    fn predict(&mut self, torque: &Vec3) {
        if self.ticks.len() == HISTORY_CAPACITY {
            self.ticks.pop_front();
        }
        self.ticks.push_back((self.now, *torque, DT_S));
        self.now = propagated(&self.vp, &self.now, torque, DT_S).unwrap();
        self.last_fused_back += 1;
    }

    /// The estimate `back` ticks before now.
    fn at(&self, back: usize) -> Estimate {
        if back == 0 {
            self.now
        } else {
            self.ticks[self.ticks.len() - back].0
        }
    }

    fn update(&mut self, q_m: &Quat, age_s: f64) -> UpdateOutcome {
        let reachable = self.ticks.len().min(self.last_fused_back);
        let (mut back, mut back_age_s) = (0, 0.0);
        for k in 1..=reachable {
            let older_age_s = back_age_s + self.ticks[self.ticks.len() - k].2;
            if (older_age_s - age_s).abs() >= (age_s - back_age_s).abs() {
                break;
            }
            (back, back_age_s) = (k, older_age_s);
        }
        let prior = self.at(back);
        let q_m = Quat::new_unchecked(q_m.into_inner() / q_m.coords.norm());
        let q_at = q_m * exp_map(&(prior.rate_rad_s * (age_s - back_age_s)));
        let vp = &self.vp;
        match corrected(&prior, &q_at, vp.meas_cov(), vp.params().gate_chi2) {
            Correction::Accepted { nis, posterior } => {
                self.last_fused_back = back;
                let mut est = posterior;
                for b in (0..back).rev() {
                    let i = self.ticks.len() - 1 - b;
                    self.ticks[i].0 = est;
                    let (_, torque, dt_s) = self.ticks[i];
                    est = propagated(vp, &est, &torque, dt_s).unwrap();
                }
                self.now = est;
                UpdateOutcome::Accepted { nis }
            }
            Correction::Rejected { nis } => UpdateOutcome::RejectedByGate { nis },
            Correction::SingularInnovation => UpdateOutcome::CovarianceReset,
        }
    }
}

/// The current estimate of `f` recomputed from its fusion horizon by full prediction steps
/// (nominal state and covariance together) through its buffered inputs.
fn repropagated_from_horizon(vp: &ValidParams<Dynamic>, f: &BodyRateFilter) -> Estimate {
    let (attitude, rate_rad_s) = f.nominal_at(f.horizon());
    let mut est = Estimate {
        attitude,
        rate_rad_s,
        covariance: f.horizon_covariance,
    };
    for k in (0..f.horizon_back).rev() {
        let s = f.history.back(k);
        est = propagated(vp, &est, &s.input, s.dt_s).unwrap();
    }
    est
}

#[test]
fn delayed_horizon_replay_equals_the_full_replay_it_replaced() {
    // A model-consistent truth flown with the filter's own nominal dynamics; a 500 Hz mocap,
    // on time during warm-up (0.1 s), then with a latency varying between 6 and 9 ticks plus a
    // sub-tick part, and a 50 ms dropout (longer than the buffer, so `predict` pushes the
    // horizon forward).
    const WARM_UP_TICKS: usize = 200;
    let vp = params(LatencyMode::Replay);
    let mut rng = Rng::new(11);
    let torque = |k: usize| {
        let t = k as f64 * DT_S;
        Vec3::new((13.0 * t).sin(), (17.0 * t).cos(), (7.0 * t).sin()) * 5e-8
    };
    let (mut q_true, mut w_true) = (q0(), Vec3::new(2.0, -1.0, 0.5));
    let mut f = BodyRateFilter::new();
    let mut reference: Option<FullReplay> = None;
    // Frames in flight: (arrival tick, age at arrival, measured attitude), in capture order.
    let mut pending: VecDeque<(usize, f64, Quat)> = VecDeque::new();
    let (mut fused, mut deepest_horizon) = (0, 0);
    for k in 0..3000 {
        let frame = k / TICKS_PER_SAMPLE;
        if k % TICKS_PER_SAMPLE == 0 && !(400..425).contains(&frame) {
            let q_m = q_true * exp_map(&rng.normal3(vp.params().sigma_meas_rad));
            if k <= WARM_UP_TICKS {
                pending.push_back((k, 0.0, q_m));
            } else {
                let latency_ticks = 6 + (frame * 7) % 4;
                let age_s = (latency_ticks as f64 + 0.3 * (frame % 3) as f64) * DT_S;
                pending.push_back((k + latency_ticks, age_s, q_m));
            }
        }
        while pending.front().is_some_and(|p| p.0 == k) {
            let (_, age_s, q_m) = pending.pop_front().unwrap();
            let outcome = f.update(&vp, &q_m, age_s);
            if let Some(r) = &mut reference {
                assert_eq!(outcome, r.update(&q_m, age_s), "tick {k}");
                fused += 1;
            }
        }
        if k == WARM_UP_TICKS {
            // Start the reference from the running filter, just after an on-time frame.
            assert!(f.is_running());
            assert_eq!(f.horizon_back, 0);
            reference = Some(FullReplay {
                vp,
                now: Estimate {
                    attitude: f.attitude,
                    rate_rad_s: f.rate_rad_s,
                    covariance: f.horizon_covariance,
                },
                ticks: VecDeque::new(),
                last_fused_back: 0,
            });
        }
        deepest_horizon = deepest_horizon.max(f.horizon_back);
        if let Some(r) = &reference {
            // The current nominal state (re-propagated without covariance) and P, recomputed
            // from the horizon by full steps: identical, as the nominal step ignores P...
            let full = repropagated_from_horizon(&vp, &f);
            assert_eq!(full.attitude, f.attitude(), "tick {k}");
            assert_eq!(full.rate_rad_s, f.rate_rad_s(), "tick {k}");
            assert_eq!(full.covariance, f.current_covariance(&vp), "tick {k}");
            // ... and the full replay's estimate now and at the horizon: the same operations in
            // the same order, so equal to the last bit.
            assert_eq!(r.now.attitude, f.attitude(), "tick {k}");
            assert_eq!(r.now.rate_rad_s, f.rate_rad_s(), "tick {k}");
            assert_eq!(r.now.covariance, full.covariance, "tick {k}");
            assert_eq!(&r.at(f.horizon_back).covariance, f.covariance(), "tick {k}");
        }
        let tau = torque(k);
        f.predict(&vp, &tau, DT_S);
        if let Some(r) = &mut reference {
            r.predict(&tau);
        }
        (q_true, w_true) = propagated_nominal(&vp, &q_true, &w_true, &tau, DT_S).unwrap();
    }
    let h = f.health();
    assert!(fused > 600, "{fused}");
    assert_eq!(
        deepest_horizon, HISTORY_CAPACITY,
        "the dropout filled the buffer"
    );
    assert!(h.latency_fallbacks == 0 && h.reinitialisations == 0 && h.covariance_resets == 0);
    assert!(h.gate_rejections < 3, "{h:?}");
}

#[test]
fn replay_of_on_time_frames_and_mode_switches_equal_the_uncompensated_filter() {
    // With age-0 frames every latency mode fuses at now; a filter switched between the modes
    // at random (so its horizon is brought back to now by a non-`Replay` call) must stay
    // bit-for-bit the plain `None` filter.
    let modes = [
        params(LatencyMode::None),
        params(LatencyMode::Extrapolate),
        params(LatencyMode::Replay),
    ];
    let vp_none = modes[0];
    let (mut plain, mut switched) = (running(&vp_none), running(&vp_none));
    let mut rng = Rng::new(5);
    let pick = |rng: &mut Rng| &modes[(rng.next_u64() % 3) as usize];
    for k in 0..400 {
        if k % TICKS_PER_SAMPLE == 0 {
            let q_m = q0() * exp_map(&rng.normal3(3e-3));
            let vp = *pick(&mut rng);
            assert_eq!(
                plain.update(&vp_none, &q_m, 0.0),
                switched.update(&vp, &q_m, 0.0)
            );
        }
        let torque = Vec3::new(2e-8, -1e-8, 3e-8) * (k as f64 * 0.05).sin();
        let vp = *pick(&mut rng);
        plain.predict(&vp_none, &torque, DT_S);
        switched.predict(&vp, &torque, DT_S);
        assert_eq!(plain.attitude(), switched.attitude(), "tick {k}");
        assert_eq!(plain.rate_rad_s(), switched.rate_rad_s());
        assert_eq!(plain.covariance(), &switched.current_covariance(&vp_none));
        if switched.horizon_back == 0 {
            assert_eq!(plain.covariance(), switched.covariance());
        }
    }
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
