//! Hover trim calibration (SPEC §1.3 step 5): fly the vehicle at hover, average what each wing
//! needed, and give the mixer per-wing lift gains that make those voltages the balanced hover.
//!
//! A lab trims every prototype before it flies experiments: fabrication leaves each wing with
//! its own lift gain (10–20 %, D4) and a misalignment offset (D3), and the untrimmed vehicle
//! hovers only with a standing attitude error that the P-D attitude law of the paper holds
//! against those torques. The calibration here is what a lab does by hand, flown on the same
//! vehicle (the same seed) the experiment will fly, in still air (D2 off: the lab trims with the
//! arena's air calm; D11 off: the drift of the trim's minutes is not the experiment's; every
//! draw of the vehicle itself is the seed's):
//!
//! 1. take off and hover at the paper's point for [`TrimPlan::hover_s`], with a slow attitude
//!    integral (`K_I = 0.2 K_q /s`, SPEC §2.3's suggestion) so that the hover becomes level in
//!    spite of the untrimmed torques;
//! 2. over the last [`TrimPlan::average_s`], average each wing's squared drive amplitude `V̄_i²`
//!    (lift is proportional to `V²`, so this is each wing's mean lift up to its unknown gain);
//! 3. the balanced hover is the nominal map's `L* = M̂⁻¹ [m̂g, 0, 0, 0]`, so the trimmed gain is
//!    `k̂_L,i = L*_i / V̄_i²`.
//!
//! A hard-to-fly prototype — a wing near the end of the gain range, whose balanced hover needs
//! 96 % of the drive — may not survive the first calibration's take-off: the untrimmed mixer asks
//! the weak wing for more than it has, the attitude loop saturates it and diverges. A lab then
//! trims more gently, and so does [`calibrate_hover`] when the first hover fails
//! ([`TrimPlan::gentle`]): roll/pitch attitude gains halved (`K_ω` by √2, the same damping), a
//! faster attitude integral, the lateral position gains halved (`K_d` by √2), so the loop asks
//! for less torque while the integral learns the imbalance.
//!
//! With these gains the mixer commands the calibrated voltages at hover with zero torque, and
//! its per-wing lift limits `k̂_L,i V_max²` are the ones the wings really have, so its saturation
//! priorities work on the true headroom. Everything that is not constant — drift, wind, noise —
//! stays for the controller. Pure and deterministic, like the rest of the crate.

use nalgebra::Vector4;
use serde::{Deserialize, Serialize};

use crate::scenario::Scenario;
use crate::simulation::{FlightError, FlightPlan, fly};
use controller::flight::{FlightConfig, Mode};
use controller::trajectory::{BlendDuration, Trajectory};
use controller::vehicle::WING_COUNT;

/// How the calibration hover is flown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrimPlan {
    /// Hover after take-off, s (the calibration flies no transfer blend: the take-off ends on
    /// the hover point).
    pub hover_s: f64,
    /// The averaged tail of the hover, s (at most `hover_s`).
    pub average_s: f64,
    /// Attitude integral gain during the calibration, as a fraction of K_q per second.
    pub attitude_integral_per_s: f64,
    /// A calibrated gain further than this fraction from the nominal one is refused.
    pub gain_tolerance_rel: f64,
    /// The second, gentler calibration flown when the first hover fails (`None`: none).
    pub gentle: Option<GentleTrim>,
}

/// How a second, gentler calibration hover softens the loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GentleTrim {
    /// Factor on the roll and pitch attitude gain `K_q` (`K_ω` by its square root).
    pub attitude_gain_scale: f64,
    /// Attitude integral gain, as a fraction of the softened `K_q` per second (every axis).
    pub attitude_integral_per_s: f64,
    /// Factor on the lateral position gain `K_p` (`K_d` by its square root).
    pub position_gain_scale: f64,
}

impl Default for GentleTrim {
    /// `K_q × 0.5`, `K_I = 1 K_q /s`, lateral `K_p × 0.5`: the softest loop that trimmed every
    /// seed of the 30-seed study's `paper` scenario.
    fn default() -> Self {
        Self {
            attitude_gain_scale: 0.5,
            attitude_integral_per_s: 1.0,
            position_gain_scale: 0.5,
        }
    }
}

