//! Physics and convention tests of the simulated Bee++ plant and its scenarios (SPEC §1, §5).

use controller::math::quat::{exp_map, log_map};
use controller::math::rng::Rng;
use controller::math::{GRAVITY_M_S2, Quat, Vec3};
use controller::mocap::MocapFrame;
use controller::validate::FieldError;
use controller::vehicle::{VehicleParams, WING_COUNT};
use sim::plant::mocap_model::{MocapModel, MocapParams};
use sim::plant::wind::WindModel;
use sim::plant::{Plant, RigidBodyState, nominal_hover_voltage_v};
use sim::scenario::{Scenario, WindConfig};

const TICK_S: f64 = 0.5e-3;

fn bee() -> VehicleParams {
    VehicleParams::bee_plus_plus()
}

/// The nominal vehicle without aerodynamic drag (for conservation and free-fall checks).
fn drag_free_bee() -> VehicleParams {
    VehicleParams {
        drag_coeff_n_s_per_m: 0.0,
        ..bee()
    }
}

fn plant(scenario: &Scenario, seed: u64) -> Plant {
    Plant::new(&bee(), scenario, seed).expect("valid scenario")
}

fn airborne(position_m: Vec3) -> RigidBodyState {
    RigidBodyState::at_rest(position_m)
}

fn run(p: &mut Plant, voltages_v: [f64; WING_COUNT], ticks: usize) {
    for _ in 0..ticks {
        p.step(&voltages_v, TICK_S);
    }
}

fn hover_v() -> f64 {
    nominal_hover_voltage_v(&bee())
}

/// Bit patterns, so that equality means bit-identical.
fn bits<const N: usize>(values: [f64; N]) -> [u64; N] {
    values.map(f64::to_bits)
}

fn tilt_rad(q: &Quat) -> f64 {
    (q * Vec3::z()).angle(&Vec3::z())
}

#[test]
fn robot_at_rest_on_ground_stays_put_with_zero_thrust() {
    let mut p = plant(&Scenario::calm(), 1);
    assert!(p.is_on_ground());
    let mut max_excursion_m: f64 = 0.0;
    for _ in 0..4000 {
        p.step(&[0.0; WING_COUNT], TICK_S);
        max_excursion_m = max_excursion_m.max(p.state().position_m.norm());
    }
    let s = p.state();
    assert!(!p.diverged() && s.is_finite());
    assert!(p.is_on_ground() && p.legs_in_contact() == 4);
    assert!(max_excursion_m < 1e-9, "moved {max_excursion_m} m");
    assert!(s.velocity_m_s.norm() < 1e-12 && s.body_rate_rad_s.norm() < 1e-9);
    assert!((p.time_s() - 2.0).abs() < 1e-9);
}

#[test]
fn robot_at_rest_stays_put_under_paper_disturbances() {
    for seed in 0..3 {
        let mut p = plant(&Scenario::paper(), seed);
        let placed_m = p.state().position_m;
        run(&mut p, [0.0; WING_COUNT], 4000);
        let s = p.state();
        assert!(p.is_on_ground(), "seed {seed}");
        assert!(
            (s.position_m - placed_m).norm() < 1e-4,
            "seed {seed}: {:?}",
            s.position_m
        );
        assert!(tilt_rad(&s.attitude) < 1e-3, "seed {seed}");
        assert!(s.velocity_m_s.norm() < 1e-4, "seed {seed}");
    }
}

#[test]
fn free_fall_accelerates_at_g() {
    let mut p = Plant::new(&drag_free_bee(), &Scenario::calm(), 1)
        .expect("valid")
        .with_initial_state(airborne(Vec3::new(0.0, 0.0, 1.0)));
    assert!(!p.is_on_ground());
    run(&mut p, [0.0; WING_COUNT], 400);
    let t = p.time_s();
    let s = p.state();
    assert!((s.position_m.z - (1.0 - 0.5 * GRAVITY_M_S2 * t * t)).abs() < 1e-12);
    assert!((s.velocity_m_s.z + GRAVITY_M_S2 * t).abs() < 1e-12);
    assert!(s.position_m.xy().norm() < 1e-15);
}

