//! `cargo xtask`: Beeline's build helper (the "xtask" pattern; the alias is in
//! `.cargo/config.toml`).
//!
//! * `cargo xtask dashboard` builds the web dashboard (the `ui` crate) for
//!   `wasm32-unknown-unknown` with the `dashboard` profile, runs wasm-bindgen on it as a library,
//!   gzips the files and leaves them in `target/dashboard-dist/`. When the wasm target is not
//!   installed it says so and installs it with `rustup target add` (the one toolchain change it
//!   makes, and only here).
//! * `cargo xtask serve [ARGS…]` builds the dashboard, then runs the station
//!   (`cargo run --release -p server --bin beeline -- ARGS…`) with it embedded.
//! * `cargo xtask test [ARGS…]` builds the dashboard, then runs
//!   `cargo test --workspace --exclude xtask ARGS…` with it embedded (the browser tests load it).
//!
//! The station embeds the dashboard when `BEELINE_DASHBOARD_DIST` names such a folder at build
//! time (`server/build.rs` only reads that variable); `serve` and `test` set it.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::SystemTime;

use anyhow::{Context as _, bail};
use clap::{Parser, Subcommand};

const WASM_TARGET: &str = "wasm32-unknown-unknown";
/// The files the station embeds (each also gzipped).
const FILES: [&str; 3] = ["index.html", "ui.js", "ui_bg.wasm"];
/// Variables of the host build that must not leak into the wasm build.
const HOST_ONLY_ENV: &[&str] = &[
    "CARGO_ENCODED_RUSTFLAGS",
    "RUSTFLAGS",
    "RUSTC_WRAPPER",
    "RUSTC_WORKSPACE_WRAPPER",
    "CARGO_BUILD_TARGET",
];

#[derive(Parser)]
#[command(about = "Beeline's build helper: the web dashboard, and the station and tests with it")]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(Subcommand)]
enum Task {
    /// Build the dashboard into target/dashboard-dist.
    Dashboard,
    /// Build the dashboard, then run the station with it (`beeline ARGS…`, release build).
    Serve {
        /// Arguments for `beeline` (default: `serve`).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Build the dashboard, then run `cargo test --workspace --exclude xtask ARGS…` with it.
    Test {
        /// Further arguments for `cargo test` (after `--`: for the test binaries).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
}

fn main() -> ExitCode {
    match run(Cli::parse().task) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("xtask: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(task: Task) -> anyhow::Result<ExitCode> {
    let workspace = Workspace::locate()?;
    let dist = workspace.dashboard()?;
    let (cargo_args, extra) = match task {
        Task::Dashboard => {
            println!("dashboard: {}", dist.display());
            return Ok(ExitCode::SUCCESS);
        }
        Task::Serve { args } => (
            vec!["run", "--release", "-p", "server", "--bin", "beeline", "--"],
            args,
        ),
        // The helper itself has no tests; excluding it spares building its dependencies again.
        Task::Test { args } => (vec!["test", "--workspace", "--exclude", "xtask"], args),
    };
    let status = workspace
        .cargo()
        .args(cargo_args)
        .args(extra)
        .env("BEELINE_DASHBOARD_DIST", &dist)
        .status()
        .context("running cargo")?;
    Ok(status
        .code()
        .and_then(|c| u8::try_from(c).ok())
        .map_or(ExitCode::FAILURE, ExitCode::from))
}

/// Where things are.
struct Workspace {
    root: PathBuf,
    target: PathBuf,
    cargo: String,
}

impl Workspace {
    fn locate() -> anyhow::Result<Self> {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
        // The workspace `cargo xtask` was run in, found now: a binary reused from a target
        // folder shared with another clone must not work on that clone's sources.
        let located = Command::new(&cargo)
            .args(["locate-project", "--workspace", "--message-format", "plain"])
            .output()
            .ok()
            .filter(|o| o.status.success())
            .and_then(|o| String::from_utf8(o.stdout).ok())
            .map(|p| PathBuf::from(p.trim()))
            .and_then(|manifest| manifest.parent().map(std::path::Path::to_path_buf));
        let root = match located {
            Some(root) => root,
            None => PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .parent()
                .context("xtask/ is inside the workspace")?
                .to_path_buf(),
        };
        let target =
            std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root.join("target"), PathBuf::from);
        Ok(Self {
            root,
            target,
            cargo,
        })
    }

    fn cargo(&self) -> Command {
        let mut cmd = Command::new(&self.cargo);
        cmd.current_dir(&self.root);
        cmd
    }

    /// Builds the dashboard and returns the folder with its files.
    fn dashboard(&self) -> anyhow::Result<PathBuf> {
        ensure_wasm_target()?;
        let mut build = self.cargo();
        build
            .args([
                "build",
                "--locked",
                "--profile",
                "dashboard",
                "-p",
                "ui",
                "--lib",
            ])
            .args(["--target", WASM_TARGET, "--target-dir"])
            .arg(&self.target);
        for v in HOST_ONLY_ENV {
            build.env_remove(v);
        }
        if !build.status().context("running cargo")?.success() {
            bail!("building the dashboard (the ui crate for {WASM_TARGET}) failed; see above");
        }
        let wasm = self
            .target
            .join(WASM_TARGET)
            .join("dashboard")
            .join("ui.wasm");
        let index = self.root.join("assets/index.html");
        let dist = self.target.join("dashboard-dist");
        let newest_input = modified(&wasm)?.max(modified(&index)?);
        let up_to_date = FILES.iter().all(|f| {
            let gz = dist.join(format!("{f}.gz"));
            modified(&gz).is_ok_and(|t| t >= newest_input)
        });
        if up_to_date {
            return Ok(dist);
        }
        std::fs::create_dir_all(&dist).with_context(|| format!("creating {}", dist.display()))?;
        let mut bindgen = wasm_bindgen_cli_support::Bindgen::new();
        bindgen
            .input_path(&wasm)
            .web(true)?
            // As the CLI does, so that `import init from "./ui.js"; init();` finds the wasm.
            .omit_default_module_path(false)
            .typescript(false);
        bindgen.generate(&dist).context("wasm-bindgen")?;
        std::fs::copy(&index, dist.join("index.html")).context("copying index.html")?;
        for f in FILES {
            gzip(&dist.join(f))?;
        }
        Ok(dist)
    }
}

fn modified(path: &Path) -> anyhow::Result<SystemTime> {
    std::fs::metadata(path)
        .and_then(|m| m.modified())
        .with_context(|| format!("reading {}", path.display()))
}

fn ensure_wasm_target() -> anyhow::Result<()> {
    let installed = Command::new("rustup")
        .args(["target", "list", "--installed"])
        .output()
        .is_ok_and(|o| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .any(|l| l.trim() == WASM_TARGET)
        });
    if installed {
        return Ok(());
    }
    eprintln!("xtask: the {WASM_TARGET} target is missing: `rustup target add {WASM_TARGET}`");
    let status = Command::new("rustup")
        .args(["target", "add", WASM_TARGET])
        .status()
        .context("running rustup (the dashboard needs the wasm32 target)")?;
    if !status.success() {
        bail!("`rustup target add {WASM_TARGET}` failed");
    }
    Ok(())
}

fn gzip(path: &Path) -> anyhow::Result<()> {
    let raw = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let mut encoder = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    encoder.write_all(&raw)?;
    let mut name = path.as_os_str().to_owned();
    name.push(".gz");
    std::fs::write(PathBuf::from(name), encoder.finish()?)
        .with_context(|| format!("writing {}.gz", path.display()))
}
