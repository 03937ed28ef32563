//! Pacing the loop against the wall clock with absolute deadlines: sleep to shortly before the
//! deadline, then spin (DESIGN §2). Unpaced, the same loop runs as fast as the CPU allows.

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use super::LoopCore;
use super::timing::TimingWindow;

/// Ticks the loop may fall behind its deadlines before it gives up catching up (running the
/// missed ticks back to back) and re-bases them: on the present when the vehicle's world waits
/// for the loop, on the same grid with the missed periods on the flight clock when it does not
/// (each late tick counts as an overrun either way).
const MAX_TICKS_BEHIND: u32 = 20;
/// Ticks per timing window when unpaced (one flight second at 2 kHz).
const UNPACED_WINDOW_TICKS: usize = 2000;

/// How the loop keeps time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pacing {
    /// Pace against the wall clock (false: as fast as possible).
    pub paced: bool,
    /// Flight seconds per wall second when paced (1 = real time).
    pub speed: f64,
    /// The control period, s (the flight configuration's T_s).
    pub period_s: f64,
    /// How long before a deadline the loop stops sleeping and spins.
    pub spin_window: Duration,
}

/// A pacing that cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PacingError {
    /// The speed is not in (0, 100].
    #[error("loop.speed = {0} must be in (0, 100]")]
    Speed(f64),
    /// The spin window is not shorter than the wall period.
    #[error(
        "loop.spin_window_us = {spin_us} must be shorter than the wall-clock tick of {period_us} µs"
    )]
    SpinWindow {
        /// Spin window, µs.
        spin_us: f64,
        /// Wall period, µs.
        period_us: f64,
    },
}

impl Pacing {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`PacingError`] naming the setting.
    pub fn validate(&self) -> Result<(), PacingError> {
        if !(self.speed.is_finite() && self.speed > 0.0 && self.speed <= 100.0) {
            return Err(PacingError::Speed(self.speed));
        }
        let period = self.wall_period();
        if self.paced && self.spin_window >= period {
            return Err(PacingError::SpinWindow {
                spin_us: self.spin_window.as_secs_f64() * 1e6,
                period_us: period.as_secs_f64() * 1e6,
            });
        }
        Ok(())
    }

    /// Wall-clock time between ticks when paced.
    #[must_use]
    pub fn wall_period(&self) -> Duration {
        Duration::from_secs_f64(self.period_s / self.speed)
    }

    fn window_ticks(&self) -> usize {
        if self.paced {
            #[expect(
                clippy::cast_possible_truncation,
                clippy::cast_sign_loss,
                reason = "a positive tick count well below 2^32"
            )]
            let n = (1.0 / self.wall_period().as_secs_f64()).round() as usize;
            n.max(1)
        } else {
            UNPACED_WINDOW_TICKS
        }
    }

    /// Called when a tick begins, after its deadline: a tick that begins too far behind to
    /// catch up, in a world that moved on meanwhile (a real vehicle), first takes the missed
    /// periods onto its flight clock, so that it runs at its true time and the vehicle holds
    /// the previous tick's command through the gap. The schedule stays on its grid (`base`
    /// and `k` re-based). Returns the tick's slot on the grid. A world that waits (the
    /// default simulation) is left alone: the schedule re-bases on the present after the tick.
    fn catch_up_before_the_tick(
        &self,
        core: &mut LoopCore,
        deadline: Instant,
        base: &mut Instant,
        k: &mut u32,
    ) -> Instant {
        let period = self.wall_period();
        let begun = Instant::now();
        if begun <= deadline + period * MAX_TICKS_BEHIND {
            return deadline;
        }
        let missed = whole_periods(begun - deadline, period);
        if !core.stalled_for(u64::from(missed)) {
            return deadline;
        }
        *base = deadline + period * missed;
        *k = 0;
        *base
    }

    /// Runs `core` until its stop flag is set.
    pub fn run(&self, core: &mut LoopCore) {
        let channels = std::sync::Arc::clone(core.channels());
        let mut window = TimingWindow::new(self.window_ticks(), self.paced, self.speed);
        let period = self.wall_period();
        channels.set_wall_period(if self.paced { period } else { Duration::ZERO });
        let mut base = Instant::now();
        let mut k: u32 = 0;
        // A tick later than the stall bound keeps the loop "not on time" (a pre-arm check) for
        // a while after it (see below).
        let stall = Duration::from_secs_f64(protocol::api::LOOP_STALL_S).max(period * 4);
        let mut late_until: Option<Instant> = None;
        while !channels.stop.load(Ordering::Acquire) {
            let deadline = base + period * k;
            let woke = if self.paced {
                wait_until(deadline, self.spin_window)
            } else {
                Instant::now()
            };
            if self.paced && woke.saturating_duration_since(deadline) > stall {
                late_until = Some(woke + LATE_KEEPS_NOT_ON_TIME);
            }
            core.set_on_time(late_until.is_none_or(|until| woke >= until));
            if let Some(held) = channels.take_stall() {
                std::thread::sleep(held); // a test's injected fault
            }
            let slot = if self.paced {
                self.catch_up_before_the_tick(core, deadline, &mut base, &mut k)
            } else {
                deadline
            };
            core.tick(channels.clock());
            let end = Instant::now();
            // A tick that ended later than the stall bound after its deadline — it woke late
            // or ran long — keeps the loop "not on time" for a while.
            if self.paced && end.saturating_duration_since(deadline) > stall {
                late_until = Some(end + LATE_KEEPS_NOT_ON_TIME);
            }
            let next = slot + period;
            let overrun = self.paced && end > deadline + period;
            window.record(
                woke.saturating_duration_since(deadline),
                end - woke,
                overrun,
            );
            if window.is_full() {
                let drops = channels.telemetry_drops.load(Ordering::Relaxed);
                // A full timing queue means nobody reads it: drop this window's figures.
                let _ = channels.timing.push(window.finish(drops));
            }
            k += 1;
            if self.paced && end > next + period * MAX_TICKS_BEHIND {
                // The tick itself ran too long to catch up: as before it (see
                // `catch_up_before_the_tick`), or a simulation that waited resumes from now.
                let missed = whole_periods(end - next, period);
                base = if core.stalled_for(u64::from(missed)) {
                    next + period * missed
                } else {
                    end
                };
                k = 0;
            } else if !self.paced || k == u32::MAX {
                base = next;
                k = 0;
            }
        }
    }
}

/// Whole periods in `late` (at most `u32::MAX`).
fn whole_periods(late: Duration, period: Duration) -> u32 {
    let n = late.as_nanos() / period.as_nanos().max(1);
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// How long a tick later than the stall bound keeps the loop from counting as on time.
const LATE_KEEPS_NOT_ON_TIME: Duration = Duration::from_secs(1);

/// Sleeps until `spin` before `deadline`, then spins to it; returns the wake-up instant (the
/// loop's way of waiting for its tick, which `beeline doctor`'s probe shares).
#[must_use]
pub fn wait_until(deadline: Instant, spin: Duration) -> Instant {
    let now = Instant::now();
    if let Some(sleep) = deadline.checked_duration_since(now + spin) {
        std::thread::sleep(sleep);
    }
    loop {
        let now = Instant::now();
        if now >= deadline {
            return now;
        }
        std::hint::spin_loop();
    }
}
