//! The lock-step soak on a short flight: the SITL and the companion core on one virtual
//! clock (frames still over loopback UDP), the companion engaging on its own, its tlog
//! stamped in flight time and rotated by size and count.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use dynsoar::config::companion::TlogFile;
use dynsoar_sitl::soak::{fly, SoakOptions};
use std::path::PathBuf;

#[test]
fn a_lock_step_flight_engages_stays_above_the_floor_and_rotates_a_flight_time_tlog() {
    let scenario = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../params/sitl/paper_dusk.toml");
    let dir = std::env::temp_dir().join(format!("dynsoar-lockstep-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let flight_s = 240.0;
    let o = SoakOptions {
        flight_s,
        tlog_dir: dir.clone(),
        tlog: TlogFile {
            max_file_mb: 0.5,
            keep_files: 2,
        },
        companion_config: None,
        latency_scale: 1.0,
        sample_s: 30.0,
        report_every_s: None,
    };
    let r = fly(&scenario, &o).unwrap();
    let s = &r.summary;
    eprintln!(
        "flight {:.0} s in {:.1} s wall, engaged {:.0} s, {} cycles, {} plans, lowest {:.2} m (steering {:?}), tlogs {} kept of {:?}",
        r.flight_s, r.wall_s, s.engaged_s, s.cycles, s.plans, r.min_h_m, r.min_h_engaged_m, r.tlog_files, r.tlog_started
    );
    assert!(!r.ground_contact);
    assert!((r.flight_s - flight_s).abs() < 1.0, "flew {} s", r.flight_s);
    // The companion's own clock is the SITL's: its summary covers the same flight time.
    assert!(
        (s.flight_s - r.flight_s).abs() < 1.0,
        "{} vs {}",
        s.flight_s,
        r.flight_s
    );
    assert!(
        s.engaged_s > 0.5 * flight_s,
        "engaged only {} s",
        s.engaged_s
    );
    assert!(s.cycles >= 5, "{} cycles", s.cycles);
    let floor = r.min_h_engaged_m.unwrap();
    assert!(floor >= r.h_min_m, "steered down to {floor} m");
    // Plans arrive after their measured solve time, so the flight is not planned instantly.
    assert!(r.solves.solves >= 1 && r.solves.wall_s > 0.0);
    // Rotation: more files started than kept, each kept one a whole tlog under the limit.
    assert!(r.tlog_started.unwrap() > 2, "{:?} files", r.tlog_started);
    let files = dynsoar::runtime::tlog::tlog_files(&dir, "companion").unwrap();
    assert_eq!(files.len(), 2);
    let last = files.last().unwrap();
    let bytes = std::fs::read(last).unwrap();
    assert!(bytes.len() as f64 <= 0.5 * 1024.0 * 1024.0 + 300.0);
    let recs = dynsoar::runtime::tlog::read_records(&bytes);
    assert!(recs.len() > 1000);
    // Stamped in flight time: the newest file spans tens of flight seconds (at about 4 KiB
    // per second of flight), more than the few seconds of wall time the run takes.
    let span_s = (recs.last().unwrap().0 - recs.first().unwrap().0) as f64 * 1e-6;
    eprintln!("newest tlog spans {span_s:.1} s of flight");
    assert!(span_s > 30.0, "span {span_s} s");
    assert!(span_s <= flight_s + 1.0, "span {span_s} s");
    let _ = std::fs::remove_dir_all(&dir);
}
