//! The study from recorded flights (`beeline experiment report`), real or simulated: each
//! recording's measurement window is found in its own record — from the first tick of the
//! mission after the transfer blend (state `flying`, flag `BLENDING` clear) to the last tick
//! before the landing — and measured as the paper measured its flights, from the
//! motion-capture measurements: per-axis RMS of the measured position error (reference minus
//! motion-capture position) and ν, the standard deviation of the measured Euler angles (the
//! newest frame's attitude) over the window. The flights become the simulated study's
//! [`Outcomes`] under an [`Experiment`] that describes them, so `results.json`, the figures and
//! the report are made by the same code as `experiment paper`'s.

use std::collections::BTreeMap;

use controller::flight::{FlightState, Mode};
use controller::math::quat::euler_zyx;
use controller::math::{Quat, Vec3};
use controller::trajectory::Trajectory;
use protocol::TelemetrySample;
use protocol::record::Code as _;
use protocol::telemetry::flags;
use sim::simulation::PhaseTimes;

use crate::{Experiment, Outcomes, PAPER_MODES, Protocol, RunFailure, RunOutcome, TracePoint};

/// The protocols a recording may belong to, in report order.
pub const PROTOCOLS: [&str; 2] = ["hover", "circle"];

/// One recorded flight, measured (its records are not kept: a study of long recordings holds
/// one flight's records at a time).
#[derive(Debug, Clone)]
pub struct MeasuredFlight {
    /// The file's name (in failures and the report).
    pub name: String,
    /// `hover` or `circle` (another protocol is skipped).
    pub protocol: String,
    /// The simulation's seed (0 for a real vehicle): runs of different configurations with the
    /// same one are paired, then ordered by name.
    pub seed: u64,
    /// The configuration it flew (`None`: it holds no record).
    pub mode: Option<Mode>,
    /// Its measurement (with the trace for the figures), or why it is not a run.
    pub outcome: Result<RunOutcome, String>,
}

/// Why a recording is not one of the study's runs (it is listed, not measured).
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    /// The file's name.
    pub name: String,
    /// Why.
    pub reason: String,
}

fn v3(v: [f32; 3]) -> Vec3 {
    Vec3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))
}

/// A recorded quaternion (w, x, y, z; f32, so normalised again).
fn quat(q: [f32; 4]) -> Quat {
    Quat::new_normalize(nalgebra::Quaternion::new(
        f64::from(q[0]),
        f64::from(q[1]),
        f64::from(q[2]),
        f64::from(q[3]),
    ))
}

/// The phases of a recorded flight and its measurement window, from the record's states and
/// blend flag.
///
/// # Errors
/// A flight that never flew, or left `flying` before its window began.
pub fn phases(records: &[TelemetrySample]) -> Result<PhaseTimes, String> {
    let first = |state: FlightState| records.iter().position(|s| s.state == state);
    let takeoff = first(FlightState::TakingOff).ok_or("it never took off")?;
    let flying = first(FlightState::Flying).ok_or("it never reached `flying`")?;
    let start = flying
        + records[flying..]
            .iter()
            .position(|s| s.state != FlightState::Flying || !s.flag(flags::BLENDING))
            .ok_or("the transfer blend never ended")?;
    if records[start].state != FlightState::Flying {
        return Err(format!(
            "it left `flying` during the transfer blend ({} at t = {:.3} s)",
            records[start].state.name(),
            records[start].time_s
        ));
    }
    let after = start
        + records[start..]
            .iter()
            .position(|s| s.state != FlightState::Flying)
            .unwrap_or(records.len() - start);
    let last = &records[after - 1];
    if let Some(next) = records.get(after)
        && next.state != FlightState::Landing
    {
        return Err(match next.failsafe {
            Some(reason) => format!("failsafe ({}) at t = {:.3} s", reason.name(), next.time_s),
            None => format!("{} at t = {:.3} s", next.state.name(), next.time_s),
        });
    }
    let dt_s = records.get(1).map_or(0.0, |s| s.time_s - records[0].time_s);
    Ok(PhaseTimes {
        takeoff_s: records[takeoff].time_s,
        flying_s: records[flying].time_s,
        window_start_s: records[start].time_s,
        // Half a tick past the last flying tick: the window holds it.
        window_end_s: last.time_s + 0.5 * dt_s,
        end_s: records[records.len() - 1].time_s,
    })
}

/// The configuration a flight flew in its window (a change inside the window is not a run).
fn mode_in_window(records: &[TelemetrySample], times: &PhaseTimes) -> Result<Mode, String> {
    let mut window = records
        .iter()
        .filter(|s| (times.window_start_s..times.window_end_s).contains(&s.time_s));
    let mode = window.next().map(|s| s.mode).ok_or("its window is empty")?;
    match window.find(|s| s.mode != mode) {
        Some(s) => Err(format!(
            "the configuration changed during the window ({} to {} at t = {:.3} s)",
            mode.key(),
            s.mode.key(),
            s.time_s
        )),
        None => Ok(mode),
    }
}

