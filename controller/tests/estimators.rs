//! Physics and consistency tests of `controller::estimate` (SPEC §4, §8 items 5, 6 and 9): the
//! MEKF Jacobian, NEES consistency, gating, latency compensation, quaternion sign invariance, the
//! benchmark D(s) filter and property tests of the covariance.

#[path = "estimators/truth.rs"]
mod truth;

#[path = "estimators/derivative.rs"]
mod derivative;
#[path = "estimators/properties.rs"]
mod properties;

use std::f64::consts::PI;

use controller::estimate::{
    BodyRateFilter, ConstantRate, Dynamic, LatencyMode, Mat6, Params, PreparedModel, ProcessModel,
    UpdateOutcome, ValidParams, Vec6,
};
use controller::math::quat::{exp_map, log_map, negate};
use controller::math::rng::Rng;
use controller::math::{Mat3, Quat, Vec3};
use controller::vehicle::VehicleParams;
use truth::{DT_S, TICKS_PER_FRAME, Truth, euler_rate, rk4};

// ---------------------------------------------------------------------------------------------
// (a) SPEC §8.5: the analytic F matches finite differences of the error-state dynamics.
// ---------------------------------------------------------------------------------------------

/// The error state `[log(q̂* ⊗ q); ω − ω̂]`.
fn error_between(q_hat: &Quat, w_hat: &Vec3, q: &Quat, w: &Vec3) -> Vec6 {
    let dtheta = log_map(&(q_hat.inverse() * q));
    let dw = w - w_hat;
    Vec6::new(dtheta.x, dtheta.y, dtheta.z, dw.x, dw.y, dw.z)
}

/// `δẋ` at error `dx` about the nominal `(q̂, ω̂)`, by central differences in time of nominal and
/// perturbed trajectories that both follow the true nonlinear dynamics `rate_dot`.
fn error_rate(q_hat: &Quat, w_hat: &Vec3, dx: &Vec6, rate_dot: &dyn Fn(&Vec3) -> Vec3) -> Vec6 {
    let h = 1e-5;
    let q = q_hat * exp_map(&dx.fixed_rows::<3>(0).into_owned());
    let w = w_hat + dx.fixed_rows::<3>(3);
    let at = |h: f64| {
        let (qh, wh) = rk4(q_hat, w_hat, h, rate_dot);
        let (qt, wt) = rk4(&q, &w, h, rate_dot);
        error_between(&qh, &wh, &qt, &wt)
    };
    (at(h) - at(-h)) / (2.0 * h)
}

fn finite_difference_jacobian(
    q_hat: &Quat,
    w_hat: &Vec3,
    rate_dot: &dyn Fn(&Vec3) -> Vec3,
) -> Mat6 {
    let eps = 1e-4;
    let mut f = Mat6::zeros();
    for j in 0..6 {
        let mut e = Vec6::zeros();
        e[j] = eps;
        let col = (error_rate(q_hat, w_hat, &e, rate_dot)
            - error_rate(q_hat, w_hat, &(-e), rate_dot))
            / (2.0 * eps);
        f.set_column(j, &col);
    }
    f
}

fn relative_error(a: &Mat6, reference: &Mat6) -> f64 {
    (a - reference).norm() / reference.norm()
}

#[test]
fn dynamic_model_jacobian_matches_finite_differences() {
    // A full (non-diagonal) inertia and a fast tumble exercise every term of F.
    let j = Mat3::new(2.2, 0.1, -0.05, 0.1, 2.0, 0.08, -0.05, 0.08, 1.6) * 1e-9;
    let torque = Vec3::new(3e-8, -2e-8, 1e-8);
    let model = Dynamic {
        inertia_kg_m2: j,
        sigma_torque_nm_sqrt_s: 2.2e-8,
    }
    .prepare()
    .unwrap();
    let j_inv = j.try_inverse().unwrap();
    let rate_dot = |w: &Vec3| euler_rate(&j, &j_inv, w, &torque);
    let q_hat = exp_map(&Vec3::new(0.4, -0.9, 2.0));
    for w_hat in [Vec3::new(3.0, -2.0, 5.0), Vec3::new(-8.0, 1.0, 0.5)] {
        let analytic = model.jacobian(&w_hat, &torque);
        let numeric = finite_difference_jacobian(&q_hat, &w_hat, &rate_dot);
        let err = relative_error(&analytic, &numeric);
        println!("dynamic F, ω̂ = {w_hat:?}: relative error {err:.2e}");
        assert!(err < 1e-3, "relative error {err}");
        // The comparison has teeth: the rate block alone is a few percent of ‖F‖.
        let mut no_gyro = analytic;
        no_gyro.fixed_view_mut::<3, 3>(3, 3).fill(0.0);
        assert!(relative_error(&no_gyro, &numeric) > 1e-2);
    }
}