#[test]
fn hover_voltages_balance_weight() {
    let mut p = plant(&Scenario::calm(), 1).with_initial_state(airborne(Vec3::new(0.0, 0.0, 0.1)));
    run(&mut p, [hover_v(); WING_COUNT], 2000);
    let s = p.state();
    let weight = bee().weight_n();
    assert!((p.wrench().thrust_n - weight).abs() < 1e-12 * weight);
    assert!(s.velocity_m_s.norm() < 1e-9, "v {:?}", s.velocity_m_s);
    assert!((s.position_m - Vec3::new(0.0, 0.0, 0.1)).norm() < 1e-9);
    assert!(s.body_rate_rad_s.norm() < 1e-9);
}

#[test]
fn thrust_above_weight_lifts_off_the_ground() {
    let mut p = plant(&Scenario::calm(), 1);
    run(&mut p, [1.1 * hover_v(); WING_COUNT], 400);
    assert!(!p.is_on_ground());
    assert!(
        p.state().position_m.z > 5e-3,
        "z {}",
        p.state().position_m.z
    );
    assert!(p.state().position_m.xy().norm() < 1e-9);
}

/// Runs the calm plant in the air for 20 ms with per-wing voltage offsets around hover and
/// returns it; also checks the measured body rate against τ t / J from the true torque.
fn torque_response(delta_v: [f64; WING_COUNT], axis: usize) -> Plant {
    let mut p = plant(&Scenario::calm(), 1).with_initial_state(airborne(Vec3::new(0.0, 0.0, 0.1)));
    let mut v = [hover_v(); WING_COUNT];
    for (vi, d) in v.iter_mut().zip(delta_v) {
        *vi += d;
    }
    run(&mut p, v, 1);
    let torque = p.wrench().actuator_torque_nm[axis];
    run(&mut p, v, 39);
    let predicted = torque * p.time_s() / bee().inertia_diag_kg_m2[axis];
    let rate = p.state().body_rate_rad_s;
    assert!(
        (rate[axis] - predicted).abs() < 0.1 * predicted.abs(),
        "rate {rate:?}, predicted {predicted}"
    );
    p
}

#[test]
fn positive_roll_torque_tilts_left_side_up() {
    // Left wings (FL, BL) above right wings (BR, FR).
    let p = torque_response([10.0, 10.0, -10.0, -10.0], 0);
    let w = p.state().body_rate_rad_s;
    assert!(w.x > 1.0, "{w:?}");
    assert!(w.y.abs() < 1e-3 * w.x && w.z.abs() < 1e-3 * w.x, "{w:?}");
    let b2_n = p.state().attitude * Vec3::y();
    assert!(b2_n.z > 0.01, "b2 in 𝒩 {b2_n:?}");
}

#[test]
fn positive_pitch_torque_from_back_wings_pitches_nose_down() {
    // Back wings (BL, BR) above front wings (FL, FR): τ2 > 0, rotation about +b2.
    let p = torque_response([-10.0, 10.0, 10.0, -10.0], 1);
    let w = p.state().body_rate_rad_s;
    assert!(w.y > 1.0, "{w:?}");
    assert!(w.x.abs() < 1e-3 * w.y && w.z.abs() < 1e-3 * w.y, "{w:?}");
    let b1_n = p.state().attitude * Vec3::x();
    assert!(b1_n.z < -0.01, "b1 in 𝒩 {b1_n:?}");
}

#[test]
fn diagonal_pair_differential_yaws_the_body() {
    // Diagonal pair FL + BR above BL + FR: τ3 > 0 with no roll or pitch torque.
    let p = torque_response([10.0, -10.0, 10.0, -10.0], 2);
    let w = p.state().body_rate_rad_s;
    assert!(w.z > 1.0, "{w:?}");
    assert!(w.x.abs() < 1e-6 * w.z && w.y.abs() < 1e-6 * w.z, "{w:?}");
    let b1_n = p.state().attitude * Vec3::x();
    assert!(b1_n.y > 0.01 && tilt_rad(&p.state().attitude) < 1e-6);
}

