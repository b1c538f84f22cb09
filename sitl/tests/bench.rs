//! `dynsoar-sitl bench` runs and reports both real-time factors (figures, not assertions on
//! speed).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use std::process::Command;

#[test]
fn bench_reports_real_time_factors_with_and_without_mavlink() {
    let out = Command::new(env!("CARGO_BIN_EXE_dynsoar-sitl"))
        .args(["bench", "--seconds", "60", "--scenario"])
        .arg(common::repo_dir().join("params/sitl/paper_dusk.toml"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    eprintln!("{text}");
    let last = text.lines().last().unwrap();
    let v: serde_json::Value = serde_json::from_str(last).unwrap();
    assert!(v["rtf_plant"].as_f64().unwrap() > 0.0);
    assert!(v["rtf_mavlink"].as_f64().unwrap() > 0.0);
    // The MAVLink run really exchanged traffic: streams out, attitude targets in.
    assert!(v["frames_out"].as_u64().unwrap() > 60 * 20);
    assert!(v["frames_in"].as_u64().unwrap() > 60 * 15);
}
