//! `beeline serve` and `beeline replay`: their flags, the logging and the runtime, and the
//! signal thread that kills on Ctrl-C.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use controller::flight::StateCommand;

use super::{Station, scheme};
use crate::config::{Overrides, ServerConfig};
use crate::hub::Hub;

/// `beeline serve` flags.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct ServeArgs {
    /// Bind address HOST:PORT (overrides the configuration and BEELINE_ADDR).
    #[arg(long)]
    pub addr: Option<String>,
    /// Operator token (overrides the configuration and BEELINE_TOKEN).
    #[arg(long)]
    pub token: Option<String>,
    /// Configuration file (default: the built-in assets/beeline.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// `beeline replay` flags.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// The recording to replay (a complete `.mcap`; a cut one needs `beeline recordings
    /// recover` first).
    pub file: PathBuf,
    /// The station's flags (its address, token and configuration; it flies nothing).
    #[command(flatten)]
    pub station: ServeArgs,
}

/// Runs the station until Ctrl-C.
///
/// # Errors
/// Bad configuration, or a station that cannot start.
pub fn run_serve(args: &ServeArgs) -> anyhow::Result<()> {
    run_station(args, None)
}

/// Runs a replay station for `args.file` until Ctrl-C: the dashboard and the WebSocket API
/// play the recording; nothing flies.
///
/// # Errors
/// Bad configuration, a file that cannot be replayed, or a station that cannot start.
pub fn run_replay(args: &ReplayArgs) -> anyhow::Result<()> {
    run_station(&args.station, Some(args.file.clone()))
}

fn run_station(args: &ServeArgs, replay: Option<PathBuf>) -> anyhow::Result<()> {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    // Lossy: when stdout is not read, lines are dropped instead of holding up whoever logs.
    let (log_writer, _log_guard) = tracing_appender::non_blocking(std::io::stdout());
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(log_writer)
        .try_init();
    let config = match &args.config {
        Some(path) => ServerConfig::load(path)?,
        None => ServerConfig::builtin(),
    };
    let overrides = Overrides::from_env_and(&Overrides {
        addr: args.addr.clone(),
        token: args.token.clone(),
    })?;
    let mut resolved = config.resolve(&overrides)?;
    if replay.is_some() {
        // A replay station records nothing and drives nothing.
        resolved.replay = replay;
        resolved.recording = None;
        resolved.arena = None;
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .thread_name("beeline-io")
        .build()
        .context("cannot start the async runtime")?;
    runtime.block_on(async {
        let station = Station::start(&resolved).await?;
        let scheme = scheme(&resolved);
        if let Some(file) = &resolved.replay {
            println!(
                "\n    Beeline replay of {} — open the dashboard:\n        {scheme}://{}/\n",
                file.display(),
                station.addr
            );
        } else if resolved.token_generated {
            println!(
                "\n    Beeline ground station — open the dashboard as the operator:\n        {scheme}://{}/?token={}\n    (the operator token is printed once; set BEELINE_TOKEN to choose it)\n",
                station.addr, resolved.token
            );
        }
        let signalled = kill_on_signal(Arc::clone(&station.hub))?;
        let signal = signalled.await.unwrap_or("signal");
        if resolved.replay.is_some() {
            tracing::info!("{signal}: shutting down");
        } else {
            // The signal thread has killed already; disarm, then stop.
            let who = format!("signal {signal}");
            // The station's own terminal outranks every client's lease.
            station.hub.take_control(&who);
            let disarm = station.hub.flight_command(StateCommand::Reset, &who).await;
            tracing::info!(
                "{signal}: killed{}; shutting down",
                if disarm.is_ok() { " and disarmed" } else { "" }
            );
        }
        station.stop().await;
        Ok(())
    })
}

/// On the first SIGINT or SIGTERM, kills from a plain thread (no async runtime needed) and
/// tells the returned receiver; a second signal exits at once.
fn kill_on_signal(hub: Arc<Hub>) -> anyhow::Result<tokio::sync::oneshot::Receiver<&'static str>> {
    use signal_hook::consts::signal::{SIGINT, SIGTERM, SIGXFSZ};
    // SIGXFSZ (a file past the process's size limit) would end the station in mid-flight by
    // default; caught, the write fails with EFBIG instead and the recorder stops with an event.
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGXFSZ])
        .context("cannot handle SIGINT/SIGTERM/SIGXFSZ")?;
    let (tx, rx) = tokio::sync::oneshot::channel();
    std::thread::Builder::new()
        .name("beeline-signals".to_owned())
        .spawn(move || {
            let mut tx = Some(tx);
            for signal in signals.forever() {
                if signal == SIGXFSZ {
                    continue;
                }
                let name = if signal == SIGTERM {
                    "SIGTERM"
                } else {
                    "SIGINT"
                };
                let Some(tx) = tx.take() else {
                    std::process::exit(130);
                };
                let _ = hub.request_kill(&format!("signal {name}"));
                let _ = tx.send(name);
            }
        })
        .context("cannot start the signal thread")?;
    Ok(rx)
}
