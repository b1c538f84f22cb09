//! GUIDED + SET_ATTITUDE_TARGET at 100x real time with a companion attached: the simulated
//! roll follows the commanded roll, holds the last target until GUID_TIMEOUT, then the
//! aircraft returns to the guided loiter; bad setpoints are counted and ignored.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::*;
use dynsoar::runtime::mav::{param_id, quaternion_from_euler, Msg};
use mavlink::dialects::ardupilotmega::*;
use std::time::{Duration, Instant};

fn target(roll_deg: f64, pitch_deg: f64, thrust: f32, mask: u8) -> Msg {
    Msg::SET_ATTITUDE_TARGET(SET_ATTITUDE_TARGET_DATA {
        time_boot_ms: 0,
        q: quaternion_from_euler(roll_deg.to_radians(), pitch_deg.to_radians(), 0.3),
        body_roll_rate: 0.0,
        body_pitch_rate: 0.0,
        body_yaw_rate: 0.0,
        thrust,
        target_system: 1,
        target_component: 1,
        type_mask: AttitudeTargetTypemask::from_bits_truncate(mask),
    })
}

#[test]
fn attitude_targets_are_followed_then_time_out_to_the_guided_loiter() {
    let dir = scratch("attitude");
    let comp = free_udp_port();
    let mut sitl = Sitl::spawn(
        &dir,
        &[
            "--scenario".into(),
            repo_dir()
                .join("params/sitl/no_wind.toml")
                .display()
                .to_string(),
            "--speedup".into(),
            "100".into(),
            "--mode".into(),
            "GUIDED".into(),
            "--endpoint".into(),
            format!("udpin:127.0.0.1:{comp}"),
            "--duration".into(),
            "60".into(),
        ],
    );
    let mut c = Client::new(comp);
    let deadline = Instant::now() + Duration::from_secs(20);
    // Say hello until the vehicle answers (the udpin endpoint learns our address).
    let mut hb = None;
    while hb.is_none() && Instant::now() < deadline {
        c.heartbeat();
        hb = c.recv_until(Instant::now() + Duration::from_millis(100), |m| {
            matches!(m, Msg::HEARTBEAT(_))
        });
    }
    match hb {
        Some(Msg::HEARTBEAT(h)) => assert_eq!(h.custom_mode, 15, "starts in GUIDED"),
        _ => panic!("no heartbeat"),
    }
    // GUID_TIMEOUT = 4 s (40 ms of wall time at 100x).
    c.send(&Msg::PARAM_SET(PARAM_SET_DATA {
        param_value: 4.0,
        target_system: 1,
        target_component: 1,
        param_id: param_id("GUID_TIMEOUT"),
        param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
    }));
    let pv = c.recv_until(deadline, |m| matches!(m, Msg::PARAM_VALUE(p) if dynsoar::runtime::mav::param_id_to_string(&p.param_id) == "GUID_TIMEOUT"));
    match pv {
        Some(Msg::PARAM_VALUE(p)) => assert_eq!(p.param_value, 4.0),
        _ => panic!("no PARAM_VALUE"),
    }
    // Bad setpoints: NaN quaternion, thrust out of range. Then a roll beyond mu_max (clamped).
    let mut nan = target(10.0, 0.0, 0.5, 0b0000_0111);
    if let Msg::SET_ATTITUDE_TARGET(d) = &mut nan {
        d.q[0] = f32::NAN;
    }
    c.send(&nan);
    c.send(&target(10.0, 0.0, 5.0, 0b0000_0111));

    // Phase plan in simulated seconds from the first ATTITUDE seen.
    let mut t0: Option<f64> = None;
    let mut samples: Vec<(f64, f64, &'static str)> = Vec::new();
    let mut stop_at = None;
    while Instant::now() < deadline {
        let Some(Msg::ATTITUDE(a)) = c.recv_until(deadline, |m| matches!(m, Msg::ATTITUDE(_)))
        else {
            break;
        };
        let t = f64::from(a.time_boot_ms) / 1000.0;
        let t_rel = t - *t0.get_or_insert(t);
        let roll = f64::from(a.roll).to_degrees();
        let phase = if t_rel < 8.0 {
            c.send(&target(30.0, 2.0, 0.6, 0b0000_0111));
            "plus30"
        } else if t_rel < 14.0 {
            // A target beyond the 60 deg roll limit: flown at the limit.
            c.send(&target(-80.0, 2.0, 0.6, 0b0000_0111));
            "minus80"
        } else {
            stop_at.get_or_insert(t_rel);
            "stopped"
        };
        samples.push((t_rel, roll, phase));
        if t_rel > 27.0 {
            break;
        }
    }
    let summary = sitl.stop();
    let stop_at = stop_at.expect("reached the stopped phase");
    let roll_at = |from: f64, to: f64| -> Vec<f64> {
        samples
            .iter()
            .filter(|s| s.0 >= from && s.0 < to)
            .map(|s| s.1)
            .collect()
    };
    // Roll follows the commands (first-order lag 0.25 s: settled after 1.5 s).
    let a = roll_at(2.0, 8.0);
    assert!(a.len() > 30, "{} samples", a.len());
    for r in &a {
        assert_close(30.0, *r, 0.0, 1.5, "roll follows +30 deg");
    }
    let b = roll_at(10.0, 14.0);
    for r in &b {
        assert_close(-60.0, *r, 0.0, 1.5, "roll clamped to -mu_max");
    }
    // After the stream stops the last target holds until GUID_TIMEOUT (4 s) ...
    for r in roll_at(stop_at + 0.3, stop_at + 3.6) {
        assert_close(
            -60.0,
            r,
            0.0,
            1.5,
            "holds the last target before the timeout",
        );
    }
    // ... then the guided loiter takes the roll back (clockwise circle: it banks away
    // from -60 deg toward the loiter's bank).
    let late = roll_at(stop_at + 6.5, stop_at + 12.0);
    assert!(!late.is_empty());
    let mean = late.iter().sum::<f64>() / late.len() as f64;
    assert!(
        mean > -30.0,
        "back in the guided loiter, mean roll {mean} deg"
    );
    let ap = &summary["autopilot"];
    assert_eq!(ap["bad_setpoints"], 2, "{ap}");
    assert!(ap["clamped_setpoints"].as_u64().unwrap() > 10, "{ap}");
    assert!(ap["guided_timeouts"].as_u64().unwrap() >= 1, "{ap}");
    assert!(ap["attitude_targets"].as_u64().unwrap() > 100, "{ap}");
    assert_eq!(summary["mode"], "GUIDED");
    assert!(summary["ground_contact"].is_null());
    // 100x real time held with the companion attached.
    let rtf = summary["real_time_factor"].as_f64().unwrap();
    eprintln!("real-time factor with a companion at --speedup 100: {rtf:.1}");
}
