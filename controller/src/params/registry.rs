//! Every parameter of the flight core, declared once: key, kind, default, bounds, UI step,
//! whether it may change in flight, and a one-line doc citing SPEC.md (the paper's values are
//! marked [PAPER], engineering estimates [EST]). The schema ([`REGISTRY`]), the typed keys
//! ([`key`]) and the choice enums' names all come from these rows.

use crate::control::rbf::RbfLayout;
use crate::estimate::{Discretisation, LatencyMode};
use crate::flight::FailsafeAction;

/// The robustness modification of the adaptation law (`mrac.modification`); its constants are
/// separate parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModificationKind {
    /// The paper's ideal gradient law.
    None,
    /// σ-modification (`mrac.sigma`).
    Sigma,
    /// e-modification (`mrac.emod_mu`).
    EMod,
    /// Projection (`mrac.projection_weight_max_n`, `mrac.projection_tolerance`).
    Projection,
}

crate::choice!(ModificationKind {
    None = "none",
    Sigma = "sigma",
    EMod = "emod",
    Projection = "projection",
});
crate::choice!(RbfLayout {
    Diagonal = "diagonal",
    Random = "random"
});
crate::choice!(LatencyMode {
    None = "none",
    Extrapolate = "extrapolate",
    Replay = "replay",
});
crate::choice!(Discretisation {
    BackwardEuler = "backward_euler",
    Tustin = "tustin",
    Zoh = "zoh",
    RampInvariant = "ramp_invariant",
});
crate::choice!(FailsafeAction {
    Descend = "descend",
    Kill = "kill"
});

