//! `beeline doctor`: whether this computer can hold the flight loop's 2 kHz, measured the way
//! `cyclictest` measures a machine. A probe thread with the loop's placement (SCHED_FIFO,
//! pinned to the loop's core, when granted) sleeps to absolute deadlines at the loop's period,
//! as the loop does, and records how late each wake-up was; beside it, what the OS says about
//! real-time operation (a PREEMPT_RT kernel, isolated and tickless cores, the CPU governor,
//! memory locking). [`verdict`] turns both into fit to fly or not, with the reasons.
//!
//! The station runs the same probe for a moment at start-up (`[loop] preflight_s`) and warns
//! when the machine is not fit.

use std::time::{Duration, Instant};

use serde::Serialize;

use crate::flight_loop::{Placement, RealtimeOutcome};

/// A wake-up later than this is a missed tick (the loop's period).
const PERIOD: Duration = Duration::from_micros(500);
/// At most this share of the wake-ups may miss their tick for the machine to be fit (one in a
/// thousand: a tick late now and then costs the controller nothing it cannot absorb).
const MISSED_SHARE_MAX: f64 = 1e-3;
/// No wake-up may be later than this (four ticks: the attitude loop's bandwidth of about
/// 40 rad/s tolerates a hold of 2 ms; past it the loop re-bases its schedule, and past 50 ms the
/// pre-arm check `loop_on_time` fails).
const WORST_MAX: Duration = Duration::from_millis(2);

/// How late the probe's wake-ups were.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProbeResult {
    /// Wake-ups measured.
    pub wakeups: u64,
    /// The period slept to, µs.
    pub period_us: f64,
    /// Lateness percentiles and maximum, µs.
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// 99.9th percentile, µs.
    pub p999_us: f64,
    /// The latest wake-up, µs.
    pub max_us: f64,
    /// Wake-ups later than a whole period (a missed tick).
    pub missed: u64,
    /// Counts of wake-ups by lateness: under 10 µs, 10–50, 50–100, 100–500 µs, 0.5–2 ms,
    /// 2–10 ms, 10 ms and more.
    pub histogram: [u64; 7],
    /// The 99th percentile of each second's wake-ups, µs (as the loop reports its own timing:
    /// per one-second window).
    pub window_p99_us: Vec<f64>,
    /// What the OS granted the probe: real-time priority, pinning.
    #[serde(skip)]
    pub placement: RealtimeOutcome,
}

/// Wake-ups in one second at the loop's period.
const WAKEUPS_PER_WINDOW: usize = 2000;

/// The histogram's upper bin edges, µs (the last bin has none).
pub const HISTOGRAM_EDGES_US: [f64; 6] = [10.0, 50.0, 100.0, 500.0, 2000.0, 10_000.0];

/// Runs the probe for `seconds` on a thread of its own with `placement`, sleeping to deadlines
/// `PERIOD` apart, spinning for the last `spin` before each as the loop does.
///
/// # Panics
/// When the thread cannot start.
#[must_use]
pub fn probe(seconds: f64, placement: Placement, spin: Duration) -> ProbeResult {
    let wakeups = (seconds / PERIOD.as_secs_f64()).round().max(1.0);
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "a positive count of wake-ups"
    )]
    let n = wakeups as usize;
    std::thread::Builder::new()
        .name("beeline-doctor".to_owned())
        .spawn(move || {
            let granted = crate::flight_loop::apply_placement(placement);
            let mut late_ns = Vec::with_capacity(n);
            let start = Instant::now() + PERIOD;
            for k in 0..n {
                let deadline = start + PERIOD * u32::try_from(k).unwrap_or(u32::MAX);
                let woke = crate::flight_loop::wait_until(deadline, spin);
                late_ns.push(u64::try_from((woke - deadline).as_nanos()).unwrap_or(u64::MAX));
            }
            let window_p99_us = late_ns
                .chunks(WAKEUPS_PER_WINDOW)
                .map(|w| {
                    let mut w = w.to_vec();
                    summarize(&mut w, RealtimeOutcome::default()).p99_us
                })
                .collect();
            ProbeResult {
                window_p99_us,
                ..summarize(&mut late_ns, granted)
            }
        })
        .expect("the probe thread starts")
        .join()
        .expect("the probe does not panic")
}

