//! Smoke test of a cross-built companion binary under qemu-user: `--version`, `params check`
//! on every shipped parameter file, and one short optimisation whose JSON must hold a finite
//! cycle. It runs when `DYNSOAR_CROSS_BIN` names a binary built by `tools/cross-build.sh`
//! (`.ci/run` builds and sets it when the cross toolchain is installed); otherwise it says so
//! and passes.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn qemu_for(bin: &Path) -> Option<(&'static str, &'static str)> {
    let s = bin.to_string_lossy();
    if s.contains("aarch64") {
        Some(("qemu-aarch64", "/usr/aarch64-linux-gnu"))
    } else if s.contains("armv7") {
        Some(("qemu-arm", "/usr/arm-linux-gnueabihf"))
    } else {
        None
    }
}

fn run(bin: &Path, args: &[&str]) -> std::process::Output {
    let (qemu, sysroot) = qemu_for(bin).expect("binary path names its target (aarch64/armv7)");
    Command::new(qemu)
        .arg("-L")
        .arg(sysroot)
        .arg(bin)
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("qemu-user runs")
}

#[test]
fn cross_built_binary_runs_under_qemu() {
    let Some(bins) = std::env::var_os("DYNSOAR_CROSS_BIN") else {
        eprintln!("skipped: set DYNSOAR_CROSS_BIN to a binary from tools/cross-build.sh (colon-separated for several)");
        return;
    };
    for bin in std::env::split_paths(&bins) {
        let bin: PathBuf = bin;
        assert!(bin.exists(), "{} does not exist", bin.display());
        let v = run(&bin, &["--version"]);
        assert!(v.status.success(), "{}: --version failed", bin.display());
        assert!(String::from_utf8_lossy(&v.stdout).starts_with("dynsoar "));

        let mut files: Vec<String> = Vec::new();
        for dir in ["aircraft", "environment", "solver", "sitl", "companion"] {
            let d = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("params")
                .join(dir);
            for e in std::fs::read_dir(&d).expect("params dir").flatten() {
                let p = e.path();
                if p.extension().is_some_and(|x| x == "toml") {
                    files.push(p.to_string_lossy().into_owned());
                }
            }
        }
        let mut args = vec!["params", "check"];
        args.extend(files.iter().map(String::as_str));
        let c = run(&bin, &args);
        assert!(
            c.status.success(),
            "{}: params check failed: {}",
            bin.display(),
            String::from_utf8_lossy(&c.stderr)
        );

        let o = run(&bin, &["optimize", "--nodes", "40", "--json"]);
        assert!(
            o.status.success(),
            "{}: optimize failed: {}",
            bin.display(),
            String::from_utf8_lossy(&o.stderr)
        );
        let j: serde_json::Value =
            serde_json::from_slice(&o.stdout).expect("optimize --json is JSON");
        let p = j["avg_net_power_w"].as_f64().expect("avg_net_power_w");
        assert!(p.is_finite(), "{}: avg net power {p}", bin.display());
        eprintln!(
            "{}: --version, params check and optimize passed ({p:.2} W)",
            bin.display()
        );
    }
}