/// Measures one recorded flight (`records`, in order): its window, its configuration, the RMS
/// of the measured position error and ν of the measured attitude, and the trace for the
/// figures (every `trace_decimation`-th tick).
#[must_use]
pub fn measure_flight(
    name: &str,
    protocol: &str,
    seed: u64,
    records: &[TelemetrySample],
    trace_decimation: u64,
) -> MeasuredFlight {
    let times = phases(records);
    let window_mode = times
        .as_ref()
        .map_err(Clone::clone)
        .and_then(|t| mode_in_window(records, t));
    let mode = window_mode
        .as_ref()
        .ok()
        .copied()
        .or_else(|| {
            records
                .iter()
                .find(|s| s.state == FlightState::Flying)
                .map(|s| s.mode)
        })
        .or_else(|| records.first().map(|s| s.mode));
    let outcome = times.and_then(|times| {
        let mode = window_mode?;
        measure_window(records, times, mode, seed, trace_decimation)
    });
    MeasuredFlight {
        name: name.to_owned(),
        protocol: protocol.to_owned(),
        seed,
        mode,
        outcome,
    }
}

fn measure_window(
    records: &[TelemetrySample],
    times: PhaseTimes,
    mode: Mode,
    seed: u64,
    trace_decimation: u64,
) -> Result<RunOutcome, String> {
    let mut samples = Vec::with_capacity(records.len());
    let mut trace = Vec::new();
    let in_window = |t: f64| (times.window_start_s..times.window_end_s).contains(&t);
    for s in records {
        let Some(attitude) = s.mocap_attitude_wxyz.map(quat) else {
            if in_window(s.time_s) {
                return Err(format!(
                    "no motion-capture attitude at t = {:.3} s inside the window",
                    s.time_s
                ));
            }
            continue;
        };
        samples.push((s.time_s, v3(s.position_error_m), attitude));
        if s.tick.is_multiple_of(trace_decimation.max(1)) {
            trace.push(TracePoint {
                t_s: s.time_s,
                reference_m: v3(s.reference_m),
                position_m: v3(s.position_m),
                adaptive_force_n: v3(s.adaptive_force_n),
                euler_rad: euler_zyx(&attitude),
                desired_euler_rad: v3(s.desired_rpy_rad),
            });
        }
    }
    Ok(RunOutcome {
        // Placed by `study`.
        protocol: 0,
        run: 0,
        mode,
        seed,
        metrics: crate::window_metrics(&times, &samples),
        mocap: None,
        times,
        trim: None,
        trace,
    })
}

/// Protocol `p` of [`PROTOCOLS`] as a study of recordings flew it: `runs` runs, windows of
/// `window_s` (their mean is the report's mission length).
fn protocol_of(p: usize, runs: usize, window_s: &[f64]) -> Protocol {
    #[expect(clippy::cast_precision_loss, reason = "a few runs")]
    let mission_s = if window_s.is_empty() {
        0.0
    } else {
        window_s.iter().sum::<f64>() / window_s.len() as f64
    };
    Protocol {
        name: PROTOCOLS[p],
        mission: if p == 0 {
            Trajectory::paper_hover()
        } else {
            Trajectory::paper_circle()
        },
        runs,
        mission_s,
        seed_offset: 0,
    }
}

