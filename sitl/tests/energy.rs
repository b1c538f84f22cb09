//! Energy bookkeeping checked from the telemetry, with the library's models:
//! motor off in still air, the mechanical energy lost equals `int D V dt`;
//! sun up and no thrust, the battery charges at the model's solar power.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::*;
use dynsoar::physics::aero::lift_drag_n;
use dynsoar::physics::attitude::cl_from_attitude;
use dynsoar::physics::constants::{G_MPS2, RHO_SEA_LEVEL_KG_M3};
use dynsoar::physics::ephemeris::sun_position;
use dynsoar::physics::frames::true_heading_to_paper_rad;
use dynsoar::physics::solar::solar_power_w;
use dynsoar::physics::sun::Sun;
use dynsoar::runtime::mav::Msg;
use std::time::Duration;

/// Telemetry samples at each ATTITUDE: (t s, roll, pitch, yaw, airspeed, vz down, h, lat, lon).
#[derive(Debug, Clone, Copy)]
struct Sample {
    t: f64,
    roll: f64,
    pitch: f64,
    yaw: f64,
    v: f64,
    vz: f64,
    h: f64,
    lat: f64,
    lon: f64,
}

fn samples(
    tlog: &std::path::Path,
) -> (
    Vec<Sample>,
    Vec<(f64, mavlink::dialects::ardupilotmega::BATTERY_STATUS_DATA)>,
) {
    let mut out = Vec::new();
    let mut bats = Vec::new();
    let (mut v, mut vz, mut h, mut lat, mut lon) = (None, 0.0, 0.0, 0.0, 0.0);
    for (ts, m) in read_tlog(tlog) {
        let t = ts as f64 * 1e-6;
        match m {
            Msg::VFR_HUD(d) => v = Some(f64::from(d.airspeed)),
            Msg::GLOBAL_POSITION_INT(d) => {
                vz = f64::from(d.vz) / 100.0;
                h = f64::from(d.relative_alt) / 1000.0;
                lat = f64::from(d.lat) * 1e-7;
                lon = f64::from(d.lon) * 1e-7;
            }
            Msg::ATTITUDE(d) => {
                if let Some(v) = v {
                    out.push(Sample {
                        t,
                        roll: f64::from(d.roll),
                        pitch: f64::from(d.pitch),
                        yaw: f64::from(d.yaw),
                        v,
                        vz,
                        h,
                        lat,
                        lon,
                    });
                }
            }
            Msg::BATTERY_STATUS(d) => bats.push((t, d)),
            _ => {}
        }
    }
    (out, bats)
}

fn run(dir: &std::path::Path, scen: &std::path::Path, seconds: f64) -> serde_json::Value {
    let tlog = dir.join("run.tlog");
    let port = free_udp_port();
    let mut s = Sitl::spawn(
        dir,
        &[
            "--plot".into(),
            dir.join("plots/run").display().to_string(),
            "--scenario".into(),
            scen.display().to_string(),
            "--speedup".into(),
            "0".into(),
            "--endpoint".into(),
            format!("udpout:127.0.0.1:{port}"),
            "--tlog".into(),
            tlog.display().to_string(),
            "--duration".into(),
            seconds.to_string(),
        ],
    );
    s.wait_summary(Duration::from_secs(60))
}

/// Trapezoid rule over consecutive samples.
fn integrate(s: &[Sample], f: impl Fn(&Sample) -> f64) -> f64 {
    s.windows(2)
        .map(|w| 0.5 * (f(&w[0]) + f(&w[1])) * (w[1].t - w[0].t))
        .sum()
}

