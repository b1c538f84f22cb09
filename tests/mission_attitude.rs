//! Attitude maps (paper section 3.3): the maxima agree with eq. 21 (wind only) and eq. 27
//! (solar only), and the total map's maximum moves toward psi = -90 deg, gamma = 45 deg as the
//! speed or the shear grows (the statement of Figs. 9-10). Also the `attitude-map` binary.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;
use common::assert_close;
use dynsoar::mission::attitude::{
    self, eq21_max_wind_w, eq26_gamma_rad, AttitudeInputs, Domain, MapKind,
};
use dynsoar::physics::sun::paper_sun;

/// The paper's Figs. 6-8 conditions: m = 5.443 kg, V = 21 m/s, dV_W/dh = 0.2 1/s, nd = 180,
/// 12:00 at 45 deg N, I_1 = 553.8 W; wind from the north.
fn paper_inputs(v: f64, shear: f64, t_h: f64) -> AttitudeInputs {
    let sun = paper_sun(45.0, 180.0, t_h);
    AttitudeInputs {
        mass_kg: 5.443,
        v_mps: v,
        shear_per_s: shear,
        sun_dir: sun.dir_wind_frame(0.0),
        i1_w: 553.8,
    }
}

#[test]
fn wind_only_maximum_is_eq21_at_upwind_climb_and_downwind_dive() {
    for (v, s) in [(21.0, 0.2), (12.0, 0.05), (30.0, 0.4)] {
        let inp = paper_inputs(v, s, 12.0);
        let eq21 = eq21_max_wind_w(&inp);
        assert_close(0.5 * s * 5.443 * v * v, eq21, 1e-12, 0.0, "eq. 21 formula");
        let m = attitude::maximum(&inp, MapKind::Wind, &Domain::full(1.0));
        assert_close(eq21, m.value_w, 1e-9, 1e-9, "wind map maximum");
        // Either of the two symmetric optima.
        let d1 = (m.psi_deg + 90.0).hypot(m.gamma_deg - 45.0);
        let d2 = (m.psi_deg - 90.0).hypot(m.gamma_deg + 45.0);
        assert!(d1.min(d2) < 0.01, "max at ({}, {})", m.psi_deg, m.gamma_deg);
        // The half domain has exactly the upwind climb.
        let h = attitude::maximum(&inp, MapKind::Wind, &Domain::upwind_climb(1.0));
        assert_close(-90.0, h.psi_deg, 0.0, 0.01, "psi of upwind-climb optimum");
        assert_close(
            45.0,
            h.gamma_deg,
            0.0,
            0.01,
            "gamma of upwind-climb optimum",
        );
        // No grid point exceeds eq. 21.
        let grid = attitude::map(&inp, MapKind::Wind, &Domain::full(2.0));
        assert!(grid.values_w.iter().flatten().all(|&p| p <= eq21 + 1e-9));
    }
}

#[test]
fn solar_only_maximum_is_eq27_along_the_eq26_curve() {
    for t in [7.0, 9.0, 12.0, 15.0, 18.0] {
        let inp = paper_inputs(21.0, 0.2, t);
        assert!(inp.sun_dir[2] > 0.0, "sun up at {t}");
        let m = attitude::maximum(&inp, MapKind::Solar, &Domain::full(1.0));
        assert_close(
            inp.i1_w,
            m.value_w,
            1e-6,
            1e-6,
            "solar maximum = I_1 (eq. 27)",
        );
        let grid = attitude::map(&inp, MapKind::Solar, &Domain::full(2.0));
        assert!(grid
            .values_w
            .iter()
            .flatten()
            .all(|&p| p <= inp.i1_w + 1e-9));
        // Eq. 26 (with the sign that follows from eq. 23): every heading reaches I_1.
        for psi_deg in [-150.0f64, -90.0, -30.0, 0.0, 45.0, 120.0] {
            let psi = psi_deg.to_radians();
            let g = eq26_gamma_rad(inp.sun_dir, psi);
            let p = attitude::solar_power_best_bank_w(&inp, psi, g);
            assert_close(inp.i1_w, p, 1e-9, 1e-9, "P_sun on the eq. 26 curve");
            // Off the curve it is lower.
            let off = attitude::solar_power_best_bank_w(&inp, psi, g + 0.3);
            assert!(off < p - 1.0, "off-curve {off} vs {p}");
        }
    }
    // Night: no solar power anywhere.
    let night = paper_inputs(21.0, 0.2, 0.0);
    let m = attitude::maximum(&night, MapKind::Solar, &Domain::full(5.0));
    assert_eq!(m.value_w, 0.0);
}