#[test]
fn drag_opposes_lateral_velocity_and_pitches_the_body() {
    let b_w = bee().drag_coeff_n_s_per_m;
    // Forward (+n1) motion: drag backwards, drag point above the CoM → nose up, b3 tilts back.
    let mut start = airborne(Vec3::new(0.0, 0.0, 0.1));
    start.velocity_m_s = Vec3::new(0.1, 0.0, 0.0);
    let mut p = plant(&Scenario::calm(), 1).with_initial_state(start);
    let f = p.wrench().aero_force_body_n;
    assert!((f.x + b_w * 0.1).abs() < 1e-12 * b_w && f.yz().norm() < 1e-18);
    run(&mut p, [hover_v(); WING_COUNT], 20);
    let s = p.state();
    assert!(s.velocity_m_s.x < 0.1 && s.body_rate_rad_s.y < 0.0, "{s:?}");
    assert!((s.attitude * Vec3::x()).z > 0.0 && (s.attitude * Vec3::z()).x < 0.0);
    // Leftward (+n2) motion: positive roll (left side up), b3 tilts right.
    let mut start = airborne(Vec3::new(0.0, 0.0, 0.1));
    start.velocity_m_s = Vec3::new(0.0, 0.1, 0.0);
    let mut p = plant(&Scenario::calm(), 1).with_initial_state(start);
    run(&mut p, [hover_v(); WING_COUNT], 20);
    let s = p.state();
    assert!(s.velocity_m_s.y < 0.1 && s.body_rate_rad_s.x > 0.0, "{s:?}");
    assert!((s.attitude * Vec3::z()).y < 0.0);
}

#[test]
fn actuator_envelope_reaches_63_percent_after_tau() {
    let mut p = plant(&Scenario::nominal(), 3);
    let tau = p.truth().actuator_time_constant_s[0];
    let v = [0.9 * hover_v(); WING_COUNT];
    let thrust_at = |p: &mut Plant, t_s: f64| {
        while p.time_s() < t_s - 1e-9 {
            p.step(&v, TICK_S);
        }
        p.wrench().thrust_n
    };
    let at_tau = thrust_at(&mut p, tau);
    let at_3tau = thrust_at(&mut p, 3.0 * tau);
    let final_n = thrust_at(&mut p, 30.0 * tau);
    let expected =
        p.truth().mixing_matrix.row(0).sum() * 5.6e-9 * p.applied_voltages_v()[0].powi(2);
    assert!((final_n - expected).abs() < 1e-9 * expected);
    assert!(
        (at_tau / final_n - (1.0 - (-1.0f64).exp())).abs() < 1e-6,
        "{}",
        at_tau / final_n
    );
    assert!((at_3tau / final_n - (1.0 - (-3.0f64).exp())).abs() < 1e-6);
}

#[test]
fn dac_quantizes_drive_voltages_to_12_bits() {
    let mut p = plant(&Scenario::nominal(), 3);
    p.step(&[100.01, -3.0, f64::NAN, 1e4], TICK_S);
    let v = p.applied_voltages_v();
    let lsb = bee().voltage_max_v / 4095.0;
    assert!(((v[0] / lsb).round() - v[0] / lsb).abs() < 1e-9 && (v[0] - 100.01).abs() <= lsb);
    assert!(v[1].abs() < 1e-15 && v[2].abs() < 1e-15);
    assert!((v[3] - bee().voltage_max_v).abs() < 1e-12);
    let mut calm = plant(&Scenario::calm(), 3);
    calm.step(&[100.01; WING_COUNT], TICK_S);
    assert!((calm.applied_voltages_v()[0] - 100.01).abs() < 1e-12);
}

