//! A disengagement in GUIDED in the middle of a dive near the ground: the autopilot holds the
//! last attitude target for its GUID_TIMEOUT (3 s) once the stream stops, so the companion
//! must not go silent on a dive's target. Against the real `dynsoar-sitl`: the pilot sets
//! `DS_ENABLE = 0` while the glider dives low; the companion streams wings-level, full-throttle
//! pull-out targets until the glider climbs clear of the floor, says so, then stops; the
//! glider never touches the ground. Enabled again it re-joins; stopped while engaged, it
//! leaves the autopilot the same wings-level climb target.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
mod companion_common;

use companion_common::*;
use dynsoar::runtime::companion::tap::TapEvent;
use dynsoar::runtime::companion::{RECOVERY_MAX_S, RECOVERY_MIN_S};
use mavlink::dialects::ardupilotmega::MavMessage as M;
use std::time::Duration;

fn text_of(e: &TapEvent) -> Option<String> {
    match &e.msg {
        Some(M::STATUSTEXT(s)) => Some(s.text.to_str().unwrap_or("").to_string()),
        _ => None,
    }
}

/// A GLOBAL_POSITION_INT from the autopilot: (height m, climb m/s).
fn position(e: &TapEvent) -> Option<(f64, f64)> {
    match &e.msg {
        Some(M::GLOBAL_POSITION_INT(g)) if !e.from_companion => {
            Some((g.relative_alt as f64 * 1e-3, -(g.vz as f64) * 0.01))
        }
        _ => None,
    }
}

/// The last one among the events.
fn last_position(ev: &[TapEvent]) -> Option<(f64, f64)> {
    ev.iter().rev().find_map(position)
}

/// Roll and pitch (rad) of an attitude quaternion `[w, x, y, z]`.
fn roll_pitch(q: &[f32; 4]) -> (f64, f64) {
    let q = q.map(|x| x as f64);
    let roll = (2.0 * (q[0] * q[1] + q[2] * q[3])).atan2(1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]));
    let pitch = (2.0 * (q[0] * q[2] - q[3] * q[1])).clamp(-1.0, 1.0).asin();
    (roll, pitch)
}

