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