#[test]
fn ground_effect_adds_thrust_near_the_ground() {
    let mut s = Scenario::calm();
    s.ground_effect.enabled = true;
    let mut p = plant(&s, 1);
    p.step(&[0.5 * hover_v(); WING_COUNT], TICK_S);
    let lifts: f64 = p.wrench().wing_lift_n.iter().sum();
    let actuator_thrust = lifts * bee().wings.stroke_tilt_rad.cos();
    let ratio = p.wrench().thrust_n / actuator_thrust;
    assert!((ratio - 1.1).abs() < 1e-3, "ratio {ratio}");
}

#[test]
fn torque_free_spin_conserves_energy_and_angular_momentum() {
    let vehicle = VehicleParams {
        inertia_diag_kg_m2: Vec3::new(2.2e-9, 1.8e-9, 1.2e-9),
        ..drag_free_bee()
    };
    let mut start = airborne(Vec3::new(0.0, 0.0, 100.0));
    start.body_rate_rad_s = Vec3::new(20.0, 1.0, 5.0);
    let mut p = Plant::new(&vehicle, &Scenario::calm(), 1)
        .expect("valid")
        .with_initial_state(start);
    let body = *p.rigid_body_params();
    let h0 = body.angular_momentum_world(p.state());
    let e0 = body.rotational_energy_j(&p.state().body_rate_rad_s);
    run(&mut p, [0.0; WING_COUNT], 2000);
    let h1 = body.angular_momentum_world(p.state());
    let e1 = body.rotational_energy_j(&p.state().body_rate_rad_s);
    assert!(
        (h1 - h0).norm() < 1e-10 * h0.norm(),
        "ΔH/H {}",
        (h1 - h0).norm() / h0.norm()
    );
    assert!((e1 - e0).abs() < 1e-10 * e0, "ΔE/E {}", (e1 - e0) / e0);
    assert!((p.state().attitude.coords.norm() - 1.0).abs() < 1e-14);
    // About a principal axis the rate vector itself is constant.
    let mut start = airborne(Vec3::new(0.0, 0.0, 100.0));
    start.body_rate_rad_s = Vec3::new(0.0, 30.0, 0.0);
    let mut p = Plant::new(&vehicle, &Scenario::calm(), 1)
        .expect("valid")
        .with_initial_state(start);
    run(&mut p, [0.0; WING_COUNT], 2000);
    assert!((p.state().body_rate_rad_s - start.body_rate_rad_s).norm() < 1e-12);
}

#[test]
fn dropped_robot_settles_on_its_legs_without_creep() {
    let mut start = airborne(Vec3::new(0.0, 0.0, 0.01));
    start.velocity_m_s = Vec3::new(0.2, -0.1, 0.0);
    let mut p = plant(&Scenario::calm(), 1).with_initial_state(start);
    run(&mut p, [0.0; WING_COUNT], 2000);
    let settled = *p.state();
    run(&mut p, [0.0; WING_COUNT], 1000);
    let s = p.state();
    assert!(!p.diverged() && p.is_on_ground() && p.legs_in_contact() == 4);
    assert!(
        s.velocity_m_s.norm() < 1e-6 && s.body_rate_rad_s.norm() < 1e-4,
        "{s:?}"
    );
    assert!(s.position_m.z.abs() < 1e-5 && tilt_rad(&s.attitude) < 1e-3);
    assert!((s.position_m - settled.position_m).norm() < 1e-7, "creep");
    assert!(
        s.position_m.x > 0.0 && s.position_m.x < 0.05,
        "slid {:?}",
        s.position_m
    );
}

