//! The cycle optimiser: re-integration, energy bookkeeping, the
//! no-wind/no-sun steady turn, DS better than no DS, independent KKT check, and the CLI.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::needless_range_loop
)]

mod common;

use dynsoar::config::{aircraft, environment, problem_from_files};
use dynsoar::optim::transcription::Transcription;
use dynsoar::optim::*;
use dynsoar::physics::integrate::integrate_interval_f64;
use dynsoar::physics::sun::Sun;
use dynsoar::physics::wind::{WindField, WindProfile};
use std::sync::OnceLock;

const M: usize = 100;

fn dusk_problem(nodes: usize) -> CycleProblem {
    let ac = aircraft::load_or_default(None).unwrap();
    let env = environment::load_or_default(None).unwrap();
    let mut ocp = OcpSettings::for_aircraft(&ac.aircraft());
    ocp.nodes = nodes;
    problem_from_files(&ac, &env, ocp)
}

fn single() -> SqpSettings {
    SqpSettings {
        multistart: false,
        threads: 1,
        ..SqpSettings::default()
    }
}

/// The dusk case solved once for several tests.
fn dusk() -> &'static (CycleProblem, CycleSolution) {
    static S: OnceLock<(CycleProblem, CycleSolution)> = OnceLock::new();
    S.get_or_init(|| {
        let p = dusk_problem(M);
        let s = solve_cycle(&p, &single(), None).unwrap();
        (p, s)
    })
}

#[test]
fn fine_reintegration_closes_the_cycle_and_reproduces_the_energies() {
    let (p, s) = dusk();
    assert!(s.converged, "status {:?}", s.status);
    // Fine RK4: 40 steps per interval instead of the transcription's 3.
    let dt = s.tf_s / M as f64;
    let mut x = s.states[0];
    let mut e = [0.0; 4];
    for k in 0..M {
        let (xn, ek) =
            integrate_interval_f64(&p.model, &x, &s.controls[k], dt, 40, p.sun_dir, p.i1_w);
        x = xn;
        for (a, b) in e.iter_mut().zip(ek.to_array()) {
            *a += b;
        }
    }
    let x0 = s.states[0].to_array();
    let xf = x.to_array();
    for i in 0..6 {
        let target = if i == 1 {
            x0[i] + s.turn_sign * std::f64::consts::TAU
        } else {
            x0[i]
        };
        assert!(
            (xf[i] - target).abs() < 1e-3,
            "periodicity residual of state {i}: {} vs {}",
            xf[i],
            target
        );
    }
    let rep = s.energy.to_array();
    for i in 0..4 {
        let tol = 1e-3 * rep[i].abs().max(1.0);
        assert!(
            (e[i] - rep[i]).abs() < tol,
            "energy {i}: fine {} vs reported {}",
            e[i],
            rep[i]
        );
    }
}

#[test]
fn energy_bookkeeping_per_cycle() {
    let (_, s) = dusk();
    let e = &s.energy;
    // Periodic mechanical energy: E_wind - E_D + E_T = 0 (eq. 15).
    assert!(
        e.mechanical_j().abs() < 1e-3 * e.drag_j,
        "E_wind - E_D + E_T = {} J (E_D {} J)",
        e.mechanical_j(),
        e.drag_j
    );
    assert!(s.energy_closure_j.abs() < 1e-3 * e.drag_j);
    // Eq. 8.
    assert!((s.e_sp_j() - (e.sun_j - e.thrust_j)).abs() < 1e-9);
    assert!((s.avg_net_power_w - s.e_sp_j() / s.tf_s).abs() < 1e-9);
    // The clearance of eq. 36 holds and the wind did work.
    assert!(
        s.min_clearance_m >= s.h_min_m - 1e-3,
        "{}",
        s.min_clearance_m
    );
    assert!(e.wind_j > 0.0, "E_wind = {}", e.wind_j);
}

