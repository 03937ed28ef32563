//! Property tests of the quaternion conventions (SPEC §0, §8.4).

use controller::math::Vec3;
use controller::math::quat::{
    euler_zyx, exp_map, from_euler_zyx, from_rotation_matrix, log_map, negate, same_hemisphere,
};
use proptest::prelude::*;

fn rotation_vector() -> impl Strategy<Value = Vec3> {
    (-3.1f64..3.1, -3.1f64..3.1, -3.1f64..3.1).prop_map(|(x, y, z)| {
        let v = Vec3::new(x, y, z);
        // Keep |θ| < π so that the log map's principal value is the input itself.
        if v.norm() >= 3.1 {
            v * (3.0 / v.norm())
        } else {
            v
        }
    })
}

proptest! {
    #[test]
    fn log_inverts_exp_below_half_a_turn(theta in rotation_vector()) {
        let back = log_map(&exp_map(&theta));
        prop_assert!((back - theta).norm() < 1e-12 * theta.norm().max(1.0));
    }

    #[test]
    fn exp_gives_unit_quaternions(theta in rotation_vector()) {
        prop_assert!((exp_map(&theta).coords.norm() - 1.0).abs() < 1e-15);
    }

    #[test]
    fn log_is_the_same_for_q_and_minus_q(theta in rotation_vector()) {
        let q = exp_map(&theta);
        prop_assert!((log_map(&q) - log_map(&negate(&q))).norm() < 1e-12);
    }

    #[test]
    fn shepperd_recovers_every_rotation(theta in rotation_vector()) {
        let q = exp_map(&theta);
        let back = from_rotation_matrix(&q.to_rotation_matrix().into_inner());
        prop_assert!(back.angle_to(&q) < 1e-9);
    }

    #[test]
    fn hemisphere_fix_keeps_the_rotation_and_makes_the_dot_product_non_negative(
        a in rotation_vector(), b in rotation_vector()
    ) {
        let (qa, qb) = (exp_map(&a), exp_map(&b));
        let fixed = same_hemisphere(&qa, &qb);
        prop_assert!(fixed.coords.dot(&qb.coords) >= 0.0);
        prop_assert!(fixed.angle_to(&qa) < 1e-12);
    }

    #[test]
    fn euler_zyx_round_trips_away_from_gimbal_lock(
        roll in -3.1f64..3.1, pitch in -1.5f64..1.5, yaw in -3.1f64..3.1
    ) {
        let e = euler_zyx(&from_euler_zyx(roll, pitch, yaw));
        prop_assert!((e - Vec3::new(roll, pitch, yaw)).norm() < 1e-9);
    }

    #[test]
    fn body_increment_composes_on_the_right(theta in rotation_vector(), w in rotation_vector()) {
        // q̇ = ½ q ⊗ [0, ω]: a body-frame rotation vector applied on the right rotates the body
        // axes about themselves, so b1 after the step equals q·(exp(ω)·e1).
        let q = exp_map(&theta);
        let step = exp_map(&(w * 0.1));
        let lhs = (q * step) * Vec3::x();
        let rhs = q * (step * Vec3::x());
        prop_assert!((lhs - rhs).norm() < 1e-12);
    }
}
