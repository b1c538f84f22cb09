//! The companion's own sensing against the real `dynsoar-sitl`, in the paper's dusk wind with
//! what a real autopilot reports (`tests/data/sensing_dusk_ekf*.toml`): WIND a lagged
//! estimate that ignores height, baro drift and noise, GPS, airspeed and attitude noise.
//!
//! - Without a rangefinder: the companion fits the profile from its own wind triangle and
//!   says so, flies the profile survey in GUIDED before it engages (the aircraft loitered at
//!   one height, so the shape was not identified and `DS_WCONF` stayed low), identifies the
//!   exponent from it, and then flies its cycles above the floor, with a floor margin that
//!   allows for the barometer.
//! - With a downward rangefinder: the height above ground comes from it and the floor margin
//!   follows its accuracy.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
mod companion_common;

use companion_common::*;
use mavlink::dialects::ardupilotmega::MavMessage as M;

/// `[height] k_sigma` times `baro_sigma_m` of the shipped companion settings, m.
const BARO_MARGIN_M: f64 = 2.0;
/// `DS_HMIN` of the shipped companion settings, m.
const H_MIN_M: f64 = 1.0;

/// What one sensing flight showed.
struct Flight {
    msgs: Vec<(u64, u8, u8, M)>,
    texts: Vec<(u64, String)>,
    stdout: String,
}

impl Flight {
    fn last(&self, name: &str) -> f64 {
        nvf(&self.msgs, name)
            .last()
            .map(|(_, v)| *v)
            .unwrap_or(f64::NAN)
    }

    fn first_text(&self, prefix: &str) -> Option<u64> {
        self.texts
            .iter()
            .find(|(_, t)| t.starts_with(prefix))
            .map(|(t, _)| *t)
    }