/// The result from the wake-ups' lateness, ns (reordered).
fn summarize(late_ns: &mut [u64], placement: RealtimeOutcome) -> ProbeResult {
    late_ns.sort_unstable();
    let n = late_ns.len().max(1);
    let us = |ns: u64| ns as f64 * 1e-3;
    let at = |q: f64| {
        #[expect(
            clippy::cast_possible_truncation,
            clippy::cast_sign_loss,
            clippy::cast_precision_loss,
            reason = "a rank"
        )]
        let rank = ((q * n as f64).ceil() as usize).clamp(1, n);
        late_ns.get(rank - 1).copied().map_or(0.0, us)
    };
    let mut histogram = [0_u64; 7];
    for &ns in late_ns.iter() {
        let bin = HISTOGRAM_EDGES_US
            .iter()
            .position(|edge| us(ns) < *edge)
            .unwrap_or(HISTOGRAM_EDGES_US.len());
        histogram[bin] += 1;
    }
    let period_ns = u64::try_from(PERIOD.as_nanos()).unwrap_or(u64::MAX);
    ProbeResult {
        wakeups: late_ns.len() as u64,
        period_us: PERIOD.as_secs_f64() * 1e6,
        p50_us: at(0.5),
        p99_us: at(0.99),
        p999_us: at(0.999),
        max_us: late_ns.last().copied().map_or(0.0, us),
        missed: late_ns.iter().filter(|&&ns| ns > period_ns).count() as u64,
        histogram,
        window_p99_us: Vec::new(),
        placement,
    }
}

/// What the OS says about real-time operation.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize)]
pub struct SystemFacts {
    /// A PREEMPT_RT kernel (`/sys/kernel/realtime`, or `PREEMPT_RT` in the kernel's version);
    /// `None`: not known.
    pub realtime_kernel: Option<bool>,
    /// The cores taken from the scheduler (`isolcpus`: `/sys/devices/system/cpu/isolated`),
    /// empty when none.
    pub isolated_cpus: String,
    /// The tickless cores (`nohz_full`), empty when none.
    pub nohz_full: String,
    /// The CPU frequency governors in use (`performance` holds the clock up), empty when the
    /// OS does not say (a VM).
    pub governors: Vec<String>,
    /// The process's locked-memory limit (`Max locked memory` of `/proc/self/limits`), as the
    /// OS gives it.
    pub memlock_limit: Option<String>,
    /// Cores this process may use.
    pub cores: usize,
}

impl SystemFacts {
    /// Reads them from `/sys` and `/proc` (what cannot be read stays empty or `None`).
    #[must_use]
    pub fn read() -> Self {
        let text = |path: &str| {
            std::fs::read_to_string(path)
                .ok()
                .map(|s| s.trim().to_owned())
        };
        let realtime_kernel = match text("/sys/kernel/realtime") {
            Some(v) => Some(v == "1"),
            None => text("/proc/version").map(|version| version.contains("PREEMPT_RT")),
        };
        let mut governors: Vec<String> = (0..1024)
            .map_while(|cpu| {
                text(&format!(
                    "/sys/devices/system/cpu/cpu{cpu}/cpufreq/scaling_governor"
                ))
            })
            .collect();
        governors.sort();
        governors.dedup();
        let memlock_limit = text("/proc/self/limits").and_then(|limits| {
            limits
                .lines()
                .find(|l| l.starts_with("Max locked memory"))
                .map(|l| {
                    l.trim_start_matches("Max locked memory")
                        .split_whitespace()
                        .collect::<Vec<_>>()
                        .join(" ")
                })
        });
        Self {
            realtime_kernel,
            isolated_cpus: text("/sys/devices/system/cpu/isolated").unwrap_or_default(),
            nohz_full: text("/sys/devices/system/cpu/nohz_full").unwrap_or_default(),
            governors,
            memlock_limit,
            cores: core_affinity::get_core_ids().map_or(0, |c| c.len()),
        }
    }
}

/// Fit to fly at 2 kHz or not, and why.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Verdict {
    /// The machine held the loop's rate.
    pub fit: bool,
    /// What decided it: the measurements against their bounds.
    pub reasons: Vec<String>,
    /// What would make the machine more punctual, from what the OS said.
    pub advice: Vec<String>,
}

/// The verdict on `probe` run on a machine with `facts`: fit when at most one wake-up in a
/// thousand missed its tick and none was later than 2 ms.
#[must_use]
pub fn verdict(probe: &ProbeResult, facts: &SystemFacts) -> Verdict {
    #[expect(clippy::cast_precision_loss, reason = "counts")]
    let missed_share = probe.missed as f64 / probe.wakeups.max(1) as f64;
    let worst_us = WORST_MAX.as_secs_f64() * 1e6;
    let mut reasons = Vec::new();
    let rate_ok = missed_share <= MISSED_SHARE_MAX;
    reasons.push(format!(
        "{} of {} wake-ups ({:.3} %) were later than a whole period ({:.0} µs): {} (at most \
         {:.1} %)",
        probe.missed,
        probe.wakeups,
        missed_share * 100.0,
        probe.period_us,
        if rate_ok { "fine" } else { "too many" },
        MISSED_SHARE_MAX * 100.0
    ));
    let worst_ok = probe.max_us <= worst_us;
    reasons.push(format!(
        "the latest wake-up was {:.0} µs late: {} (at most {worst_us:.0} µs, four ticks)",
        probe.max_us,
        if worst_ok { "fine" } else { "too late" }
    ));
    Verdict {
        fit: rate_ok && worst_ok,
        reasons,
        advice: advice(probe, facts),
    }
}

