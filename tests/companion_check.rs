//! `dynsoar companion --check` against `dynsoar-sitl`: every pre-engage check passes on the
//! full link; with VFR_HUD dropped by the tap (no airspeed) the airspeed check fails, the
//! command exits non-zero, and it never steered either way.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod companion_common;

use companion_common::*;
use dynsoar::runtime::companion::tap::Tap;
use mavlink::dialects::ardupilotmega::MavMessage as M;
use std::process::{Command, Stdio};

fn run_check(drop: &[u32]) -> (bool, String, usize) {
    let port = free_port();
    let gcs = free_port();
    let _sitl = Proc(Some(
        Command::new(sitl_exe())
            .arg("--scenario")
            .arg(scenario("paper_dusk"))
            .args(["--speedup", "5"])
            .args(["--endpoint", &format!("udpin:127.0.0.1:{port}")])
            .args(["--endpoint", &format!("udpout:127.0.0.1:{gcs}")])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start dynsoar-sitl"),
    ));
    let tap = Tap::start(format!("127.0.0.1:{port}").parse().unwrap()).unwrap();
    tap.set_drop(drop);
    let out = Command::new(dynsoar_exe())
        .arg("companion")
        .arg("--check")
        .args(["--check-wait", "8"])
        .args([
            "--connect",
            &format!("udpout:127.0.0.1:{}", tap.companion_port()),
        ])
        .output()
        .expect("run dynsoar companion --check");
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    let steered = tap
        .events()
        .iter()
        .filter(|e| e.from_companion && matches!(e.msg, Some(M::SET_ATTITUDE_TARGET(_))))
        .count();
    (out.status.success(), text, steered)
}

fn line<'a>(text: &'a str, name: &str) -> &'a str {
    text.lines()
        .find(|l| {
            l.get(6..)
                .map(|r| r.starts_with(name) && r[name.len()..].starts_with("  "))
                .unwrap_or(false)
        })
        .unwrap_or("")
}

#[test]
fn check_passes_on_the_full_link_and_fails_without_airspeed() {
    let _g = serial();
    let (ok, text, steered) = run_check(&[]);
    assert!(ok, "{text}");
    assert_eq!(steered, 0);
    for name in [
        "autopilot heartbeat",
        "roll limit",
        "pitch max",
        "pitch min",
        "airspeed min",
        "airspeed",
        "position",
        "time",
        "ATTITUDE rate",
        "VFR_HUD rate",
        "WIND rate",
    ] {
        assert!(line(&text, name).starts_with("PASS"), "{name}:\n{text}");
    }
    assert!(
        line(&text, "roll limit").contains("ROLL_LIMIT_DEG"),
        "{text}"
    );
    assert!(text.contains("envelope: bank"), "{text}");
    assert!(text.contains("preflight PASSED"), "{text}");
    // The sensing in use: its own wind triangle, the autopilot's baro height, the MPPT.
    assert!(
        line(&text, "wind source").starts_with("PASS")
            && line(&text, "wind source").contains("measured GPS-air"),
        "{text}"
    );
    assert!(line(&text, "height source").contains("baro"), "{text}");
    assert!(line(&text, "solar input").contains("MPPT"), "{text}");

    let (ok, text, steered) = run_check(&[74]);
    assert!(!ok, "passed without VFR_HUD:\n{text}");
    assert_eq!(steered, 0);
    assert!(line(&text, "airspeed").starts_with("FAIL"), "{text}");
    assert!(line(&text, "VFR_HUD rate").starts_with("FAIL"), "{text}");
    assert!(line(&text, "position").starts_with("PASS"), "{text}");
    assert!(text.contains("preflight FAILED"), "{text}");
    // Without an airspeed there is no wind triangle: the autopilot's WIND, reported.
    assert!(
        line(&text, "wind source").starts_with("warn")
            && line(&text, "wind source").contains("autopilot WIND"),
        "{text}"
    );
}
