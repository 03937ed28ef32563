//! Environment sections of a [`super::Scenario`]: ground contact (SPEC §1.5), the take-off
//! placement, D1 tether, D2 wind and D10 ground effect (SPEC §5).

use serde::{Deserialize, Serialize};

use controller::math::Vec3;

use controller::validate::{FieldError, check, check_positive, check3};

/// Ground contact on the four leg tips (SPEC §1.5); per leg.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GroundConfig {
    /// Normal spring stiffness per leg, N/m (SPEC: ≈ 50).
    pub stiffness_n_per_m: f64,
    /// Normal damping per leg, N·s/m (SPEC: ≈ 0.01).
    pub damping_n_s_per_m: f64,
    /// Coulomb friction coefficient μ (SPEC: ≈ 0.5).
    pub friction_coeff: f64,
    /// Tangential (stiction) spring per leg, N/m.
    pub tangential_stiffness_n_per_m: f64,
    /// Tangential damping per leg, N·s/m.
    pub tangential_damping_n_s_per_m: f64,
    /// Radius of the leg tips from the body z-axis, m (legs under the wings, 45° + k·90°).
    pub leg_radius_m: f64,
}

impl Default for GroundConfig {
    fn default() -> Self {
        Self {
            stiffness_n_per_m: 50.0,
            damping_n_s_per_m: 0.01,
            friction_coeff: 0.5,
            tangential_stiffness_n_per_m: 50.0,
            tangential_damping_n_s_per_m: 0.01,
            leg_radius_m: 8e-3,
        }
    }
}

/// Where the vehicle stands before take-off: the lab places it by hand on the floor under the
/// target, a few millimetres off. The take-off climbs from where it stands and the transfer to
/// the mission moves it across, which leaves the lateral integral ξ with a state the hover does
/// not need and excites the slow lateral mode (SPEC §2: ≈ 3.5 s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TakeoffConfig {
    /// Whether the placement is drawn (off: at the origin, under the paper's hover point).
    pub enabled: bool,
    /// Std of the placement per horizontal axis, m (5 mm; clipped at ±2.5 std).
    pub placement_std_m: f64,
}

impl Default for TakeoffConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            placement_std_m: 5e-3,
        }
    }
}

impl TakeoffConfig {
    /// Rejects non-finite or out-of-range values (field paths `takeoff.*`).
    ///
    /// # Errors
    /// [`FieldError`] for the first offending field.
    pub fn validate(&self) -> Result<(), FieldError> {
        check("takeoff.placement_std_m", self.placement_std_m, 0.0, 0.1)
    }
}

/// D1: power-tether tension at `r_att` (SPEC §5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TetherConfig {
    /// Whether the tether acts.
    pub enabled: bool,
    /// Linear stiffness toward the anchor k_tet, N/m (2e-4; 0–1e-3).
    pub stiffness_n_per_m: f64,
    /// Weight of the hanging wire w_wire·ℓ, N, along −n3 (10 µN; 0–50 µN).
    pub wire_weight_n: f64,
    /// Angular stiffness k_θ on roll and pitch, N·m/rad (0; 0–0.5e-6).
    pub angular_stiffness_nm_per_rad: f64,
    /// Attachment point r_att relative to the CoM, body frame, m ([0, 0, −6 mm]).
    pub attachment_point_body_m: Vec3,
    /// Tether anchor r_anchor in 𝒩, m.
    pub anchor_world_m: Vec3,
}

impl Default for TetherConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            stiffness_n_per_m: 2e-4,
            wire_weight_n: 10e-6,
            angular_stiffness_nm_per_rad: 0.0,
            attachment_point_body_m: Vec3::new(0.0, 0.0, -6e-3),
            anchor_world_m: Vec3::zeros(),
        }
    }
}

/// A wind step of D2: the wind jumps by `velocity_m_s` at `start_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindStep {
    /// Whether the step happens.
    pub enabled: bool,
    /// Time of the step, s on the flight clock.
    pub start_s: f64,
    /// Wind added from `start_s` on, 𝒩, m/s.
    pub velocity_m_s: Vec3,
}

impl Default for WindStep {
    fn default() -> Self {
        Self {
            enabled: false,
            start_s: 10.0,
            velocity_m_s: Vec3::new(0.3, 0.0, 0.0),
        }
    }
}

/// A 1-cosine gust of D2: `peak/2 · (1 − cos(2π (t − start)/duration))` during the gust.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindGust {
    /// Whether the gust happens.
    pub enabled: bool,
    /// Start of the gust, s on the flight clock.
    pub start_s: f64,
    /// Length of the gust, s.
    pub duration_s: f64,
    /// Peak wind of the gust, 𝒩, m/s (SPEC: up to 0.8–1.6 m/s).
    pub peak_m_s: Vec3,
}