fn advice(probe: &ProbeResult, facts: &SystemFacts) -> Vec<String> {
    let mut advice = Vec::new();
    match &probe.placement.priority {
        Some(Err(why)) => advice.push(format!(
            "the loop cannot run at real-time priority ({why}): run the station with \
             CAP_SYS_NICE or an rtprio limit (ulimit -r)"
        )),
        None => advice
            .push("real-time priority was not asked for ([loop] realtime_priority)".to_owned()),
        Some(Ok(_)) => {}
    }
    match &probe.placement.pinning {
        Some(Err(why)) => advice.push(format!("the loop could not be pinned to a core: {why}")),
        None => advice.push("the loop is not pinned to a core ([loop] pin_core)".to_owned()),
        Some(Ok(_)) => {}
    }
    if facts.realtime_kernel != Some(true) {
        advice.push(
            "the kernel is not PREEMPT_RT: a real-time kernel keeps wake-ups within tens of \
             microseconds"
                .to_owned(),
        );
    }
    if facts.isolated_cpus.is_empty() {
        advice.push(
            "no core is isolated from the scheduler: boot with isolcpus=N nohz_full=N and pin \
             the loop to N"
                .to_owned(),
        );
    } else if facts.nohz_full.is_empty() {
        advice.push(format!(
            "cores {} are isolated but not tickless: add nohz_full with the same list",
            facts.isolated_cpus
        ));
    }
    if facts.governors.iter().any(|g| g != "performance") {
        advice.push(format!(
            "the CPU governor is {}: `performance` keeps the clock from ramping down between \
             ticks",
            facts.governors.join(", ")
        ));
    }
    if probe.max_us > 10_000.0 {
        advice.push(format!(
            "a wake-up {:.0} ms late is the CPU taken away for that long, which no setting of \
             this process can prevent: on a virtual machine, the host's scheduler; on a real \
             one, another process or an interrupt storm",
            probe.max_us * 1e-3
        ));
    }
    advice
}

