//! Builds the web dashboard (the `ui` crate) for `wasm32-unknown-unknown`, runs wasm-bindgen on
//! it as a library, gzips the result and leaves it in `OUT_DIR/dashboard` for the server to embed.
//! So `cargo run -p server` (and `cargo test`) build the dashboard by themselves, and only again
//! when the sources it is made of change. `BEELINE_SKIP_DASHBOARD=1` skips it (the station then
//! serves a page that says so).
//!
//! The nested cargo uses its own target directory (`target/dashboard`): on the outer one it would
//! wait forever for the build lock the outer cargo holds.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

const WASM_TARGET: &str = "wasm32-unknown-unknown";
/// Variables of the outer build that must not leak into the wasm build.
const HOST_ONLY_ENV: &[&str] = &[
    "CARGO_ENCODED_RUSTFLAGS",
    "RUSTFLAGS",
    "RUSTC_WRAPPER",
    "RUSTC_WORKSPACE_WRAPPER",
    "CARGO_TARGET_DIR",
    "CARGO_BUILD_TARGET",
    "CARGO_PRIMARY_PACKAGE",
];

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let root = manifest
        .parent()
        .expect("server/ is inside the workspace")
        .to_path_buf();
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets it")).join("dashboard");
    println!("cargo::rustc-check-cfg=cfg(beeline_dashboard)");
    println!("cargo::rerun-if-env-changed=BEELINE_SKIP_DASHBOARD");
    for p in [
        "ui/src",
        "ui/Cargo.toml",
        "protocol/src",
        "protocol/Cargo.toml",
        "controller/src",
        "controller/Cargo.toml",
        "assets/index.html",
        "Cargo.lock",
        "Cargo.toml",
    ] {
        println!("cargo::rerun-if-changed={}", root.join(p).display());
    }
    if std::env::var_os("BEELINE_SKIP_DASHBOARD").is_some_and(|v| !v.is_empty() && v != "0") {
        println!("cargo::warning=BEELINE_SKIP_DASHBOARD is set: the dashboard is not built");
        return;
    }
    std::fs::create_dir_all(&out).expect("create OUT_DIR/dashboard");
    ensure_wasm_target();
    let wasm = build_ui(&root);
    bindgen(&wasm, &out);
    std::fs::copy(root.join("assets/index.html"), out.join("index.html")).expect("copy index.html");
    for f in ["ui_bg.wasm", "ui.js", "index.html"] {
        gzip(&out.join(f));
    }
    println!("cargo::rustc-cfg=beeline_dashboard");
}

fn ensure_wasm_target() {
    let installed = Command::new("rustup")
        .args(["target", "list", "--installed"])
        .output()
        .is_ok_and(|o| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .any(|l| l.trim() == WASM_TARGET)
        });
    if !installed {
        let status = Command::new("rustup")
            .args(["target", "add", WASM_TARGET])
            .status()
            .expect("run rustup");
        assert!(status.success(), "`rustup target add {WASM_TARGET}` failed");
    }
}

fn build_ui(root: &Path) -> PathBuf {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_owned());
    let target_dir = root.join("target/dashboard");
    let mut cmd = Command::new(cargo);
    cmd.current_dir(root).args([
        "build",
        "--locked",
        "--profile",
        "dashboard",
        "-p",
        "ui",
        "--lib",
        "--target",
        WASM_TARGET,
        "--target-dir",
    ]);
    cmd.arg(&target_dir);
    for v in HOST_ONLY_ENV {
        cmd.env_remove(v);
    }
    let status = cmd.status().expect("run cargo for the dashboard");
    assert!(
        status.success(),
        "building the dashboard failed (see above); BEELINE_SKIP_DASHBOARD=1 builds the station without it"
    );
    target_dir
        .join(WASM_TARGET)
        .join("dashboard")
        .join("ui.wasm")
}

fn bindgen(wasm: &Path, out: &Path) {
    let mut b = wasm_bindgen_cli_support::Bindgen::new();
    b.input_path(wasm)
        .web(true)
        .expect("the web target is available")
        .omit_default_module_path(false)
        .typescript(false);
    b.generate(out).expect("wasm-bindgen");
}

fn gzip(path: &Path) {
    let raw = std::fs::read(path).expect("read a dashboard file");
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    e.write_all(&raw).expect("gzip");
    let gz = e.finish().expect("gzip");
    let mut name = path.as_os_str().to_owned();
    name.push(".gz");
    std::fs::write(PathBuf::from(name), gz).expect("write .gz");
}