impl GentleTrim {
    /// `config` softened.
    ///
    /// # Errors
    /// [`TrimError::Plan`] for a scale that is not in (0, 1] or an integral that is negative,
    /// or softened position gains that do not certify.
    fn soften(&self, config: &FlightConfig) -> Result<FlightConfig, TrimError> {
        let unit = |x: f64| x > 0.0 && x <= 1.0;
        if !(unit(self.attitude_gain_scale) && unit(self.position_gain_scale)) {
            return Err(TrimError::Plan(
                "the gentle trim's gain scales must be in (0, 1]",
            ));
        }
        if !(self.attitude_integral_per_s.is_finite() && self.attitude_integral_per_s >= 0.0) {
            return Err(TrimError::Plan(
                "the gentle trim's attitude_integral_per_s must be non-negative",
            ));
        }
        let mut c = config.clone();
        for axis in 0..2 {
            c.attitude.kq_nm[axis] *= self.attitude_gain_scale;
            c.attitude.kw_nm_s[axis] *= self.attitude_gain_scale.sqrt();
        }
        c.attitude.ki_nm_per_s = c.attitude.kq_nm * self.attitude_integral_per_s;
        let mut gains = c.position.gains;
        for axis in 0..2 {
            gains.kp_n_per_m[axis] *= self.position_gain_scale;
            gains.kd_n_s_per_m[axis] *= self.position_gain_scale.sqrt();
        }
        c.position = c.position.with_gains(&gains).map_err(|_| {
            TrimError::Plan("the gentle trim's softened position gains do not certify")
        })?;
        Ok(c)
    }
}

impl Default for TrimPlan {
    /// 2.5 s of hover, the last 2 s averaged, `K_I = 0.2 K_q /s`, gains within ±50 %, and the
    /// default gentle retry.
    fn default() -> Self {
        Self {
            hover_s: 2.5,
            average_s: 2.0,
            attitude_integral_per_s: 0.2,
            gain_tolerance_rel: 0.5,
            gentle: Some(GentleTrim::default()),
        }
    }
}

/// The result of one calibration hover.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HoverTrim {
    /// Per-wing lift gain for the mixer, N/V².
    pub lift_gain_n_per_v2: [f64; WING_COUNT],
    /// RMS drive amplitude `√(V̄²)` of each wing over the averaged tail, V.
    pub hover_voltage_v: [f64; WING_COUNT],
}

impl HoverTrim {
    /// `config` with the mixer's lift gains replaced by the calibrated ones.
    #[must_use]
    pub fn applied_to(&self, mut config: FlightConfig) -> FlightConfig {
        config.mixer.lift_gain_n_per_v2 = self.lift_gain_n_per_v2;
        config
    }

    /// Each calibrated gain relative to `nominal_n_per_v2` (1 = unchanged).
    #[must_use]
    pub fn gain_ratio(&self, nominal_n_per_v2: &[f64; WING_COUNT]) -> [f64; WING_COUNT] {
        std::array::from_fn(|i| self.lift_gain_n_per_v2[i] / nominal_n_per_v2[i])
    }
}

/// `config` with `trim` applied, or unchanged without one.
#[must_use]
pub fn trimmed(config: FlightConfig, trim: Option<&HoverTrim>) -> FlightConfig {
    match trim {
        Some(t) => t.applied_to(config),
        None => config,
    }
}

/// Why a calibration could not produce a trim.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrimError {
    /// The plan itself is unusable.
    #[error("trim plan: {0}")]
    Plan(&'static str),
    /// The calibration hover did not fly to its end.
    #[error("the calibration hover failed: {0}")]
    Flight(FlightError),
    /// Neither the calibration hover nor the gentle one flew to its end.
    #[error("the calibration hover failed: {first}; the gentle one too: {gentle}")]
    GentleFailed {
        /// The first hover's failure.
        first: FlightError,
        /// The gentle hover's failure.
        gentle: FlightError,
    },
    /// A wing's calibrated gain is not plausible: the wing is broken or the hover was not steady.
    #[error(
        "wing {wing}: calibrated lift gain is {ratio:.3}× the nominal one, outside the accepted ±{tolerance:.0} %"
    )]
    Implausible {
        /// Wing index, 1-based (FL, BL, BR, FR).
        wing: usize,
        /// Calibrated over nominal gain.
        ratio: f64,
        /// Accepted deviation, percent.
        tolerance: f64,
    },
}

// Not a `#[source]`: the message already holds the flight's error, and an error chain would say
// it twice.
impl From<FlightError> for TrimError {
    fn from(e: FlightError) -> Self {
        Self::Flight(e)
    }
}