impl Default for WindGust {
    fn default() -> Self {
        Self {
            enabled: false,
            start_s: 10.0,
            duration_s: 1.0,
            peak_m_s: Vec3::new(0.8, 0.0, 0.0),
        }
    }
}

/// D2: wind, an Ornstein–Uhlenbeck process per axis plus mean, step and gust (SPEC §5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WindConfig {
    /// Whether wind acts (through the drag model of SPEC §1.2).
    pub enabled: bool,
    /// Stationary standard deviation of the OU wind per 𝒩 axis, m/s (0.05 indoor, 0.3 stress).
    pub std_m_s: Vec3,
    /// OU correlation time τ_c, s (0.5).
    pub correlation_time_s: f64,
    /// Constant mean wind, 𝒩, m/s.
    pub mean_m_s: Vec3,
    /// Optional step.
    pub step: WindStep,
    /// Optional 1-cosine gust.
    pub gust: WindGust,
}

impl Default for WindConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            std_m_s: Vec3::repeat(0.05),
            correlation_time_s: 0.5,
            mean_m_s: Vec3::zeros(),
            step: WindStep::default(),
            gust: WindGust::default(),
        }
    }
}

/// D10: ground effect, thrust multiplier `1 + gain·exp(−z/decay_height)` (SPEC §5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GroundEffectConfig {
    /// Whether ground effect acts.
    pub enabled: bool,
    /// Extra thrust fraction at z = 0 (0.1).
    pub thrust_gain: f64,
    /// Decay height, m (5 mm).
    pub decay_height_m: f64,
}

impl Default for GroundEffectConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            thrust_gain: 0.1,
            decay_height_m: 5e-3,
        }
    }
}

impl GroundConfig {
    /// Rejects non-finite or out-of-range values (field paths `ground.*`).
    ///
    /// # Errors
    /// [`FieldError`] for the first offending field.
    pub fn validate(&self) -> Result<(), FieldError> {
        check_positive("ground.stiffness_n_per_m", self.stiffness_n_per_m, 1e4)?;
        check(
            "ground.damping_n_s_per_m",
            self.damping_n_s_per_m,
            0.0,
            10.0,
        )?;
        check("ground.friction_coeff", self.friction_coeff, 0.0, 5.0)?;
        let kt = self.tangential_stiffness_n_per_m;
        check_positive("ground.tangential_stiffness_n_per_m", kt, 1e4)?;
        let ct = self.tangential_damping_n_s_per_m;
        check("ground.tangential_damping_n_s_per_m", ct, 0.0, 10.0)?;
        check_positive("ground.leg_radius_m", self.leg_radius_m, 0.1)
    }
}

impl TetherConfig {
    /// Rejects non-finite or out-of-range values (field paths `tether.*`).
    ///
    /// # Errors
    /// [`FieldError`] for the first offending field.
    pub fn validate(&self) -> Result<(), FieldError> {
        check("tether.stiffness_n_per_m", self.stiffness_n_per_m, 0.0, 1.0)?;
        check("tether.wire_weight_n", self.wire_weight_n, 0.0, 1e-3)?;
        let kth = self.angular_stiffness_nm_per_rad;
        check("tether.angular_stiffness_nm_per_rad", kth, 0.0, 1e-4)?;
        check3(
            "tether.attachment_point_body_m",
            &self.attachment_point_body_m,
            -0.1,
            0.1,
        )?;
        check3("tether.anchor_world_m", &self.anchor_world_m, -100.0, 100.0)
    }
}

impl WindConfig {
    /// Rejects non-finite or out-of-range values (field paths `wind.*`).
    ///
    /// # Errors
    /// [`FieldError`] for the first offending field.
    pub fn validate(&self) -> Result<(), FieldError> {
        check3("wind.std_m_s", &self.std_m_s, 0.0, 10.0)?;
        check_positive("wind.correlation_time_s", self.correlation_time_s, 1000.0)?;
        check3("wind.mean_m_s", &self.mean_m_s, -20.0, 20.0)?;
        check("wind.step.start_s", self.step.start_s, 0.0, 1e6)?;
        check3(
            "wind.step.velocity_m_s",
            &self.step.velocity_m_s,
            -20.0,
            20.0,
        )?;
        check("wind.gust.start_s", self.gust.start_s, 0.0, 1e6)?;
        check_positive("wind.gust.duration_s", self.gust.duration_s, 1000.0)?;
        check3("wind.gust.peak_m_s", &self.gust.peak_m_s, -20.0, 20.0)
    }
}

impl GroundEffectConfig {
    /// Rejects non-finite or out-of-range values (field paths `ground_effect.*`).
    ///
    /// # Errors
    /// [`FieldError`] for the first offending field.
    pub fn validate(&self) -> Result<(), FieldError> {
        check("ground_effect.thrust_gain", self.thrust_gain, 0.0, 1.0)?;
        check_positive("ground_effect.decay_height_m", self.decay_height_m, 0.1)
    }
}
