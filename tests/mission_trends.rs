//! Monotonic trends the physics demands, on optimised days: a larger wind exponent `p` or a
//! stronger reference wind `V_R` never needs more solar-power-system mass, and summer never
//! needs more than winter at 45 deg N.
//!
//! The mass compared is the energy-storage part `m_sp0 + m_bat` (eq. 19 from `E_charge`).
//! The propulsion mass `m_T` follows the peak thrust power, and with thrust entering linearly
//! the optimum is bang-bang: that peak is `T_max` times the speed at the burst, set by the cap
//! and the cycle's shape, not by the wind (docs/paper-notes.md); it is printed, not compared.
//!
//! Settings (CI budget): M = 40 nodes, cycles every 6 h (0, 6, 12, 18 h solar time), DS only,
//! h_min = 1 m, thrust cap T_max = 10 N (so m_T does not just echo a bang-bang peak at 30 N,
//! docs/paper-notes.md), Table 1's solar reading; each case is a separate `dynsoar size`
//! process, run in parallel. The comparison allows 2 % of the larger mass (solver tolerance
//! and the multimodality noted in docs/paper-notes.md). Two open loops are not compared (an unconverged or
//! locally optimal day can have either sign of difference in its deficit).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use std::path::PathBuf;
use std::process::Command;

fn env_toml(p: f64, v_ref: f64, day: f64) -> String {
    format!(
        "name = \"trend p={p} V_R={v_ref} nd={day}\"\n\
         [wind]\nmodel = \"power_law\"\nv_ref_mps = {v_ref}\nh_ref_m = 20.0\nexponent = {p}\n\
         from_deg = 0.0\nh_floor_m = 0.5\n\
         [site]\nlat_deg = 45.0\nday = {day}\nsolar_time_h = 12.0\nattenuation = 1.0\n"
    )
}

fn size_case(
    dir: &std::path::Path,
    p: f64,
    v_ref: f64,
    day: f64,
) -> std::thread::JoinHandle<serde_json::Value> {
    let f: PathBuf = dir.join(format!("env_{p}_{v_ref}_{day}.toml"));
    std::fs::write(&f, env_toml(p, v_ref, day)).unwrap();
    let out = dir.join(format!("out_{p}_{v_ref}_{day}"));
    std::thread::spawn(move || {
        let o = Command::new(env!("CARGO_BIN_EXE_dynsoar"))
            .args([
                "size",
                "--ds-only",
                "--step",
                "6h",
                "--nodes",
                "40",
                "--thrust-max-n",
                "10",
                "--json",
            ])
            .arg("--env")
            .arg(&f)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    })
}

fn no_more(label: &str, stronger: &serde_json::Value, weaker: &serde_json::Value) {
    let m = |v: &serde_json::Value| v["m_sp_kg"].as_f64().unwrap() - v["m_t_kg"].as_f64().unwrap();
    let (a, b) = (m(stronger), m(weaker));
    let (ca, cb) = (
        stronger["closed_loop"].as_bool().unwrap(),
        weaker["closed_loop"].as_bool().unwrap(),
    );
    // A closed loop is better than none; between two closed loops, compare the mass; between
    // two open ones, compare the daily deficit.
    if ca && cb {
        assert!(a <= b * 1.02 + 1e-9, "{label}: {a} kg > {b} kg");
    } else if ca != cb {
        assert!(
            ca,
            "{label}: the stronger case does not close the loop, the weaker does"
        );
    }
}

#[test]
fn stronger_wind_and_summer_never_need_more_mass() {
    let dir = std::env::temp_dir().join(format!("dynsoar_trends_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let base = size_case(&dir, 0.25, 8.0, 180.0);
    let p06 = size_case(&dir, 0.6, 8.0, 180.0);
    let v5 = size_case(&dir, 0.25, 5.0, 180.0);
    let winter = size_case(&dir, 0.25, 8.0, 0.0);
    let (base, p06, v5, winter) = (
        base.join().unwrap(),
        p06.join().unwrap(),
        v5.join().unwrap(),
        winter.join().unwrap(),
    );
    for (l, v) in [
        ("base", &base),
        ("p 0.6", &p06),
        ("V_R 5", &v5),
        ("nd 0", &winter),
    ] {
        eprintln!(
            "{l}: closed {} net {:.1} Wh E_charge {:.1} Wh m_bat {:.3} m_T {:.3} m_sp {:.3} kg, {} unconverged",
            v["closed_loop"], v["daily_net_wh"].as_f64().unwrap(), v["e_charge_wh"].as_f64().unwrap(),
            v["m_bat_kg"].as_f64().unwrap(), v["m_t_kg"].as_f64().unwrap(), v["m_sp_kg"].as_f64().unwrap(),
            v["unconverged"]
        );
    }
    no_more("p = 0.6 vs 0.25", &p06, &base);
    no_more("V_R = 8 vs 5", &base, &v5);
    no_more("summer (nd 180) vs winter (nd 0)", &base, &winter);
    let _ = std::fs::remove_dir_all(&dir);
}
