//! Exact (dual-number) derivatives of the shooting intervals against central differences on
//! random points (property test): the Jacobian of (end state, objective) and the Hessian of the
//! stage Lagrangian.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::needless_range_loop
)]

use dynsoar::config::{aircraft, environment, problem_from_files};
use dynsoar::optim::transcription::{Transcription, NW, STATE_SCALE};
use dynsoar::optim::*;
use proptest::prelude::*;

fn noon_problem() -> CycleProblem {
    let ac = aircraft::load_or_default(None).unwrap();
    let mut env = environment::load_or_default(None).unwrap();
    // Noon: the sun is high, so moderate attitudes keep the panel lit (no max(0, .) kink).
    env.site.solar_time_h = 12.0;
    let mut ocp = OcpSettings::for_aircraft(&ac.aircraft());
    ocp.nodes = 40;
    problem_from_files(&ac, &env, ocp)
}

fn arb_w() -> impl Strategy<Value = [f64; NW]> {
    (
        (
            9.0..30.0f64,
            -3.0..3.0f64,
            -0.3..0.3f64,
            1.0..40.0f64,
            -50.0..50.0f64,
        ),
        (
            -50.0..50.0f64,
            -0.5..0.5f64,
            0.5..2.0f64,
            0.0..30.0f64,
            5.0..30.0f64,
        ),
    )
        .prop_map(|((v, p, g, h, x), (y, mu, load, t, tf))| {
            // C_L around the trim value (load factor 0.5-2), as flown cycles have.
            let cl_trim = 2.0 * 5.443 * 9.81 / (1.225 * 0.957 * v * v);
            let cl = (load * cl_trim).clamp(0.05, 1.5);
            [v, p, g, h, x, y, mu, cl, t, tf]
        })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn jacobian_matches_central_differences(w in arb_w()) {
        let p = noon_problem();
        let tr = Transcription::new(&p, 1.0);
        let ev = tr.stage_jac(&w);
        for j in 0..NW {
            let h = 1e-6 * w[j].abs().max(1.0);
            let mut wp = w;
            let mut wm = w;
            wp[j] += h;
            wm[j] -= h;
            let (xp, _, op) = tr.stage_f64(&wp);
            let (xm, _, om) = tr.stage_f64(&wm);
            for i in 0..6 {
                let fd = (xp[i] - xm[i]) / (2.0 * h);
                let tol = 1e-5 * (1.0 + fd.abs().max(ev.jac[i][j].abs()));
                prop_assert!((fd - ev.jac[i][j]).abs() < tol,
                    "dF{}/dw{}: dual {} fd {}", i, j, ev.jac[i][j], fd);
            }
            let fd = (op - om) / (2.0 * h);
            prop_assert!((fd - ev.obj_grad[j]).abs() < 1e-5 * (1.0 + fd.abs()),
                "df/dw{}: dual {} fd {}", j, ev.obj_grad[j], fd);
        }
    }

    #[test]
    fn lagrangian_hessian_matches_differences_of_the_gradient(
        w in arb_w(),
        y in proptest::array::uniform6(-5.0..5.0f64),
    ) {
        let p = noon_problem();
        let tr = Transcription::new(&p, 1.0);
        let ev = tr.stage_hess(&w, &y);
        let hess = ev.hess.unwrap();
        // Gradient of f_k - sum_i y_i F_i / D_i from the exact Jacobian.
        let grad = |w: &[f64; NW]| {
            let e = tr.stage_jac(w);
            let mut g = e.obj_grad;
            for i in 0..6 {
                for j in 0..NW {
                    g[j] -= y[i] / STATE_SCALE[i] * e.jac[i][j];
                }
            }
            g
        };
        // The dual Jacobian agrees with the second-order one.
        let e1 = tr.stage_jac(&w);
        for i in 0..6 {
            for j in 0..NW {
                prop_assert!((e1.jac[i][j] - ev.jac[i][j]).abs() < 1e-9 * (1.0 + e1.jac[i][j].abs()));
            }
        }
        for j in 0..NW {
            let h = 1e-5 * w[j].abs().max(1.0);
            let mut wp = w;
            let mut wm = w;
            wp[j] += h;
            wm[j] -= h;
            let gp = grad(&wp);
            let gm = grad(&wm);
            for r in 0..NW {
                let fd = (gp[r] - gm[r]) / (2.0 * h);
                let tol = 1e-4 * (1.0 + fd.abs().max(hess[r][j].abs()));
                prop_assert!((fd - hess[r][j]).abs() < tol,
                    "H[{}][{}]: dual {} fd {}", r, j, hess[r][j], fd);
            }
        }
    }

    #[test]
    fn difference_curvature_matches_the_second_order_duals(w in arb_w()) {
        // The SQP's second derivatives (forward differences of the exact Jacobian) against
        // the exact second-order dual ones, for every end-state component and the objective.
        let p = noon_problem();
        let tr = Transcription::new(&p, 1.0);
        let (ev_fd, fd) = tr.stage_curvature_fd(&w);
        let (ev, ex) = tr.stage_curvature(&w);
        for i in 0..6 {
            prop_assert_eq!(ev_fd.x_end[i], ev.x_end[i]);
            let size = ex.outputs[i].iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
            for r in 0..NW {
                for c in 0..NW {
                    let (a, b) = (fd.outputs[i][r][c], ex.outputs[i][r][c]);
                    prop_assert!((a - b).abs() <= 1e-5 * (1.0 + size),
                        "d2F{}/dw{}dw{}: differences {} duals {}", i, r, c, a, b);
                }
            }
        }
        let size = ex.objective.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        for r in 0..NW {
            for c in 0..NW {
                let (a, b) = (fd.objective[r][c], ex.objective[r][c]);
                prop_assert!((a - b).abs() <= 1e-5 * (1.0 + size),
                    "d2f/dw{}dw{}: differences {} duals {}", r, c, a, b);
            }
        }
    }
}
