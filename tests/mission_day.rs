//! The day sweep with the real optimiser, through the binaries: per optimised cycle the energy
//! bookkeeping closes (eq. 15: `E_wind - E_D + E_T = 0` for a periodic cycle; eq. 17:
//! `P_bat = P_need - P_sun - P_wind` equals `P_T - P_sun`, i.e. `E_sp = E_sun - E_T`), and
//! `mission` and `size` agree with the sweep they are given.
//!
//! Settings (to keep the file as short as the optimiser allows): M = 40 nodes, cycles at 0 and
//! 12 h solar time (night and noon), day 180 at 45 deg N, the default h_min = 1 m and
//! T_max = 30 N, Table 1's solar reading, warm start from the neighbouring time (no fallback).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::assert_close;
use std::path::{Path, PathBuf};
use std::process::Command;

fn dynsoar() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dynsoar"))
}

fn json(cmd: &mut Command) -> serde_json::Value {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{:?}: {}",
        cmd,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dynsoar_mission_day_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

fn sweep_file() -> PathBuf {
    let save = tmp("sweep.json");
    let out = tmp("day");
    let v = json(
        dynsoar()
            .args([
                "day", "--day", "180", "--times", "0,12", "--nodes", "40", "--json",
            ])
            .arg("--save")
            .arg(&save)
            .arg("--out")
            .arg(&out),
    );
    assert_eq!(v["rows"].as_array().unwrap().len(), 2);
    for f in v["files"].as_array().unwrap() {
        assert!(Path::new(f.as_str().unwrap()).exists());
    }
    save
}

#[test]
fn day_sweep_bookkeeping_closes_and_mission_and_size_follow_it() {
    let save = sweep_file();
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&save).unwrap()).unwrap();
    let mut converged = 0;
    for p in saved["sweep"]["points"].as_array().unwrap() {
        for key in ["ds", "no_ds"] {
            let c = &p[key];
            let e = &c["energy"];
            let (sun, thrust, wind, drag) = (
                e["sun_j"].as_f64().unwrap(),
                e["thrust_j"].as_f64().unwrap(),
                e["wind_j"].as_f64().unwrap(),
                e["drag_j"].as_f64().unwrap(),
            );
            let tf = c["tf_s"].as_f64().unwrap();
            assert!(tf > 0.0 && sun >= 0.0 && thrust >= -1e-6 && drag > 0.0);
            if key == "no_ds" {
                assert_eq!(wind, 0.0, "no wind, no wind energy");
            }
            if !c["converged"].as_bool().unwrap() {
                continue;
            }
            converged += 1;
            // Eq. 15 over a periodic cycle: mechanical energy returns to its start value.
            assert_close(
                0.0,
                wind - drag + thrust,
                0.0,
                1e-3 * drag + 0.5,
                "E_wind - E_D + E_T",
            );
            // Eq. 17 with P_need = P_D equals P_T - P_sun, so E_sp = E_sun - E_T (eq. 8).
            let p_bat = (drag - sun - wind) / tf;
            assert_close(
                (thrust - sun) / tf,
                p_bat,
                0.0,
                1e-3 * drag / tf + 0.05,
                "P_bat",
            );
            // Thrust within the cap: peak T V is at most T_max * V_max.
            assert!(c["p_thrust_max_w"].as_f64().unwrap() <= 30.0 * 40.0 + 1e-6);
        }
    }
    assert!(converged >= 1, "no optimised cycle converged");

    // mission: 72 h from 0:00 with 597 Wh, from the same sweep.
    let m = json(
        dynsoar()
            .args([
                "mission",
                "--hours",
                "72",
                "--start",
                "00:00",
                "--battery-wh",
                "597",
            ])
            .arg("--from-sweep")
            .arg(&save)
            .arg("--out")
            .arg(tmp("mission"))
            .arg("--json"),
    );
    let hourly = m["hourly"].as_array().unwrap();
    assert_eq!(hourly.len(), 73);
    assert!(m.get("exhausted_at_h").is_some());
    // Energy follows the interpolated P_sp while the battery is neither empty nor full.
    let eta = 0.72 * 0.95;
    for w in hourly.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        let (ea, eb) = (
            a["energy_wh"].as_f64().unwrap(),
            b["energy_wh"].as_f64().unwrap(),
        );
        if ea > 1.0 && eb > 1.0 && ea < 596.0 && eb < 596.0 {
            let mean = 0.5 * (a["p_sp_w"].as_f64().unwrap() + b["p_sp_w"].as_f64().unwrap());
            // The table is piecewise linear with 12-h pieces: the trapezoid over 1 h is exact
            // except across a node, where the error is bounded by the slope change.
            assert_close(
                mean / eta,
                eb - ea,
                0.0,
                0.02 * mean.abs() / eta + 2.0,
                "dE/dt",
            );
        }
    }
    match m["exhausted_at_h"].as_f64() {
        Some(t) => assert!(t > 0.0 && t <= 72.0),
        None => assert!(hourly
            .iter()
            .all(|h| h["energy_wh"].as_f64().unwrap() > 0.0)),
    }

    // size from the same sweep: the defined E_charge is what a battery must hold.
    let z = json(
        dynsoar()
            .args(["size", "--json"])
            .arg("--from-sweep")
            .arg(&save)
            .arg("--out")
            .arg(tmp("size")),
    );
    for k in [
        "closed_loop",
        "daily_net_wh",
        "e_charge_wh",
        "m_bat_kg",
        "m_t_kg",
        "m_sp_kg",
        "p_thrust_max_w",
    ] {
        assert!(z.get(k).is_some(), "size --json lacks {k}");
    }
    let closed = z["closed_loop"].as_bool().unwrap();
    assert_eq!(closed, z["daily_net_wh"].as_f64().unwrap() >= 0.0);
    assert_close(
        0.2 + z["m_bat_kg"].as_f64().unwrap() + z["m_t_kg"].as_f64().unwrap(),
        z["m_sp_kg"].as_f64().unwrap(),
        1e-12,
        1e-12,
        "eq. 18",
    );
    if closed {
        let cap = z["e_charge_wh"].as_f64().unwrap() / eta;
        let long = json(
            dynsoar()
                .args(["mission", "--hours", "120", "--start", "12:00"])
                .arg(format!("--battery-wh={}", cap * 1.02 + 0.01))
                .arg("--from-sweep")
                .arg(&save)
                .arg("--out")
                .arg(tmp("mission_min"))
                .arg("--json"),
        );
        assert!(
            long["exhausted_at_h"].is_null(),
            "{}",
            long["exhausted_at_h"]
        );
    }
    let _ = std::fs::remove_dir_all(save.parent().unwrap());
}
