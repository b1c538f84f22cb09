//! Against ArduPlane's own SITL (the real autopilot's code, `--model plane`): runs when
//! `DYNSOAR_ARDUPLANE` names the binary (`tools/build-arduplane-sitl.sh` builds one), and is
//! skipped with a message otherwise.
//!
//! The ground station harness boots it, sets parameters, takes off in TAKEOFF, and switches
//! to GUIDED, LOITER and RTL; the companion sits on SERIAL1 and must find the vehicle there,
//! and in a wind shear it flies its cycles in GUIDED and hands back on LOITER.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod arduplane_common;

use arduplane_common::*;
use mavlink::dialects::ardupilotmega::MavMessage as M;

#[test]
fn ground_station_takes_off_and_switches_modes_with_the_companion_on_serial1() {
    let Some(bin) = arduplane_binary("ground_station_takes_off_and_switches_modes") else {
        return;
    };
    let _g = serial();
    let t0 = std::time::Instant::now();
    let sitl = Sitl::start(
        &bin,
        SitlOpts {
            tag: "modes",
            speedup: 10.0,
        },
    );
    sitl.request_streams(10.0);
    sitl.gcs.param_set("SIM_WIND_SPD", 6.0);
    sitl.gcs.param_set("SIM_WIND_DIR", 270.0);
    let mut companion = start_companion(&sitl, &[], 120.0);
    sitl.take_off(80.0);
    println!(
        "airborne at {:.1} m after {:.1} s wall",
        sitl.gcs.seen().rel_alt_m,
        t0.elapsed().as_secs_f64()
    );
    for mode in [MODE_GUIDED, MODE_LOITER, MODE_RTL] {
        sitl.gcs.set_mode(mode, 10.0);
        sitl.gcs.fly_for(10.0);
        let s = sitl.gcs.seen();
        assert_eq!(s.mode, Some(mode));
        assert!(
            s.rel_alt_m > 30.0,
            "mode {mode}: down to {:.1} m",
            s.rel_alt_m
        );
    }
    let out = companion.interrupt_and_wait(20.0);
    println!("companion: {out}");
    println!("wall {:.1} s", t0.elapsed().as_secs_f64());
    let log = sitl.gcs.log();
    let companion_hb = log
        .iter()
        .any(|r| r.header.component_id == 191 && matches!(r.msg, M::HEARTBEAT(_)));
    assert!(
        companion_hb,
        "ArduPlane did not route the companion's HEARTBEAT to the ground station"
    );
}