crate::parameters! {
    group position {
        // Position law, eq. 4 (SPEC §3.1) [PAPER].
        /// Proportional gain K_p on x and y [PAPER]
        kp_xy: real = 1.8e-2, "N/m" in [1e-5, 1.0] step 1e-3; flight;
        /// Proportional gain K_p on z [PAPER]
        kp_z: real = 2.0e-2, "N/m" in [1e-5, 1.0] step 1e-3; flight;
        /// Integral gain K_i on x and y [PAPER]
        ki_xy: real = 5e-3, "N/(m·s)" in [1e-6, 1.0] step 1e-3; flight;
        /// Integral gain K_i on z [PAPER]
        ki_z: real = 15e-3, "N/(m·s)" in [1e-6, 1.0] step 1e-3; flight;
        /// Derivative gain K_d on x and y [PAPER]
        kd_xy: real = 2e-3, "N·s/m" in [1e-6, 0.1] step 1e-4; flight;
        /// Derivative gain K_d on z [PAPER]
        kd_z: real = 5e-3, "N·s/m" in [1e-6, 0.1] step 1e-4; flight;
        /// Freeze ξ while thrust, tilt or torque saturate (SPEC §3.8.5)
        anti_windup: flag = false; flight;
    }
    group mrac {
        // Lyapunov weights, eq. 12 (SPEC §3.4) [PAPER].
        /// Lyapunov weight Q on ξ, all axes [PAPER: 0]
        q_integral: real = 0.0, "1" in [0.0, 1e3] step 1e-3; flight;
        /// Lyapunov weight Q on r_e, x and y [PAPER]
        q_position_xy: real = 1e-2, "1" in [0.0, 1e3] step 1e-3; flight;
        /// Lyapunov weight Q on r_e, z [PAPER]
        q_position_z: real = 0.5, "1" in [0.0, 1e3] step 1e-2; flight;
        /// Lyapunov weight Q on ṙ_e, x and y [PAPER]
        q_velocity_xy: real = 1e-4, "1" in [0.0, 1e3] step 1e-5; flight;
        /// Lyapunov weight Q on ṙ_e, z [PAPER]
        q_velocity_z: real = 5e-3, "1" in [0.0, 1e3] step 1e-4; flight;
        // MRAC (SPEC §3.5–3.8).
        /// Adaptation gain γ of eq. 13 [PAPER]
        gamma: real = 5e-4, "1" in [0.0, 1.0] step 1e-4; flight;
        /// Number of Gaussian RBFs n [PAPER: 40]
        rbf_count: integer = 40, "1" in [1, 64] step 1; ground;
        /// RBF centre layout: SPEC §3.6 interpretation A (diagonal) or B (random)
        rbf_layout: choice(RbfLayout) = "diagonal"; ground;
        /// Lowest RBF centre coordinate [PAPER: −5]
        rbf_center_min: real = -5.0, "m | m/s" in [-100.0, 100.0] step 0.1; ground;
        /// Highest RBF centre coordinate [PAPER: 5]
        rbf_center_max: real = 5.0, "m | m/s" in [-100.0, 100.0] step 0.1; ground;
        /// Smallest RBF width σ [PAPER: 0.01]
        rbf_sigma_min: real = 0.01, "m | m/s" in [1e-4, 100.0] step 0.01; ground;
        /// Largest RBF width σ [PAPER: 5]
        rbf_sigma_max: real = 5.0, "m | m/s" in [1e-4, 100.0] step 0.1; ground;
        /// Seed of the random RBF layout
        rbf_seed: integer = 0, "1" in [0, u32::MAX] step 1; ground;
        /// Robustness modification of the adaptation law (SPEC §3.8) [PAPER: none]
        modification: choice(ModificationKind) = "none"; flight;
        /// σ-modification leakage; time constant 1/(γσ) (SPEC §3.8.2)
        sigma: real = 200.0, "1" in [0.0, 1e6] step 10.0; flight;
        /// e-modification leakage gain μ (SPEC §3.8.3)
        emod_mu: real = 1.0, "1" in [0.0, 1e6] step 0.1; flight;
        /// Projection bound on each column norm of Ŵ (SPEC §3.8.1)
        projection_weight_max_n: real = 1e-4, "N" in [1e-9, 1.0] step 1e-5; flight;
        /// Projection tolerance band ε (SPEC §3.8.1)
        projection_tolerance: real = 0.1, "1" in [1e-3, 1.0] step 0.01; flight;
        /// Dead-zone on |e_j| for x and y; 0 = off (SPEC §3.8.4: 8e-4)
        deadzone_xy: real = 0.0, "1" in [0.0, 1.0] step 1e-4; flight;
        /// Dead-zone on |e_z|; 0 = off (SPEC §3.8.4: 1.6e-2)
        deadzone_z: real = 0.0, "1" in [0.0, 1.0] step 1e-3; flight;
        /// Per-axis limit on |f_ad|; 0 = off (SPEC §3.8.5: 0.3 m g ≈ 2.8e-4)
        force_limit_n: real = 0.0, "N" in [0.0, 1e-2] step 1e-5; flight;
        /// Freeze Ŵ while thrust, tilt or torque saturate (SPEC §3.8.5)
        freeze_on_saturation: flag = false; flight;
        /// Re-sync z_r ← z when the reference or the gains change (SPEC §3.3.4)
        resync_on_mode_change: flag = true; flight;
        /// Forget Ŵ at each take-off (else warm-start from the last flight)
        reset_between_flights: flag = true; ground;
        /// Lift-off detection: height (SPEC §3.3.1)
        engage_height_m: real = 0.01, "m" in [0.0, 0.5] step 1e-3; flight;
        /// Lift-off detection: thrust as a fraction of m g (SPEC §3.3.1)
        engage_thrust_fraction: real = 0.8, "1" in [0.0, 1.5] step 0.05; flight;
        /// Lift-off detection: how long both hold (SPEC §3.3.1)
        engage_hold_s: real = 0.05, "s" in [0.0, 2.0] step 0.01; flight;
        /// Adaptation freezes below this height while landing (SPEC §3.8.6)
        landing_freeze_height_m: real = 0.01, "m" in [0.0, 0.5] step 1e-3; flight;
    }
    group attitude {
        // Attitude law (SPEC §2) [EST].
        /// Attitude gain K_q, roll and pitch: 2Jω_n², ω_n = 40 rad/s [EST; SPEC §2.3's 60 rad/s is unstable with the 8-ms actuator lag]
        kq_roll_pitch: real = 7.04e-6, "N·m" in [1e-9, 1e-3] step 1e-7; flight;
        /// Attitude gain K_q, yaw: ω_n = 20 rad/s [EST; SPEC §2.3: 30 rad/s, lowered with roll/pitch]
        kq_yaw: real = 1.28e-6, "N·m" in [1e-9, 1e-3] step 1e-8; flight;
        /// Rate gain K_ω, roll and pitch: 2ζω_nJ, ζ = 0.9 [EST]
        kw_roll_pitch: real = 1.584e-7, "N·m·s" in [1e-11, 1e-4] step 1e-9; flight;
        /// Rate gain K_ω, yaw: 2ζω_nJ, ζ = 0.9 [EST]
        kw_yaw: real = 5.76e-8, "N·m·s" in [1e-11, 1e-4] step 1e-9; flight;
        /// Optional attitude integral gain, roll and pitch; 0 = off [PAPER: none]
        ki_roll_pitch: real = 0.0, "N·m/s" in [0.0, 1e-3] step 1e-7; flight;
        /// Optional attitude integral gain, yaw; 0 = off
        ki_yaw: real = 0.0, "N·m/s" in [0.0, 1e-3] step 1e-8; flight;
        /// Largest commanded tilt of b3 from n3 (35°) (SPEC §2.1)
        tilt_max_rad: real = 0.610_865_238_198_015_2, "rad" in [0.05, 1.2] step 0.01; flight;
        /// Smallest vertical desired force as a fraction of m g (SPEC §2.1)
        thrust_min_fraction: real = 0.2, "1" in [0.0, 1.0] step 0.05; flight;
        /// Hysteresis δ of the sign of q_e0 (SPEC §2.2)
        sign_hysteresis: real = 0.1, "1" in [0.0, 0.5] step 0.01; flight;
        /// Add ω̂ × Ĵω̂ to the torque (SPEC §2.3)
        gyroscopic_compensation: flag = true; flight;
    }
    group ekf {
        // Hybrid MEKF for q, ω (SPEC §4.2).
        /// Mocap attitude noise σ_m per axis (0.3°) [EST]
        sigma_meas_rad: real = 5.2e-3, "rad" in [1e-5, 0.2] step 1e-4; flight;
        /// Rate random walk σ_α = σ_τ/J [DERIVED]
        sigma_alpha: real = 10.0, "rad/s^1.5" in [0.01, 1e3] step 1.0; flight;
        /// Rate random walk before lift-off, when ground contact torques are unmodelled
        ground_sigma_alpha: real = 300.0, "rad/s^1.5" in [0.01, 1e4] step 10.0; flight;
        /// Attitude process noise (regularisation)
        sigma_theta_w: real = 1e-4, "rad/s^0.5" in [0.0, 1e-1] step 1e-5; flight;
        /// χ²₃ innovation gate; 16.27 = 99.9 % (SPEC §4.2)
        gate_chi2: real = 16.27, "1" in [1.0, 1e6] step 0.5; flight;
        /// Consecutive gate rejections after which the MEKF re-seeds (a 180° outlier is one frame)
        reinit_after_rejections: integer = 5, "1" in [1, 1000] step 1; flight;
        /// Assumed mocap latency L (SPEC §4.2)
        latency_s: real = 4e-3, "s" in [0.0, 0.03] step 5e-4; flight;
        /// Nominal actuator lag applied to τ_cmd before it drives the MEKF; 0 = raw τ_cmd as in the paper (SPEC §1.1 τ_act)
        actuator_lag_s: real = 8e-3, "s" in [0.0, 0.05] step 5e-4; flight;
        /// Add the nominal drag torque r_w × (−b_w (R̂ᵀv̂ + ω̂ × r_w)) (still air) to the MEKF's torque input; off = τ_cmd only, as in the paper (SPEC §4.2)
        drag_torque_input: flag = false; flight;
        /// Time constant of the running mean of the MEKF's torque input, which is removed from the input as the standing torque the attitude loop holds against a bias the model lacks (so a mocap gap does not spin the prediction up); 0 = the input of SPEC §4.2
        standing_torque_time_constant_s: real = 1.0, "s" in [0.0, 100.0] step 0.1; flight;
        /// Latency compensation: none, extrapolate (b) or replay (a) (SPEC §4.2)
        latency_mode: choice(LatencyMode) = "replay"; flight;
    }
    group ekf_desired {
        // Desired-rate filter (SPEC §4.3).
        /// Desired-rate random walk σ_α,d (SPEC §4.3)
        sigma_alpha: real = 60.0, "rad/s^1.5" in [0.01, 1e4] step 5.0; flight;
        /// q_d 'measurement' noise (1°) (SPEC §4.3)
        sigma_meas_rad: real = 1.745_329_251_994_329_5e-2, "rad" in [1e-5, 0.5] step 1e-3; flight;
    }
    group lpf {
        // Benchmark derivative filters D(s) (SPEC §4.1) [EST].
        /// λ of D(s) for position → velocity (used by every configuration)
        position_lambda_rad_s: real = 125.0, "rad/s" in [1.0, 2000.0] step 5.0; flight;
        /// λ of D(s) for q → ω (benchmark rates); SPEC's 60–150 rad/s does not stabilise the simulated Bee++ with τ_act = 8 ms
        attitude_lambda_rad_s: real = 500.0, "rad/s" in [1.0, 5000.0] step 10.0; flight;
        /// λ of D(s) for q_d → ω_d (benchmark rates); faster makes ω_d a double derivative of the mocap noise
        desired_lambda_rad_s: real = 60.0, "rad/s" in [1.0, 5000.0] step 5.0; flight;
        /// Discretisation of D(s) (SPEC §4.1)
        discretisation: choice(Discretisation) = "backward_euler"; flight;
    }
    group flight {
        // Flight phases.
        /// Duration of the take-off ramp to the first setpoint
        takeoff_duration_s: real = 2.0, "s" in [0.2, 30.0] step 0.1; flight;
        /// Duration of the landing descent
        landing_duration_s: real = 3.0, "s" in [0.2, 30.0] step 0.1; flight;
        /// Blend time when the trajectory changes (SPEC §6.2: 2–3 s)
        transfer_duration_s: real = 2.5, "s" in [0.1, 30.0] step 0.1; flight;
    }
    group failsafe {
        // Failsafes (DESIGN §3).
        /// No mocap frame for this long triggers TRACKING_LOST (SPEC §4.2)
        mocap_stale_s: real = 0.05, "s" in [0.004, 1.0] step 0.005; flight;
        /// Tilt beyond this (60°) triggers the failsafe
        tilt_limit_rad: real = 1.047_197_551_196_597_7, "rad" in [0.1, 3.2] step 0.05; flight;
        /// Half-width of the arena box in x and y
        geofence_xy_m: real = 0.5, "m" in [0.05, 10.0] step 0.05; flight;
        /// Ceiling of the arena box
        geofence_z_max_m: real = 0.6, "m" in [0.05, 10.0] step 0.05; flight;
        /// What the stale-mocap failsafe does: blind level descent or kill
        action_mocap_stale: choice(FailsafeAction) = "descend"; flight;
        /// What the geofence failsafe does: position-controlled descent or kill
        action_geofence: choice(FailsafeAction) = "descend"; flight;
        /// What the tilt failsafe does: position-controlled descent or kill (a non-finite estimate always kills)
        action_tilt: choice(FailsafeAction) = "descend"; flight;
        /// Yaw error (estimate against the reference, followed through whole turns) beyond this (half a turn) for `yaw_lost_s` triggers the yaw-lost failsafe: a vehicle that spins has lost its yaw authority (a hard vehicle's take-off can drift 110° and recover)
        yaw_error_limit_rad: real = std::f64::consts::PI, "rad" in [0.05, 20.0] step 0.05; flight;
        /// How long the yaw error must stay beyond its limit
        yaw_lost_s: real = 0.5, "s" in [0.01, 10.0] step 0.05; flight;
        /// What the yaw-lost failsafe does: position-controlled descent or kill
        action_yaw_lost: choice(FailsafeAction) = "descend"; flight;
        /// A gap between two control ticks longer than this fires the loop-stalled failsafe: the vehicle flew that long unattended, on its last command until the drive's 20-ms timeout and with the wings off after it (the station's stall bound, 50 ms, is the default; only a vehicle whose world moves on while the loop stalls sees a gap, and a stall under 20 periods, 10 ms, is caught up tick by tick and never reaches the flight clock, hence the lower bound)
        loop_stall_s: real = 0.05, "s" in [0.011, 1.0] step 0.001; flight;
        /// What the loop-stalled failsafe does: position-controlled descent or kill
        action_loop_stalled: choice(FailsafeAction) = "descend"; flight;
        /// Vertical speed of the failsafe descent
        descent_rate_m_s: real = 0.05, "m/s" in [0.005, 1.0] step 0.005; flight;
        /// Arm and take-off are refused while the measured attitude is tilted more than this (15°) from level: an inverted or fallen vehicle must be set upright first
        prearm_tilt_limit_rad: real = 0.261_799_387_799_149_4, "rad" in [0.01, 3.2] step 0.01; flight;
    }
}
