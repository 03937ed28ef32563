//! Failed authentication over REST, per client address: after `limits.rest_auth_backoff_after`
//! wrong tokens in a row, that address is answered 429 for a back-off that starts at one second
//! and doubles with each further lock-out (at most a minute), with `Retry-After`; the right
//! token ends the run. Each lock-out is a warning event. A missing token is not a guess and is
//! not counted. The map is bounded: past [`MAX_TRACKED`] addresses the oldest quiet ones go.

use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Addresses tracked at most.
const MAX_TRACKED: usize = 4096;
/// The first lock-out's length.
const FIRST_BACKOFF: Duration = Duration::from_secs(1);
/// The longest lock-out.
const MAX_BACKOFF: Duration = Duration::from_mins(1);

#[derive(Debug, Clone, Copy)]
struct Entry {
    /// Wrong tokens in a row since the last lock-out (or the last right one).
    failures: u32,
    /// Lock-outs so far in this run of wrong tokens.
    lockouts: u32,
    /// Locked until then.
    locked_until: Option<Instant>,
    /// The last wrong token's time.
    last: Instant,
}

/// What the guard says about a request from one address.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Look at its token.
    Check,
    /// Refuse it for this much longer.
    LockedOut(Duration),
}

/// The per-address failure counts.
#[derive(Debug, Default)]
pub struct AuthGuard {
    entries: Mutex<HashMap<IpAddr, Entry>>,
}

impl AuthGuard {
    /// Whether a request from `ip` at `now` may have its token looked at.
    pub fn verdict(&self, ip: IpAddr, now: Instant) -> Verdict {
        let entries = crate::lock::lock(&self.entries);
        match entries.get(&ip).and_then(|e| e.locked_until) {
            Some(until) if until > now => Verdict::LockedOut(until - now),
            _ => Verdict::Check,
        }
    }

    /// A wrong token from `ip`: returns the lock-out it starts, if this one does.
    pub fn failed(&self, ip: IpAddr, now: Instant, threshold: u32) -> Option<Duration> {
        let mut entries = crate::lock::lock(&self.entries);
        if entries.len() >= MAX_TRACKED && !entries.contains_key(&ip) {
            // Forget the addresses quiet the longest (they lose their count, not the station).
            let mut by_age: Vec<(IpAddr, Instant)> =
                entries.iter().map(|(ip, e)| (*ip, e.last)).collect();
            by_age.sort_by_key(|(_, last)| *last);
            for (old, _) in by_age.into_iter().take(MAX_TRACKED / 4) {
                entries.remove(&old);
            }
        }
        let e = entries.entry(ip).or_insert(Entry {
            failures: 0,
            lockouts: 0,
            locked_until: None,
            last: now,
        });
        e.failures += 1;
        e.last = now;
        if e.failures < threshold {
            return None;
        }
        let backoff = FIRST_BACKOFF
            .saturating_mul(1_u32 << e.lockouts.min(6))
            .min(MAX_BACKOFF);
        e.failures = 0;
        e.lockouts += 1;
        e.locked_until = Some(now + backoff);
        Some(backoff)
    }

    /// The right token from `ip`: its run of wrong ones is over.
    pub fn succeeded(&self, ip: IpAddr) {
        crate::lock::lock(&self.entries).remove(&ip);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_threshold_locks_out_with_a_doubling_backoff_and_the_right_token_forgives() {
        let g = AuthGuard::default();
        let ip: IpAddr = "10.0.0.7".parse().expect("an address");
        let t0 = Instant::now();
        assert_eq!(g.failed(ip, t0, 3), None);
        assert_eq!(g.failed(ip, t0, 3), None);
        assert_eq!(g.failed(ip, t0, 3), Some(Duration::from_secs(1)));
        assert_eq!(
            g.verdict(ip, t0),
            Verdict::LockedOut(Duration::from_secs(1))
        );
        let later = t0 + Duration::from_secs(2);
        assert_eq!(g.verdict(ip, later), Verdict::Check);
        for _ in 0..2 {
            assert_eq!(g.failed(ip, later, 3), None);
        }
        assert_eq!(g.failed(ip, later, 3), Some(Duration::from_secs(2)));
        // Another address is not affected; the right token ends the run.
        let other: IpAddr = "10.0.0.8".parse().expect("an address");
        assert_eq!(g.verdict(other, later), Verdict::Check);
        g.succeeded(ip);
        assert_eq!(g.verdict(ip, later), Verdict::Check);
    }
}