/// An ordinary flight for the identification: loiter turns, airspeed steps (14 and 28 m/s:
/// throttle steps), a glide (THR_MAX 0) and a full-throttle climb, in still air.
fn fly_identification_flight(sitl: &Sitl) {
    use mavlink::dialects::ardupilotmega::MavCmd;
    sitl.gcs.set_mode(MODE_LOITER, 10.0);
    sitl.gcs.fly_for(40.0);
    sitl.gcs.set_mode(MODE_GUIDED, 10.0);
    for v in [14.0f32, 28.0, 18.0] {
        sitl.gcs.command_long(
            MavCmd::MAV_CMD_DO_CHANGE_SPEED,
            [0.0, v, -1.0, 0.0, 0.0, 0.0, 0.0],
        );
        sitl.gcs.fly_for(30.0);
    }
    // Manoeuvres as a flight-test card flies them: 6 s of a held roll, pitch and throttle
    // (SET_ATTITUDE_TARGET in GUIDED, every 50 ms of wall time), then 12 s of GUIDED's own
    // navigation.
    for (roll, pitch, thr) in [
        (50.0f32, 8.0f32, 1.0f32),
        (-50.0, 8.0, 0.6),
        (0.0, 15.0, 0.2),
        (0.0, -8.0, 0.0),
        (60.0, 5.0, 1.0),
        (-40.0, 12.0, 0.3),
        (0.0, 20.0, 1.0),
        (30.0, -5.0, 0.0),
    ] {
        let t_end = sitl.gcs.flight_s() + 6.0;
        while sitl.gcs.flight_s() < t_end {
            sitl.gcs
                .attitude_target(roll.to_radians(), pitch.to_radians(), thr);
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        sitl.gcs.fly_for(12.0);
    }
    sitl.gcs.param_set("THR_MAX", 0.0);
    sitl.gcs.fly_for(15.0);
    sitl.gcs.param_set("THR_MAX", 100.0);
    sitl.gcs.command_long(
        MavCmd::MAV_CMD_DO_CHANGE_SPEED,
        [0.0, 22.0, -1.0, 0.0, 0.0, 0.0, 0.0],
    );
    sitl.gcs.fly_for(40.0);
}

/// `dynsoar aircraft fit` on a ground station's tlog of ArduPlane SITL's `plane` model
/// recovers SIM_Plane's coefficients (params/aircraft/arduplane_sitl_plane.toml: C_D0 0.1,
/// K_D 0.045, lift slope 6.9 /rad, 28.0 N at full throttle) within 15 % (25 % for K_D).
///
/// What the fit has to get right against this simulator (docs/arduplane.md has the detail):
/// SIM_Plane's angle of attack is the body-frame angle of the air velocity, and ArduPlane
/// flies its turns with sideslip, so the fit takes alpha from the ground velocity and the
/// attitude rather than from pitch minus flight path; VFR_HUD's airspeed lags the flight by
/// about 0.2 s and reads sqrt(rho(h) / rho_0) of SIM_Plane's equivalent airspeed (its
/// dynamic pressure is `rho(h) EAS^2 / 2`), so the kinematics come from the navigation
/// velocity and the airspeed only scales the dynamic pressure; the thrust follows the
/// reported throttle through SIM's servo filter (fitted lag); VFR_HUD belongs to the
/// GLOBAL_POSITION_INT before it; the ground roll is left out. The lift slope comes out a
/// few per cent low (errors in the logged attitude and velocity against a small spread of
/// alpha in the flight). Three flights gave C_D0 0.1012-0.1014 (+- 0.0006), K_D
/// 0.0510-0.0528 (+- 0.0033), lift slope 6.42-6.43 (+- 0.12) /rad, 28.40-28.45 (+- 0.13) N,
/// thrust lag 0.23 s; the standard errors are statistical only, and K_D (+13 to +17 %) and
/// the lift slope (-7 %) are off by more than them.
#[test]
fn aircraft_fit_recovers_sim_plane_coefficients_from_an_arduplane_flight() {
    let Some(bin) = arduplane_binary("aircraft_fit_recovers_sim_plane_coefficients") else {
        return;
    };
    let _g = serial();
    let t0 = std::time::Instant::now();
    let mut sitl = Sitl::start(
        &bin,
        SitlOpts {
            tag: "fit",
            speedup: 10.0,
        },
    );
    sitl.request_streams(10.0);
    sitl.take_off(120.0);
    fly_identification_flight(&sitl);
    sitl.stop();
    println!("flight done in {:.1} s wall", t0.elapsed().as_secs_f64());
    let out = std::process::Command::new(dynsoar_exe())
        .args(["aircraft", "fit"])
        .arg(sitl.gcs_tlog())
        .arg("--base")
        .arg(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("params/aircraft/arduplane_sitl_plane.toml"),
        )
        .arg("--json")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    println!("{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "the fit refused the flight");
    let j: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    for (key, truth, tol) in [
        ("cd0", 0.1, 0.15),
        ("k_d", 0.045, 0.25),
        ("thrust_per_throttle_n", 28.0, 0.15),
        ("lift_slope_per_rad", 6.9, 0.15),
    ] {
        let v = j[key]["value"].as_f64().unwrap();
        assert!(
            (v - truth).abs() <= tol * truth,
            "{key}: {v}, SIM_Plane has {truth} (tolerance {:.0} %)",
            100.0 * tol
        );
    }
}

/// Flight time (the autopilot's `time_boot_ms`, s) of every record of a tlog, from the last
/// ATTITUDE of component 1 at or before it.
fn flight_clock(msgs: &[(u64, u8, u8, M)]) -> Vec<f64> {
    let mut t = f64::NAN;
    msgs.iter()
        .map(|(_, _, c, m)| {
            if let (1, M::ATTITUDE(a)) = (*c, m) {
                t = a.time_boot_ms as f64 * 1e-3;
            }
            t
        })
        .collect()
}

/// Every decodable message of a tlog: (record time, sysid, compid, message).
fn tlog_messages(path: &std::path::Path) -> Vec<(u64, u8, u8, M)> {
    use dynsoar::runtime::companion::tap::decode_frames;
    let bytes = std::fs::read(path).unwrap();
    let mut out = Vec::new();
    for (t, f) in dynsoar::runtime::tlog::read_records(&bytes) {
        for (s, c, m) in decode_frames(&f) {
            if let Some(m) = m {
                out.push((t, s, c, m));
            }
        }
    }
    out
}

/// Mean thrust power `T V` (T = VFR_HUD throttle x `thrust_max_n` of the airframe file, V its
/// airspeed), W, over the ground station's records between two flight times.
fn thrust_power_w(log: &[Rx], t0_s: f64, t1_s: f64, thrust_max_n: f64) -> f64 {
    let (mut t, mut p, mut n) = (f64::NAN, 0.0, 0usize);
    for r in log {
        match &r.msg {
            M::ATTITUDE(a) if r.header.component_id == 1 => t = a.time_boot_ms as f64 * 1e-3,
            M::VFR_HUD(v) if r.header.component_id == 1 && t >= t0_s && t < t1_s => {
                p += v.throttle as f64 / 100.0 * thrust_max_n * v.airspeed as f64;
                n += 1;
            }
            _ => {}
        }
    }
    p / n.max(1) as f64
}

/// The companion's STATUSTEXTs the ground station received, with their flight time.
fn companion_texts(log: &[Rx]) -> Vec<(f64, String)> {
    let mut t = f64::NAN;
    let mut out = Vec::new();
    for r in log {
        match &r.msg {
            M::ATTITUDE(a) if r.header.component_id == 1 => t = a.time_boot_ms as f64 * 1e-3,
            M::STATUSTEXT(s) if r.header.component_id == 191 => {
                out.push((t, dynsoar::runtime::mav::chars_to_string(&s.text)))
            }
            _ => {}
        }
    }
    out
}

/// The highest DS_CYCLE the companion reported.
fn cycles(log: &[Rx]) -> f64 {
    log.iter()
        .filter_map(|r| match &r.msg {
            M::NAMED_VALUE_FLOAT(n)
                if r.header.component_id == 191
                    && dynsoar::runtime::mav::chars_to_string(&n.name) == "DS_CYCLE" =>
            {
                Some(n.value as f64)
            }
            _ => None,
        })
        .fold(0.0, f64::max)
}

/// The companion against ArduPlane SITL in a shear (SIM_WIND_T 0: square-root profile below
/// SIM_WIND_T_ALT), with the airframe file of the `plane` model and a floor of 25 m plus 5 m
/// margin: ArduPlane's own loiter flies first (the reference); in GUIDED the companion
/// engages and flies at least 10 cycles, the plane never goes below the floor plus margin and
/// ArduPlane stays in GUIDED; after the switch to LOITER the companion stops steering within
/// 0.2 s of flight time. It prints measured against planned energy per cycle and the thrust
/// power of the companion's cycles against ArduPlane's loiter in the same wind.
///
/// What it shows for this airframe (max L/D 7.5): the plan beats the no-wind cycle by only
/// 0.0-0.3 W, so the companion engages because its slow cycle near AIRSPEED_MIN costs about a
/// ninth of the thrust power of ArduPlane's loiter at AIRSPEED_CRUISE, not because the shear
/// pays (README, Figures). The measured energy per cycle comes from the SITL battery, whose
/// 50 A x throttle^2 is a stand-in rather than a motor model.
#[test]
fn companion_soars_arduplane_in_a_shear_above_the_floor_and_hands_back_on_loiter() {
    let Some(bin) = arduplane_binary("companion_soars_arduplane_in_a_shear") else {
        return;
    };
    let _g = serial();
    let wall = std::time::Instant::now();
    let speedup = 10.0;
    let sitl = Sitl::start(
        &bin,
        SitlOpts {
            tag: "soar",
            speedup,
        },
    );
    sitl.request_streams(10.0);
    for (k, v) in [
        ("SIM_WIND_SPD", 12.0f32),
        ("SIM_WIND_DIR", 270.0),
        ("SIM_WIND_T", 0.0),
        ("SIM_WIND_T_ALT", 150.0),
    ] {
        sitl.gcs.param_set(k, v);
    }
    // The companion's floor for this airframe: 25 m plus 5 m margin.
    let (h_min, h_margin) = (25.0, 5.0);
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut cfg: toml::Value = toml::from_str(
        &std::fs::read_to_string(root.join("params/companion/default.toml")).unwrap(),
    )
    .unwrap();
    cfg["envelope"]["h_min_m"] = toml::Value::Float(h_min);
    cfg["envelope"]["h_margin_m"] = toml::Value::Float(h_margin);
    // GUIDED's own loiter flies at AIRSPEED_CRUISE (22 m/s), the plan near AIRSPEED_MIN: the
    // join takes the difference.
    cfg["envelope"]["join_speed_mps"] = toml::Value::Float(14.0);
    // The plan's lowest point 10 m above the floor plus margin: room for the tracking error
    // of this airframe behind ArduPlane's attitude loops.
    cfg["envelope"]["plan_clearance_m"] = toml::Value::Float(10.0);
    // Flight time runs up to 10 times the wall clock here: a scheduling hiccup of 0.3 s on a
    // loaded machine is 3 s of flight without a heartbeat.
    cfg["link"]["heartbeat_timeout_s"] = toml::Value::Float(8.0);
    let cfg_path = sitl.dir.join("companion.toml");
    std::fs::write(&cfg_path, toml::to_string(&cfg).unwrap()).unwrap();
    let aircraft = root.join("params/aircraft/arduplane_sitl_plane.toml");
    let ac = dynsoar::config::aircraft::load(&aircraft).unwrap();
    let thrust_max_n = ac.thrust_max_n;
    let mut companion = start_companion(
        &sitl,
        &[
            "--engage",
            "--aircraft",
            aircraft.to_str().unwrap(),
            "--config",
            cfg_path.to_str().unwrap(),
        ],
        240.0,
    );
    sitl.take_off(80.0);
    println!(
        "airborne at {:.1} m after {:.1} s wall",
        sitl.gcs.seen().rel_alt_m,
        wall.elapsed().as_secs_f64()
    );
    // ArduPlane's own loiter in the same wind: the reference.
    sitl.gcs.set_mode(MODE_LOITER, 10.0);
    sitl.gcs.fly_for(10.0);
    let l0 = sitl.gcs.flight_s();
    sitl.gcs.fly_for(40.0);
    let l1 = sitl.gcs.flight_s();
    // GUIDED: the companion's turn.
    sitl.gcs.set_mode(MODE_GUIDED, 10.0);
    let g0 = sitl.gcs.flight_s();
    let t_wait = std::time::Instant::now();
    let mut engaged_at = None;
    while cycles(&sitl.gcs.log()) < 11.0 && t_wait.elapsed().as_secs_f64() < 150.0 {
        std::thread::sleep(std::time::Duration::from_millis(200));
        let texts = companion_texts(&sitl.gcs.log());
        if engaged_at.is_none() {
            engaged_at = texts
                .iter()
                .find(|(_, s)| s.starts_with("DS engaged"))
                .map(|(t, _)| *t);
        }
        if texts
            .iter()
            .any(|(t, s)| *t > g0 && (s.starts_with("DS off") || s.starts_with("DS gains nothing")))
        {
            break;
        }
    }
    let g1 = sitl.gcs.flight_s();
    sitl.gcs.set_mode(MODE_LOITER, 10.0);
    sitl.gcs.fly_for(3.0);
    let out = companion.interrupt_and_wait(20.0);
    let log = sitl.gcs.log();
    let texts = companion_texts(&log);
    println!("companion: {out}");
    for (t, s) in &texts {
        println!("  {t:8.2} s  {s}");
    }
    // Heights and modes while the ground station left the plane to the companion.
    let (mut t, mut mode, mut min_h, mut modes) = (f64::NAN, 0u32, f64::INFINITY, Vec::new());
    for r in &log {
        if r.header.component_id != 1 {
            continue;
        }
        match &r.msg {
            M::ATTITUDE(a) => t = a.time_boot_ms as f64 * 1e-3,
            M::HEARTBEAT(h) => {
                mode = h.custom_mode;
                if t > g0 + 1.0 && t < g1 && !modes.contains(&mode) {
                    modes.push(mode);
                }
            }
            M::GLOBAL_POSITION_INT(g) if mode == MODE_GUIDED && t > g0 && t < g1 => {
                min_h = min_h.min(g.relative_alt as f64 * 1e-3)
            }
            _ => {}
        }
    }
    let n_cycles = cycles(&log);
    let loiter_w = thrust_power_w(&log, l0, l1, thrust_max_n);
    let ds_from = engaged_at.unwrap_or(g0);
    let ds_w = thrust_power_w(&log, ds_from, g1, thrust_max_n);
    println!(
        "ArduPlane LOITER {:.0} s: thrust power {loiter_w:.1} W ({:.0} J/min)",
        l1 - l0,
        60.0 * loiter_w
    );
    println!(
        "companion engaged {:.0} s: thrust power {ds_w:.1} W ({:.0} J/min); min height in GUIDED {min_h:.1} m; modes {modes:?}; {n_cycles} cycles; wall {:.0} s",
        g1 - ds_from,
        60.0 * ds_w,
        wall.elapsed().as_secs_f64()
    );
    // Disengagement: the last SET_ATTITUDE_TARGET after the first HEARTBEAT showing LOITER,
    // in the companion's own tlog, in flight time.
    let ctlog = companion_tlog(&sitl.dir).expect("companion tlog");
    let summary = std::process::Command::new(dynsoar_exe())
        .args(["log", "summary"])
        .arg(&ctlog)
        .output()
        .unwrap();
    println!(
        "dynsoar log summary:\n{}",
        String::from_utf8_lossy(&summary.stdout)
    );
    let cm = tlog_messages(&ctlog);
    let clock = flight_clock(&cm);
    let i_hb = cm
        .iter()
        .enumerate()
        .position(|(i, (_, _, c, m))| {
            *c == 1
                && clock[i] > g1 - 1.0
                && matches!(m, M::HEARTBEAT(h) if h.custom_mode == MODE_LOITER)
        })
        .expect("the companion saw LOITER");
    let last_sp = cm
        .iter()
        .rposition(|(_, _, c, m)| *c == 191 && matches!(m, M::SET_ATTITUDE_TARGET(_)));
    let stop_delay_s = last_sp.map(|i| clock[i] - clock[i_hb]).unwrap_or(f64::NAN);
    println!("last setpoint {stop_delay_s:.3} s of flight after the HEARTBEAT showing LOITER");

    assert!(
        engaged_at.is_some(),
        "the companion did not engage: {texts:?}"
    );
    assert!(
        min_h >= h_min + h_margin,
        "in GUIDED the plane went down to {min_h:.1} m, below the floor {h_min} + {h_margin} m"
    );
    assert_eq!(
        modes,
        vec![MODE_GUIDED],
        "ArduPlane left GUIDED by itself: {modes:?}"
    );
    assert!(n_cycles >= 10.0, "only {n_cycles} cycles");
    assert!(
        stop_delay_s <= 0.2,
        "setpoints {stop_delay_s:.3} s after LOITER"
    );
}