/// The report `beeline doctor` prints.
#[must_use]
pub fn report(probe: &ProbeResult, facts: &SystemFacts, verdict: &Verdict) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "wake-up lateness over {} wake-ups at {:.0} µs: p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs",
        probe.wakeups, probe.period_us, probe.p50_us, probe.p99_us, probe.p999_us, probe.max_us
    );
    let labels = [
        "< 10 µs",
        "10-50 µs",
        "50-100 µs",
        "0.1-0.5 ms",
        "0.5-2 ms",
        "2-10 ms",
        ">= 10 ms",
    ];
    for (label, count) in labels.iter().zip(probe.histogram) {
        let _ = writeln!(out, "  {label:>10}: {count}");
    }
    let placement = |r: &Option<Result<String, String>>| match r {
        Some(Ok(s)) => s.clone(),
        Some(Err(e)) => format!("refused: {e}"),
        None => "not asked".to_owned(),
    };
    let pinning = match &probe.placement.pinning {
        Some(Ok(core)) => format!("core {core}"),
        Some(Err(e)) => format!("refused: {e}"),
        None => "not asked".to_owned(),
    };
    let known = |s: &str| {
        if s.is_empty() {
            "none".to_owned()
        } else {
            s.to_owned()
        }
    };
    let _ = writeln!(
        out,
        "real-time priority: {}",
        placement(&probe.placement.priority)
    );
    let _ = writeln!(out, "core pinning: {pinning}");
    let _ = writeln!(
        out,
        "PREEMPT_RT kernel: {}",
        facts
            .realtime_kernel
            .map_or("unknown", |rt| if rt { "yes" } else { "no" })
    );
    let _ = writeln!(
        out,
        "isolated cores: {}; tickless: {}",
        known(&facts.isolated_cpus),
        known(&facts.nohz_full)
    );
    let _ = writeln!(
        out,
        "CPU governor: {}",
        if facts.governors.is_empty() {
            "not reported".to_owned()
        } else {
            facts.governors.join(", ")
        }
    );
    let _ = writeln!(
        out,
        "locked-memory limit: {}; cores: {}",
        facts.memlock_limit.as_deref().unwrap_or("unknown"),
        facts.cores
    );
    let _ = writeln!(
        out,
        "verdict: {}",
        if verdict.fit {
            "FIT to fly at 2 kHz"
        } else {
            "NOT FIT to fly at 2 kHz"
        }
    );
    for r in &verdict.reasons {
        let _ = writeln!(out, "  - {r}");
    }
    for a in &verdict.advice {
        let _ = writeln!(out, "  * {a}");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(late_us: &[u64]) -> ProbeResult {
        let mut ns: Vec<u64> = late_us.iter().map(|us| us * 1000).collect();
        summarize(
            &mut ns,
            RealtimeOutcome {
                priority: Some(Ok("SCHED_FIFO".to_owned())),
                pinning: Some(Ok(1)),
            },
        )
    }

    fn tuned() -> SystemFacts {
        SystemFacts {
            realtime_kernel: Some(true),
            isolated_cpus: "1".to_owned(),
            nohz_full: "1".to_owned(),
            governors: vec!["performance".to_owned()],
            memlock_limit: Some("unlimited unlimited bytes".to_owned()),
            cores: 2,
        }
    }

    #[test]
    fn the_summary_counts_percentiles_missed_ticks_and_the_histogram_bins() {
        // 10 000 wake-ups: 9 980 at 5 µs, 15 at 700 µs, 5 at 3 ms.
        let mut late = vec![5; 9980];
        late.extend([700; 15]);
        late.extend([3000; 5]);
        let r = result(&late);
        assert_eq!(r.wakeups, 10_000);
        assert!(
            (r.p50_us - 5.0).abs() < 1e-9 && (r.p99_us - 5.0).abs() < 1e-9,
            "{r:?}"
        );
        assert!((r.p999_us - 700.0).abs() < 1e-9, "{r:?}");
        assert!((r.max_us - 3000.0).abs() < 1e-9);
        assert_eq!(r.missed, 20, "later than 500 µs");
        assert_eq!(r.histogram, [9980, 0, 0, 0, 15, 5, 0]);
    }

    #[test]
    fn a_punctual_tuned_machine_is_fit_and_gets_no_advice() {
        let mut late = vec![3; 19_990];
        late.extend([120; 10]);
        let v = verdict(&result(&late), &tuned());
        assert!(v.fit, "{v:?}");
        assert!(v.advice.is_empty(), "{v:?}");
    }

    #[test]
    fn one_stall_longer_than_four_ticks_makes_a_machine_unfit_however_punctual_otherwise() {
        let mut late = vec![3; 19_999];
        late.push(2500);
        let v = verdict(&result(&late), &tuned());
        assert!(!v.fit, "{v:?}");
        assert!(v.reasons[1].contains("too late"), "{v:?}");
    }

    #[test]
    fn more_than_one_missed_tick_in_a_thousand_makes_a_machine_unfit() {
        let mut late = vec![3; 9_980];
        late.extend([600; 20]);
        let v = verdict(&result(&late), &tuned());
        assert!(!v.fit, "{v:?}");
        assert!(v.reasons[0].contains("too many"), "{v:?}");
        // Ten in ten thousand is at the bound: fit.
        let mut late = vec![3; 9_990];
        late.extend([600; 10]);
        assert!(verdict(&result(&late), &tuned()).fit);
    }

    #[test]
    fn a_vm_that_loses_the_cpu_for_44_ms_is_unfit_and_told_why_and_what_to_change() {
        // As measured on this kind of VM: ten stalls a second, up to 44 ms.
        let mut late = vec![8; 19_900];
        late.extend([900; 80]);
        late.extend([44_000; 20]);
        let mut r = result(&late);
        r.placement = RealtimeOutcome {
            priority: Some(Err("EPERM".to_owned())),
            pinning: Some(Ok(1)),
        };
        let facts = SystemFacts {
            realtime_kernel: Some(false),
            governors: Vec::new(),
            cores: 2,
            ..SystemFacts::default()
        };
        let v = verdict(&r, &facts);
        assert!(!v.fit);
        let advice = v.advice.join("\n");
        for needle in ["real-time priority", "PREEMPT_RT", "isolcpus", "44 ms late"] {
            assert!(advice.contains(needle), "{needle}: {advice}");
        }
        let text = report(&r, &facts, &v);
        assert!(text.contains("NOT FIT") && text.contains("p99.9"), "{text}");
    }

    #[test]
    fn the_probe_measures_every_wake_up_of_its_time_at_the_loop_period() {
        let r = probe(
            0.05,
            Placement {
                realtime_priority: false,
                core: None,
            },
            Duration::from_micros(100),
        );
        assert_eq!(r.wakeups, 100);
        assert_eq!(r.histogram.iter().sum::<u64>(), 100);
        assert_eq!(r.window_p99_us.len(), 1, "one (partial) window");
        assert!(r.p50_us <= r.p99_us && r.p99_us <= r.max_us);
        assert_eq!(r.placement, RealtimeOutcome::default());
    }
}