#[test]
fn non_finite_state_is_flagged_not_propagated() {
    let mut start = airborne(Vec3::new(0.0, 0.0, 1.0));
    start.body_rate_rad_s = Vec3::new(1e160, 1e160, 0.0);
    let vehicle = VehicleParams {
        inertia_diag_kg_m2: Vec3::new(2.2e-9, 1.8e-9, 1.2e-9),
        ..bee()
    };
    let mut p = Plant::new(&vehicle, &Scenario::calm(), 1)
        .expect("valid")
        .with_initial_state(start);
    p.step(&[0.0; WING_COUNT], TICK_S);
    assert!(p.diverged() && p.state().is_finite());
    assert!(p.poll_mocap().is_none());
    p.step(&[0.0; WING_COUNT], TICK_S);
    assert!((p.time_s() - 2.0 * TICK_S).abs() < 1e-15);
    let mut p = plant(&Scenario::calm(), 1);
    p.set_state(airborne(Vec3::new(f64::NAN, 0.0, 0.0)));
    assert!(p.diverged());
}

#[test]
fn ou_wind_has_configured_std_and_correlation_time() {
    let config = WindConfig {
        enabled: true,
        std_m_s: Vec3::new(0.05, 0.1, 0.2),
        correlation_time_s: 0.5,
        ..WindConfig::default()
    };
    let mut wind = WindModel::new(&config, Rng::new(11));
    let dt = 2e-3;
    let n = 1_000_000;
    let lag = 250; // = τ_c
    let mut history = vec![Vec3::zeros(); n];
    for h in &mut history {
        *h = wind.velocity_m_s(0.0);
        wind.advance(dt);
    }
    let (mut rho_num, mut rho_den) = (0.0, 0.0);
    for axis in 0..3 {
        let sigma = config.std_m_s[axis];
        let var = history.iter().map(|w| w[axis] * w[axis]).sum::<f64>() / n as f64;
        assert!(
            (var.sqrt() / sigma - 1.0).abs() < 0.08,
            "axis {axis}: std {}",
            var.sqrt()
        );
        for k in 0..n - lag {
            rho_num += history[k][axis] * history[k + lag][axis] / (sigma * sigma);
        }
        rho_den += var * (n - lag) as f64 / (sigma * sigma);
    }
    let rho = rho_num / rho_den;
    let tau_est = -(lag as f64 * dt) / rho.ln();
    assert!(
        (tau_est / 0.5 - 1.0).abs() < 0.15,
        "ρ(τ) {rho}, τ̂ {tau_est}"
    );
}

#[test]
fn paper_wind_reaches_the_plant_and_calm_has_none() {
    let mut p = plant(&Scenario::paper(), 5);
    run(&mut p, [0.0; WING_COUNT], 10);
    assert!(p.wrench().wind_m_s.norm() > 1e-4);
    let mut c = plant(&Scenario::calm(), 5);
    run(&mut c, [0.0; WING_COUNT], 10);
    assert!(c.wrench().wind_m_s.norm() < 1e-30);
}

/// Polls every tick for `ticks` ticks; returns (poll time, frame) pairs.
fn collect_frames(p: &mut Plant, ticks: usize) -> Vec<(f64, MocapFrame)> {
    let mut out = Vec::new();
    for _ in 0..ticks {
        p.step(&[0.0; WING_COUNT], TICK_S);
        if let Some(f) = p.poll_mocap() {
            out.push((p.time_s(), f));
        }
    }
    out
}

#[test]
fn mocap_frames_arrive_every_2ms_with_configured_latency() {
    let mut s = Scenario::nominal();
    s.mocap_link.jitter_s = 0.0;
    let mut p = plant(&s, 2);
    let frames = collect_frames(&mut p, 400);
    // Captures at 0, 2, …, 198 ms; with 4 ms latency, those up to 196 ms have arrived by 200 ms.
    assert_eq!(frames.len(), 99);
    for (k, (polled_s, f)) in frames.iter().enumerate() {
        assert!(f.is_well_formed());
        assert_eq!(f.sequence, k as u64);
        assert!((f.capture_time_s - 2e-3 * k as f64).abs() < 1e-12);
        assert!((f.latency_s() - 4e-3).abs() < 1e-12);
        assert!(*polled_s >= f.arrival_time_s - 1e-9 && *polled_s < f.arrival_time_s + TICK_S);
    }
    s.mocap_link.jitter_s = 0.5e-3;
    let mut p = plant(&s, 2);
    let frames = collect_frames(&mut p, 20_000);
    let lat: Vec<f64> = frames.iter().map(|(_, f)| f.latency_s()).collect();
    assert!(
        frames.len() > 4900
            && frames
                .windows(2)
                .all(|w| w[1].1.sequence == w[0].1.sequence + 1)
    );
    assert!(
        lat.iter()
            .all(|l| (3.5e-3 - 1e-12..=4.5e-3 + 1e-12).contains(l))
    );
    let mean = lat.iter().sum::<f64>() / lat.len() as f64;
    let std = (lat.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / lat.len() as f64).sqrt();
    assert!((mean - 4e-3).abs() < 2e-5 && (std / (0.5e-3 / 3f64.sqrt()) - 1.0).abs() < 0.05);
}

