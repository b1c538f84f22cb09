//! A realistic scenario on the wire, in-process: the SITL library stepped here, a UDP client
//! as the companion. The rangefinder streams DISTANCE_SENSOR (PITCH_270) near the true slant
//! range, the baro height is noisy but close, WIND lags a height change, ArduPlane's limits
//! are answered as parameters, and the scheduled switch to GUIDED happens without a ground
//! station.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::Client;
use dynsoar::runtime::mav::{self, FrameResult, Msg};
use dynsoar_sitl::{build, vehicle::Sitl, BuildOptions};
use mavlink::dialects::ardupilotmega::{MavSensorOrientation, PARAM_REQUEST_READ_DATA};
use std::path::PathBuf;

fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../params/sitl/{name}.toml"))
}

/// Step `n` physics steps, collecting what the vehicle sent to the client.
fn step(s: &mut Sitl, c: &Client, n: usize, out: &mut Vec<(f64, Msg)>) {
    c.sock.set_nonblocking(true).unwrap();
    let mut buf = [0u8; 4096];
    for _ in 0..n {
        s.step();
        while let Ok((len, _)) = c.sock.recv_from(&mut buf) {
            for fr in mav::parse_datagram(&buf[..len]) {
                if let FrameResult::Message { msg, header, .. } = fr {
                    if header.system_id == 1 && header.component_id == 1 {
                        out.push((s.plant.t_s, *msg));
                    }
                }
            }
        }
    }
}

fn param(msgs: &[(f64, Msg)], name: &str) -> Option<f32> {
    msgs.iter().rev().find_map(|(_, m)| match m {
        Msg::PARAM_VALUE(p) if mav::param_id_to_string(&p.param_id) == name => Some(p.param_value),
        _ => None,
    })
}

#[test]
fn a_realistic_scenario_reports_through_its_sensors_and_switches_to_guided() {
    let mut setup = build(
        &scenario("south_summer_afternoon"),
        &BuildOptions {
            endpoints: vec!["udpin:127.0.0.1:0".into()],
            guided_after_s: Some(5.0),
            ..BuildOptions::default()
        },
    )
    .unwrap();
    assert_eq!(setup.sc.autopilot.mode, "LOITER");
    let s = &mut setup.sitl;
    let port = s.endpoints[0].local_addr().unwrap().port();
    let mut c = Client::new(port);
    c.heartbeat();
    // Start lower, inside the rangefinder's 40 m.
    s.plant.state.h_m = 15.0;
    let mut msgs = Vec::new();
    step(s, &c, 200, &mut msgs);
    for name in [
        "ROLL_LIMIT_DEG",
        "PTCH_LIM_MAX_DEG",
        "PTCH_LIM_MIN_DEG",
        "AIRSPEED_MIN",
    ] {
        c.send(&Msg::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: -1,
            target_system: 1,
            target_component: 1,
            param_id: mav::param_id(name),
        }));
    }
    step(s, &c, 1000, &mut msgs);

    // ArduPlane's limits, as the scenario sets them.
    assert_eq!(param(&msgs, "ROLL_LIMIT_DEG"), Some(65.0));
    assert_eq!(param(&msgs, "PTCH_LIM_MAX_DEG"), Some(25.0));
    assert_eq!(param(&msgs, "PTCH_LIM_MIN_DEG"), Some(-20.0));
    assert_eq!(param(&msgs, "AIRSPEED_MIN"), Some(8.5));

    // LOITER first, GUIDED from 5 s on, with nobody asking.
    let modes: Vec<(f64, u32)> = msgs
        .iter()
        .filter_map(|(t, m)| match m {
            Msg::HEARTBEAT(h) => Some((*t, h.custom_mode)),
            _ => None,
        })
        .collect();
    assert!(modes.iter().any(|&(t, m)| t < 4.9 && m == 12), "{modes:?}");
    assert!(
        modes
            .iter()
            .filter(|(t, _)| *t > 5.1)
            .all(|&(_, m)| m == 15),
        "{modes:?}"
    );
    assert!(s.statustexts.iter().any(|t| t.contains("GUIDED")));

    // The rangefinder: down-looking, near the true slant range, at its 10 Hz.
    let ranges: Vec<(f64, f64, MavSensorOrientation)> = msgs
        .iter()
        .filter_map(|(t, m)| match m {
            Msg::DISTANCE_SENSOR(d) => {
                Some((*t, f64::from(d.current_distance) * 0.01, d.orientation))
            }
            _ => None,
        })
        .collect();
    assert!(ranges.len() >= 100, "{} DISTANCE_SENSOR", ranges.len());
    assert!(ranges
        .iter()
        .all(|r| r.2 == MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270));
    let last = ranges.last().unwrap().1;
    let p = &s.plant;
    let slant = p.state.h_m / (p.roll_rad.cos() * p.pitch_rad.cos());
    assert!((last - slant).abs() < 0.3, "range {last} vs slant {slant}");

    // The baro height is close to the truth but not the truth.
    let errs: Vec<f64> = msgs
        .iter()
        .filter_map(|(_, m)| match m {
            Msg::GLOBAL_POSITION_INT(g) => Some(f64::from(g.relative_alt) * 1e-3),
            _ => None,
        })
        .collect();
    let h_now = s.plant.state.h_m;
    let baro_now = *errs.last().unwrap();
    assert!((baro_now - h_now).abs() < 3.0, "baro {baro_now} vs {h_now}");
    let distinct = errs.windows(2).filter(|w| w[0] != w[1]).count();
    assert!(distinct > errs.len() / 2);

    // WIND lags a height change: teleport down to 3 m, and a second later it still reports
    // nearly what it reported before.
    let last_wind = |msgs: &[(f64, Msg)]| {
        msgs.iter()
            .rev()
            .find_map(|(_, m)| match m {
                Msg::WIND(w) => Some(f64::from(w.speed)),
                _ => None,
            })
            .unwrap()
    };
    let before = last_wind(&msgs);
    let w_old = s.plant.wind_speed_mps();
    s.plant.state.h_m = 3.0;
    let w_new = s.plant.wind_speed_mps();
    assert!(w_old > w_new + 2.0, "{w_old} vs {w_new}");
    msgs.clear();
    step(s, &c, 100, &mut msgs);
    let after = last_wind(&msgs);
    assert!(
        (after - before).abs() < 0.3 * (w_old - w_new),
        "WIND {before} -> {after} one second after a descent from {w_old} to {w_new} m/s of wind"
    );
}
