//! Simulated motion capture (SPEC §0, §5 D7–D8, §6.1): frames captured at every multiple of the
//! mocap period (2 ms at 500 Hz), corrupted, delayed and sometimes lost.
//!
//! For frame k captured at `t_k = k·T_m` from the true pose (r, q_NB):
//!
//! * D7: `r_rep = r + b_p + N(0, σ_p² I)`, `q_rep = q ⊗ q_err ⊗ exp(N(0, σ_m² I))` with the fixed
//!   body-frame definition error `q_err` (body-frame rotation vector noise);
//! * D8: latency `L + U(−J, J)`; a Gilbert–Elliott chain over frames (good → bad with
//!   `p_start`, bad → good with `1/mean_burst`; a frame is lost in the bad state), and with
//!   probability `p_flip` the attitude is rotated 180° about a random body axis (an outlier);
//! * optionally the reported quaternion is `−q_rep` with probability ½ (same rotation).
//!
//! Each of the three random sources has its own stream, and noise is drawn for every captured
//! frame whether or not it is then lost, so enabling dropouts does not change the noise sequence.
//! Frames in flight wait in a delay line of fixed capacity, sized at construction from the
//! largest latency; capture and poll never allocate.

use serde::{Deserialize, Serialize};

use crate::scenario::Scenario;
use controller::math::quat::{exp_map, negate};
use controller::math::rng::Rng;
use controller::math::{Quat, Vec3};
use controller::mocap::MocapFrame;

/// Tolerance for comparing times on the flight clock, s.
const TIME_EPS_S: f64 = 1e-9;

/// Mocap model parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MocapParams {
    /// Capture period T_m, s (2 ms).
    pub period_s: f64,
    /// Whether D7 noise and frame error apply.
    pub noise_enabled: bool,
    /// Position noise σ_p per axis, m.
    pub position_std_m: f64,
    /// Attitude noise σ_m per body axis (rotation vector), rad.
    pub attitude_std_rad: f64,
    /// Body-frame definition error, reported `q = q_NB ⊗ q_err`.
    pub frame_error: Quat,
    /// Fixed position error, 𝒩, m.
    pub position_bias_m: Vec3,
    /// Whether D8 latency, dropouts and outliers apply.
    pub link_enabled: bool,
    /// Constant latency, s.
    pub latency_s: f64,
    /// Half-width of the uniform latency jitter, s.
    pub jitter_s: f64,
    /// Probability per frame of entering a dropout burst.
    pub dropout_start_prob: f64,
    /// Probability per frame of leaving a dropout burst (1/mean burst length).
    pub dropout_end_prob: f64,
    /// Probability per frame of a 180° attitude outlier.
    pub outlier_flip_prob: f64,
    /// Whether the reported quaternion sign is random.
    pub random_hemisphere: bool,
}

impl MocapParams {
    /// Parameters from a validated scenario and the flight's body-frame error `frame_error`.
    #[must_use]
    pub fn new(scenario: &Scenario, frame_error: Quat) -> Self {
        let n = &scenario.mocap_noise;
        let l = &scenario.mocap_link;
        Self {
            period_s: 1.0 / scenario.mocap.rate_hz,
            noise_enabled: n.enabled,
            position_std_m: n.position_std_m,
            attitude_std_rad: n.attitude_std_rad,
            frame_error,
            position_bias_m: n.position_bias_m,
            link_enabled: l.enabled,
            latency_s: l.latency_s,
            jitter_s: l.jitter_s,
            dropout_start_prob: l.dropout_start_prob,
            dropout_end_prob: 1.0 / l.dropout_mean_burst_frames,
            outlier_flip_prob: l.outlier_flip_prob,
            random_hemisphere: scenario.mocap.random_hemisphere,
        }
    }

    /// Largest latency a frame can have, s.
    #[must_use]
    pub fn max_latency_s(&self) -> f64 {
        if self.link_enabled {
            self.latency_s + self.jitter_s
        } else {
            0.0
        }
    }
}

