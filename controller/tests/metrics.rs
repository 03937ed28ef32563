//! Metrics of SPEC §6.2–6.3 against hand-computed values: RMS, ESD (N − 1), the Euler-angle σ
//! with yaw unwrapping, the vibration metric ν and the percentage reductions of the paper.

use std::f64::consts::PI;

use controller::math::Vec3;
use controller::math::quat::from_euler_zyx;
use controller::metrics::{
    AngleUnwrapper, EulerStdAccumulator, MetricsError, RmsAccumulator, RunningStats, TimeWindow,
    euler_std_rad, mean_and_esd, mean_and_esd_per_axis, percent_reduction,
    percent_reduction_per_axis, report_cm_from_m, report_cm3_from_m, report_deg_from_rad,
    report_deg3_from_rad, rms, rms_per_axis, rms_per_axis_in_window, unwrap_angles_rad,
    vibration_nu_from_runs_rad, vibration_nu_rad,
};
use proptest::prelude::*;

fn v(x: f64, y: f64, z: f64) -> Vec3 {
    Vec3::new(x, y, z)
}

#[test]
fn rms_of_3_and_4_is_sqrt_12_5() {
    assert!((rms(&[3.0, 4.0]).expect("two samples") - 12.5_f64.sqrt()).abs() < 1e-15);
    let per_axis = rms_per_axis(&[v(3.0, 1.0, -2.0), v(4.0, -1.0, 0.0)]).expect("two");
    assert!((per_axis - v(12.5_f64.sqrt(), 1.0, 2.0_f64.sqrt())).norm() < 1e-15);
    assert_eq!(rms(&[]), Err(MetricsError::Empty { what: "rms" }));
}

#[test]
fn rms_in_a_window_counts_only_samples_in_start_inclusive_end_exclusive() {
    let times = [0.0, 1.0, 2.0, 3.0];
    let errors = [
        v(100.0, 0.0, 0.0),
        v(3.0, 0.0, 1.0),
        v(4.0, 0.0, 1.0),
        v(100.0, 0.0, 0.0),
    ];
    let window = TimeWindow::new(1.0, 3.0).expect("valid");
    let r = rms_per_axis_in_window(&times, &errors, window).expect("two samples in");
    assert!((r - v(12.5_f64.sqrt(), 0.0, 1.0)).norm() < 1e-15);

    let mut acc = RmsAccumulator::with_window(window);
    for (t, e) in times.iter().zip(&errors) {
        acc.push(*t, e);
    }
    acc.push(2.5, &v(f64::NAN, 0.0, 0.0));
    assert_eq!((acc.count(), acc.skipped_non_finite()), (2, 1));
    assert_eq!(acc.rms(), Some(r), "streaming and slice RMS agree");
    acc.reset();
    assert_eq!(acc.rms(), None);

    assert!(matches!(
        rms_per_axis_in_window(&times[..3], &errors, window),
        Err(MetricsError::LengthMismatch {
            times: 3,
            values: 4
        })
    ));
    let late = TimeWindow::new(10.0, 20.0).expect("valid");
    assert!(matches!(
        rms_per_axis_in_window(&times, &errors, late),
        Err(MetricsError::Empty { .. })
    ));
    assert!(TimeWindow::new(2.0, 2.0).is_err() && TimeWindow::new(0.0, f64::INFINITY).is_err());
}

#[test]
fn esd_of_1_2_3_4_uses_n_minus_1_and_is_1_2909944() {
    let s = mean_and_esd(&[1.0, 2.0, 3.0, 4.0]).expect("four runs");
    assert!((s.mean - 2.5).abs() < 1e-15);
    // √(5/3) with N − 1 = 3; the population value √(5/4) = 1.118 would be wrong.
    let esd = s.esd.expect("N > 1");
    assert!((esd - 1.290_994_448_735_805_6).abs() < 1e-15, "{esd}");
    assert_eq!(s.runs, 4);
}

#[test]
fn esd_of_a_single_run_is_none() {
    let s = mean_and_esd(&[2.32]).expect("one run");
    assert_eq!((s.mean, s.esd, s.runs), (2.32, None, 1));
    assert_eq!(
        mean_and_esd_per_axis(&[v(1.0, 2.0, 3.0)]).expect("one").esd,
        None
    );
    assert!(mean_and_esd(&[]).is_err() && mean_and_esd(&[1.0, f64::NAN]).is_err());
}

#[test]
fn per_axis_mean_and_esd_match_hand_values() {
    let runs = [v(1.0, 10.0, 0.5), v(2.0, 10.0, 1.5), v(3.0, 10.0, 1.0)];
    let s = mean_and_esd_per_axis(&runs).expect("three runs");
    assert!((s.mean - v(2.0, 10.0, 1.0)).norm() < 1e-15);
    // Σ(x − x̄)² = 2, 0, 0.5 over N − 1 = 2.
    assert!((s.esd.expect("N > 1") - v(1.0, 0.0, 0.5)).norm() < 1e-15);
}

#[test]
fn euler_std_is_the_n_minus_1_sample_std_of_each_angle() {
    let rolls = [0.1, 0.2, 0.3];
    let attitudes: Vec<_> = rolls
        .iter()
        .map(|&r| from_euler_zyx(r, -0.05, 0.7))
        .collect();
    let sigma = euler_std_rad(&attitudes).expect("three attitudes");
    assert!((sigma - v(0.1, 0.0, 0.0)).norm() < 1e-12, "{sigma:?}");
    assert!(matches!(
        euler_std_rad(&attitudes[..1]),
        Err(MetricsError::TooFewSamples {
            count: 1,
            required: 2,
            ..
        })
    ));
}

