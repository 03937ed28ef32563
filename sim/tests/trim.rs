//! The hover trim calibration (SPEC §1.3 step 5): what it finds, what it fixes, what it refuses.

use controller::flight::{FlightConfig, Mode, PositionController};
use controller::math::quat::euler_zyx;
use controller::trajectory::Trajectory;
use sim::plant::Plant;
use sim::scenario::Scenario;
use sim::simulation::{FlightPlan, fly};
use sim::trim::{TrimError, TrimPlan, calibrate_hover};

/// Only the per-wing lift-gain errors of D4, 15 % std: the calibration should find them.
fn gain_errors_only() -> Scenario {
    let mut s = Scenario::calm();
    s.actuator_map.enabled = true;
    s.actuator_map.cross_coupling_std = 0.0;
    s.actuator_map.lift_gain_rel_std = 0.15;
    s.actuator_map.lift_gain_drift_rel_per_s = 0.0;
    s
}

#[test]
fn hover_trim_recovers_each_wings_true_lift_gain() {
    let config = FlightConfig::paper();
    let scenario = gain_errors_only();
    for seed in [3, 1003] {
        let truth = *Plant::new(&config.vehicle, &scenario, seed)
            .expect("valid scenario")
            .truth();
        let trim = calibrate_hover(&config, &scenario, seed, &TrimPlan::default())
            .expect("the calibration hover flies");
        let nominal = config.mixer.lift_gain_n_per_v2;
        let true_gain = truth.vehicle.lift_gain_n_per_v2;
        // The draw is far from nominal on some wing, so returning the nominal gains would fail.
        let worst = (0..4)
            .map(|i| (true_gain[i] / nominal[i] - 1.0).abs())
            .fold(0.0, f64::max);
        assert!(worst > 0.05, "seed {seed}: draw too close to nominal");
        for (i, (found, truth)) in trim.lift_gain_n_per_v2.iter().zip(true_gain).enumerate() {
            let ratio = found / truth;
            assert!(
                (ratio - 1.0).abs() < 0.02,
                "seed {seed}, wing {}: calibrated/true = {ratio}",
                i + 1
            );
        }
    }
}

/// The paper scenario with its standing torques only: without the D11 drift, which no trim can
/// remove.
fn standing_torques_only() -> Scenario {
    let mut s = Scenario::paper();
    s.torque_drift.enabled = false;
    s
}

/// Mean |yaw| (rad) and mean |τ_z| (N·m) over the hover window of a paper hover on seed 1003.
fn yaw_offset_and_torque(config: FlightConfig) -> (f64, f64) {
    let plan = FlightPlan::paper(Trajectory::paper_hover(), 8.0);
    let benchmark = Mode {
        controller: PositionController::Benchmark,
        ..Mode::PAPER
    };
    let mut samples = Vec::new();
    let times = fly(
        config,
        benchmark,
        &plan,
        &standing_torques_only(),
        1003,
        |s| {
            samples.push((
                s.flight.time_s,
                euler_zyx(&s.truth.attitude).z.abs(),
                s.flight.torque_nm.z.abs(),
            ));
        },
    )
    .expect("the hover flies");
    let window: Vec<_> = samples
        .iter()
        .filter(|(t, _, _)| *t >= times.window_start_s && *t <= times.window_end_s)
        .collect();
    let n = window.len() as f64;
    (
        window.iter().map(|w| w.1).sum::<f64>() / n,
        window.iter().map(|w| w.2).sum::<f64>() / n,
    )
}

#[test]
fn a_trimmed_vehicle_hovers_on_its_yaw_setpoint_where_the_untrimmed_one_holds_an_offset() {
    let config = FlightConfig::paper();
    let trim = calibrate_hover(
        &config,
        &standing_torques_only(),
        1003,
        &TrimPlan::default(),
    )
    .expect("the calibration hover flies");
    let (yaw_untrimmed, tau_untrimmed) = yaw_offset_and_torque(config.clone());
    let (yaw_trimmed, tau_trimmed) = yaw_offset_and_torque(trim.applied_to(config));
    // Untrimmed, the P-only yaw law holds the wings' yaw torque with a standing offset.
    assert!(yaw_untrimmed > 20f64.to_radians(), "{yaw_untrimmed}");
    assert!(tau_untrimmed > 0.25e-6, "{tau_untrimmed}");
    assert!(yaw_trimmed < 3f64.to_radians(), "{yaw_trimmed}");
    assert!(tau_trimmed < 0.1e-6, "{tau_trimmed}");
}

#[test]
fn a_trim_plan_that_cannot_be_flown_is_refused_by_name() {
    let config = FlightConfig::paper();
    let plan = TrimPlan {
        average_s: 6.0,
        hover_s: 5.0,
        ..TrimPlan::default()
    };
    let err = calibrate_hover(&config, &Scenario::calm(), 1, &plan).unwrap_err();
    assert!(matches!(err, TrimError::Plan(_)));
    assert!(err.to_string().contains("average_s"), "{err}");
}

#[test]
fn a_calibrated_gain_outside_the_tolerance_is_refused_with_its_wing() {
    let config = FlightConfig::paper();
    let plan = TrimPlan {
        gain_tolerance_rel: 0.01,
        ..TrimPlan::default()
    };
    let err = calibrate_hover(&config, &gain_errors_only(), 3, &plan).unwrap_err();
    let TrimError::Implausible { wing, ratio, .. } = err else {
        panic!("expected an implausible gain, got {err}");
    };
    assert!((1..=4).contains(&wing));
    assert!((ratio - 1.0).abs() > 0.01);
    assert!(err.to_string().contains(&format!("wing {wing}")));
}

#[test]
fn a_hard_to_fly_vehicle_fails_the_first_calibration_and_is_trimmed_gently() {
    // Seed 1028 of the `paper` scenario: a wing 20 % weak whose balanced hover needs 240 of its
    // 250 V (the study's hardest circle seed).
    let config = FlightConfig::paper();
    let scenario = Scenario::paper();
    let seed = 1028;
    let first_only = TrimPlan {
        gentle: None,
        ..TrimPlan::default()
    };
    let refused = calibrate_hover(&config, &scenario, seed, &first_only)
        .expect_err("the untrimmed take-off saturates the weak wing");
    assert!(matches!(refused, TrimError::Flight(_)), "{refused}");
    let trim = calibrate_hover(&config, &scenario, seed, &TrimPlan::default())
        .expect("the gentle calibration hover flies");
    let truth = *Plant::new(&config.vehicle, &scenario, seed)
        .expect("valid scenario")
        .truth();
    let nominal = config.mixer.lift_gain_n_per_v2;
    let weakest = (0..4)
        .map(|i| truth.vehicle.lift_gain_n_per_v2[i] / nominal[i])
        .fold(f64::INFINITY, f64::min);
    assert!(weakest < 0.81, "the draw has its weak wing: {weakest}");
    // The trim finds each wing's effective gain (the lift offsets and the torque bias are in it,
    // so not the bare gain): the weak wing is found weak.
    let ratio = trim.gain_ratio(&nominal);
    let found_weakest = ratio.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(
        (found_weakest - weakest).abs() < 0.1,
        "found {ratio:?}, weakest true {weakest}"
    );
}