fn mocap_model(scenario: &Scenario, frame_error: Quat, seed: u64) -> MocapModel {
    let r = Rng::new(seed);
    MocapModel::new(
        MocapParams::new(scenario, frame_error),
        r.fork(7),
        r.fork(8),
        r.fork(11),
    )
}

#[test]
fn mocap_noise_has_configured_std_and_body_frame_error() {
    let s = Scenario::nominal();
    let error = exp_map(&s.mocap_noise.body_frame_error_rad);
    let mut m = mocap_model(&s, error, 4);
    let truth_q = controller::math::quat::from_euler_zyx(0.3, -0.2, 1.0);
    let n = 20_000;
    let (mut pos_sq, mut rot_sum, mut rot_sq) = (0.0, Vec3::zeros(), 0.0);
    for k in 0..n {
        m.capture(&Vec3::new(1.0, 2.0, 3.0), &truth_q);
        let f = m
            .poll(2e-3 * f64::from(k) + 1.0)
            .expect("no dropouts in nominal");
        pos_sq += (f.position_m - Vec3::new(1.0, 2.0, 3.0)).norm_squared();
        let e = log_map(&(truth_q.inverse() * f.attitude)); // body-frame error vector
        rot_sum += e;
        rot_sq += (e - s.mocap_noise.body_frame_error_rad).norm_squared();
    }
    let sigma_p = (pos_sq / (3.0 * f64::from(n))).sqrt();
    let sigma_m = (rot_sq / (3.0 * f64::from(n))).sqrt();
    assert!(
        (sigma_p / s.mocap_noise.position_std_m - 1.0).abs() < 0.03,
        "σ_p {sigma_p}"
    );
    assert!(
        (sigma_m / s.mocap_noise.attitude_std_rad - 1.0).abs() < 0.03,
        "σ_m {sigma_m}"
    );
    let mean = rot_sum / f64::from(n);
    assert!(
        (mean - s.mocap_noise.body_frame_error_rad).norm() < 2e-4,
        "mean error {mean:?}"
    );
}

#[test]
fn gilbert_elliott_dropout_rate_matches_configuration() {
    let s = Scenario::paper();
    let mut m = mocap_model(&s, Quat::identity(), 6);
    let n = 1_000_000u32;
    let (mut lost, mut bursts, mut previous_ok) = (0u32, 0u32, true);
    for _ in 0..n {
        let ok = m.capture(&Vec3::zeros(), &Quat::identity());
        if !ok {
            lost += 1;
            if previous_ok {
                bursts += 1;
            }
        }
        previous_ok = ok;
    }
    let l = &s.mocap_link;
    let p_end = 1.0 / l.dropout_mean_burst_frames;
    let expected_rate = l.dropout_start_prob / (l.dropout_start_prob + p_end);
    let rate = f64::from(lost) / f64::from(n);
    let mean_burst = f64::from(lost) / f64::from(bursts);
    assert!(
        (rate / expected_rate - 1.0).abs() < 0.1,
        "rate {rate} vs {expected_rate}"
    );
    assert!(
        (mean_burst / l.dropout_mean_burst_frames - 1.0).abs() < 0.1,
        "burst {mean_burst}"
    );
    assert_eq!(m.stats().dropped, u64::from(lost));
    let outliers = m.stats().outliers;
    assert!(
        (50..=150).contains(&outliers),
        "outliers {outliers} (expect ~100)"
    );
}

