//! Physics and convention tests of the position law, the MRAC and the solvers behind them
//! (SPEC §8 items 1–3, 7).

use controller::control::mrac::{Modification, MracConfig, MracParams, MracState, rbf_input};
use controller::control::position::{
    LqrWeights, LyapunovWeights, PositionGains, PositionInput, PositionReference, PositionState,
    certify, design_axis_lqr,
};
use controller::control::rbf::RBF_CAPACITY;
use controller::math::lyapunov::{norm_inf, residual};
use controller::math::{GRAVITY_M_S2, Vec3};

const MASS_KG: f64 = 9.5e-5;
const DT_S: f64 = 5e-4;

/// The paper's gains, certified for the Bee++ at 2 kHz.
fn paper_gains() -> controller::control::position::CertifiedPositionGains {
    certify(
        &PositionGains::paper(),
        MASS_KG,
        &LyapunovWeights::paper(),
        DT_S,
    )
    .expect("the paper's gains certify")
}

#[test]
fn lyapunov_residual_with_paper_gains_is_below_1e_12() {
    let c = paper_gains();
    let r = norm_inf(&residual(&c.a, &c.p, &c.q));
    assert!(r < 1e-12, "‖AᵀP + PA + Q‖∞ = {r:e}");
    // SPEC §3.4: eig(P) ∈ [3.07e-6, 0.197].
    let (lo, hi) = c.p_eigenvalue_range;
    assert!((lo - 3.07e-6).abs() / 3.07e-6 < 5e-3, "λ_min = {lo:e}");
    assert!((hi - 0.197).abs() / 0.197 < 5e-3, "λ_max = {hi:e}");
}

fn rel(a: f64, b: f64) -> f64 {
    ((a - b) / b).abs()
}

#[test]
fn p_blocks_and_pb_match_spec_to_four_significant_figures() {
    let c = paper_gains();
    // Per-axis blocks in the order (ξ, r_e, ṙ_e), SPEC §3.4.
    let xy = [
        [1.4427e-3, 1.9353e-4],
        [1.2738e-3, 2.7410e-5],
        [3.6770e-6, 0.0],
    ];
    let z = [
        [1.9592e-1, 1.1222e-2],
        [8.0269e-2, 1.2408e-3],
        [7.1075e-5, 0.0],
    ];
    for (axis, table) in [(0, xy), (1, xy), (2, z)] {
        let p = |i: usize, j: usize| c.p[(3 * i + axis, 3 * j + axis)];
        assert!(
            rel(p(0, 0), table[0][0]) < 5e-4,
            "axis {axis} P_ξξ {}",
            p(0, 0)
        );
        assert!(
            rel(p(0, 1), table[0][1]) < 5e-4,
            "axis {axis} P_ξr {}",
            p(0, 1)
        );
        assert!(p(0, 2).abs() < 1e-9, "axis {axis} P_ξv {}", p(0, 2));
        assert!(
            rel(p(1, 1), table[1][0]) < 5e-4,
            "axis {axis} P_rr {}",
            p(1, 1)
        );
        assert!(
            rel(p(1, 2), table[1][1]) < 5e-4,
            "axis {axis} P_rv {}",
            p(1, 2)
        );
        assert!(
            rel(p(2, 2), table[2][0]) < 5e-4,
            "axis {axis} P_vv {}",
            p(2, 2)
        );
    }
    // P·B: ξ rows ≈ 0, r_e rows −0.28853 (x, y) and −13.061 (z), ṙ_e rows −0.038705 and −0.74816.
    let pb = c.pb;
    for axis in 0..3 {
        for other in 0..3 {
            if other != axis {
                for block in 0..3 {
                    assert!(pb[(3 * block + other, axis)].abs() < 1e-12);
                }
            }
        }
        assert!(pb[(axis, axis)].abs() < 1e-6);
    }
    assert!(rel(pb[(3, 0)], -0.28853) < 5e-5 && rel(pb[(4, 1)], -0.28853) < 5e-5);
    assert!(rel(pb[(5, 2)], -13.061) < 5e-5);
    assert!(rel(pb[(6, 0)], -0.038_705) < 5e-5 && rel(pb[(8, 2)], -0.74816) < 5e-5);
}

