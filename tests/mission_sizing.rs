//! Mass sizing (eqs. 16-19) and the battery integration, on inputs that need no optimiser:
//! eq. 19's arithmetic on the paper's own inputs (Table 3), `E_charge` as the deepest
//! steady-state discharge of a synthetic power-vs-time table, and the exhaustion time.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::assert_close;
use dynsoar::mission::budget::{integrate_mission, size_from_table, MissionSettings, PowerTable};
use dynsoar::physics::battery::PowerSystem;

const ETA_M: f64 = 0.72;
const ETA_T: f64 = 0.95;

#[test]
fn eq19_arithmetic_on_the_papers_inputs_via_the_binary() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dynsoar"))
        .args([
            "size",
            "--e-charge-wh",
            "48.6",
            "--p-thrust-max-w",
            "15.8",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Table 3, DS row: 0.355 kg + 0.104 kg + m_sp0 0.2 kg = 0.659 kg.
    assert_close(0.355, v["m_bat_kg"].as_f64().unwrap(), 0.0, 0.0005, "m_bat");
    assert_close(0.104, v["m_t_kg"].as_f64().unwrap(), 0.0, 0.0005, "m_T");
    assert_close(0.659, v["m_sp_kg"].as_f64().unwrap(), 0.0, 0.0005, "m_sp");
    for k in [
        "closed_loop",
        "daily_net_wh",
        "e_charge_wh",
        "m_bat_kg",
        "m_t_kg",
        "m_sp_kg",
        "p_thrust_max_w",
    ] {
        assert!(v.get(k).is_some(), "key {k} missing");
    }
    // The no-DS row of Table 3 (1066.36 Wh, 72.7 W) -> 7.789 + 0.478 + 0.2 = 8.467 kg. Eq. 19
    // gives 1066.36 / 136.8 = 7.795 kg: the paper's own m_bat is 0.08 % lower, hence 0.01 kg.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dynsoar"))
        .args([
            "size",
            "--e-charge-wh",
            "1066.36",
            "--p-thrust-max-w",
            "72.7",
            "--json",
        ])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_close(
        7.789,
        v["m_bat_kg"].as_f64().unwrap(),
        0.0,
        0.01,
        "m_bat no DS",
    );
    assert_close(
        0.478,
        v["m_t_kg"].as_f64().unwrap(),
        0.0,
        0.0005,
        "m_T no DS",
    );
    assert_close(
        8.467,
        v["m_sp_kg"].as_f64().unwrap(),
        0.0,
        0.01,
        "m_sp no DS",
    );
    // Bad input refused.
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_dynsoar"))
        .args(["size", "--e-charge-wh", "NaN", "--p-thrust-max-w", "1"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
}

/// A synthetic day: -20 W at night, a half-sine of solar surplus from 6 to 18 h.
fn synthetic_day(peak_w: f64) -> PowerTable {
    let t: Vec<f64> = (0..48).map(|k| k as f64 * 0.5).collect();
    let p = t
        .iter()
        .map(|&h| {
            if (6.0..=18.0).contains(&h) {
                -20.0 + peak_w * (std::f64::consts::PI * (h - 6.0) / 12.0).sin()
            } else {
                -20.0
            }
        })
        .collect();
    PowerTable::new(t, p).unwrap()
}

fn settings(battery_wh: f64, start_h: f64, hours: f64) -> MissionSettings {
    MissionSettings {
        hours,
        start_h,
        battery_wh,
        soc0: 1.0,
        dt_h: 1.0 / 60.0,
        eta_m: ETA_M,
        eta_t: ETA_T,
    }
}

#[test]
fn e_charge_is_the_smallest_battery_that_closes_the_loop() {
    let day = synthetic_day(80.0);
    let z = size_from_table(&day, 15.8, ETA_M, ETA_T, &PowerSystem::PAPER);
    assert!(z.closed_loop && z.daily_net_wh > 0.0);
    // Analytic daily net of the linear interpolant is close to -480 + 80 * 24/pi.
    assert_close(
        -480.0 + 80.0 * 24.0 / std::f64::consts::PI,
        z.daily_net_wh,
        0.01,
        0.0,
        "net",
    );
    // Battery mass follows eq. 19 from E_charge.
    assert_close(
        z.e_charge_wh / (ETA_M * ETA_T * 200.0),
        z.m_bat_kg,
        1e-12,
        0.0,
        "m_bat",
    );
    // In steady state (five days, started full at noon) a battery 2 % larger never empties,
    // one 3 % smaller does.
    let big =
        integrate_mission(&day, &settings(z.battery_electrical_wh * 1.02, 12.0, 120.0)).unwrap();
    assert!(big.exhausted_at_h.is_none(), "{:?}", big.exhausted_at_h);
    assert!(big.min_energy_wh < 0.05 * z.battery_electrical_wh);
    let small =
        integrate_mission(&day, &settings(z.battery_electrical_wh * 0.97, 12.0, 120.0)).unwrap();
    assert!(small.exhausted_at_h.is_some());
    assert!(small.spilled_wh > 0.0);
}

#[test]
fn a_negative_day_cannot_close_and_the_exhaustion_time_is_exact() {
    // Constant -30 W mechanical: a 100 Wh electrical battery lasts 100 * 0.684 / 30 h.
    let flat = PowerTable::new(vec![0.0, 12.0], vec![-30.0, -30.0]).unwrap();
    let z = size_from_table(&flat, 0.0, ETA_M, ETA_T, &PowerSystem::PAPER);
    assert!(!z.closed_loop);
    assert_close(-720.0, z.daily_net_wh, 1e-9, 1e-9, "daily net");
    let run = integrate_mission(&flat, &settings(100.0, 0.0, 10.0)).unwrap();
    let t = run.exhausted_at_h.unwrap();
    assert_close(100.0 * ETA_M * ETA_T / 30.0, t, 0.0, 1e-6, "exhausted at");
    assert_eq!(run.hourly.len(), 11);
    assert!(run.hourly.last().unwrap().energy_wh.abs() < 1e-9);
    // A weak sun can still be a net loss: no battery closes the loop.
    let weak = synthetic_day(20.0);
    let z = size_from_table(&weak, 0.0, ETA_M, ETA_T, &PowerSystem::PAPER);
    assert!(!z.closed_loop && z.daily_net_wh < 0.0);
}

#[test]
fn bad_tables_and_settings_are_refused() {
    assert!(PowerTable::new(vec![], vec![]).is_err());
    assert!(PowerTable::new(vec![1.0, 1.0], vec![0.0, 0.0]).is_err());
    assert!(PowerTable::new(vec![0.0, 25.0], vec![0.0, 0.0]).is_err());
    assert!(PowerTable::new(vec![0.0], vec![f64::NAN]).is_err());
    let t = synthetic_day(80.0);
    assert!(integrate_mission(&t, &settings(f64::NAN, 0.0, 10.0)).is_err());
    assert!(integrate_mission(&t, &settings(100.0, 0.0, -1.0)).is_err());
}