#[test]
fn disengaging_in_a_low_dive_recovers_wings_level_then_hands_back() {
    let _g = serial();
    let speedup = 5.0;
    let mut s = Session::dusk_engaged("recovery", speedup, 80.0);
    // Two cycles flown, then the next steep dive: below 18 m, sinking faster than 6 m/s (held
    // for 3 s, the target of that moment flies the glider into the ground). Caught early in
    // the dive: the floor now allows for the baro's error, so the dive bottoms out higher and
    // a later trigger reaches the companion after the cycle's own pull-up began.
    assert!(
        wait_for(&s.tap, 40.0, |ev| cycles_flown(ev) >= 2.0),
        "{:?}",
        tap_texts(&s.tap.events())
    );
    let diving = wait_for(
        &s.tap,
        20.0,
        |ev| matches!(last_position(ev), Some((h, c)) if h < 18.0 && c < -6.0),
    );
    assert!(diving, "no low dive seen: {:?}", tap_texts(&s.tap.events()));
    let (h_dive, climb_dive) = last_position(&s.tap.events()).unwrap();
    s.tap.param_set(1, 191, "DS_ENABLE", 0.0);
    std::thread::sleep(Duration::from_secs_f64(
        2.0 * RECOVERY_MAX_S / speedup + 2.0,
    ));
    let ev = s.tap.events();
    let texts = tap_texts(&ev);
    // Enabled again it re-joins the cycle; stopped while engaged (Ctrl-C), it leaves the
    // autopilot a wings-level climb target, not a point of the cycle.
    s.tap.param_set(1, 191, "DS_ENABLE", 1.0);
    let n0 = ev.len();
    let rejoined = wait_for(&s.tap, 30.0, |e| {
        e[n0.min(e.len())..]
            .iter()
            .any(|e| e.from_companion && text_of(e).is_some_and(|t| t.starts_with("DS engaged")))
    });
    std::thread::sleep(Duration::from_millis(500));
    s.companion.interrupt();
    let _ = s.companion.wait_output(20.0);
    std::thread::sleep(Duration::from_millis(200));
    s.sitl.kill();
    let all = s.tap.events();
    assert!(rejoined, "did not re-engage: {:?}", tap_texts(&all));
    assert!(
        tap_texts(&all)
            .iter()
            .any(|t| t.contains("DS off: companion stopping")),
        "{:?}",
        tap_texts(&all)
    );
    let last = all
        .iter()
        .rev()
        .find_map(|e| match &e.msg {
            Some(M::SET_ATTITUDE_TARGET(a)) if e.from_companion => Some(a.clone()),
            _ => None,
        })
        .unwrap();
    let (roll, _) = roll_pitch(&last.q);
    assert!(
        roll.abs() < 1e-3 && (last.thrust - 1.0).abs() < 1e-6,
        "last target on stopping: roll {roll} thrust {}",
        last.thrust
    );

    let at_text = |prefix: &str| {
        ev.iter()
            .find(|e| e.from_companion && text_of(e).is_some_and(|t| t.starts_with(prefix)))
            .map(|e| e.at)
    };
    let off = at_text("DS off").unwrap_or_else(|| panic!("no DS off: {texts:?}"));
    let rec = at_text("DS recovered").unwrap_or_else(|| panic!("no DS recovered: {texts:?}"));
    assert!(rec > off, "{texts:?}");
    // Flight time the recovery took (the SITL runs at `speedup`; the tap's clock is wall).
    let rec_s = rec.duration_since(off).as_secs_f64() * speedup;
    assert!(
        (RECOVERY_MIN_S * 0.8..=RECOVERY_MAX_S * 1.3).contains(&rec_s),
        "recovery took {rec_s:.2} s of flight: {texts:?}"
    );
    // Between the two: wings-level, full-throttle targets, the pitch rising as it pulls out.
    let sp: Vec<(std::time::Instant, f64, f64, f32)> = ev
        .iter()
        .filter(|e| e.from_companion && e.at > off && e.at < rec)
        .filter_map(|e| match &e.msg {
            Some(M::SET_ATTITUDE_TARGET(a)) => {
                let (roll, pitch) = roll_pitch(&a.q);
                Some((e.at, roll, pitch, a.thrust))
            }
            _ => None,
        })
        .collect();
    assert!(
        sp.len() >= 3,
        "{} recovery targets in {rec_s:.2} s of flight",
        sp.len()
    );
    for &(_, roll, _, thrust) in &sp {
        assert!(roll.abs() < 1e-3, "recovery target rolled {roll}");
        assert!((thrust - 1.0).abs() < 1e-6, "recovery thrust {thrust}");
    }
    // The first target pitches for the path a moment ahead at 0.9 C_Lmax, so its sign depends
    // on how far the dive has come by the time the pilot's DS_ENABLE reaches the companion
    // (at 5x a wall-clock delay of 0.1 s is half a second of flight); what holds however late
    // it is caught in the dive is the rise to the climb attitude.
    let (p_first, p_last) = (sp[0].2, sp[sp.len() - 1].2);
    eprintln!(
        "recovery: {} targets in {rec_s:.2} s of flight, pitch {p_first:.2} -> {p_last:.2} rad",
        sp.len()
    );
    assert!(
        p_last > p_first + 0.15,
        "pitch {p_first:.2} -> {p_last:.2} rad: not a pull-out from a dive"
    );
    // Then silence: the autopilot's own navigation takes over from the last (climb) target.
    let after = ev
        .iter()
        .filter(|e| {
            e.from_companion
                && e.at > rec + Duration::from_millis(20)
                && matches!(e.msg, Some(M::SET_ATTITUDE_TARGET(_)))
        })
        .count();
    assert_eq!(after, 0, "setpoints after the recovery ended: {texts:?}");
    // The glider pulled out above the ground and was climbing when the companion let go.
    let track: Vec<(std::time::Instant, f64, f64)> = ev
        .iter()
        .filter(|e| e.at > off)
        .filter_map(|e| position(e).map(|(h, c)| (e.at, h, c)))
        .collect();
    let h_low = track
        .iter()
        .filter(|p| p.0 <= rec)
        .map(|p| p.1)
        .fold(f64::INFINITY, f64::min);
    assert!(
        h_low > 0.3,
        "sank to {h_low:.2} m from {h_dive:.1} m at {climb_dive:.1} m/s: {texts:?}"
    );
    let climb_at_rec = track
        .iter()
        .filter(|p| p.0 >= rec)
        .map(|p| p.2)
        .next()
        .unwrap_or(f64::NAN);
    assert!(climb_at_rec > 0.0, "climb {climb_at_rec} when released");
    assert!(
        !texts.iter().any(|t| t.contains("Ground contact")),
        "{texts:?}"
    );
}