#[test]
fn yaw_crossing_plus_minus_pi_is_unwrapped_and_does_not_inflate_sigma() {
    let yaws = [PI - 0.01, -PI + 0.01, PI - 0.02, -PI + 0.02];
    let attitudes: Vec<_> = yaws.iter().map(|&y| from_euler_zyx(0.0, 0.0, y)).collect();
    let sigma = euler_std_rad(&attitudes).expect("four attitudes");
    // Unwrapped: π ∓ 0.01, π ∓ 0.02 → Σ(ψ − ψ̄)² = 1e-3, σ = √(1e-3/3); wrapped it would be ≈ 3.6.
    assert!(
        (sigma.z - (1e-3_f64 / 3.0).sqrt()).abs() < 1e-9,
        "{}",
        sigma.z
    );
    let mut acc = EulerStdAccumulator::new();
    for q in &attitudes {
        acc.push(q);
    }
    assert_eq!(acc.std_rad(), Some(sigma));
    assert!((acc.mean_rad().expect("non-empty").z - PI).abs() < 1e-9);

    let unwrapped = unwrap_angles_rad(&[3.1, -3.1, -3.0, 3.1]);
    let tau = std::f64::consts::TAU;
    let want = [3.1, -3.1 + tau, -3.0 + tau, 3.1];
    for (u, w) in unwrapped.iter().zip(want) {
        assert!((u - w).abs() < 1e-12, "{unwrapped:?}");
    }
    let mut u = AngleUnwrapper::new();
    let many_turns: Vec<f64> = (0..40)
        .map(|i| u.unwrap_angle((0.5 * f64::from(i)).sin().atan2((0.5 * f64::from(i)).cos())))
        .collect();
    assert!(
        (many_turns[39] - 0.5 * 39.0).abs() < 1e-9,
        "keeps counting turns"
    );
}

#[test]
fn vibration_nu_is_the_mean_over_runs_of_each_runs_sigma() {
    let nu = vibration_nu_rad(&[v(1.0, 2.0, 3.0), v(3.0, 4.0, 5.0)]).expect("two runs");
    assert!((nu - v(2.0, 3.0, 4.0)).norm() < 1e-15);
    // From attitudes: run 1 rolls 0.1/0.2/0.3 (σ 0.1), run 2 rolls 0/0.3 (σ 0.3/√2).
    let run1: Vec<_> = [0.1, 0.2, 0.3]
        .iter()
        .map(|&r| from_euler_zyx(r, 0.0, 0.0))
        .collect();
    let run2: Vec<_> = [0.0, 0.3]
        .iter()
        .map(|&r| from_euler_zyx(r, 0.0, 0.0))
        .collect();
    let nu = vibration_nu_from_runs_rad(&[&run1, &run2]).expect("two runs");
    let want = 0.5 * (0.1 + 0.3 / 2.0_f64.sqrt());
    assert!((nu.x - want).abs() < 1e-12 && nu.y.abs() < 1e-12 && nu.z.abs() < 1e-12);
    assert!(vibration_nu_rad(&[]).is_err());
}

#[test]
fn percent_reduction_reproduces_the_papers_hover_and_circle_claims() {
    // SPEC §6.3, hover: benchmark 2.74/1.54/0.20 cm vs MRAC 2.32/0.87/0.13 cm → 15.3/43.5/35 %.
    let hover = percent_reduction_per_axis(&v(2.74, 1.54, 0.20), &v(2.32, 0.87, 0.13))
        .expect("non-zero benchmark");
    assert!(
        (hover - v(15.328_467, 43.506_494, 35.0)).norm() < 1e-5,
        "{hover:?}"
    );
    // Circle n3: 0.35 → 0.25 cm is 28.57 % (the paper truncates it to 28 %).
    assert!((percent_reduction(0.35, 0.25).expect("ok") - 28.571_428_6).abs() < 1e-6);
    assert!(
        percent_reduction(2.0, 3.0).expect("ok") < 0.0,
        "worse is a negative reduction"
    );
    assert_eq!(
        percent_reduction(0.0, 1.0),
        Err(MetricsError::InvalidBenchmark { value: 0.0 })
    );
}

#[test]
fn report_conversions_are_to_cm_and_degrees() {
    assert!((report_cm_from_m(0.0232) - 2.32).abs() < 1e-12);
    assert!((report_cm3_from_m(&v(0.01, 0.02, 0.03)) - v(1.0, 2.0, 3.0)).norm() < 1e-12);
    assert!((report_deg_from_rad(PI) - 180.0).abs() < 1e-12);
    assert!((report_deg3_from_rad(&v(PI / 2.0, 0.0, -PI)) - v(90.0, 0.0, -180.0)).norm() < 1e-12);
}

proptest! {
    #[test]
    fn streaming_welford_matches_the_two_pass_esd(xs in prop::collection::vec(-1e3f64..1e3, 2..200)) {
        let mut w = RunningStats::new();
        for &x in &xs {
            w.push(x);
        }
        let two_pass = mean_and_esd(&xs).expect("N ≥ 2");
        let esd = two_pass.esd.expect("N ≥ 2");
        prop_assert!((w.mean().expect("non-empty") - two_pass.mean).abs() < 1e-9);
        prop_assert!((w.sample_std().expect("N ≥ 2") - esd).abs() < 1e-9 * esd.max(1.0));
    }

    #[test]
    fn rms_is_at_least_the_mean_absolute_value(xs in prop::collection::vec(-1.0f64..1.0, 1..100)) {
        let mean_abs = xs.iter().map(|x| x.abs()).sum::<f64>() / xs.len() as f64;
        prop_assert!(rms(&xs).expect("non-empty") >= mean_abs - 1e-15);
    }
}
