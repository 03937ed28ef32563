//! The arena's two benchmarks (issue 13), printed as a table:
//!
//! * **Loop step with the arena vehicle**: `FlightLoop::step` over the station's `ArenaVehicle`
//!   (no plant in the station) while flying a hover — the newest pose from the VRPN client's
//!   queue (one every fourth tick, 500 Hz), the MEKF, the MRAC, the attitude law, the mixer, and
//!   one drive packet sent over a loopback UDP socket per tick. Unpaced; each step timed alone,
//!   200 000 steps: median, p99, p99.9, max.
//! * **Pose-to-drive latency**: a station (in-process, paced at real time) flying the
//!   `beeline-arena` process over loopback in VRPN's default mode; for every armed tick that took
//!   a new pose, the time from the VRPN client's receipt of that pose to the drive packet leaving
//!   the station (the vehicle's own histogram, as `GET /api/status` shows it): p50, p99, max over
//!   20 s of hover.
//!
//! `cargo bench -p arena --bench link`

use std::net::UdpSocket;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::{Duration, Instant};

use controller::flight::{FlightController, FlightLoop, FlightState, Mode, StateCommand};
use controller::math::{Quat, Vec3};
use controller::trajectory::Trajectory;
use crossbeam_queue::ArrayQueue;
use server::arena::vehicle::ArenaVehicle;
use server::arena::vrpn_client::ReceivedPose;
use server::config::VehicleKind;

const STEPS: usize = 200_000;

fn quantile_us(sorted_ns: &[u64], q: f64) -> f64 {
    #[expect(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        reason = "an index"
    )]
    let i = ((q * sorted_ns.len() as f64).ceil() as usize).clamp(1, sorted_ns.len()) - 1;
    sorted_ns[i] as f64 * 1e-3
}

/// The step of a loop that flies the arena vehicle against a vehicle that follows its reference
/// exactly (the pose is the previous tick's setpoint).
fn loop_step() {
    let sink = UdpSocket::bind("127.0.0.1:0").expect("a sink");
    let (_, config) = server::flight_setup::certified(&[]).expect("the default parameters");
    let poses = Arc::new(ArrayQueue::new(64));
    let vehicle = ArenaVehicle::new(
        Arc::clone(&poses),
        sink.local_addr().expect("an address"),
        config.vehicle.voltage_max_v,
    )
    .expect("the vehicle's socket");
    let flight = FlightController::new(config, Mode::PAPER, Trajectory::paper_hover());
    let mut lp = FlightLoop::new(flight, vehicle);
    let mut position_m = Vec3::zeros();
    let mut k = 0_u64;
    let mut tick = |lp: &mut FlightLoop<ArenaVehicle>, position_m: &mut Vec3| {
        if k.is_multiple_of(4) {
            let pose = ReceivedPose {
                received: Instant::now(),
                #[expect(clippy::cast_precision_loss, reason = "seconds")]
                sender_time_s: k as f64 * 5e-4,
                transit_s: 0.0,
                position_m: *position_m,
                attitude: Quat::identity(),
            };
            let _ = poses.force_push(pose);
        }
        k += 1;
        let started = Instant::now();
        let s = lp.step();
        let took = started.elapsed();
        *position_m = s.setpoint.position_m;
        (s, took)
    };
    while !tick(&mut lp, &mut position_m).0.ekf_running {}
    lp.command(StateCommand::Arm).expect("arms");
    lp.command(StateCommand::Takeoff).expect("takes off");
    for _ in 0..20_000 {
        tick(&mut lp, &mut position_m);
    }
    let mut took_ns = Vec::with_capacity(STEPS);
    let mut last = FlightState::Disarmed;
    for _ in 0..STEPS {
        let (s, took) = tick(&mut lp, &mut position_m);
        took_ns.push(u64::try_from(took.as_nanos()).unwrap_or(u64::MAX));
        last = s.state;
    }
    assert_eq!(
        last,
        FlightState::Flying,
        "the benchmark flew the whole time"
    );
    took_ns.sort_unstable();
    println!(
        "loop step with the arena vehicle ({STEPS} steps, flying): median {:.2} µs, p99 {:.2} µs, \
         p99.9 {:.2} µs, max {:.1} µs",
        quantile_us(&took_ns, 0.5),
        quantile_us(&took_ns, 0.99),
        quantile_us(&took_ns, 0.999),
        quantile_us(&took_ns, 1.0)
    );
}

/// Kills the arena process whatever happens.
struct ArenaProcess(std::process::Child);

impl Drop for ArenaProcess {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

async fn pose_to_drive() {
    let (mocap_port, drive_port) = (free_port(), free_port());
    let _arena = ArenaProcess(
        Command::new(env!("CARGO_BIN_EXE_beeline-arena"))
            .args(["--mocap", &format!("Bee@127.0.0.1:{mocap_port}")])
            .args(["--drive", &format!("udp://127.0.0.1:{drive_port}")])
            .args(["--status-every-s", "0"])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("starts beeline-arena"),
    );
    let mut config = tests::test_config(1.0);
    config.vehicle.kind = VehicleKind::Arena;
    config.arena.mocap = format!("Bee@127.0.0.1:{mocap_port}");
    config.arena.drive = format!("udp://127.0.0.1:{drive_port}");
    let station = tests::start(&config).await;
    let started = Instant::now();
    loop {
        let r = tests::request(
            &station,
            "POST",
            "/api/flight/arm",
            Some(tests::TOKEN),
            None,
        )
        .await;
        if r.status == 200 {
            break;
        }
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "never ready: {}",
            r.text
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let r = tests::request(
        &station,
        "POST",
        "/api/flight/takeoff",
        Some(tests::TOKEN),
        None,
    )
    .await;
    assert_eq!(r.status, 200, "{}", r.text);
    let mut worst_step_median_us: f64 = 0.0;
    for _ in 0..24 {
        tokio::time::sleep(Duration::from_secs(1)).await;
        worst_step_median_us = worst_step_median_us.max(station.hub.status().timing.step_median_us);
    }
    let status = station.hub.status();
    assert_eq!(status.state, FlightState::Flying, "{status:?}");
    let links = status.links.expect("links");
    let l = links.drive.pose_to_drive.expect("latencies");
    println!(
        "pose-to-drive latency through the station ({} armed ticks with a new pose, loopback, \
         beeline-arena process): p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
        l.samples, l.p50_us, l.p99_us, l.max_us
    );
    println!(
        "the same flight: VRPN frames {:.0} Hz, latency receive − capture {:.2} ms (the scenario's \
         modelled latency included), {} rejected; drive {} packets, {} failed; the live loop's \
         step median (worst 1-s window) {:.1} µs",
        links.mocap.frame_rate_hz,
        links.mocap.latency_s.unwrap_or(f64::NAN) * 1e3,
        links.mocap.rejected.total(),
        links.drive.packets_sent,
        links.drive.send_failures,
        worst_step_median_us
    );
    station.stop().await;
}

fn main() {
    // `cargo test --benches` runs this binary with `--test`: a quick check is enough then.
    if std::env::args().any(|a| a == "--test") {
        return;
    }
    loop_step();
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("a runtime")
        .block_on(pose_to_drive());
}