#[test]
fn constant_rate_model_jacobian_matches_finite_differences() {
    let model = ConstantRate::default().prepare().unwrap();
    let rate_dot = |_: &Vec3| Vec3::zeros();
    let q_hat = exp_map(&Vec3::new(-1.0, 0.3, 0.2));
    let w_hat = Vec3::new(4.0, 6.0, -3.0);
    let analytic = model.jacobian(&w_hat, &());
    let numeric = finite_difference_jacobian(&q_hat, &w_hat, &rate_dot);
    let err = relative_error(&analytic, &numeric);
    println!("constant-rate F: relative error {err:.2e}");
    assert!(err < 1e-3, "relative error {err}");
    let mut wrong_sign = analytic;
    wrong_sign.fixed_view_mut::<3, 3>(0, 0).neg_mut();
    assert!(relative_error(&wrong_sign, &numeric) > 0.5);
}

// ---------------------------------------------------------------------------------------------
// A flight: the synthetic truth, its mocap (500 Hz, optional latency) and one body-rate filter.
// ---------------------------------------------------------------------------------------------

fn body_params(latency: LatencyMode) -> ValidParams<Dynamic> {
    Params {
        latency,
        ..Params::<Dynamic>::default()
    }
    .validate()
    .expect("default parameters are valid")
}

/// A truth consistent with the default filter model (σ_τ scaled by `torque_noise_scale`, σ_θw,
/// initial rate spread of P₀) and a commanded torque of J × 30 rad/s² sinusoids.
fn consistent_truth(seed: u64, torque_noise_scale: f64) -> Truth {
    let p = Params::<Dynamic>::default();
    Truth::new(
        seed,
        VehicleParams::bee_plus_plus().inertia_kg_m2(),
        p.model.sigma_torque_nm_sqrt_s * torque_noise_scale,
        p.sigma_theta_w_rad_sqrt_s,
        p.init_sigma_rate_rad_s,
        30.0,
    )
}

#[derive(Clone)]
struct Flight {
    vp: ValidParams<Dynamic>,
    truth: Truth,
    filter: BodyRateFilter,
    tick: usize,
    latency_ticks: usize,
    pending: [Option<(usize, Quat)>; 8],
}

impl Flight {
    fn new(vp: &ValidParams<Dynamic>, truth: Truth, latency_ticks: usize) -> Self {
        Self {
            vp: *vp,
            truth,
            filter: BodyRateFilter::new(),
            tick: 0,
            latency_ticks,
            pending: [None; 8],
        }
    }

    /// Captures a frame on frame ticks; fuses the frame arriving now, with its true age.
    fn deliver(&mut self) -> Option<UpdateOutcome> {
        if self.tick.is_multiple_of(TICKS_PER_FRAME) {
            let slot = (self.tick / TICKS_PER_FRAME) % self.pending.len();
            self.pending[slot] = Some((
                self.tick,
                self.truth.measure(self.vp.params().sigma_meas_rad),
            ));
        }
        let mut outcome = None;
        for frame in &mut self.pending {
            if let Some((captured, q_m)) = *frame
                && captured + self.latency_ticks == self.tick
            {
                let age_s = (self.tick - captured) as f64 * DT_S;
                outcome = Some(self.filter.update(&self.vp, &q_m, age_s));
                *frame = None;
            }
        }
        outcome
    }

    fn torque(&self, tick: usize) -> Vec3 {
        self.truth.commanded_torque(tick as f64 * DT_S)
    }

    /// Predicts the filter and steps the truth by one control tick.
    fn advance(&mut self) {
        let torque = self.torque(self.tick);
        self.filter.predict(&self.vp, &torque, DT_S);
        self.truth.step(&torque);
        self.tick += 1;
    }

    /// Runs `ticks` ticks; `observe` sees each tick after its update and before its predict.
    fn run(&mut self, ticks: usize, observe: &mut dyn FnMut(&Self)) {
        for _ in 0..ticks {
            self.deliver();
            observe(self);
            self.advance();
        }
    }