    /// Lowest height the autopilot reported while the companion steered (survey and
    /// cycles), m: from the first survey or engagement to the first disengagement.
    fn min_height_steered_m(&self) -> f64 {
        let from = [self.first_text("DS survey "), self.first_text("DS engaged")]
            .into_iter()
            .flatten()
            .min()
            .unwrap_or(u64::MAX);
        let until = self.first_text("DS off").unwrap_or(u64::MAX);
        self.msgs
            .iter()
            .filter_map(|(t, sy, c, m)| match m {
                M::GLOBAL_POSITION_INT(g) if *sy == 1 && *c == 1 && *t >= from && *t <= until => {
                    Some(g.relative_alt as f64 * 1e-3)
                }
                _ => None,
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Lowest height the autopilot reported while the companion steered, above the floor
    /// the companion had in force then (`DS_FLOOR`), m.
    fn min_above_floor_m(&self) -> f64 {
        let from = [self.first_text("DS survey "), self.first_text("DS engaged")]
            .into_iter()
            .flatten()
            .min()
            .unwrap_or(u64::MAX);
        let until = self.first_text("DS off").unwrap_or(u64::MAX);
        let (mut floor, mut least) = (f64::NAN, f64::INFINITY);
        for (t, sy, c, m) in &self.msgs {
            match m {
                M::NAMED_VALUE_FLOAT(n)
                    if *c == 191 && n.name.to_str().unwrap_or("") == "DS_FLOOR" =>
                {
                    floor = n.value as f64
                }
                M::GLOBAL_POSITION_INT(g)
                    if *sy == 1 && *c == 1 && *t >= from && *t <= until && floor.is_finite() =>
                {
                    least = least.min(g.relative_alt as f64 * 1e-3 - floor)
                }
                _ => {}
            }
        }
        least
    }

    fn ground_contact(&self) -> bool {
        self.msgs.iter().any(|(_, _, c, m)| {
            matches!(m, M::STATUSTEXT(x) if *c == 1 && x.text.to_str().unwrap_or("").contains("Ground"))
        })
    }
}

/// Fly `scenario` engaged until `cycles` cycles are flown (or `wait_s` of wall time), then
/// stop the companion and read its tlog.
fn fly(scenario: &str, tag: &str, cycles: f64, wait_s: f64) -> Flight {
    let speedup = 5.0;
    let mut s = Session::engaged_in(scenario, tag, speedup, wait_s + 30.0);
    let done = wait_for(&s.tap, wait_s, |ev| cycles_flown(ev) >= cycles);
    s.companion.interrupt();
    let stdout = s.companion.wait_output(20.0);
    s.sitl.kill();
    let msgs = tlog_messages(&s.companion_tlog());
    let texts = statustexts(&msgs);
    assert!(
        done,
        "fewer than {cycles} cycles in {wait_s} s: {:?}",
        texts.iter().map(|(_, t)| t).collect::<Vec<_>>()
    );
    Flight {
        msgs,
        texts,
        stdout,
    }
}

#[test]
fn lagged_ekf_wind_the_companion_fits_its_own_wind_and_surveys_the_profile_before_engaging() {
    let _g = serial();
    let f = fly(
        "tests/data/sensing_dusk_ekf.toml",
        "sensing-ekf",
        10.0,
        150.0,
    );
    let texts: Vec<&String> = f.texts.iter().map(|(_, t)| t).collect();
    // The wind source: its own triangle, said in a STATUSTEXT, in the telemetry and in the
    // exit summary; the autopilot's lagged WIND is the cross-check.
    assert!(
        f.first_text("DS wind source: measured GPS-air").is_some(),
        "{texts:?}"
    );
    assert_eq!(f.last("DS_WSRC"), 1.0, "DS_WSRC");
    assert!(f.last("DS_WDIFF").is_finite(), "no WIND cross-check");
    assert!(
        f.stdout.contains("wind from measured GPS-air"),
        "exit summary: {}",
        f.stdout
    );
    // The survey: started (profile not identified), done, then engaged.
    let start = f
        .first_text("DS survey ")
        .unwrap_or_else(|| panic!("no survey: {texts:?}"));
    let done = f
        .first_text("DS survey done")
        .unwrap_or_else(|| panic!("survey not done: {texts:?}"));
    let engaged = f
        .first_text("DS engaged")
        .unwrap_or_else(|| panic!("never engaged: {texts:?}"));
    assert!(start < done && done < engaged, "{texts:?}");
    let done_line = texts
        .iter()
        .find(|t| t.starts_with("DS survey done"))
        .unwrap();
    eprintln!("{done_line}");
    // Without height spread the confidence stays low; the survey identifies p (0.25 here).
    let conf = nvf(&f.msgs, "DS_WCONF");
    let before = conf
        .iter()
        .filter(|(t, _)| *t < start)
        .map(|(_, v)| *v)
        .fold(0.0, f64::max);
    let after_p: Vec<f64> = nvf(&f.msgs, "DS_P")
        .into_iter()
        .filter(|(t, _)| *t > engaged)
        .map(|(_, v)| v)
        .collect();
    let p_mean = after_p.iter().sum::<f64>() / after_p.len().max(1) as f64;
    let conf_engaged: Vec<f64> = conf
        .iter()
        .filter(|(t, _)| *t > engaged)
        .map(|(_, v)| *v)
        .collect();
    let conf_min = conf_engaged.iter().copied().fold(f64::INFINITY, f64::min);
    let conf_mean = conf_engaged.iter().sum::<f64>() / conf_engaged.len().max(1) as f64;
    let fitted: Vec<f64> = nvf(&f.msgs, "DS_WMOD")
        .into_iter()
        .filter(|(t, _)| *t > engaged)
        .map(|(_, v)| v)
        .collect();
    let fitted_share =
        fitted.iter().filter(|m| **m >= 1.0).count() as f64 / fitted.len().max(1) as f64;
    eprintln!(
        "DS_WCONF before the survey <= {before:.2}, while engaged {conf_min:.2}-, mean {conf_mean:.2}; fitted shape {:.0} % of the time engaged; DS_P while engaged {p_mean:.3}",
        100.0 * fitted_share
    );
    assert!(before < 0.5, "confidence {before} before any height spread");
    // The survey identifies the shape: the confidence it reaches before the engagement.
    let surveyed = conf
        .iter()
        .filter(|(t, _)| *t > start && *t < engaged)
        .map(|(_, v)| *v)
        .fold(0.0, f64::max);
    eprintln!("DS_WCONF after the survey {surveyed:.2}");
    assert!(surveyed >= 0.5, "confidence {surveyed} after the survey");
    assert!((p_mean - 0.25).abs() < 0.05, "p {p_mean} after the survey");
    // The floor: DS_HMIN plus at least the barometer's 2 sigma, never reached.
    let margin = f.last("DS_FLOOR") - H_MIN_M;
    assert!(margin >= BARO_MARGIN_M - 1e-6, "floor margin {margin} m");
    assert_eq!(f.last("DS_HSRC"), 0.0, "height source (baro)");
    let min_h = f.min_height_steered_m();
    let above = f.min_above_floor_m();
    eprintln!(
        "min height while steered {min_h:.2} m, at least {above:.2} m above the floor in force (last floor {:.1} m); cycles {}",
        H_MIN_M + margin,
        f.last("DS_CYCLES")
    );
    assert!(min_h > H_MIN_M, "min height {min_h} m while steered");
    // The baro height the companion steers on never went below its floor.
    assert!(above >= 0.0, "{above} m below the floor while steered");
    assert!(!f.ground_contact(), "ground contact");
}

#[test]
fn a_downward_rangefinder_gives_the_height_and_its_accuracy_sets_the_floor_margin() {
    let _g = serial();
    let f = fly(
        "tests/data/sensing_dusk_ekf_rangefinder.toml",
        "sensing-rangefinder",
        6.0,
        150.0,
    );
    let texts: Vec<&String> = f.texts.iter().map(|(_, t)| t).collect();
    assert!(
        f.first_text("DS height: rangefinder").is_some(),
        "{texts:?}"
    );
    let hsrc: Vec<f64> = nvf(&f.msgs, "DS_HSRC")
        .into_iter()
        .map(|(_, v)| v)
        .collect();
    let rf_share = hsrc.iter().filter(|v| **v == 2.0).count() as f64 / hsrc.len().max(1) as f64;
    eprintln!(
        "height from the rangefinder {:.0} % of the flight",
        100.0 * rf_share
    );
    assert!(rf_share > 0.5, "height source (rangefinder) {hsrc:?}");
    assert_eq!(f.last("DS_WSRC"), 1.0, "DS_WSRC");
    // The margin with the rangefinder: from its accuracy (a few cm to tens of cm as its
    // reading ages), not the barometer's 2 m.
    let since = f.first_text("DS height: rangefinder");
    let margins: Vec<f64> = nvf(&f.msgs, "DS_HMRG")
        .into_iter()
        .filter(|(t, _)| Some(*t) > since)
        .map(|(_, v)| v)
        .collect();
    let least = margins.iter().copied().fold(f64::INFINITY, f64::min);
    eprintln!(
        "floor margin with the rangefinder {least:.2} m at least, last {:.2} m; floor in use last {:.2} m",
        f.last("DS_HMRG"),
        f.last("DS_FLOOR")
    );
    assert!(
        least < BARO_MARGIN_M,
        "floor margin {least} m with a rangefinder"
    );
    let min_h = f.min_height_steered_m();
    let above = f.min_above_floor_m();
    eprintln!(
        "min height while steered {min_h:.2} m, at least {above:.2} m above the floor in force (autopilot height; the companion steers on the rangefinder's)"
    );
    assert!(min_h > H_MIN_M, "min height {min_h} m while steered");
    // The autopilot's height differs from the rangefinder's by the baro drift (0.5 m, 1-sigma).
    assert!(above >= -1.5, "{above} m below the floor while steered");
    assert!(!f.ground_contact(), "ground contact");
    assert!(f.stdout.contains("height rangefinder"), "{}", f.stdout);
}