/// Closed form of the minimum-power steady level turn that closes one full circle within
/// `tf_max`: `P(V) = q S C_D0 V + K W^2 (1 + tan^2 mu) V / (q S)`, `tan mu = 2 pi V / (g t_f)`,
/// minimised over `V >= V_min` (golden section on the closed form).
fn steady_turn_power_w(p: &CycleProblem) -> f64 {
    let a = &p.model.aircraft;
    let g = p.model.g_mps2;
    let w = a.mass_kg * g;
    let tf = p.ocp.tf_max_s;
    let power = |v: f64| {
        let qs = 0.5 * p.model.rho_kg_m3 * a.wing_area_m2 * v * v;
        let tan_mu = std::f64::consts::TAU * v / (g * tf);
        let lift = w * (1.0 + tan_mu * tan_mu).sqrt();
        let cl = lift / qs;
        (qs * (a.cd0 + a.k_d * cl * cl)) * v
    };
    let (mut lo, mut hi) = (p.ocp.v_min_mps, 30.0);
    let r = 0.618_033_988_75;
    for _ in 0..200 {
        let m1 = hi - r * (hi - lo);
        let m2 = lo + r * (hi - lo);
        if power(m1) < power(m2) {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    power(0.5 * (lo + hi))
}

#[test]
fn no_wind_no_sun_gives_the_minimum_power_steady_level_turn() {
    let ac = aircraft::load_or_default(None).unwrap();
    let mut ocp = OcpSettings::for_aircraft(&ac.aircraft());
    ocp.nodes = 30;
    let p = problem_with_sun(
        ac.aircraft(),
        WindField::new(WindProfile::Calm),
        &Sun::NONE,
        1.0,
        ocp,
    );
    assert_eq!(p.i1_w, 0.0);
    // The height is a free direction here (no wind): a case that needs `t_f` kept out of
    // the per-block Hessian clipping to converge.
    let s = solve_cycle(&p, &single(), None).unwrap();
    println!(
        "status {:?} after {} iterations, KKT {:.1e}",
        s.status, s.iterations, s.kkt_residual
    );
    assert!(s.converged, "status {:?}", s.status);
    assert!(s.feas_residual < 1e-5, "violation {}", s.feas_residual);
    let p_turn = steady_turn_power_w(&p);
    let p_opt = -s.avg_net_power_w;
    println!(
        "steady turn {p_turn:.3} W, optimiser {p_opt:.3} W, t_f {:.2} s",
        s.tf_s
    );
    common::assert_close(
        p_turn,
        p_opt,
        0.015,
        0.0,
        "average thrust power vs steady turn",
    );
    // Nearly steady speed. (The height may drift within the cycle: with no wind it is a free
    // direction and a gently tilted circle costs within 1 % of the level turn.)
    let hs: Vec<f64> = s.states.iter().map(|x| x.h_m).collect();
    let vs: Vec<f64> = s.states.iter().map(|x| x.v_mps).collect();
    let span = |v: &[f64]| {
        v.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - v.iter().copied().fold(f64::INFINITY, f64::min)
    };
    println!("h span {:.2} m, V span {:.2} m/s", span(&hs), span(&vs));
    assert!(span(&vs) < 1.0, "V span {}", span(&vs));
}

#[test]
fn dynamic_soaring_beats_no_wind_in_the_same_sun() {
    // Both with the multistart: each case is multimodal (docs/paper-notes.md).
    let p = dusk_problem(30);
    let multi = SqpSettings::default();
    let s = solve_cycle(&p, &multi, None).unwrap();
    let s0 = solve_cycle(&p.without_wind(), &multi, None).unwrap();
    assert!(s.converged, "{:?}", s.status);
    assert!(s0.converged, "{:?}", s0.status);
    println!(
        "DS {:.2} W (E_sp {:.1} J, E_wind {:.1} J)  no DS {:.2} W (E_sp {:.1} J)",
        s.avg_net_power_w,
        s.e_sp_j(),
        s.energy.wind_j,
        s0.avg_net_power_w,
        s0.e_sp_j()
    );
    assert!(s.avg_net_power_w > s0.avg_net_power_w + 1.0);
    assert!(s0.energy.wind_j.abs() < 1e-6);
}

/// The QP counters the bench reports: every SQP iteration solves at least one QP (and the
/// converged one a last QP for its KKT test), every QP at least one interior-point iteration,
/// and the time in Clarabel is part of the solve's.
#[test]
fn qp_counters_are_consistent() {
    let (_, s) = dusk();
    assert!(s.converged, "status {:?}", s.status);
    assert!(
        s.qps > s.iterations,
        "{} QPs for {} iterations",
        s.qps,
        s.iterations
    );
    assert!(
        s.qp_iterations >= s.qps,
        "{} IPM iterations",
        s.qp_iterations
    );
    assert!(
        s.qp_ms > 0.0 && s.qp_ms <= s.solve_ms,
        "{} of {} ms",
        s.qp_ms,
        s.solve_ms
    );
}

#[test]
fn kkt_conditions_hold_independently_of_the_solver_report() {
    let (p, s) = dusk();
    let tr = Transcription::new(p, s.turn_sign);
    let z = tr.pack(s).unwrap();
    let mu = &s.multipliers;
    assert_eq!(mu.eq.len(), tr.n_eq());
    assert_eq!(mu.ineq.len(), tr.n_ineq());
    // Primal feasibility (scaled rows) by direct evaluation.
    let (_, c, g) = tr.eval(&z);
    let viol = tr.violation(&z, &c, &g);
    assert!(viol < 1e-5, "violation {viol}");
    // Dual feasibility and complementarity.
    let minl = mu
        .ineq
        .iter()
        .chain(&mu.lower)
        .chain(&mu.upper)
        .fold(0.0f64, |m, v| m.min(*v));
    assert!(minl > -1e-6, "negative inequality multiplier {minl}");
    let mult_inf = mu
        .eq
        .iter()
        .chain(&mu.ineq)
        .chain(&mu.lower)
        .chain(&mu.upper)
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let s_d = (mult_inf / 100.0).max(1.0);
    let mut comp = 0.0f64;
    for (l, gi) in mu.ineq.iter().zip(&g) {
        comp = comp.max((l * gi).abs());
    }
    for j in 0..tr.n() {
        if tr.lb[j].is_finite() {
            comp = comp.max((mu.lower[j] * (z[j] - tr.lb[j]) / tr.scale[j]).abs());
        }
        if tr.ub[j].is_finite() {
            comp = comp.max((mu.upper[j] * (tr.ub[j] - z[j]) / tr.scale[j]).abs());
        }
    }
    assert!(comp / s_d < 5e-3, "complementarity {comp}");
    // Stationarity of the Lagrangian by central differences in scaled variables.
    let mut worst = 0.0f64;
    let mut zp = z.clone();
    for j in 0..tr.n() {
        let h = 1e-6 * tr.scale[j];
        zp[j] = z[j] + h;
        let lp = tr.lagrangian(&zp, mu);
        zp[j] = z[j] - h;
        let lm = tr.lagrangian(&zp, mu);
        zp[j] = z[j];
        let grad_scaled = (lp - lm) / (2.0 * h) * tr.scale[j];
        worst = worst.max(grad_scaled.abs());
    }
    println!("independent KKT: stationarity {worst:.2e} (s_d {s_d:.1}), complementarity {comp:.2e}, violation {viol:.1e}");
    assert!(worst / s_d < 5e-3, "stationarity {worst} (s_d {s_d})");
}

/// A warm start from the M = 100 dusk cycle, re-meshed to M = 30 and under a 0.5 m/s
/// stronger wind, converges without fallbacks to a cycle near the one it started from and at
/// least as good as the default start's. The iteration count is not asserted: how many
/// iterations a start takes depends on the local optimum it reaches (measured: the warm start
/// ends 6-9 W above the cold one, in more iterations; `dynsoar bench optimizer` reports warm
/// and cold times).
#[test]
fn warm_start_from_another_node_count_and_a_changed_wind() {
    let (_, s) = dusk();
    let p2 = dusk_problem(30).with_wind_scaled(8.5 / 8.0);
    let w = solve_cycle(&p2, &single(), Some(s)).unwrap();
    let c = solve_cycle(&p2, &single(), None).unwrap();
    println!(
        "warm: {} iterations, {:.2} W, t_f {:.2} s; cold: {} iterations, {:.2} W, t_f {:.2} s; previous {:.2} W, t_f {:.2} s",
        w.iterations, w.avg_net_power_w, w.tf_s, c.iterations, c.avg_net_power_w, c.tf_s, s.avg_net_power_w, s.tf_s
    );
    assert!(w.converged, "{:?}", w.status);
    assert_eq!(w.controls.len(), 30);
    assert_eq!(w.starts.len(), 1, "the warm start needed no fallback");
    assert!(
        w.avg_net_power_w >= c.avg_net_power_w - 0.5,
        "warm {} W, cold {} W",
        w.avg_net_power_w,
        c.avg_net_power_w
    );
    assert!((w.tf_s - s.tf_s).abs() < 0.25 * s.tf_s);
}

#[test]
fn cli_json_has_the_keys_and_consistent_energies() {
    let dir = std::env::temp_dir().join(format!("dynsoar_optim_cli_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("c.csv");
    let png = dir.join("c.png");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dynsoar"))
        .args([
            "optimize",
            "--json",
            "--nodes",
            "24",
            "--single-start",
            "--csv",
        ])
        .arg(&csv)
        .arg("--plot")
        .arg(&png)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("h_floor_m"),
        "the shipped files warn about the wind floor"
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for k in [
        "converged",
        "status",
        "tf_s",
        "avg_net_power_w",
        "e_sp_j",
        "e_sun_j",
        "e_thrust_j",
        "e_wind_j",
        "e_drag_j",
        "p_thrust_max_w",
        "solve_ms",
        "qp_ms",
        "qps",
        "qp_iterations",
        "iterations",
        "sun_dir",
        "frame",
        "trajectory",
    ] {
        assert!(v.get(k).is_some(), "missing {k}");
    }
    let f = |k: &str| v[k].as_f64().unwrap();
    assert!((f("e_sp_j") - (f("e_sun_j") - f("e_thrust_j"))).abs() < 1e-6);
    let t = &v["trajectory"];
    for (k, n) in [
        ("t_s", 25),
        ("v_mps", 25),
        ("psi_rad", 25),
        ("gamma_rad", 25),
        ("h_m", 25),
        ("x_m", 25),
        ("y_m", 25),
        ("mu_rad", 24),
        ("cl", 24),
        ("thrust_n", 24),
    ] {
        assert_eq!(t[k].as_array().unwrap().len(), n, "{k}");
    }
    let sd: Vec<f64> = v["sun_dir"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!((sd.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-9);
    assert!(std::fs::read_to_string(&csv).unwrap().lines().count() == 26);
    assert!(std::fs::metadata(&png).unwrap().len() > 10_000);
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_dynsoar"))
        .args(["optimize", "--nodes", "3"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Total variation of one control over the cycle (cyclic).
fn total_variation(
    s: &CycleSolution,
    f: impl Fn(&dynsoar::physics::dynamics::Control<f64>) -> f64,
) -> f64 {
    let m = s.controls.len();
    (0..m)
        .map(|k| (f(&s.controls[(k + 1) % m]) - f(&s.controls[k])).abs())
        .sum()
}

#[test]
fn the_control_smoothness_penalty_smooths_the_plan_and_stays_periodic() {
    let (_, rough) = dusk();
    let mut p = dusk_problem(M);
    p.ocp.control_rate_weight_w = 10.0;
    let s = solve_cycle(&p, &single(), None).unwrap();
    assert!(s.converged, "status {:?}", s.status);
    assert!(s.feas_residual < 1e-5, "violation {}", s.feas_residual);
    let (cl0, cl1) = (
        total_variation(rough, |u| u.cl),
        total_variation(&s, |u| u.cl),
    );
    let (mu0, mu1) = (
        total_variation(rough, |u| u.mu_rad),
        total_variation(&s, |u| u.mu_rad),
    );
    println!(
        "TV C_L {cl0:.2} -> {cl1:.2}, TV mu {mu0:.2} -> {mu1:.2} rad, P {:.2} -> {:.2} W",
        rough.avg_net_power_w, s.avg_net_power_w
    );
    assert!(cl1 < 0.5 * cl0, "C_L variation {cl0} -> {cl1}");
    assert!(mu1 < 0.5 * mu0, "bank variation {mu0} -> {mu1}");
    // The penalty is paid in power: the smooth cycle harvests less than the rough one but
    // still harvests (energy bookkeeping closes as for any solution).
    assert!(s.avg_net_power_w < rough.avg_net_power_w + 0.5);
    assert!(s.avg_net_power_w > 0.0);
}

#[test]
fn cli_warns_when_the_wind_floor_is_not_below_the_clearance() {
    // The shipped floor is 0.25 m: a clearance of 0.25 m puts the C1 continuation on it.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dynsoar"))
        .args([
            "optimize",
            "--json",
            "--nodes",
            "8",
            "--single-start",
            "--h-min",
            "0.25",
            "--time-limit",
            "0.5",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("warning: wind.h_floor_m 0.25 m is not below h_min 0.25 m"),
        "stderr: {err}"
    );
}

/// `dynsoar bench optimizer --robustness N` reports the convergence rate, how the default
/// start alone ended when it did not converge, and the means over the converged cases; the
/// counts it prints agree with each other.
#[test]
fn robustness_report_counts_agree() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_dynsoar"))
        .args([
            "bench",
            "optimizer",
            "--robustness",
            "4",
            "--robustness-nodes",
            "12",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text
        .lines()
        .find(|l| l.starts_with("robustness: "))
        .unwrap_or_else(|| panic!("no summary in {text}"));
    // "robustness: K/4 converged (..; F/4 from the default start alone, ..."
    let num = |s: &str| s.trim().parse::<usize>().unwrap();
    let ok = num(line["robustness: ".len()..].split('/').next().unwrap());
    let first = num(line.split("; ").nth(1).unwrap().split('/').next().unwrap());
    assert!(first <= ok && ok <= 4, "{line}");
    let rescued = text
        .lines()
        .filter(|l| l.contains("rescued by a fallback"))
        .count();
    let failed = text
        .lines()
        .filter(|l| l.contains("not converged:"))
        .count();
    assert_eq!(rescued, ok - first, "{text}");
    assert_eq!(failed, 4 - ok, "{text}");
    if ok > 0 {
        assert!(
            text.contains("over the converged cases: mean P_avg"),
            "{text}"
        );
    }
    if first < 4 {
        assert!(text.contains("the default start alone ended: "), "{text}");
    }
}
