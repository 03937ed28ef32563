//! Embeds the web dashboard when `BEELINE_DASHBOARD_DIST` names a folder with the files
//! `cargo xtask dashboard` makes (`index.html`, `ui.js`, `ui_bg.wasm`, each with its `.gz`):
//! `cargo xtask serve` and `cargo xtask test` set it. Without it the station serves a page that
//! says how to get the dashboard. It also records the git commit the station is built from
//! (`BEELINE_GIT_COMMIT`, `unknown` outside a git checkout), which every flight recording
//! carries. This script builds nothing and installs nothing.

use std::path::PathBuf;

const FILES: [&str; 6] = [
    "index.html",
    "index.html.gz",
    "ui.js",
    "ui.js.gz",
    "ui_bg.wasm",
    "ui_bg.wasm.gz",
];

/// The commit of the checkout, and the files whose change means a new one.
fn git_commit() -> (String, Vec<PathBuf>) {
    let root = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default()).join("..");
    let git = root.join(".git");
    let mut watch = vec![git.join("HEAD"), git.join("packed-refs")];
    if let Ok(head) = std::fs::read_to_string(git.join("HEAD"))
        && let Some(reference) = head.trim().strip_prefix("ref: ")
    {
        watch.push(git.join(reference));
    }
    let commit = std::process::Command::new("git")
        .arg("-C")
        .arg(&root)
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_owned())
        .filter(|c| !c.is_empty())
        .unwrap_or_else(|| "unknown".to_owned());
    (commit, watch)
}

fn main() {
    println!("cargo::rustc-check-cfg=cfg(beeline_dashboard)");
    println!("cargo::rerun-if-changed=build.rs");
    let (commit, watch) = git_commit();
    for path in watch.iter().filter(|p| p.exists()) {
        println!("cargo::rerun-if-changed={}", path.display());
    }
    println!("cargo::rustc-env=BEELINE_GIT_COMMIT={commit}");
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
