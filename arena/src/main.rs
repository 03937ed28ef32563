//! `beeline-arena`: the simulated Bee++ behind real sockets, for `beeline serve --config
//! assets/arena.toml` to fly. See the crate documentation.

use std::net::{SocketAddr, ToSocketAddrs};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use arena::{Arena, ArenaConfig};
use clap::Parser;
use signal_hook::consts::{SIGINT, SIGTERM};

/// The lab on the other side of the wires: the simulated Bee++ paced at real time, its pose
/// published as a VRPN tracker, its wings driven by the station's drive packets.
#[derive(Debug, Parser)]
#[command(name = "beeline-arena", version)]
struct Args {
    /// The tracker and where to serve it, as the station's `[arena] mocap` names it:
    /// NAME@HOST[:PORT] (both VRPN modes are served on that port; a transport after the `@`,
    /// as in NAME@tcp://HOST:PORT, is accepted and changes nothing).
    #[arg(long, default_value = "Bee@127.0.0.1:3883")]
    mocap: String,
    /// Where the drive packets arrive, as the station's `[arena] drive` names it.
    #[arg(long, default_value = "udp://127.0.0.1:9000")]
    drive: String,
    /// The scenario: calm, nominal, paper, or a scenario file (the station's names and files).
    #[arg(long, default_value = "nominal")]
    scenario: String,
    /// Seed of the disturbance realisation (the station's `[vehicle] seed` flies the same
    /// vehicle in simulation).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Outputs off after this long without a valid drive packet, ms.
    #[arg(long, default_value_t = protocol::drive::DRIVE_TIMEOUT_S * 1e3)]
    drive_timeout_ms: f64,
    /// Seconds between status lines in the log (0: none).
    #[arg(long, default_value_t = 5.0)]
    status_every_s: f64,
}

fn resolve(host: &str, port: u16, what: &str) -> anyhow::Result<SocketAddr> {
    (host, port)
        .to_socket_addrs()
        .with_context(|| format!("{what}: cannot resolve {host}"))?
        .next()
        .with_context(|| format!("{what}: {host} names no address"))
}

fn config(args: &Args) -> anyhow::Result<ArenaConfig> {
    let mocap: vrpn::Address = args
        .mocap
        .parse()
        .with_context(|| format!("--mocap {}", args.mocap))?;
    let drive = server::arena::config::parse_drive(&args.drive)
        .map_err(|e| anyhow::anyhow!("--drive {}: {e}", args.drive))?;
    let scenario = server::flight_setup::scenario(&args.scenario)
        .with_context(|| format!("--scenario {}", args.scenario))?;
    let timeout_s = args.drive_timeout_ms * 1e-3;
    if !(timeout_s.is_finite() && timeout_s > 0.0 && timeout_s <= 1.0) {
        bail!(
            "--drive-timeout-ms {}: must be in (0, 1000]",
            args.drive_timeout_ms
        );
    }
    if !(args.status_every_s.is_finite() && args.status_every_s >= 0.0) {
        bail!("--status-every-s {}: must be ≥ 0", args.status_every_s);
    }
    let (_, flight) = server::flight_setup::certified(&[])
        .map_err(|e| anyhow::anyhow!("the nominal vehicle: {e:?}"))?;
    let mut config = ArenaConfig::new(
        resolve(&mocap.host, mocap.port, "--mocap")?,
        drive,
        scenario,
        args.seed,
    );
    config.tracker = mocap.tracker;
    config.vehicle = flight.vehicle;
    config.drive_timeout_s = timeout_s;
    Ok(config)
}

fn run(args: &Args) -> anyhow::Result<()> {
    let config = config(args)?;
    let arena = Arena::start(&config)?;
    tracing::info!(
        "beeline-arena: tracker {} on {} (VRPN, TCP and UDP), drive packets on udp://{}, \
         scenario {} seed {}, drive timeout {:.1} ms",
        config.tracker,
        arena.mocap_addr,
        arena.drive_addr,
        args.scenario,
        args.seed,
        config.drive_timeout_s * 1e3
    );
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])
        .context("cannot install the signal handlers")?;
    let every = Duration::from_secs_f64(args.status_every_s);
    let mut next_status = Instant::now() + every;
    loop {
        if signals.pending().next().is_some() {
            break;
        }
        if !arena.is_running() {
            bail!("the arena loop ended on its own");
        }
        if !every.is_zero() && Instant::now() >= next_status {
            next_status += every;
            let s = arena.stats();
            let p = s.truth.position_m * 100.0;
            tracing::info!(
                "t = {:.1} s: position ({:.1}, {:.1}, {:.1}) cm, outputs {:.0?} V; {} VRPN \
                 client(s), {} frames; drive: {} applied, {} refused, {} timeouts; {} late \
                 ticks",
                s.time_s,
                p.x,
                p.y,
                p.z,
                s.outputs_v,
                s.vrpn.clients,
                s.frames_published,
                s.drive.applied,
                s.drive.malformed + s.drive.stale + s.drive.above_hardware,
                s.drive.timeouts,
                s.late_ticks
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    tracing::info!("beeline-arena: stopping");
    arena.stop();
    Ok(())
}

fn main() -> ExitCode {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    match run(&Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("beeline-arena: {e:#}");
            ExitCode::FAILURE
        }
    }
}
