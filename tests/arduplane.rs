//! Against ArduPlane's own SITL (the real autopilot's code, `--model plane`): runs when
//! `DYNSOAR_ARDUPLANE` names the binary (`tools/build-arduplane-sitl.sh` builds one), and is
//! skipped with a message otherwise.
//!
//! The ground station harness boots it, sets parameters, takes off in TAKEOFF, and switches
//! to GUIDED, LOITER and RTL; the companion sits on SERIAL1 and must find the vehicle there.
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
/// recovers SIM_Plane's coefficients (params/aircraft/arduplane_sitl_plane.toml).
///
/// Ignored: it does not hold. On this flight the fit gives C_D0 0.080 +- 0.003 (SIM_Plane:
/// 0.1), K_D 0.16 +- 0.02 (0.045), lift slope 2.9 +- 0.3 /rad (6.9) and 23.8 +- 0.6 N at full
/// throttle (28.0), while the same fit recovers the paper glider from a dynsoar-sitl flight
/// within 8 % (tests/aircraft_fit.rs); docs/arduplane.md says what differs.
/// `DYNSOAR_ARDUPLANE=... cargo test --release --test arduplane -- --ignored` runs it.
#[test]
#[ignore]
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
