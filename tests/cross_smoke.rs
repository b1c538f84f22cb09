//! Smoke test of a cross-built companion binary under qemu-user: `--version`, `params check`
//! on every shipped parameter file, one short optimisation whose JSON must hold a finite
//! cycle, and the figures of a build without the `plot` feature: `optimize --plot` refused
//! with a message, `attitude-map` writing its CSV and skipping its PNG. It runs when
//! `DYNSOAR_CROSS_BIN` names binaries built by `tools/cross-build.sh` (colon-separated; the
//! commands are in docs/deploy.md, `.ci/run` does not cross-build); otherwise it says so and
//! passes.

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

        // The board binary has no plotting: an explicit --plot is refused before the solve,
        // a command's own figures are skipped and the rest is written.
        let r = run(&bin, &["optimize", "--nodes", "40", "--plot", "cycle.png"]);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(
            !r.status.success() && err.contains("built without the plot feature"),
            "{}: optimize --plot: {err}",
            bin.display()
        );
        assert!(!err.contains("panicked"), "{}: {err}", bin.display());
        let out = Path::new(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("cross-smoke-{}", std::process::id()));
        let out_s = out.to_string_lossy().into_owned();
        let m = run(
            &bin,
            &["attitude-map", "--step-deg", "5", "--json", "--out", &out_s],
        );
        let err = String::from_utf8_lossy(&m.stderr);
        assert!(m.status.success(), "{}: attitude-map: {err}", bin.display());
        assert!(
            err.contains("skipped: built without the plot feature"),
            "{err}"
        );
        let j: serde_json::Value =
            serde_json::from_slice(&m.stdout).expect("attitude-map --json is JSON");
        let files: Vec<&str> = j["files"]
            .as_array()
            .expect("files")
            .iter()
            .filter_map(|f| f.as_str())
            .collect();
        assert!(
            !files.is_empty() && files.iter().all(|f| f.ends_with(".csv")),
            "{files:?}"
        );
        assert!(files.iter().all(|f| Path::new(f).exists()), "{files:?}");
        let _ = std::fs::remove_dir_all(&out);
        eprintln!(
            "{}: --version, params check and optimize passed ({p:.2} W)",
            bin.display()
        );
    }
}
