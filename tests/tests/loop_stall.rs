//! Issue 17 §4, a stalled loop thread (an injected fault: one tick held 30 ms, then one held
//! 120 ms, as when the machine takes the CPU away). Nothing is silently wrong: the loop counts
//! the overrun and the tick's length, re-bases its schedule instead of rushing ticks to catch up,
//! numbers every tick (no tick lost, the record's wall clock showing the gap), and the longer
//! stall is reported as `loop_stalled` then `loop_resumed` and fails the pre-arm check
//! `loop_on_time` for a second. By default the simulated world waits for the loop and the
//! flight goes on. A world that moves on (a real vehicle, or `vehicle.sim_keeps_wall_time`)
//! flew on the last command meanwhile: the flight clock jumps by the stall, the estimators
//! propagate over it, and a stall past `failsafe.loop_stall_s` fires the loop-stalled failsafe.

use std::time::Duration;

use controller::flight::{FailsafeReason, FlightState, PreArmCheck};
use protocol::EventKind;
use tests::{WsClient, start, test_config};

/// Waits for the status to show `done`, pumping the client.
async fn until_status(
    station: &server::serve::Station,
    op: &mut WsClient,
    what: &str,
    done: impl Fn(&protocol::api::Status) -> bool,
) -> protocol::api::Status {
    for _ in 0..200 {
        let s = station.hub.status();
        if done(&s) {
            return s;
        }
        op.pump_for(Duration::from_millis(20)).await;
    }
    panic!("{what}: {:?}", station.hub.status());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stalled_tick_is_counted_and_reported_and_the_flight_goes_on() {
    let station = start(&test_config(1.0)).await;
    let mut op = WsClient::connect(&station, "?rate_hz=2000").await;
    op.take_off().await;
    assert!(
        op.until(Duration::from_secs(30), |s| s.state == FlightState::Flying)
            .await
    );
    let overruns = station.hub.status().timing.overruns_total;

    // 30 ms: below the 50-ms stall bound. The record shows the gap, the timing the tick's
    // length and an overrun. (The stalled tick may follow the newest sample received.)
    let before = op.samples.len().saturating_sub(1);
    station.hub.stall_loop_once(Duration::from_millis(30));
    let widest_gap_ns = |samples: &[protocol::TelemetrySample]| {
        samples
            .windows(2)
            .map(|w| w[1].unix_time_ns.saturating_sub(w[0].unix_time_ns))
            .max()
            .unwrap_or(0)
    };
    for _ in 0..50 {
        if widest_gap_ns(&op.samples[before..]) >= 29_000_000 {
            break;
        }
        op.pump_for(Duration::from_millis(100)).await;
    }
    let gap_ns = widest_gap_ns(&op.samples[before..]);
    assert!(
        gap_ns >= 29_000_000,
        "the record shows the gap: {gap_ns} ns"
    );
    let s = until_status(&station, &mut op, "the stalled tick in the timing", |s| {
        s.timing.step_max_us >= 25_000.0
    })
    .await;
    assert!(s.timing.overruns_total > overruns, "{:?}", s.timing);
    op.pump_for(Duration::from_millis(300)).await;
    let after = &op.samples[before..];
    assert!(
        after.windows(2).all(|w| w[1].tick == w[0].tick + 1),
        "every tick, in order"
    );
    // Re-based, not rushed: no burst of ticks a few microseconds apart to catch up the 60 ticks.
    let rushed = after
        .windows(2)
        .filter(|w| w[1].unix_time_ns.saturating_sub(w[0].unix_time_ns) < 100_000)
        .count();
    assert!(rushed < 20, "{rushed} ticks rushed after the stall");
    assert!(
        after
            .iter()
            .all(|s| s.failsafe.is_none() && s.state == FlightState::Flying)
    );

    // 120 ms: past the stall bound, so an event each way and a second of not being on time.
    station.hub.stall_loop_once(Duration::from_millis(120));
    let s = until_status(&station, &mut op, "loop_on_time failing", |s| {
        s.pre_arm.contains(&PreArmCheck::LoopOnTime)
    })
    .await;
    assert_eq!(s.state, FlightState::Flying, "the flight goes on");
    let _ = until_status(&station, &mut op, "on time again", |s| {
        !s.pre_arm.contains(&PreArmCheck::LoopOnTime)
    })
    .await;
    let kinds: Vec<&EventKind> = op.events.iter().map(|e| &e.kind).collect();
    let stalled = kinds
        .iter()
        .position(|k| matches!(k, EventKind::LoopStalled { .. }))
        .expect("a loop_stalled event");
    assert!(
        kinds[stalled..]
            .iter()
            .any(|k| matches!(k, EventKind::LoopResumed { .. })),
        "{kinds:?}"
    );
    assert!(
        op.samples
            .last()
            .is_some_and(|s| s.state == FlightState::Flying),
        "still flying"
    );
    station.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stall_in_a_world_that_moves_on_is_on_the_flight_clock_and_past_the_bound_fails_safe() {
    // The simulated vehicle flies on through a stall, as a real one does; the loop at real-time
    // priority where the OS grants it, so that only the injected stalls pass the bound.
    let mut config = test_config(1.0);
    config.vehicle.sim_keeps_wall_time = true;
    config.flight_loop.realtime_priority = true;
    let station = start(&config).await;
    let mut op = WsClient::connect(&station, "?rate_hz=2000").await;
    op.take_off().await;
    assert!(
        op.until(Duration::from_secs(30), |s| s.state == FlightState::Flying)
            .await
    );

    // 30 ms: the next tick is numbered next and stamped 30 ms later; the flight goes on.
    let before = op.samples.len().saturating_sub(1);
    station.hub.stall_loop_once(Duration::from_millis(30));
    let widest_clock_gap_s = |samples: &[protocol::TelemetrySample]| {
        samples
            .windows(2)
            .filter(|w| w[1].tick == w[0].tick + 1)
            .map(|w| w[1].time_s - w[0].time_s)
            .fold(0.0, f64::max)
    };
    for _ in 0..50 {
        if widest_clock_gap_s(&op.samples[before..]) >= 0.029 {
            break;
        }
        op.pump_for(Duration::from_millis(100)).await;
    }
    let gap_s = widest_clock_gap_s(&op.samples[before..]);
    assert!(
        (0.029..0.05).contains(&gap_s),
        "the flight clock moved on by the stall: {gap_s} s"
    );
    op.pump_for(Duration::from_millis(500)).await;
    let after = &op.samples[before..];
    assert!(
        after.windows(2).all(|w| w[1].tick == w[0].tick + 1),
        "every tick, in order"
    );
    assert!(
        after
            .iter()
            .all(|s| s.failsafe.is_none() && s.state == FlightState::Flying),
        "flown through"
    );

    // 120 ms: past failsafe.loop_stall_s, the loop-stalled failsafe and its descent.
    station.hub.stall_loop_once(Duration::from_millis(120));
    let s = until_status(&station, &mut op, "the loop-stalled failsafe", |s| {
        s.failsafe.is_some()
    })
    .await;
    assert_eq!(s.failsafe, Some(FailsafeReason::LoopStalled), "{s:?}");
    assert_eq!(s.state, FlightState::Failsafe);
    op.pump_for(Duration::from_millis(200)).await;
    assert!(
        op.events.iter().any(|e| matches!(
            e.kind,
            EventKind::Failsafe {
                reason: FailsafeReason::LoopStalled,
                state: FlightState::Failsafe,
            }
        )),
        "the event names the failsafe"
    );
    station.stop().await;
}