#[test]
fn outliers_are_half_turns_and_quaternion_sign_is_random() {
    let mut s = Scenario::calm();
    s.mocap_link.enabled = true;
    s.mocap_link.latency_s = 0.0;
    s.mocap_link.jitter_s = 0.0;
    s.mocap_link.dropout_start_prob = 0.0;
    s.mocap_link.outlier_flip_prob = 0.05;
    s.mocap.random_hemisphere = true;
    let mut m = mocap_model(&s, Quat::identity(), 8);
    let q = controller::math::quat::from_euler_zyx(0.1, 0.2, 0.3);
    let (mut flips, mut negative) = (0, 0);
    for k in 0..10_000 {
        m.capture(&Vec3::zeros(), &q);
        let f = m.poll(2e-3 * f64::from(k)).expect("no dropouts");
        let angle = f.attitude.angle_to(&q);
        if angle > 1e-9 {
            assert!(
                (angle - std::f64::consts::PI).abs() < 1e-9,
                "outlier angle {angle}"
            );
            flips += 1;
        }
        negative += usize::from(f.attitude.w < 0.0);
    }
    assert!((400..=600).contains(&flips), "flips {flips}");
    assert!(
        (4700..=5300).contains(&negative),
        "negative sign {negative}"
    );
}

fn flight(scenario: &Scenario, seed: u64) -> (Plant, Vec<MocapFrame>) {
    let mut p = plant(scenario, seed);
    let mut frames = Vec::new();
    for k in 0..600 {
        let wobble = 5.0 * (f64::from(k) * 0.05).sin();
        let v = hover_v() * 1.1;
        p.step(&[v + wobble, v - wobble, v, v], TICK_S);
        frames.extend(p.poll_mocap());
    }
    (p, frames)
}

#[test]
fn same_seed_gives_bit_identical_plant() {
    let (a, fa) = flight(&Scenario::paper(), 42);
    let (b, fb) = flight(&Scenario::paper(), 42);
    let ja = serde_json::to_string(&a).expect("serialize");
    assert_eq!(ja, serde_json::to_string(&b).expect("serialize"));
    assert_eq!(fa, fb);
    // Open loop, the perturbed paper vehicle tumbles: plenty of contact and motion to compare.
    assert!(!fa.is_empty() && a.state().position_m.norm() > 1e-3);
    let (c, fc) = flight(&Scenario::paper(), 43);
    assert_ne!(a.truth().torque_bias_nm, c.truth().torque_bias_nm);
    assert_ne!(a.state().position_m, c.state().position_m);
    assert_ne!(fa, fc);
}

#[test]
fn disturbance_draws_are_independent_of_other_enables() {
    let base = Scenario::paper();
    let mut other = base;
    other.mass_properties.enabled = true;
    other.vibration.enabled = true;
    other.mocap_noise.enabled = false;
    other.actuator_dynamics.time_constant_rel_std = 0.2;
    other.tether.enabled = false;
    let (a, b) = (plant(&base, 9), plant(&other, 9));
    let (ta, tb) = (a.truth(), b.truth());
    assert_eq!(ta.torque_bias_nm, tb.torque_bias_nm);
    assert_eq!(bits(ta.lift_offset_n), bits(tb.lift_offset_n));
    assert_eq!(ta.mixing_matrix, tb.mixing_matrix);
    assert_eq!(
        bits(ta.vehicle.lift_gain_n_per_v2),
        bits(tb.vehicle.lift_gain_n_per_v2)
    );
    assert_eq!(
        bits(ta.lift_gain_drift_rel_per_s),
        bits(tb.lift_gain_drift_rel_per_s)
    );
    assert_ne!(ta.inertia_kg_m2, tb.inertia_kg_m2);
    let (mut a, mut b) = (a, b);
    for _ in 0..200 {
        a.step(&[200.0; WING_COUNT], TICK_S);
        b.step(&[200.0; WING_COUNT], TICK_S);
        assert_eq!(a.wrench().wind_m_s, b.wrench().wind_m_s);
    }
}