/// The study made of `flights`: an [`Experiment`] that describes them (the protocols and
/// configurations found, in the paper's order; the runs of each; the mean window length) and
/// their [`Outcomes`]. Run *i* of a protocol and configuration is its *i*-th flight by seed
/// (then name), so runs of equal seeds are paired; only run 0 keeps its trace (the figures'). A
/// flight of another protocol, or without records, is skipped, with why.
#[must_use]
pub fn study(
    flights: Vec<MeasuredFlight>,
    trace_decimation: u64,
) -> (Experiment, Outcomes, Vec<Skipped>) {
    let files = flights.len();
    let mut skipped = Vec::new();
    let mut grouped: BTreeMap<(usize, String), Vec<MeasuredFlight>> = BTreeMap::new();
    let mut modes: Vec<Mode> = Vec::new();
    for f in flights {
        let Some(p) = PROTOCOLS.iter().position(|p| *p == f.protocol) else {
            skipped.push(Skipped {
                reason: format!(
                    "its trajectory is {:?}, not one of the study's protocols ({})",
                    f.protocol,
                    PROTOCOLS.join(", ")
                ),
                name: f.name,
            });
            continue;
        };
        let Some(mode) = f.mode else {
            skipped.push(Skipped {
                name: f.name,
                reason: "it holds no record".to_owned(),
            });
            continue;
        };
        if !modes.contains(&mode) {
            modes.push(mode);
        }
        grouped
            .entry((p, mode.key().to_owned()))
            .or_default()
            .push(f);
    }
    modes.sort_by_key(|m| {
        PAPER_MODES
            .iter()
            .position(|p| p == m)
            .unwrap_or(usize::MAX)
    });
    let present: Vec<usize> = (0..PROTOCOLS.len())
        .filter(|p| grouped.keys().any(|(q, _)| q == p))
        .collect();
    let mut outcomes = Outcomes::default();
    let mut runs = vec![0_usize; PROTOCOLS.len()];
    let mut window_s = vec![Vec::new(); PROTOCOLS.len()];
    for ((p, _), mut group) in grouped {
        // The protocol's index in the experiment's list, which has only the present ones.
        let index = present.iter().position(|q| *q == p).unwrap_or(0);
        group.sort_by(|a, b| a.seed.cmp(&b.seed).then(a.name.cmp(&b.name)));
        runs[p] = runs[p].max(group.len());
        for (run, f) in group.into_iter().enumerate() {
            let mode = f.mode.unwrap_or(Mode::PAPER);
            match f.outcome {
                Ok(mut o) => {
                    window_s[p].push(o.times.window_end_s - o.times.window_start_s);
                    o.protocol = index;
                    o.run = run;
                    if run > 0 {
                        o.trace = Vec::new();
                    }
                    outcomes.runs.push(o);
                }
                Err(reason) => outcomes.failures.push(RunFailure {
                    protocol: index,
                    run,
                    mode,
                    seed: f.seed,
                    reason: format!("{}: {reason}", f.name),
                }),
            }
        }
    }
    let mut experiment = Experiment::paper("recorded flights", sim::scenario::Scenario::paper(), 0);
    experiment.trim = None;
    experiment.modes = modes;
    experiment.trace_decimation = trace_decimation;
    experiment.protocols = present
        .iter()
        .map(|&p| protocol_of(p, runs[p], &window_s[p]))
        .collect();
    experiment.recorded = Some(crate::RecordedFrom {
        files,
        skipped: skipped
            .iter()
            .map(|s| format!("{}: {}", s.name, s.reason))
            .collect(),
    });
    (experiment, outcomes, skipped)
}

#[cfg(test)]
mod tests {
    #![expect(
        clippy::float_cmp,
        clippy::cast_precision_loss,
        reason = "tick times are exact multiples in these records"
    )]
    use super::*;
    use controller::flight::FailsafeReason;

    /// A flight: resting, take-off (100 ticks), a blend (50 ticks), the mission (200 ticks),
    /// then `after` (landing, or a failsafe).
    fn flight(after: FlightState) -> Vec<TelemetrySample> {
        let mut out = Vec::new();
        let phases = [
            (FlightState::Armed, 20, false),
            (FlightState::TakingOff, 100, false),
            (FlightState::Flying, 50, true),
            (FlightState::Flying, 200, false),
            (after, 30, false),
        ];
        for (state, ticks, blending) in phases {
            for _ in 0..ticks {
                let tick = out.len() as u64;
                let mut s = TelemetrySample::resting(tick, tick as f64 * 5e-4, state);
                s.flags = if blending { flags::BLENDING } else { 0 };
                if state == FlightState::Failsafe {
                    s.failsafe = Some(FailsafeReason::Tilt);
                }
                s.mocap_attitude_wxyz = Some([1.0, 0.0, 0.0, 0.0]);
                out.push(s);
            }
        }
        out
    }

    #[test]
    fn the_window_runs_from_the_end_of_the_blend_to_the_last_tick_before_the_landing() {
        let t = phases(&flight(FlightState::Landing)).expect("a window");
        assert_eq!(t.takeoff_s, 20.0 * 5e-4);
        assert_eq!(t.flying_s, 120.0 * 5e-4);
        assert_eq!(
            t.window_start_s,
            170.0 * 5e-4,
            "the first tick after the blend"
        );
        assert!(
            (t.window_end_s - 369.5 * 5e-4).abs() < 1e-12,
            "half a tick past the last"
        );
        let inside = flight(FlightState::Landing)
            .iter()
            .filter(|s| (t.window_start_s..t.window_end_s).contains(&s.time_s))
            .count();
        assert_eq!(inside, 200, "the mission's ticks, no more");
    }

    #[test]
    fn a_flight_that_fails_safe_or_never_flies_is_not_a_run_and_says_why() {
        let e = phases(&flight(FlightState::Failsafe)).expect_err("not a run");
        assert!(e.contains("failsafe (tilt) at t = 0.185 s"), "{e}");
        let grounded: Vec<_> = flight(FlightState::Landing)
            .into_iter()
            .filter(|s| s.state == FlightState::Armed)
            .collect();
        assert_eq!(
            phases(&grounded).expect_err("not a run"),
            "it never took off"
        );
        let m = measure_flight("a.mcap", "hover", 3, &flight(FlightState::Failsafe), 20);
        assert_eq!(
            m.mode,
            Some(Mode::PAPER),
            "its configuration is still known"
        );
        assert!(m.outcome.is_err());
    }
}