#[test]
fn motor_off_in_still_air_energy_loss_is_drag_power_integrated() {
    let dir = scratch("energy-glide");
    let scen = derived_scenario(
        &dir,
        "no_wind",
        &[("[autopilot]\n", "[autopilot]\nthrottle_max = 0.0\n")],
    );
    let sum = run(&dir, &scen, 40.0);
    let e = &sum["energy"];
    let i = &e["integrals"];
    assert_eq!(i["thrust_j"].as_f64().unwrap(), 0.0, "motor off");
    assert!(sum["ground_contact"].is_null(), "{sum}");
    // The plant's own bookkeeping (eq. 15 with E_wind = E_T = 0): RK4-exact.
    let de = e["mechanical_end_j"].as_f64().unwrap() - e["mechanical_start_j"].as_f64().unwrap();
    let drag_j = i["drag_j"].as_f64().unwrap();
    assert_close(-drag_j, de, 1e-6, 1e-6, "plant: dE_mech = -int D V");
    assert!(drag_j > 1000.0, "a real glide: {drag_j} J");

    // Independent check from the telemetry: E = m g h + m V^2 / 2 from GLOBAL_POSITION_INT and
    // VFR_HUD, and D V from the attitude with the documented attitude -> C_L relation.
    let af = dynsoar::config::aircraft::load(&repo_dir().join("params/aircraft/paper_glider.toml"))
        .unwrap();
    let ac = af.aircraft();
    let (s, _) = samples(&dir.join("run.tlog"));
    assert!(s.len() > 300, "{} samples", s.len());
    let m = ac.mass_kg;
    let energy = |x: &Sample| m * G_MPS2 * x.h + 0.5 * m * x.v * x.v;
    let s = &s[5..];
    let de_tel = energy(&s[s.len() - 1]) - energy(&s[0]);
    let dv = |x: &Sample| {
        let gamma = (-x.vz / x.v).clamp(-1.0, 1.0).asin();
        let cl = cl_from_attitude(&ac, x.pitch, gamma, x.roll).clamp(-0.5, ac.cl_max);
        let (_, d) = lift_drag_n(
            RHO_SEA_LEVEL_KG_M3,
            ac.wing_area_m2,
            ac.cd0,
            ac.k_d,
            x.v,
            cl,
        );
        d * x.v
    };
    let drag_tel = integrate(s, dv);
    assert_close(
        -drag_tel,
        de_tel,
        0.03,
        20.0,
        "telemetry: dE_mech = -int D V",
    );
    let lost = -de_tel;
    assert!(lost > 800.0, "it glided down: {lost} J");
    // The plots were written (PNG signature).
    for name in ["track", "height", "power"] {
        let b = std::fs::read(dir.join(format!("plots/run-{name}.png"))).unwrap();
        assert_eq!(&b[..4], b"\x89PNG", "{name}");
    }
}

#[test]
fn sun_up_no_thrust_battery_charges_at_the_model_solar_power() {
    let dir = scratch("energy-sun");
    let scen = derived_scenario(
        &dir,
        "noon",
        &[
            ("[autopilot]\n", "[autopilot]\nthrottle_max = 0.0\n"),
            ("v_ref_mps = 8.0", "v_ref_mps = 0.0"),
        ],
    );
    let sum = run(&dir, &scen, 30.0);
    let e = &sum["energy"];
    let gain = e["battery_end_j"].as_f64().unwrap() - e["battery_start_j"].as_f64().unwrap();
    let i = &e["integrals"];
    assert_eq!(i["thrust_j"].as_f64().unwrap(), 0.0);
    let panel_j = i["panel_j"].as_f64().unwrap();
    let sun_j = i["sun_j"].as_f64().unwrap();
    assert_close(
        panel_j,
        gain,
        1e-9,
        1e-6,
        "plant: battery gain = int P_panel",
    );
    let ac0 =
        dynsoar::config::aircraft::load(&repo_dir().join("params/aircraft/paper_glider.toml"))
            .unwrap()
            .aircraft();
    let eta = ac0.solar.eta_m * ac0.solar.eta_t;
    assert_close(
        sun_j / eta,
        panel_j,
        1e-9,
        1e-6,
        "P_panel = P_sun / (eta_m eta_T)",
    );

    // Independent: the sun model (SPA at the telemetry's time and place) on the wing of the
    // telemetry's attitude, integrated over the flight.
    let (s, bats) = samples(&dir.join("run.tlog"));
    let from = 0.0;
    let p = |x: &Sample| {
        let sun = Sun::from_ephemeris(&sun_position(x.lat, x.lon, x.t).unwrap());
        let gamma = (-x.vz / x.v).clamp(-1.0, 1.0).asin();
        let psi = true_heading_to_paper_rad(x.yaw, from);
        let i_panel = sun.irradiance_w_m2 * ac0.solar.panel_area_eff_m2(ac0.wing_area_m2);
        solar_power_w(i_panel, sun.dir_wind_frame(from), psi, gamma, x.roll)
    };
    let e_model = integrate(&s, p);
    let span = s[s.len() - 1].t - s[0].t;
    // The telemetry covers [t0, t_end]; scale the plant's gain to the same span.
    let gain_span = gain * span / sum["sim_time_s"].as_f64().unwrap();
    assert_close(
        e_model,
        gain_span,
        0.02,
        10.0,
        "battery gain vs int P_panel from the sun model",
    );
    let mean_w = e_model / span;
    assert!(mean_w > 100.0, "noon: {mean_w} W on the panels");

    // BATTERY_STATUS id 0: charging current (negative), energy_consumed negative in hJ.
    let last = bats.iter().rev().find(|b| b.1.id == 0).unwrap().1.clone();
    assert!(
        last.current_battery < 0,
        "charging current is negative: {}",
        last.current_battery
    );
    let consumed_hj = f64::from(last.energy_consumed);
    let t_last = bats.iter().rev().find(|b| b.1.id == 0).unwrap().0;
    let t_start = dynsoar::config::scenario::load(&repo_dir().join("params/sitl/noon.toml"))
        .unwrap()
        .start_unix_s();
    let gain_at = gain * (t_last - t_start) / sum["sim_time_s"].as_f64().unwrap();
    assert_close(
        -gain_at / 100.0,
        consumed_hj,
        0.02,
        1.0,
        "energy_consumed (hJ)",
    );
}
