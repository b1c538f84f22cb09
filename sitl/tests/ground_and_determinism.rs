//! Touching the ground ends the flight (STATUSTEXT, frozen state); a run is a pure function
//! of the scenario and the seed (gusts included).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::*;
use dynsoar::runtime::mav::Msg;
use std::time::Duration;

fn run(
    dir: &std::path::Path,
    scen: &std::path::Path,
    secs: &str,
    extra: &[&str],
) -> serde_json::Value {
    let port = free_udp_port();
    let mut args: Vec<String> = vec![
        "--scenario".into(),
        scen.display().to_string(),
        "--speedup".into(),
        "0".into(),
        "--endpoint".into(),
        format!("udpout:127.0.0.1:{port}"),
        "--tlog".into(),
        dir.join("run.tlog").display().to_string(),
        "--duration".into(),
        secs.into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    Sitl::spawn(dir, &args).wait_summary(Duration::from_secs(60))
}

#[test]
fn ground_contact_ends_the_flight_and_freezes_the_state() {
    let dir = scratch("ground");
    let scen = derived_scenario(
        &dir,
        "no_wind",
        &[
            ("h_m = 40.0", "h_m = 4.0"),
            ("[autopilot]\n", "[autopilot]\nthrottle_max = 0.0\n"),
            ("mode = \"LOITER\"", "mode = \"FBWA\""),
        ],
    );
    let sum = run(&dir, &scen, "60", &[]);
    let gc = &sum["ground_contact"];
    assert!(!gc.is_null(), "no ground contact: {sum}");
    let t_gc = gc["t_s"].as_f64().unwrap();
    assert!(t_gc > 1.0 && t_gc < 50.0, "contact at {t_gc} s");
    assert_eq!(sum["final"]["h_m"].as_f64().unwrap(), 0.0);
    let texts: Vec<String> = serde_json::from_value(sum["statustexts"].clone()).unwrap();
    assert!(
        texts.iter().any(|t| t.starts_with("Ground contact")),
        "{texts:?}"
    );
    // After the contact every position report is the same, at height 0, and the
    // STATUSTEXT is in the tlog.
    let start = dynsoar::config::scenario::load(&repo_dir().join("params/sitl/no_wind.toml"))
        .unwrap()
        .start_unix_s();
    let msgs = read_tlog(&dir.join("run.tlog"));
    let after: Vec<_> = msgs
        .iter()
        .filter(|(t, _)| *t as f64 * 1e-6 > start + t_gc + 0.05)
        .filter_map(|(_, m)| match m {
            Msg::GLOBAL_POSITION_INT(g) => Some((g.lat, g.lon, g.relative_alt, g.vx, g.vz)),
            _ => None,
        })
        .collect();
    assert!(after.len() > 20);
    assert!(
        after.iter().all(|p| *p == after[0]),
        "state moved after contact"
    );
    assert_eq!(after[0].2, 0);
    assert!(msgs.iter().any(|(_, m)| matches!(m, Msg::STATUSTEXT(s) if dynsoar::runtime::mav::chars_to_string(&s.text).starts_with("Ground contact"))));
    assert!(msgs.iter().any(|(_, m)| matches!(m, Msg::HEARTBEAT(h) if h.system_status == mavlink::dialects::ardupilotmega::MavState::MAV_STATE_CRITICAL)));
}

#[test]
fn runs_are_deterministic_for_a_scenario_and_seed() {
    let dir = scratch("determinism");
    let scen = derived_scenario(
        &dir,
        "paper_dusk",
        &[(
            "[solar]",
            "[wind.gusts]\nsigma_mps = 1.5\ntau_s = 3.0\nseed = 4\n\n[solar]",
        )],
    );
    let a = run(&dir, &scen, "120", &[]);
    let b = run(&dir, &scen, "120", &[]);
    let c = run(&dir, &scen, "120", &["--seed", "2"]);
    assert_eq!(
        a["final"], b["final"],
        "same scenario and seed, same flight"
    );
    assert_eq!(a["energy"], b["energy"]);
    assert_ne!(a["final"], c["final"], "another seed, other gusts");
    let gust_j = a["energy"]["integrals"]["gust_j"].as_f64().unwrap();
    assert!(gust_j.abs() > 0.0, "gusts did act");
}
