use super::*;
use crate::control::position::PositionGains;
use crate::estimate::Params;
use crate::params::ParamValue;

#[test]
fn registry_defaults_build_a_certified_configuration() {
    let c = FlightConfig::paper();
    assert_eq!(c.position.gains, PositionGains::paper());
    assert_eq!(c.mrac.network.count(), 40);
    assert!((c.attitude.kq_nm.x - 7.04e-6).abs() < 1e-12);
}

#[test]
fn uncertifiable_gains_are_reported_against_the_failing_axis_keys() {
    let p = ParamSet::defaults()
        .with("position.kd_z", ParamValue::Number(5e-5))
        .unwrap();
    let errors = FlightConfig::from_params(&p, &VehicleParams::bee_plus_plus(), 5e-4)
        .err()
        .unwrap();
    let keys: Vec<&str> = errors.iter().map(|e| e.key.as_str()).collect();
    assert_eq!(keys, ["position.kp_z", "position.ki_z", "position.kd_z"]);
    assert!(errors[1].reason.contains("Hurwitz"), "{}", errors[1].reason);
}

#[test]
fn a_vehicle_without_lift_gain_is_rejected_naming_the_field() {
    let mut v = VehicleParams::bee_plus_plus();
    v.lift_gain_n_per_v2[2] = 0.0;
    let errors = FlightConfig::from_params(&ParamSet::defaults(), &v, 5e-4)
        .err()
        .unwrap();
    assert!(
        errors[0].reason.contains("lift_gain_n_per_v2[2]"),
        "{}",
        errors[0].reason
    );
}

#[test]
fn a_commanded_tilt_beyond_the_failsafe_tilt_is_rejected() {
    let p = ParamSet::defaults()
        .with("attitude.tilt_max_rad", ParamValue::Number(1.1))
        .unwrap();
    let errors = FlightConfig::from_params(&p, &VehicleParams::bee_plus_plus(), 5e-4)
        .err()
        .unwrap();
    assert_eq!(errors[0].key, "attitude.tilt_max_rad");
}

#[test]
fn an_estimator_failure_is_reported_against_the_parameter_of_its_field() {
    let p = ParamSet::defaults();
    let mut b = Builder {
        p: &p,
        errors: Vec::new(),
    };
    let bad = Params {
        gate_chi2: -1.0,
        ..Params::<Dynamic>::default()
    };
    let fields = [
        ("sigma_torque_nm_sqrt_s", key::ekf::sigma_alpha::KEY),
        ("gate_chi2", key::ekf::gate_chi2::KEY),
    ];
    assert!(b.keep_estimator(bad.validate(), &fields).is_none());
    assert_eq!(b.errors.len(), 1);
    assert_eq!(b.errors[0].key, "ekf.gate_chi2");
    assert!(
        b.errors[0].reason.contains("gate_chi2"),
        "{}",
        b.errors[0].reason
    );
}

#[test]
fn inverted_rbf_width_range_is_rejected() {
    let p = ParamSet::defaults()
        .with("mrac.rbf_sigma_min", ParamValue::Number(6.0))
        .unwrap();
    let errors = FlightConfig::from_params(&p, &VehicleParams::bee_plus_plus(), 5e-4)
        .err()
        .unwrap();
    assert_eq!(errors[0].key, "mrac.rbf_sigma_min");
}
