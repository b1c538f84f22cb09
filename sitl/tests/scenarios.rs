//! The scenario runner on a fast subset: the paper's dusk case (idealised sensors and
//! attitude response) and a southern-hemisphere afternoon with the realistic sensors, the
//! lagged EKF-like WIND, a rangefinder and ArduPlane's attitude limits, each flown in-process
//! with the companion and then in the autopilot's own loiter. The whole set is
//! `dynsoar-sitl bench scenarios`; this test checks what must hold in every flight (no
//! ground contact, the loiter holds its height, the report is consistent) and prints the
//! table.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use dynsoar_sitl::runner::{fly_scenario, markdown, FlightOptions};
use std::path::PathBuf;

fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../params/sitl/{name}.toml"))
}

#[test]
fn a_fast_subset_flies_safely_with_the_companion_and_reports_against_the_loiter() {
    let o = FlightOptions {
        duration_s: 200.0,
        speedup: 10.0,
        ..FlightOptions::default()
    };
    let mut reports = Vec::new();
    for name in ["paper_dusk", "south_summer_afternoon"] {
        let r = fly_scenario(&scenario(name), &o).unwrap();
        eprintln!("{}", serde_json::to_string(&r).unwrap());
        reports.push(r);
    }
    eprintln!("\n{}", markdown(&reports));
    for r in &reports {
        assert!(!r.ground_contact, "{}: ground contact", r.name);
        assert!(r.min_h_m > 0.0, "{}: min height {}", r.name, r.min_h_m);
        assert!(
            (r.flight_s - o.duration_s).abs() < 1.0,
            "{}: flew {} s of {}",
            r.name,
            r.flight_s,
            o.duration_s
        );
        // The autopilot's loiter holds its 40 m circle (it starts there).
        assert!(
            r.loiter_min_h_m > 30.0,
            "{}: loiter went down to {}",
            r.name,
            r.loiter_min_h_m
        );
        let loiter = r.loiter_j_per_min.expect("loiter battery figure");
        assert!(loiter.is_finite());
        assert!(r.ds_j_per_min.map(f64::is_finite).unwrap_or(false));
        match (r.engaged_at_s, r.engaged_after_frac) {
            (Some(t), Some(f)) => {
                assert!(t >= 0.0 && t < r.flight_s, "{}: engaged at {t}", r.name);
                assert!((0.0..=1.0).contains(&f), "{}: fraction {f}", r.name);
                assert!((r.window_start_s - t).abs() < 1e-9);
            }
            (None, None) => assert_eq!(r.cycles, 0, "{}: cycles without engaging", r.name),
            other => panic!("{}: inconsistent engagement {other:?}", r.name),
        }
        if r.cycles > 0 {
            assert!(r.e_cycle_measured_j.map(f64::is_finite).unwrap_or(false));
        }
    }
}
