//! Embeds the web dashboard when `BEELINE_DASHBOARD_DIST` names a folder with the files
//! `cargo xtask dashboard` makes (`index.html`, `ui.js`, `ui_bg.wasm`, each with its `.gz`):
//! `cargo xtask serve` and `cargo xtask test` set it. Without it the station serves a page that
//! says how to get the dashboard. This script builds nothing and installs nothing.

use std::path::PathBuf;

const FILES: [&str; 6] = [
    "index.html",
    "index.html.gz",
    "ui.js",
    "ui.js.gz",
    "ui_bg.wasm",
    "ui_bg.wasm.gz",
];

fn main() {
    println!("cargo::rustc-check-cfg=cfg(beeline_dashboard)");
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rerun-if-env-changed=BEELINE_DASHBOARD_DIST");
    let Some(dist) = std::env::var_os("BEELINE_DASHBOARD_DIST").filter(|d| !d.is_empty()) else {
        return;
    };
    let dist = PathBuf::from(dist);
    for f in FILES {
        let path = dist.join(f);
        assert!(
            path.is_file(),
            "BEELINE_DASHBOARD_DIST={}: {f} is missing (`cargo xtask dashboard` makes it)",
            dist.display()
        );
        println!("cargo::rerun-if-changed={}", path.display());
    }
    println!(
        "cargo::rustc-env=BEELINE_DASHBOARD_FILES={}",
        dist.display()
    );
    println!("cargo::rustc-cfg=beeline_dashboard");
}
