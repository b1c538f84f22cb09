//! The models against the independent reference values of `tests/data/model_reference.json`
//! (paper frame: x south, y east, h up; wind toward +x; Table 1 aircraft, rho 1.225, g 9.81).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
mod common;
use common::{assert_close, fixture_json};
use dynsoar::physics::dynamics::{Aircraft, Control, FlightModel, State};
use dynsoar::physics::integrate::integrate_interval_f64;
use dynsoar::physics::sun::paper_sun;
use dynsoar::physics::wind::{WindField, WindProfile};

fn arr<const N: usize>(v: &serde_json::Value) -> [f64; N] {
    let a = v.as_array().unwrap();
    assert_eq!(a.len(), N);
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64().unwrap();
    }
    out
}

fn paper_model() -> FlightModel {
    FlightModel::new(Aircraft::paper(), WindField::new(WindProfile::PAPER))
}

#[test]
fn eq7_right_hand_sides_and_powers_match_reference() {
    let r = fixture_json("model_reference.json");
    let sun = arr::<3>(&r["environment"]["sun_dir"]);
    let i1 = r["environment"]["I1_w"].as_f64().unwrap();
    let m = paper_model();
    for (k, case) in r["rhs_cases"].as_array().unwrap().iter().enumerate() {
        let x = State::from_array(arr::<6>(&case["state_V_psi_gamma_h_x_y"]));
        let u = Control::from_array(arr::<3>(&case["control_mu_CL_T"]));
        let rate = m.rates(&x, &u).to_array();
        let want = arr::<6>(&case["state_rate"]);
        for i in 0..6 {
            assert_close(
                want[i],
                rate[i],
                1e-9,
                1e-12,
                &format!("case {k} rate[{i}]"),
            );
        }
        let p = m.powers(&x, &u, sun, i1);
        let wp = arr::<4>(&case["p_sun_w_p_thrust_w_p_wind_w_p_drag_w"]);
        assert_close(wp[0], p.sun_w, 1e-9, 1e-12, "P_sun");
        assert_close(wp[1], p.thrust_w, 1e-9, 1e-12, "P_T");
        assert_close(wp[2], p.wind_w, 1e-9, 1e-12, "P_wind");
        assert_close(wp[3], p.drag_w, 1e-9, 1e-12, "P_D");
        let f = m.forces(&x, &u);
        let wf = arr::<5>(&case["vw_mps_dvwdh_per_s_cos_ns_nw_lift_n_drag_n"]);
        assert_close(wf[0], f.wind_mps, 1e-9, 1e-12, "V_w");
        assert_close(wf[1], f.wind_gradient_per_s, 1e-9, 1e-12, "dV_w/dh");
        assert_close(wf[3], f.lift_n, 1e-9, 1e-12, "L");
        assert_close(wf[4], f.drag_n, 1e-9, 1e-12, "D");
    }
}

#[test]
fn rk4_rollout_matches_reference() {
    let r = fixture_json("model_reference.json");
    let sun = arr::<3>(&r["environment"]["sun_dir"]);
    let i1 = r["environment"]["I1_w"].as_f64().unwrap();
    let m = paper_model();
    let x0 = State::from_array([18.0, 0.0, 0.0, 12.0, 0.0, 0.0]);
    let u = Control::from_array([40f64.to_radians(), 0.6, 3.0]);
    let (x, e) = integrate_interval_f64(&m, &x0, &u, 9.0, 100, sun, i1);
    let want = arr::<6>(&r["rk4_rollout"]["state_final"]);
    let got = x.to_array();
    for i in 0..6 {
        assert_close(want[i], got[i], 1e-8, 1e-9, &format!("state[{i}]"));
    }
    let we = arr::<4>(&r["rk4_rollout"]["e_sun_j_e_thrust_j_e_wind_j_e_drag_j"]);
    let ge = e.to_array();
    for i in 0..4 {
        assert_close(we[i], ge[i], 1e-8, 1e-9, &format!("energy[{i}]"));
    }
}

#[test]
fn paper_sun_model_matches_reference() {
    let r = fixture_json("model_reference.json");
    let s = paper_sun(45.0, 180.0, 18.0);
    let want = arr::<3>(&r["environment"]["sun_dir"]);
    // Paper frame for wind from the north: x = south, y = east.
    let got = s.dir_wind_frame(0.0);
    for i in 0..3 {
        assert_close(want[i], got[i], 1e-9, 1e-12, &format!("sun_dir[{i}]"));
    }
    for row in r["paper_sun_model"].as_array().unwrap() {
        let nd = row["nd"].as_f64().unwrap();
        let hour = row["hour"].as_f64().unwrap();
        let s = paper_sun(45.0, nd, hour);
        let label = format!("nd {nd} hour {hour}");
        assert_close(
            row["I0"].as_f64().unwrap(),
            s.irradiance_w_m2,
            1e-9,
            1e-9,
            &label,
        );
        assert_close(
            row["beta_deg"].as_f64().unwrap(),
            s.elevation_rad().to_degrees(),
            1e-9,
            1e-7,
            &label,
        );
        let got = s.dir_wind_frame(0.0);
        let want = arr::<3>(&row["n_s"]);
        for i in 0..3 {
            assert_close(want[i], got[i], 1e-9, 1e-9, &format!("{label} n_s[{i}]"));
        }
        let a = Aircraft::paper();
        assert_close(
            row["I1_table1"].as_f64().unwrap(),
            a.solar.i1_w(s.irradiance_w_m2, a.wing_area_m2),
            1e-9,
            1e-9,
            &label,
        );
    }
}