/// Counters of the mocap model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct MocapStats {
    /// Frames captured (delivered or not).
    pub captured: u64,
    /// Frames lost to Gilbert–Elliott dropouts.
    pub dropped: u64,
    /// Frames whose attitude was flipped 180°.
    pub outliers: u64,
    /// Frames delivered by [`MocapModel::poll`].
    pub delivered: u64,
    /// Frames overwritten because the delay line was full (0 unless misused).
    pub overflowed: u64,
}

/// The simulated mocap: random streams, dropout chain and the delay line.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MocapModel {
    params: MocapParams,
    noise_rng: Rng,
    link_rng: Rng,
    hemisphere_rng: Rng,
    next_sequence: u64,
    in_dropout: bool,
    last_delivered: Option<u64>,
    delay_line: Vec<Option<MocapFrame>>,
    stats: MocapStats,
}

impl MocapModel {
    /// A mocap model with its three independent streams (noise, link, quaternion sign).
    #[must_use]
    pub fn new(params: MocapParams, noise_rng: Rng, link_rng: Rng, hemisphere_rng: Rng) -> Self {
        let in_flight = (params.max_latency_s() / params.period_s).ceil();
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            reason = "validated latency ≤ 0.1 s and rate ≤ 10 kHz: at most 1000 frames"
        )]
        let capacity = in_flight.max(0.0) as usize + 3;
        Self {
            params,
            noise_rng,
            link_rng,
            hemisphere_rng,
            next_sequence: 0,
            in_dropout: false,
            last_delivered: None,
            delay_line: vec![None; capacity],
            stats: MocapStats::default(),
        }
    }

    /// Capture time of the next frame, s (`sequence · T_m`).
    #[must_use]
    pub fn next_capture_time_s(&self) -> f64 {
        self.next_sequence as f64 * self.params.period_s
    }

    /// Number of frame slots in the delay line.
    #[must_use]
    pub fn capacity(&self) -> usize {
        self.delay_line.len()
    }

    /// Counters so far.
    #[must_use]
    pub fn stats(&self) -> MocapStats {
        self.stats
    }

    /// Parameters in use.
    #[must_use]
    pub fn params(&self) -> &MocapParams {
        &self.params
    }

    /// Captures the next frame from the true pose at [`Self::next_capture_time_s`] (position in
    /// 𝒩, m; attitude q_NB). Returns whether the frame will be delivered (not dropped).
    pub fn capture(&mut self, position_m: &Vec3, attitude: &Quat) -> bool {
        let p = self.params;
        let capture_time_s = self.next_capture_time_s();
        let sequence = self.next_sequence;
        self.next_sequence += 1;
        self.stats.captured += 1;

        let mut reported_position = *position_m;
        let mut reported_attitude = *attitude;
        if p.noise_enabled {
            let dp = self.noise_rng.normal3(p.position_std_m);
            let dtheta = self.noise_rng.normal3(p.attitude_std_rad);
            reported_position += p.position_bias_m + dp;
            reported_attitude = reported_attitude * p.frame_error * exp_map(&dtheta);
        }

        let mut latency_s = 0.0;
        if p.link_enabled {
            latency_s = p.latency_s + self.link_rng.uniform(-p.jitter_s, p.jitter_s);
            self.in_dropout = if self.in_dropout {
                !self.link_rng.bernoulli(p.dropout_end_prob)
            } else {
                self.link_rng.bernoulli(p.dropout_start_prob)
            };
            if self.link_rng.bernoulli(p.outlier_flip_prob) {
                let mut axis = self.link_rng.normal3(1.0);
                let n = axis.norm();
                axis = if n > 1e-9 { axis / n } else { Vec3::x() };
                reported_attitude *= exp_map(&(axis * std::f64::consts::PI));
                self.stats.outliers += 1;
            }
        }
        if p.random_hemisphere && self.hemisphere_rng.bernoulli(0.5) {
            reported_attitude = negate(&reported_attitude);
        }
        if p.link_enabled && self.in_dropout {
            self.stats.dropped += 1;
            return false;
        }
        let frame = MocapFrame {
            sequence,
            capture_time_s,
            arrival_time_s: capture_time_s + latency_s,
            position_m: reported_position,
            attitude: reported_attitude,
        };
        self.enqueue(frame);
        true
    }

    /// Puts a frame into the delay line. Frames that had arrived by its capture time and are
    /// superseded by a newer arrived one are discarded first, so the line never holds more than
    /// the frames in flight plus one.
    fn enqueue(&mut self, frame: MocapFrame) {
        let now = frame.capture_time_s + TIME_EPS_S;
        let newest_arrived = self
            .delay_line
            .iter()
            .flatten()
            .filter(|f| f.arrival_time_s <= now)
            .map(|f| f.sequence)
            .max();
        if let Some(newest) = newest_arrived {
            for slot in &mut self.delay_line {
                if slot.is_some_and(|f| f.arrival_time_s <= now && f.sequence < newest) {
                    *slot = None;
                }
            }
        }
        if let Some(slot) = self.delay_line.iter_mut().find(|s| s.is_none()) {
            *slot = Some(frame);
            return;
        }
        // Unreachable with the capacity chosen in `new`; keep the newest frames anyway.
        self.stats.overflowed += 1;
        if let Some(oldest) = self
            .delay_line
            .iter_mut()
            .min_by_key(|s| s.map_or(0, |f| f.sequence))
        {
            *oldest = Some(frame);
        }
    }

    /// The newest frame that has arrived by `now_s` and is newer than every frame delivered so
    /// far; older arrived frames are discarded.
    pub fn poll(&mut self, now_s: f64) -> Option<MocapFrame> {
        let limit = now_s + TIME_EPS_S;
        let mut best: Option<MocapFrame> = None;
        for slot in &mut self.delay_line {
            if let Some(f) = *slot
                && f.arrival_time_s <= limit
            {
                *slot = None;
                if best.is_none_or(|b| f.sequence > b.sequence) {
                    best = Some(f);
                }
            }
        }
        let frame = best?;
        if self.last_delivered.is_some_and(|s| frame.sequence <= s) {
            return None;
        }
        self.last_delivered = Some(frame.sequence);
        self.stats.delivered += 1;
        Some(frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(scenario: &Scenario) -> MocapModel {
        let r = Rng::new(5);
        MocapModel::new(
            MocapParams::new(scenario, Quat::identity()),
            r.fork(1),
            r.fork(2),
            r.fork(3),
        )
    }

    #[test]
    fn perfect_mocap_reports_the_truth_immediately() {
        let mut m = model(&Scenario::calm());
        let q = controller::math::quat::from_euler_zyx(0.1, 0.2, 0.3);
        assert!(m.capture(&Vec3::new(1.0, 2.0, 3.0), &q));
        let f = m.poll(0.0).expect("zero latency");
        assert_eq!(f.sequence, 0);
        assert!((f.position_m - Vec3::new(1.0, 2.0, 3.0)).norm() < 1e-15);
        assert!(f.attitude.angle_to(&q) < 1e-15);
        assert!(m.poll(0.001).is_none(), "a frame is delivered once");
    }

    #[test]
    fn delay_line_never_overflows_when_nobody_polls() {
        let mut s = Scenario::nominal();
        s.mocap_link.jitter_s = s.mocap_link.latency_s;
        let mut m = model(&s);
        for _ in 0..10_000 {
            m.capture(&Vec3::zeros(), &Quat::identity());
        }
        assert_eq!(m.stats().overflowed, 0);
        let newest = m.poll(1e9).expect("frames arrived");
        assert_eq!(newest.sequence, 9_999);
    }
}