#[test]
fn reference_model_transition_is_the_exact_discretisation() {
    // Φ = e^{A T_s}: one step of Φ equals a fine RK4 integration of ż = A z over T_s.
    let c = paper_gains();
    let z0 = controller::control::position::Vec9::from_fn(|i, _| (i as f64 + 1.0) * 1e-3);
    let mut z = z0;
    let h = DT_S / 100.0;
    for _ in 0..100 {
        let k1 = c.a * z;
        let k2 = c.a * (z + k1 * (h / 2.0));
        let k3 = c.a * (z + k2 * (h / 2.0));
        let k4 = c.a * (z + k3 * h);
        z += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    assert!((c.transition * z0 - z).norm() < 1e-12 * z0.norm());
}

#[test]
fn lqr_design_gives_certifiable_gains_of_the_papers_order() {
    // Weights chosen so that the x/y design lands near the paper's hand-tuned gains.
    let w = LqrWeights {
        q_state: [6.0, 150.0, 1.0],
        r_force: 1.0e6,
    };
    let k = design_axis_lqr(MASS_KG, &w).unwrap();
    assert!(k.iter().all(|g| *g > 0.0), "{k:?}");
    let gains = PositionGains {
        ki_n_per_m_s: Vec3::repeat(k[0]),
        kp_n_per_m: Vec3::repeat(k[1]),
        kd_n_s_per_m: Vec3::repeat(k[2]),
    };
    let c = certify(&gains, MASS_KG, &LyapunovWeights::paper(), DT_S).unwrap();
    assert!(c.poles.iter().flatten().all(|p| p.0 < 0.0));
    // LQR with r = 1e6 gives K_i = √(q_ξ/r) exactly for this structure.
    assert!(rel(k[0], (6.0f64 / 1.0e6).sqrt()) < 1e-9, "K_i = {}", k[0]);
}

/// Point mass `m r̈ = f_d − m g n3 + d` under eq. 4 with the MRAC, perfect measurements.
fn fly_point_mass(
    disturbance_n: Vec3,
    modification: Modification,
    seconds: f64,
) -> (MracState, PositionState, Vec3) {
    let gains = paper_gains();
    let config = MracConfig::new(MracParams {
        modification,
        ..MracParams::default()
    });
    let reference = PositionReference::hold(Vec3::new(0.0, 0.0, 0.1));
    let (mut r, mut v) = (reference.position_m, Vec3::zeros());
    let mut pos = PositionState::default();
    let mut mrac = MracState::default();
    let mut phi = [0.0; RBF_CAPACITY];
    let mut engaged = false;
    let mut t = 0.0;
    while t < seconds {
        t += DT_S;
        config.network.evaluate(&rbf_input(&r, &v), &mut phi);
        let f_ad = mrac.force(&config, &phi);
        let input = PositionInput {
            reference,
            position_m: r,
            velocity_m_s: v,
            adaptive_force_n: f_ad,
            integrate: true,
        };
        let out = pos.step(&gains, &input, DT_S);
        if !engaged {
            mrac.engaged = true;
            mrac.resync(&out.error_state);
            engaged = true;
        }
        mrac.adapt(&config, &gains, &phi, &out.error_state, true, DT_S);
        let accel =
            (out.desired_force_n + disturbance_n) / MASS_KG - Vec3::new(0.0, 0.0, GRAVITY_M_S2);
        v += accel * DT_S;
        r += v * DT_S;
    }
    let r_e = reference.position_m - r;
    (mrac, pos, r_e)
}

#[test]
fn mrac_force_has_the_sign_of_the_disturbance() {
    // SPEC §8.3: d = [30, −20, 50] µN for 20 s.
    let d = Vec3::new(30e-6, -20e-6, 50e-6);
    let (mrac, pos, r_e) = fly_point_mass(d, Modification::None, 20.0);
    let f_ad = mrac.last_force_n;
    let ki = PositionGains::paper().ki_n_per_m_s;
    for axis in 0..3 {
        assert!(f_ad[axis] * d[axis] > 0.0, "axis {axis}: f_ad = {f_ad:?}");
    }
    // At equilibrium f_d = m g − d, i.e. f_ad − K_i ξ = d: the adaptive force and the integrator
    // share the compensation. (SPEC writes "f_ad + K_i ξ" with ξ taken as a magnitude.)
    let shared = f_ad - ki.component_mul(&pos.integral_m_s);
    assert!(
        (shared - d).norm() < 1e-6,
        "f_ad − K_i ξ = {shared:?}, d = {d:?}"
    );
    assert!(r_e.norm() < 2e-4, "residual error {r_e:?}");
    // SPEC §3.7: f_ad settles near 18 % of d in x/y and 77 % in z.
    let share = f_ad.component_div(&d);
    assert!(share.x > 0.10 && share.x < 0.30, "x share {}", share.x);
    assert!(share.z > 0.65 && share.z < 0.90, "z share {}", share.z);
}

#[test]
fn mrac_reduces_vertical_error_under_a_step_disturbance() {
    // The adaptive term is extra integral action (SPEC §3.7): with it, the error 2 s after a
    // constant push is smaller than with the integrator alone (γ = 0).
    let d = Vec3::new(0.0, 0.0, 50e-6);
    let (_, _, with) = fly_point_mass(d, Modification::None, 2.0);
    let gains = paper_gains();
    let reference = PositionReference::hold(Vec3::new(0.0, 0.0, 0.1));
    let (mut r, mut v) = (reference.position_m, Vec3::zeros());
    let mut pos = PositionState::default();
    for _ in 0..4000 {
        let input = PositionInput {
            reference,
            position_m: r,
            velocity_m_s: v,
            adaptive_force_n: Vec3::zeros(),
            integrate: true,
        };
        let out = pos.step(&gains, &input, DT_S);
        v += ((out.desired_force_n + d) / MASS_KG - Vec3::new(0.0, 0.0, GRAVITY_M_S2)) * DT_S;
        r += v * DT_S;
    }
    let without = reference.position_m - r;
    assert!(
        with.z.abs() < 0.8 * without.z.abs(),
        "with {} without {}",
        with.z,
        without.z
    );
}

#[test]
fn projection_keeps_every_weight_column_inside_its_bound() {
    let bound = 2e-6;
    let d = Vec3::new(30e-6, -20e-6, 50e-6);
    let (mrac, _, _) = fly_point_mass(
        d,
        Modification::Projection {
            weight_max_n: bound,
            tolerance: 0.1,
        },
        10.0,
    );
    let norms = mrac.weight_norms();
    assert!(norms.iter().all(|n| *n <= bound * 1.001), "{norms:?}");
    assert!(
        norms.z > 0.5 * bound,
        "projection should be active: {norms:?}"
    );
}

#[test]
fn sigma_modification_leaks_weights_towards_zero() {
    let d = Vec3::new(0.0, 0.0, 50e-6);
    let (ideal, _, _) = fly_point_mass(d, Modification::None, 10.0);
    let (leaky, _, _) = fly_point_mass(d, Modification::Sigma { sigma: 200.0 }, 10.0);
    assert!(leaky.weight_norms().z < 0.8 * ideal.weight_norms().z);
}

#[test]
fn per_axis_blocks_reproduce_the_full_reference_model_and_pb() {
    let c = paper_gains();
    let z = controller::control::position::Vec9::from_fn(|i, _| (i as f64 - 4.0) * 1e-3);
    let full_next = c.transition * z;
    let full_e = c.pb.transpose() * z;
    for axis in 0..3 {
        let za = Vec3::new(z[axis], z[3 + axis], z[6 + axis]);
        let next = c.axis_transition[axis] * za;
        assert!(
            (next - Vec3::new(full_next[axis], full_next[3 + axis], full_next[6 + axis])).norm()
                < 1e-18
        );
        assert!((c.axis_pb[axis].dot(&za) - full_e[axis]).abs() < 1e-15);
    }
    // And the off-axis couplings of Φ really are zero.
    for i in 0..9 {
        for j in 0..9 {
            if i % 3 != j % 3 {
                assert_eq!(c.transition[(i, j)].to_bits(), 0);
            }
        }
    }
}
