//! (g) Property tests: under any sequence of predictions and (good, bad or non-finite)
//! measurements, P stays symmetric positive definite and q̂ stays unit-norm.

use controller::estimate::{ConstantRate, Dynamic, Mekf, Params, ProcessModel, ValidParams};
use controller::math::quat::exp_map;
use controller::math::{Quat, Vec3};
use nalgebra::Quaternion;
use proptest::prelude::*;

#[derive(Debug, Clone)]
enum Op {
    /// Predict with this torque (N·m) over this dt (s).
    Predict([f64; 3], f64),
    /// A measurement this rotation (rad) away from the estimate, with this age (s).
    Near([f64; 3], f64),
    /// A measurement anywhere (rotation vector, rad), with this age (s).
    Anywhere([f64; 3], f64),
    /// A NaN quaternion.
    NonFinite,
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        4 => (prop::array::uniform3(-2e-6..2e-6_f64), 1e-4..5e-3_f64)
            .prop_map(|(t, dt)| Op::Predict(t, dt)),
        3 => (prop::array::uniform3(-0.03..0.03_f64), 0.0..0.03_f64)
            .prop_map(|(r, age)| Op::Near(r, age)),
        1 => (prop::array::uniform3(-3.0..3.0_f64), 0.0..0.03_f64)
            .prop_map(|(r, age)| Op::Anywhere(r, age)),
        1 => Just(Op::NonFinite),
    ]
}

fn apply<M: ProcessModel>(
    vp: &ValidParams<M>,
    f: &mut Mekf<M>,
    op: &Op,
    input: impl Fn([f64; 3]) -> M::Input,
) {
    match op {
        Op::Predict(t, dt) => {
            f.predict(vp, &input(*t), *dt);
        }
        Op::Near(r, age) => {
            let q = f.attitude() * exp_map(&Vec3::from(*r));
            f.update(vp, &q, *age);
        }
        Op::Anywhere(r, age) => {
            f.update(vp, &exp_map(&Vec3::from(*r)), *age);
        }
        Op::NonFinite => {
            let nan = Quat::new_unchecked(Quaternion::new(f64::NAN, 0.0, 0.0, 0.0));
            f.update(vp, &nan, 0.0);
        }
    }
}

/// P symmetric positive definite, both at the fusion horizon (`covariance()`) and now
/// (`current_covariance`), and q̂ unit-norm.
fn check<M: ProcessModel>(vp: &ValidParams<M>, f: &Mekf<M>) -> Result<(), TestCaseError> {
    for p in [*f.covariance(), f.current_covariance(vp)] {
        prop_assert!(p.iter().all(|x| x.is_finite()));
        let asymmetry = (p - p.transpose()).amax();
        prop_assert!(asymmetry <= 1e-15 * p.amax(), "asymmetry {}", asymmetry);
        let min_eig = p.symmetric_eigenvalues().min();
        prop_assert!(min_eig > 0.0, "λ_min(P) = {}", min_eig);
        prop_assert!(p.cholesky().is_some());
    }
    let norm_err = (f.attitude().coords.norm() - 1.0).abs();
    prop_assert!(norm_err < 1e-12, "|‖q̂‖ − 1| = {}", norm_err);
    Ok(())
}

proptest! {
    // No regression file: proptest cannot locate a source root for a tests/ submodule.
    #![proptest_config(ProptestConfig {
        cases: 64,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn body_rate_filter_keeps_p_spd_and_q_unit(ops in prop::collection::vec(op(), 1..300)) {
        let vp = Params::<Dynamic>::default().validate().unwrap();
        let mut f = Mekf::<Dynamic>::new();
        for op in &ops {
            apply(&vp, &mut f, op, Vec3::from);
            check(&vp, &f)?;
        }
    }

    #[test]
    fn desired_rate_filter_keeps_p_spd_and_q_unit(ops in prop::collection::vec(op(), 1..300)) {
        let vp = Params::<ConstantRate>::default().validate().unwrap();
        let mut f = Mekf::<ConstantRate>::new();
        for op in &ops {
            apply(&vp, &mut f, op, |_| ());
            check(&vp, &f)?;
        }
    }
}