    fn error(&self) -> Vec6 {
        let f = &self.filter;
        error_between(&f.attitude(), &f.rate_rad_s(), &self.truth.q, &self.truth.w)
    }
}

fn weighted(e: &Vec6, p: &Mat6, from: usize) -> f64 {
    let (e3, p3) = (e.fixed_rows::<3>(from), p.fixed_view::<3, 3>(from, from));
    e3.dot(
        &p3.into_owned()
            .cholesky()
            .expect("P block is SPD")
            .solve(&e3.into_owned()),
    )
}

/// Mean NEES (total, attitude block, rate block) of the current estimate against its current
/// covariance over `runs` flights of 0.4 s, sampled every tick over t ∈ [0.1, 0.4) s. (With
/// `Replay`, `covariance()` is P at the fusion horizon, the capture time of the last frame;
/// `current_covariance` is P of the current estimate.)
fn mean_nees(vp: &ValidParams<Dynamic>, runs: u64, latency_ticks: usize) -> (f64, f64, f64) {
    let (mut total, mut att, mut rate, mut n) = (0.0, 0.0, 0.0, 0.0);
    for run in 0..runs {
        let mut flight = Flight::new(vp, consistent_truth(1000 + run, 1.0), latency_ticks);
        flight.run(800, &mut |fl| {
            if fl.tick >= 200 {
                let (e, p) = (fl.error(), &fl.filter.current_covariance(&fl.vp));
                total += e.dot(&p.cholesky().expect("P is SPD").solve(&e));
                att += weighted(&e, p, 0);
                rate += weighted(&e, p, 3);
                n += 1.0;
            }
        });
    }
    (total / n, att / n, rate / n)
}

// ---------------------------------------------------------------------------------------------
// (b) SPEC §8.6: NEES consistency.
// ---------------------------------------------------------------------------------------------

#[test]
fn mekf_nees_averages_six_over_200_monte_carlo_runs() {
    let (total, att, rate) = mean_nees(&body_params(LatencyMode::None), 200, 0);
    println!("mean NEES {total:.3} (attitude {att:.3}, rate {rate:.3}); expected 6 (3 + 3)");
    assert!((total - 6.0).abs() < 1.0, "mean NEES {total}");
    // Tighter than SPEC's ±1: the mean over 120 000 correlated samples has σ ≈ 0.03.
    assert!((total - 6.0).abs() < 0.3, "mean NEES {total}");
    assert!(
        (att - 3.0).abs() < 0.2 && (rate - 3.0).abs() < 0.2,
        "{att} {rate}"
    );
}

#[test]
fn replay_filter_stays_consistent_with_4ms_latency() {
    let (total, att, rate) = mean_nees(&body_params(LatencyMode::Replay), 100, 8);
    println!("replay, 4 ms: mean NEES {total:.3} (attitude {att:.3}, rate {rate:.3})");
    assert!((total - 6.0).abs() < 0.4, "mean NEES {total}");
}

#[test]
fn uncompensated_latency_makes_the_filter_overconfident() {
    let (total, ..) = mean_nees(&body_params(LatencyMode::None), 50, 8);
    println!("no compensation, 4 ms: mean NEES {total:.3}");
    assert!(total > 10.0, "mean NEES {total}");
}

// ---------------------------------------------------------------------------------------------
// (c) SPEC §8.6: a 180° outlier is rejected by the gate.
// ---------------------------------------------------------------------------------------------

