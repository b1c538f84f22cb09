//! `dynsoar params check` and `dynsoar sun` through the real binary: every bad-parameter case
//! gets its own clear error (file, key, allowed range) and a non-zero exit.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod common;
use common::params_dir;
use std::path::{Path, PathBuf};
use std::process::Command;

fn dynsoar() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dynsoar"))
}

fn scratch(kind: &str, name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir()
        .join(format!("dynsoar-params-{}", std::process::id()))
        .join(kind);
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn check(path: &Path) -> (bool, String) {
    let out = dynsoar()
        .args(["params", "check"])
        .arg(path)
        .output()
        .unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

fn paper_glider() -> String {
    std::fs::read_to_string(params_dir().join("aircraft/paper_glider.toml")).unwrap()
}

#[test]
fn shipped_parameter_files_all_pass() {
    let mut files = Vec::new();
    for dir in ["aircraft", "environment", "solver", "sitl", "companion"] {
        if let Ok(rd) = std::fs::read_dir(params_dir().join(dir)) {
            for e in rd {
                let p = e.unwrap().path();
                if p.extension().map(|x| x == "toml").unwrap_or(false) {
                    files.push(p);
                }
            }
        }
    }
    assert!(files.len() >= 5);
    let out = dynsoar()
        .args(["params", "check"])
        .args(&files)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn unknown_key_is_refused_with_its_name() {
    let p = scratch(
        "aircraft",
        "unknown.toml",
        &format!("{}\nwing_twist_deg = 2.0\n", paper_glider()),
    );
    let (ok, err) = check(&p);
    assert!(!ok);
    assert!(
        err.contains("unknown.toml") && err.contains("wing_twist_deg"),
        "{err}"
    );
}

#[test]
fn wrong_type_is_refused_with_the_key() {
    let p = scratch(
        "aircraft",
        "wrongtype.toml",
        &paper_glider().replace("mass_kg = 5.443", "mass_kg = \"heavy\""),
    );
    let (ok, err) = check(&p);
    assert!(!ok);
    assert!(
        err.contains("wrongtype.toml") && err.contains("mass_kg"),
        "{err}"
    );
}

#[test]
fn out_of_range_value_names_key_and_range() {
    let p = scratch(
        "aircraft",
        "range.toml",
        &paper_glider().replace("bank_max_deg = 60.0", "bank_max_deg = 120.0"),
    );
    let (ok, err) = check(&p);
    assert!(!ok);
    assert!(
        err.contains("range.toml") && err.contains("bank_max_deg") && err.contains("5 ..= 85"),
        "{err}"
    );
    let env = std::fs::read_to_string(params_dir().join("environment/paper_dusk.toml")).unwrap();
    let p = scratch(
        "environment",
        "neg.toml",
        &env.replace("exponent = 0.25", "exponent = -0.3"),
    );
    let (ok, err) = check(&p);
    assert!(!ok);
    assert!(
        err.contains("wind.exponent") && err.contains("0.01 ..= 2"),
        "{err}"
    );
    let p = scratch(
        "environment",
        "nan.toml",
        &env.replace("v_ref_mps = 8.0", "v_ref_mps = nan"),
    );
    let (ok, err) = check(&p);
    assert!(!ok);
    assert!(err.contains("wind.v_ref_mps"), "{err}");
}

#[test]
fn missing_key_and_missing_file_are_refused() {
    let p = scratch(
        "aircraft",
        "missing.toml",
        &paper_glider().replace("cd0 = 0.017\n", ""),
    );
    let (ok, err) = check(&p);
    assert!(!ok);
    assert!(err.contains("missing.toml") && err.contains("cd0"), "{err}");
    let (ok, err) = check(Path::new("/nonexistent/aircraft/none.toml"));
    assert!(!ok);
    assert!(
        err.contains("/nonexistent/aircraft/none.toml") && err.contains("cannot read"),
        "{err}"
    );
}

#[test]
fn inconsistent_values_and_unknown_kind_are_refused() {
    let p = scratch(
        "aircraft",
        "ar.toml",
        &paper_glider().replace("aspect_ratio = 19.54", "aspect_ratio = 30.0"),
    );
    let (ok, err) = check(&p);
    assert!(!ok);
    assert!(err.contains("aspect_ratio"), "{err}");
    let p = scratch("misc", "what.toml", "a = 1\n");
    let (ok, err) = check(&p);
    assert!(!ok);
    assert!(err.contains("cannot tell the kind"), "{err}");
}

#[test]
fn sun_json_from_spa_and_paper_model() {
    let out = dynsoar()
        .args([
            "sun",
            "--lat",
            "35.0511",
            "--lon",
            "-79.0528",
            "--utc",
            "2026-07-01T20:37:35Z",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Row of tests/data/sun_spa.csv: 45.691 deg, 268.0668 deg, 1321.41 W/m^2.
    assert!((v["elevation_deg"].as_f64().unwrap() - 45.691).abs() < 0.05);
    assert!((v["azimuth_deg"].as_f64().unwrap() - 268.0668).abs() < 0.05);
    assert!((v["extra_wm2"].as_f64().unwrap() - 1321.41).abs() < 13.2);
    let out = dynsoar()
        .args([
            "sun",
            "--model",
            "paper",
            "--lat",
            "45",
            "--day",
            "180",
            "--solar-time",
            "18:00",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // 18:00 in summer at 45 N: the sun is in the west-north-west, low.
    let az = v["azimuth_deg"].as_f64().unwrap();
    let el = v["elevation_deg"].as_f64().unwrap();
    assert!(az > 270.0 && az < 310.0, "{az}");
    assert!(el > 10.0 && el < 25.0, "{el}");
    let out = dynsoar()
        .args(["sun", "--lat", "45", "--utc", "yesterday"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("ISO 8601"));
}

#[test]
fn a_closed_stdout_ends_quietly_instead_of_panicking() {
    use std::process::Stdio;
    let mut child = dynsoar()
        .args([
            "sun",
            "--model",
            "paper",
            "--lat",
            "45",
            "--day",
            "180",
            "--solar-time",
            "12:00",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Close the reading end before the first line is written (`dynsoar ... | head -0`).
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "stderr: {err}");
    assert!(
        out.status.success() || out.status.code() == Some(141),
        "status {:?}, stderr {err}",
        out.status
    );
}