/// Flies the calibration hover of `plan` on the vehicle of `scenario` and `seed`, in still air,
/// and returns the trim for `config`'s mixer.
///
/// # Errors
/// [`TrimError`] when the plan is unusable, the hover fails, or a gain is implausible.
pub fn calibrate_hover(
    config: &FlightConfig,
    scenario: &Scenario,
    seed: u64,
    plan: &TrimPlan,
) -> Result<HoverTrim, TrimError> {
    if !(plan.hover_s.is_finite() && plan.hover_s > 0.0) {
        return Err(TrimError::Plan("hover_s must be positive"));
    }
    if !(plan.average_s > 0.0 && plan.average_s <= plan.hover_s) {
        return Err(TrimError::Plan("average_s must be in (0, hover_s]"));
    }
    if !(plan.attitude_integral_per_s.is_finite() && plan.attitude_integral_per_s >= 0.0) {
        return Err(TrimError::Plan(
            "attitude_integral_per_s must be non-negative",
        ));
    }
    if !(plan.gain_tolerance_rel > 0.0 && plan.gain_tolerance_rel < 1.0) {
        return Err(TrimError::Plan("gain_tolerance_rel must be in (0, 1)"));
    }
    let mut flown = config.clone();
    flown.attitude.ki_nm_per_s = flown.attitude.kq_nm * plan.attitude_integral_per_s;
    flown.phases.transfer = BlendDuration::ZERO;
    let tail = match hover_tail(&flown, scenario, seed, plan) {
        Ok(tail) => tail,
        Err(first) => {
            let Some(gentle) = &plan.gentle else {
                return Err(TrimError::Flight(first));
            };
            hover_tail(&gentle.soften(&flown)?, scenario, seed, plan)
                .map_err(|gentle| TrimError::GentleFailed { first, gentle })?
        }
    };
    let count = tail.len() as f64;
    let mean_square: [f64; WING_COUNT] =
        std::array::from_fn(|i| tail.iter().map(|v| v[i]).sum::<f64>() / count);
    let balanced =
        config.mixer.inverse_map * Vector4::new(config.vehicle.weight_n(), 0.0, 0.0, 0.0);
    let trim = HoverTrim {
        lift_gain_n_per_v2: std::array::from_fn(|i| balanced[i] / mean_square[i]),
        hover_voltage_v: mean_square.map(f64::sqrt),
    };
    for (i, ratio) in trim
        .gain_ratio(&config.mixer.lift_gain_n_per_v2)
        .into_iter()
        .enumerate()
    {
        if !(ratio.is_finite() && (ratio - 1.0).abs() <= plan.gain_tolerance_rel) {
            return Err(TrimError::Implausible {
                wing: i + 1,
                ratio,
                tolerance: plan.gain_tolerance_rel * 100.0,
            });
        }
    }
    Ok(trim)
}

/// Flies one calibration hover with `flown` and returns each flying tick's squared drive
/// amplitudes over the plan's averaged tail.
fn hover_tail(
    flown: &FlightConfig,
    scenario: &Scenario,
    seed: u64,
    plan: &TrimPlan,
) -> Result<Vec<[f64; WING_COUNT]>, FlightError> {
    let flight = FlightPlan {
        land: false,
        ..FlightPlan::paper(Trajectory::paper_hover(), plan.hover_s)
    };
    let benchmark = Mode {
        controller: controller::flight::PositionController::Benchmark,
        ..Mode::PAPER
    };
    // Squared amplitudes of every flying tick, with their times; the tail is chosen afterwards,
    // when the window's end is known.
    let mut squares: Vec<(f64, [f64; WING_COUNT])> = Vec::new();
    // The trim is flown before the experiment, in calm air; the D11 drift it met then is not the
    // one the experiment will meet, so it trims without it (its mean is zero).
    let mut still_air = *scenario;
    still_air.wind.enabled = false;
    still_air.torque_drift.enabled = false;
    let times = fly(flown.clone(), benchmark, &flight, &still_air, seed, |s| {
        squares.push((s.flight.time_s, s.flight.voltages_v.map(|v| v * v)));
    })?;
    let from_s = times.window_end_s - plan.average_s;
    Ok(squares
        .into_iter()
        .filter(|(t, _)| *t >= from_s)
        .map(|(_, v)| v)
        .collect())
}