#[test]
fn mocap_noise_is_independent_of_dropouts() {
    let mut with_drops = Scenario::paper();
    with_drops.mocap_link.outlier_flip_prob = 0.0;
    with_drops.mocap_link.jitter_s = 0.0;
    with_drops.mocap_link.dropout_start_prob = 0.005;
    with_drops.mocap_link.dropout_mean_burst_frames = 10.0;
    let mut without = with_drops;
    without.mocap_link.dropout_start_prob = 0.0;
    let (mut a, mut b) = (
        mocap_model(&with_drops, Quat::identity(), 3),
        mocap_model(&without, Quat::identity(), 3),
    );
    let mut compared = 0;
    for k in 0..5000 {
        let delivered = a.capture(&Vec3::zeros(), &Quat::identity());
        b.capture(&Vec3::zeros(), &Quat::identity());
        let now = 2e-3 * f64::from(k) + 4e-3;
        let fb = b.poll(now).expect("no dropouts");
        if delivered && let Some(fa) = a.poll(now) {
            assert_eq!(fa.position_m, fb.position_m);
            compared += 1;
        }
    }
    assert!(compared > 4000 && a.stats().dropped > 50);
}

#[test]
fn scenario_rejects_negative_noise_naming_the_field() {
    let mut s = Scenario::nominal();
    s.mocap_noise.position_std_m = -1e-4;
    let err = s.validate().expect_err("negative σ_p");
    let text = err.to_string();
    assert!(
        text.contains("mocap_noise.position_std_m") && text.contains("-0.0001"),
        "{text}"
    );
    assert!(text.contains("[0, 0.1]"), "{text}");
    assert!(matches!(
        Plant::new(&bee(), &s, 1),
        Err(FieldError::OutOfRange { .. })
    ));
    let mut v = bee();
    v.mass_kg = f64::NAN;
    let err = Plant::new(&v, &Scenario::calm(), 1).expect_err("NaN mass");
    assert!(err.to_string().contains("vehicle.mass_kg"), "{err}");
}

#[test]
fn scenario_round_trips_through_json() {
    for name in Scenario::BUILT_IN_NAMES {
        let s = Scenario::by_name(name).expect("built-in");
        let json = serde_json::to_string_pretty(&s).expect("serialize");
        let back: Scenario = serde_json::from_str(&json).expect("deserialize");
        assert_eq!(back, s, "{name}");
    }
    let partial: Scenario =
        serde_json::from_str(r#"{"wind": {"enabled": true, "std_m_s": [0.3, 0.3, 0.1]}}"#)
            .expect("partial file");
    assert!(partial.wind.enabled && (partial.wind.correlation_time_s - 0.5).abs() < 1e-15);
    assert_eq!(partial.mocap_noise, Scenario::calm().mocap_noise);
    let unknown = serde_json::from_str::<Scenario>(r#"{"wind": {"enabled": true, "gusty": 1}}"#);
    assert!(unknown.is_err());
}

#[test]
fn truth_is_nominal_in_calm_and_perturbed_in_paper() {
    let calm = plant(&Scenario::calm(), 1);
    assert_eq!(calm.truth().mixing_matrix, bee().wings.mixing_matrix());
    assert_eq!(calm.truth().vehicle, bee());
    let paper = plant(&Scenario::paper(), 1);
    let m_nom = bee().wings.mixing_matrix();
    let rel = (paper.truth().mixing_matrix - m_nom).norm() / m_nom.norm();
    assert!(rel > 1e-3 && rel < 0.3, "relative map error {rel}");
    assert!(paper.truth().torque_bias_nm.norm() > 0.0);
}
