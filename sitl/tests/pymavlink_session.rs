//! A real pymavlink client against a running `dynsoar-sitl` over UDP: heartbeat, GUIDED,
//! WIND and BATTERY_STATUS checked against the library's models, and the SITL's tlog read
//! back by pymavlink.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::*;
use dynsoar::physics::ephemeris::sun_position;
use dynsoar::physics::frames::true_heading_to_paper_rad;
use dynsoar::physics::solar::solar_power_w;
use dynsoar::physics::sun::Sun;

#[test]
fn pymavlink_session_heartbeat_guided_wind_battery_and_tlog() {
    let dir = scratch("pymavlink");
    // The dusk case with the wind from 240 deg (FROM -120 in WIND's -180..180 convention).
    let scen = derived_scenario(
        &dir,
        "paper_dusk",
        &[("from_deg = 0.0", "from_deg = -120.0")],
    );
    let gcs = free_udp_port();
    let comp = free_udp_port();
    let tlog = dir.join("run.tlog");
    // Make the venv before the SITL starts (the first run installs pymavlink from PyPI).
    let _ = python_with_pymavlink();
    let mut sitl = Sitl::spawn(
        &dir,
        &[
            "--scenario".into(),
            scen.display().to_string(),
            "--speedup".into(),
            "8".into(),
            "--endpoint".into(),
            format!("udpout:127.0.0.1:{gcs}"),
            "--endpoint".into(),
            format!("udpin:127.0.0.1:{comp}"),
            "--tlog".into(),
            tlog.display().to_string(),
            "--duration".into(),
            "3000".into(),
        ],
    );
    let out = run_python("session.py", &[gcs.to_string()]);
    let summary = sitl.stop();
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();

    // A fixed-wing ArduPilot vehicle, sysid 1 compid 1, MAVLink 2.
    let hb = &v["heartbeat"];
    assert_eq!(hb["type"], 1, "MAV_TYPE_FIXED_WING");
    assert_eq!(hb["autopilot"], 3, "MAV_AUTOPILOT_ARDUPILOTMEGA");
    assert_eq!(hb["srcSystem"], 1);
    assert_eq!(hb["srcComponent"], 1);
    assert_eq!(hb["mavlink20"], true);
    assert_eq!(hb["custom_mode"], 12, "starts in LOITER");
    assert_ne!(hb["base_mode"].as_u64().unwrap() & 128, 0, "armed flag");
    // set_mode_apm('GUIDED') acknowledged and reflected in the next heartbeat.
    assert_eq!(v["ack"]["command"], 176);
    assert_eq!(v["ack"]["result"], 0, "MAV_RESULT_ACCEPTED");
    assert_eq!(v["heartbeat_after"]["custom_mode"], 15);
    assert_eq!(v["heartbeat_after"]["flightmode"], "GUIDED");

    // WIND: FROM direction and the eq. 1 speed at the aircraft's height.
    let path = repo_dir().join("params/sitl/paper_dusk.toml");
    let sc = dynsoar::config::scenario::load(&path).unwrap();
    let mut field = sc.wind_field();
    field.from_rad = (-120f64).to_radians();
    let winds = v["winds"].as_array().unwrap();
    assert!(winds.len() >= 5, "{} WIND messages", winds.len());
    for w in winds {
        let dir_deg = w["wind"]["direction"].as_f64().unwrap();
        assert_close(-120.0, dir_deg, 0.0, 1e-3, "WIND.direction (FROM)");
        let h = w["gpi"]["relative_alt"].as_f64().unwrap() / 1000.0;
        let expected = field.speed_mps(h);
        let got = w["wind"]["speed"].as_f64().unwrap();
        assert_close(
            expected,
            got,
            1e-4,
            1e-3,
            &format!("WIND.speed at h = {h} m"),
        );
        assert!(h > 5.0, "flying at {h} m");
    }

    // BATTERY_STATUS: id 1 is the MPPT input, V x I = I0 S_w eta_sc eta_asc max(0, cos).
    let af = sc.load_aircraft(&path).unwrap();
    let ac = af.aircraft();
    let bats = v["batteries"].as_array().unwrap();
    let (mut n0, mut n1) = (0, 0);
    for b in bats {
        let bat = &b["battery"];
        let id = bat["id"].as_u64().unwrap();
        let volts = bat["voltages"][0].as_f64().unwrap() / 1000.0;
        let amps = bat["current_battery"].as_f64().unwrap() / 100.0;
        let gpi = &b["global_position_int"];
        let att = &b["attitude"];
        let hud = &b["vfr_hud"];
        let t = b["system_time"]["time_unix_usec"].as_f64().unwrap() * 1e-6;
        let lat = gpi["lat"].as_f64().unwrap() * 1e-7;
        let lon = gpi["lon"].as_f64().unwrap() * 1e-7;
        let sun = Sun::from_ephemeris(&sun_position(lat, lon, t).unwrap());
        let airspeed = hud["airspeed"].as_f64().unwrap();
        let gamma = (-gpi["vz"].as_f64().unwrap() / 100.0 / airspeed).asin();
        let psi = true_heading_to_paper_rad(att["yaw"].as_f64().unwrap(), field.from_rad);
        let mu = att["roll"].as_f64().unwrap();
        let i_panel = sun.irradiance_w_m2 * ac.solar.panel_area_eff_m2(ac.wing_area_m2);
        let panel_w = solar_power_w(i_panel, sun.dir_wind_frame(field.from_rad), psi, gamma, mu);
        if id == 1 {
            n1 += 1;
            assert_close(
                panel_w,
                volts * amps,
                0.02,
                0.3,
                "MPPT input V x I vs the sun model",
            );
            assert!(
                sun.elevation_rad() > 0.0 && panel_w > 10.0,
                "dusk sun is up"
            );
        } else {
            n0 += 1;
            // Battery current: negative when charging; eq. 8 with the throttle of VFR_HUD.
            let thrust_w = hud["throttle"].as_f64().unwrap() / 100.0 * ac.thrust_max_n * airspeed;
            let net_w = panel_w - thrust_w / (ac.solar.eta_m * ac.solar.eta_t);
            assert_close(-net_w / volts, amps, 0.0, 0.6, "battery current (signed)");
            assert_eq!(bat["battery_remaining"], 80);
            assert!(bat["energy_consumed"].as_i64().unwrap().abs() < 1000);
            let cs = bat["charge_state"].as_u64().unwrap();
            assert_eq!(
                cs == 7,
                amps < 0.0,
                "charge_state CHARGING iff current < 0 ({amps} A)"
            );
        }
    }
    assert!(n0 >= 3 && n1 >= 3, "battery samples {n0} {n1}");

    // The SITL's tlog reads back in pymavlink with monotonic timestamps.
    let t = run_python("tlog_read.py", &[tlog.display().to_string()]);
    let r: serde_json::Value = serde_json::from_str(t.trim()).unwrap();
    assert_eq!(r["monotonic"], true);
    assert!(r["counts"].get("BAD_DATA").is_none(), "{r}");
    let n = r["n"].as_u64().unwrap();
    let sent = summary["frames_sent"].as_u64().unwrap();
    let received = summary["input"]["frames_ok"].as_u64().unwrap();
    assert_eq!(n, sent + received, "every frame in and out is in the tlog");
    for ty in [
        "HEARTBEAT",
        "ATTITUDE",
        "GLOBAL_POSITION_INT",
        "WIND",
        "BATTERY_STATUS",
        "COMMAND_LONG",
        "COMMAND_ACK",
        "SYSTEM_TIME",
    ] {
        assert!(
            r["counts"].get(ty).is_some(),
            "{ty} missing from the tlog: {r}"
        );
    }
    // Timestamps are the simulated UTC: they start at the scenario's start time.
    let first = r["first"].as_f64().unwrap();
    assert_close(sc.start_unix_s(), first, 0.0, 1.0, "first tlog timestamp");
}