#[test]
fn total_maximum_moves_toward_upwind_45_deg_climb_with_speed_and_shear() {
    let half = Domain::upwind_climb(0.5);
    let dist = |inp: &AttitudeInputs| {
        let m = attitude::maximum(inp, MapKind::Total, &half);
        (attitude::distance_to_wind_optimum_deg(&m), m.value_w)
    };
    for t in [9.0, 12.0, 15.0] {
        // Fig. 9: speed.
        let first = dist(&paper_inputs(10.0, 0.2, t)).0;
        let mut last = (f64::INFINITY, f64::NEG_INFINITY);
        for v in [10.0, 14.0, 18.0, 21.0, 25.0, 30.0, 40.0, 80.0] {
            let (d, p) = dist(&paper_inputs(v, 0.2, t));
            assert!(
                d <= last.0 + 1e-6,
                "t {t}: V {v}: distance {d} > {}",
                last.0
            );
            assert!(p > last.1, "t {t}: V {v}: the maximum must grow");
            last = (d, p);
        }
        // The wind term grows as V^2 while the solar one is bounded by I_1: the distance
        // falls roughly as 1/V^2 (80 m/s is far outside the envelope, only for the limit).
        assert!(last.0 < 0.2 * first, "t {t}: {} vs {first}", last.0);
        assert!(
            last.0 < 2.0,
            "t {t}: at 80 m/s the maximum is {} deg away",
            last.0
        );
        // Fig. 10: shear.
        let first = dist(&paper_inputs(21.0, 0.05, t)).0;
        let mut last = (f64::INFINITY, f64::NEG_INFINITY);
        for s in [0.05, 0.1, 0.15, 0.2, 0.3, 0.5, 1.0, 3.0] {
            let (d, p) = dist(&paper_inputs(21.0, s, t));
            assert!(
                d <= last.0 + 1e-6,
                "t {t}: shear {s}: distance {d} > {}",
                last.0
            );
            assert!(p > last.1);
            last = (d, p);
        }
        assert!(last.0 < 0.2 * first, "t {t}: {} vs {first}", last.0);
        assert!(
            last.0 < 2.0,
            "t {t}: at 3 1/s the maximum is {} deg away",
            last.0
        );
    }
    // With a weak wind the sun dominates: the maximum is far from (-90, 45).
    let (d, _) = dist(&paper_inputs(8.0, 0.01, 9.0));
    assert!(d > 10.0, "weak-wind maximum only {d} deg away");
}

#[test]
fn attitude_map_binary_writes_maps_and_reports_maxima() {
    let out = std::env::temp_dir().join(format!("dynsoar_am_{}", std::process::id()));
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_dynsoar"))
        .args([
            "attitude-map",
            "--speed",
            "21",
            "--shear",
            "0.2",
            "--time",
            "12:00",
        ])
        .args(["--step-deg", "3", "--json", "--out"])
        .arg(&out)
        .arg("--aircraft")
        .arg(common::params_dir().join("aircraft/paper_glider_i1_553.toml"))
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    // The 0.64 reading gives the text's I_1 = 553.8 W at nd = 180 noon.
    assert_close(
        553.8,
        v["inputs"]["i1_w"].as_f64().unwrap(),
        0.0,
        0.1,
        "I_1",
    );
    assert_close(
        v["wind"]["eq21_w"].as_f64().unwrap(),
        v["wind"]["value_w"].as_f64().unwrap(),
        1e-6,
        1e-6,
        "wind max",
    );
    assert_close(
        v["solar"]["eq27_w"].as_f64().unwrap(),
        v["solar"]["value_w"].as_f64().unwrap(),
        1e-6,
        1e-6,
        "solar max",
    );
    for k in ["wind", "solar", "total"] {
        let png = out.join(format!("{k}.png"));
        let meta = std::fs::metadata(&png).unwrap();
        assert!(meta.len() > 10_000, "{} too small", png.display());
        let csv = std::fs::read_to_string(out.join(format!("{k}.csv"))).unwrap();
        assert_eq!(csv.lines().count(), 1 + 121 * 61);
    }
    // Bad input is refused with a message.
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_dynsoar"))
        .args(["attitude-map", "--speed=-3"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("--speed"));
    let _ = std::fs::remove_dir_all(&out);
}
