//! Hold-to-confirm for the keys that start something (A arms, T takes off): the command goes
//! out once the key has been held for [`HOLD_S`], not on a stray press. K and Esc (kill) stay
//! instant.

/// How long a key must be held, s.
pub const HOLD_S: f64 = 0.6;

/// One key's hold.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Hold {
    /// When the current press began, s (`None`: the key is up).
    since_s: Option<f64>,
    /// This press has fired.
    fired: bool,
}

impl Hold {
    /// Feeds the key's state at `now_s`; true exactly once per press, when it has been held
    /// for [`HOLD_S`].
    pub fn update(&mut self, down: bool, now_s: f64) -> bool {
        if !down {
            *self = Self::default();
            return false;
        }
        let since = *self.since_s.get_or_insert(now_s);
        if !self.fired && now_s - since >= HOLD_S {
            self.fired = true;
            return true;
        }
        false
    }

    /// How far the current press is towards firing, 0–1 (0 when the key is up).
    #[must_use]
    pub fn progress(&self, now_s: f64) -> f64 {
        self.since_s
            .map_or(0.0, |since| ((now_s - since) / HOLD_S).clamp(0.0, 1.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tap_sends_nothing_and_a_hold_sends_once() {
        let mut h = Hold::default();
        assert!(!h.update(true, 10.0));
        assert!(!h.update(true, 10.2));
        assert!(!h.update(false, 10.3), "released early: nothing");
        assert!(!h.update(true, 11.0));
        assert!((h.progress(11.3) - 0.5).abs() < 1e-9);
        assert!(h.update(true, 11.61), "held 0.61 s");
        assert!(!h.update(true, 12.5), "once per press");
        assert!(!h.update(false, 12.6));
        assert!(!h.update(true, 13.0));
        assert!(h.update(true, 13.7), "a new press fires again");
    }
}