#[test]
fn a_180_degree_flipped_measurement_is_rejected_and_changes_nothing() {
    let vp = body_params(LatencyMode::Replay);
    let mut flight = Flight::new(&vp, consistent_truth(5, 1.0), 8);
    flight.run(400, &mut |_| {});
    assert!(flight.filter.is_running());
    let mut twin = flight.clone();
    let flip = flight.truth.q * exp_map(&(Vec3::new(0.3, -1.0, 0.5).normalize() * PI));
    let outcome = flight.filter.update(&vp, &flip, 8.0 * DT_S);
    let UpdateOutcome::RejectedByGate { nis } = outcome else {
        panic!("{outcome:?}")
    };
    println!("180° flip: NIS {nis:.3e} vs gate {}", vp.params().gate_chi2);
    assert!(nis > 1e4);
    assert_eq!(
        flight.filter.attitude().coords,
        twin.filter.attitude().coords
    );
    assert_eq!(flight.filter.rate_rad_s(), twin.filter.rate_rad_s());
    assert_eq!(flight.filter.covariance(), twin.filter.covariance());
    assert_eq!(
        flight.filter.current_covariance(&vp),
        twin.filter.current_covariance(&vp)
    );
    assert!(flight.filter.health().innovation_rejected);
    assert_eq!(flight.filter.health().gate_rejections, 1);
    // Nothing hidden changed either (replay buffer, counters of consecutive samples): the two
    // filters go on to produce identical estimates from identical data, all of it accepted.
    let accepted_before = flight.filter.health().accepted_updates;
    for _ in 0..400 {
        assert_eq!(flight.deliver(), twin.deliver());
        flight.advance();
        twin.advance();
        assert_eq!(
            flight.filter.attitude().coords,
            twin.filter.attitude().coords
        );
    }
    assert_eq!(flight.filter.covariance(), twin.filter.covariance());
    assert_eq!(
        flight.filter.health().accepted_updates,
        accepted_before + 100
    );
    assert_eq!(flight.filter.health().gate_rejections, 1);
}

// ---------------------------------------------------------------------------------------------
// (d) SPEC §8.9: latency compensation.
// ---------------------------------------------------------------------------------------------

#[test]
fn replay_equals_the_on_time_filter_predicted_over_the_latency() {
    // The best any estimator can do with 4-ms-old frames is the zero-latency posterior at the
    // capture time, predicted to now with the known torques. Replay must be exactly that: its
    // fusion horizon (`covariance()`, and the state the gate and gain see) is the on-time
    // filter at the capture time of the last fused frame, and its current estimate (and
    // `current_covariance`) is that posterior predicted to now.
    let truth = consistent_truth(21, 1.0);
    let mut on_time = Flight::new(&body_params(LatencyMode::None), truth.clone(), 0);
    let mut late = Flight::new(&body_params(LatencyMode::Replay), truth, 8);
    // On-time filters after their tick's update, newest last: past[past.len() − 1 − k] is k
    // ticks before now.
    let mut past: std::collections::VecDeque<BodyRateFilter> = std::collections::VecDeque::new();
    let (mut worst_angle, mut worst_rate, mut worst_horizon) = (0.0_f64, 0.0_f64, 0.0_f64);
    for tick in 0..1600 {
        on_time.deliver();
        late.deliver();
        past.push_back(on_time.filter.clone());
        if past.len() > 12 {
            past.pop_front();
        }
        if tick >= 1000 {
            // The horizon is the last fused capture: 8 to 11 ticks back.
            let horizon_ticks = 8 + tick % TICKS_PER_FRAME;
            let horizon_age_s = late.filter.horizon_age_s();
            assert!(
                (horizon_age_s - horizon_ticks as f64 * DT_S).abs() < 1e-12,
                "tick {tick}: horizon {horizon_age_s} s"
            );
            let at_capture = &past[past.len() - 1 - horizon_ticks];
            let dp = (at_capture.covariance() - late.filter.covariance()).amax();
            worst_horizon = worst_horizon.max(dp / at_capture.covariance().amax());
            let mut predicted = past[past.len() - 9].clone();
            for k in tick - 8..tick {
                predicted.predict(&on_time.vp, &on_time.torque(k), DT_S);
            }
            worst_angle = worst_angle.max(predicted.attitude().angle_to(&late.filter.attitude()));
            worst_rate = worst_rate.max((predicted.rate_rad_s() - late.filter.rate_rad_s()).norm());
            let now = late.filter.current_covariance(&late.vp);
            let dp = (predicted.covariance() - now).amax();
            assert!(
                dp < 1e-9 * predicted.covariance().amax(),
                "tick {tick}: ΔP {dp}"
            );
        }
        on_time.advance();
        late.advance();
    }
    println!(
        "replay vs on-time-and-predicted: {worst_angle:.1e} rad, {worst_rate:.1e} rad/s; \
         horizon P vs on-time P at capture: {worst_horizon:.1e} (relative)"
    );
    assert!(
        worst_angle < 1e-10 && worst_rate < 1e-8,
        "{worst_angle} {worst_rate}"
    );
    assert!(worst_horizon < 1e-12, "{worst_horizon}");
}

/// Steady-state RMS error norms, attitude (rad) and rate (rad/s), over t ∈ [0.2, 1.0) s.
fn steady_rms(latency: LatencyMode, latency_ticks: usize, unmodelled_scale: f64) -> (f64, f64) {
    let (mut sa, mut sr, mut n) = (0.0, 0.0, 0.0);
    for run in 0..10 {
        let truth = consistent_truth(77 + run, unmodelled_scale);
        let mut flight = Flight::new(&body_params(latency), truth, latency_ticks);
        flight.run(2000, &mut |fl| {
            if fl.tick >= 400 {
                let e = fl.error();
                sa += e.fixed_rows::<3>(0).norm_squared();
                sr += e.fixed_rows::<3>(3).norm_squared();
                n += 1.0;
            }
        });
    }
    ((sa / n).sqrt(), (sr / n).sqrt())
}

#[test]
fn with_4ms_latency_replay_keeps_rate_accuracy_and_no_compensation_is_worse() {
    // Default filter (σ_α = 10 rad·s⁻¹·⁵, tuned to cover unmodelled torque) flying a truth whose
    // unmodelled torque is 20 % of that design value; the commanded torque is known.
    let scale = 0.2;
    let zero = steady_rms(LatencyMode::Replay, 0, scale);
    let replay = steady_rms(LatencyMode::Replay, 8, scale);
    let extrapolate = steady_rms(LatencyMode::Extrapolate, 8, scale);
    let none = steady_rms(LatencyMode::None, 8, scale);
    for (name, (a, r)) in [
        ("replay", replay),
        ("extrapolate", extrapolate),
        ("none", none),
    ] {
        println!(
            "4 ms {name}: attitude {:.2} mrad ({:.3}×), rate {r:.3} rad/s ({:.3}×); zero latency {:.2} mrad, {:.3} rad/s",
            a * 1e3,
            a / zero.0,
            r / zero.1,
            zero.0 * 1e3,
            zero.1
        );
    }
    assert!(
        replay.1 < 1.10 * zero.1,
        "rate: replay {} vs zero {}",
        replay.1,
        zero.1
    );
    // Attitude now = attitude at capture + L·δω: the delayed frame cannot carry that
    // information, so even the exact replay (test above) pays ≈ 1.5× here; it is the floor.
    assert!(
        replay.0 < 1.6 * zero.0,
        "attitude: replay {} vs zero {}",
        replay.0,
        zero.0
    );
    assert!(replay.0 < extrapolate.0 && replay.1 < extrapolate.1);
    assert!(
        extrapolate.1 > 1.2 * replay.1,
        "extrapolation inflates the rate error"
    );
    assert!(
        none.0 > 2.0 * replay.0 && none.0 > 3.0 * zero.0,
        "uncompensated attitude"
    );
}

// ---------------------------------------------------------------------------------------------
// (e) SPEC §8.4: q and −q are the same measurement.
// ---------------------------------------------------------------------------------------------

#[test]
fn quaternion_and_its_negative_give_identical_updates() {
    let vp = body_params(LatencyMode::Replay);
    let mut truth = consistent_truth(9, 1.0);
    let (mut plain, mut signed) = (BodyRateFilter::new(), BodyRateFilter::new());
    let mut coin = Rng::new(3);
    let mut negated = 0;
    for tick in 0..2000 {
        if tick % TICKS_PER_FRAME == 0 {
            let q_m = truth.measure(vp.params().sigma_meas_rad);
            let q_sent = if coin.bernoulli(0.5) {
                negated += 1;
                negate(&q_m)
            } else {
                q_m
            };
            assert_eq!(
                plain.update(&vp, &q_m, 0.0),
                signed.update(&vp, &q_sent, 0.0)
            );
            assert_eq!(
                plain.attitude().coords,
                signed.attitude().coords,
                "tick {tick}"
            );
            assert_eq!(plain.rate_rad_s(), signed.rate_rad_s());
            assert_eq!(plain.covariance(), signed.covariance());
            assert_eq!(
                plain.current_covariance(&vp),
                signed.current_covariance(&vp)
            );
        }
        let torque = truth.commanded_torque(tick as f64 * DT_S);
        plain.predict(&vp, &torque, DT_S);
        signed.predict(&vp, &torque, DT_S);
        truth.step(&torque);
    }
    assert!(negated > 200 && plain.is_running());
}
