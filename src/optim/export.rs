//! Export of one transcribed cycle problem (eqs. 33-36) as self-contained JSON, so that the
//! exact same multiple-shooting NLP can be rebuilt by another tool (the IPOPT peer
//! `tools/ipopt_peer.py`) and solved from the exact same initial point.
//!
//! The document (`format = "dynsoar-ocp"`, `version = 1`) holds:
//! - `model`: `aircraft` (the [`crate::physics::dynamics::Aircraft`] fields, SI, including the
//!   solar chain `solar.{eta_sc, eta_asc, eta_m, eta_t}`), `wind` (the
//!   [`crate::physics::wind::WindField`]: `profile.model` is `power_law` (eq. 1, `v_ref_mps`,
//!   `h_ref_m`, `exponent`), `log` (`v_ref_mps`, `h_ref_m`, `roughness_m`) or `calm`; `from_rad`;
//!   `h_floor_m`, below which the profile is continued by the C1 quadratic `a h + c h^2`, and
//!   at or below `h = 0` the speed is 0 with gradient `a`; the floor used is
//!   `max(h_floor_m, 1e-3)`), `rho_kg_m3`, `g_mps2`;
//! - `sun`: `sun_dir` (unit vector, wind-aligned paper frame), `i1_w` (eq. 22), and the
//!   solar-power rule (eqs. 5, 22-24: `P_sun = I_1 max(0, n_w . n_s)` when `I_1 > 0` and
//!   `n_s3 > 0`, else 0; wing normal of eq. 23);
//! - `ocp`: nodes `M`, RK4 `substeps`, bounds, `h_min_m`, `objective` (`avg_power` /
//!   `cycle_energy`), `free_heading`, `turn_sign`;
//! - `transcription`: the variable layout (`z = [x_0, u_0, ..., x_{M-1}, u_{M-1}, x_M, t_f]`,
//!   `n = 9 M + 7`), the variable scales `scale` and bounds `lb`/`ub` (`null` = unbounded), the
//!   row scales, the objective scales, the thrust regularisation weight, the
//!   control-smoothness coefficients ([`Transcription::rate_coefs`]), the row order;
//! - `z0`: the default single-start initial point ([`super::guess::default_starts`] with
//!   `multistart = false`, then [`super::guess::circle`]);
//! - `reference`: the Rust values of [`Transcription::eval`] (scaled objective `f`, equality
//!   rows `c`, inequality rows `g`, their norms, the energy totals) at `z0` and at a
//!   deterministic perturbation `z1` of it, so the rebuilt model can be checked against this
//!   one before any comparison is trusted.

use super::guess::{circle, default_starts};
use super::transcription::{Transcription, ENERGY_SCALE_J, POWER_SCALE_W, STATE_SCALE};
use super::{CycleProblem, Objective};
use serde_json::{json, Value};

/// Version of the exported document.
pub const EXPORT_VERSION: u32 = 1;

/// Top-level keys every export carries (documented in the module docs).
pub const EXPORT_KEYS: [&str; 8] = [
    "format",
    "version",
    "model",
    "sun",
    "ocp",
    "transcription",
    "z0",
    "reference",
];

/// A finite value as a JSON number, an infinite bound as `null`.
fn bound(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

fn two_norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The Rust evaluation of the transcription at `z` (see the module docs, `reference`).
fn reference_at(tr: &Transcription, label: &str, z: &[f64]) -> Value {
    let (f, c, g) = tr.eval(z);
    let e = tr.energy_totals(z);
    json!({
        "label": label,
        "z": z,
        "f": f,
        "c": c,
        "g": g,
        "c_inf": inf_norm(&c),
        "c_2": two_norm(&c),
        "g_inf": inf_norm(&g),
        "g_2": two_norm(&g),
        "energy_j": {"sun": e.sun_j, "thrust": e.thrust_j, "wind": e.wind_j, "drag": e.drag_j},
        "violation": tr.violation(z, &c, &g),
    })
}

/// A deterministic perturbation of `z0` (a few per cent of each variable's scale, clamped
/// into the bounds) that leaves the symmetric circle so every term of eq. 7 is exercised.
fn perturbed(tr: &Transcription, z0: &[f64]) -> Vec<f64> {
    z0.iter()
        .enumerate()
        .map(|(j, &v)| {
            let w = v + 0.03 * tr.scale[j] * (1.7 * j as f64 + 0.3).sin();
            // max/min rather than clamp: no panic even for inconsistent bounds.
            w.max(tr.lb[j]).min(tr.ub[j])
        })
        .collect()
}

/// Everything needed to rebuild the transcription of `problem` with turn sign `turn_sign`
/// (`>= 0`: psi increasing) elsewhere, with the default single-start initial point and the
/// Rust model's values there (see the module docs for the keys).
pub fn export_ocp(problem: &CycleProblem, turn_sign: f64) -> Value {
    let s = if turn_sign < 0.0 { -1.0 } else { 1.0 };
    let tr = Transcription::new(problem, s);
    let mut start = default_starts(problem, false)
        .into_iter()
        .next()
        .unwrap_or_else(|| super::guess::Start {
            label: "tilted".into(),
            turn_sign: s,
            v_mps: 1.25 * super::guess::v_min_power_mps(problem),
            bank_rad: 35f64.to_radians(),
            h_mid_m: problem.ocp.h_min_m + 5.0,
            tilt_m: 0.0,
        });
    start.turn_sign = s;
    let z0 = circle(&tr, &start);
    let z1 = perturbed(&tr, &z0);
    let o = &problem.ocp;
    let m = &problem.model;
    json!({
        "format": "dynsoar-ocp",
        "version": EXPORT_VERSION,
        "frame": "wind-aligned paper frame of eq. 7: x downwind, y left of downwind, h up (m); psi from +y toward +x",
        "model": {
            "aircraft": serde_json::to_value(m.aircraft).unwrap_or(Value::Null),
            "wind": serde_json::to_value(m.wind).unwrap_or(Value::Null),
            "wind_floor_min_m": 1e-3,
            "rho_kg_m3": m.rho_kg_m3,
            "g_mps2": m.g_mps2,
        },
        "sun": {
            "sun_dir": problem.sun_dir,
            "i1_w": problem.i1_w,
            "rule": "P_sun = i1_w * max(0, n_w . sun_dir) if i1_w > 0 and sun_dir[2] > 0 else 0; n_w = [sin mu cos psi - sin gamma cos mu sin psi, -sin mu sin psi - sin gamma cos mu cos psi, cos mu cos gamma] (eq. 23)",
        },
        "ocp": {
            "nodes": o.nodes,
            "substeps": tr.substeps,
            "h_min_m": o.h_min_m,
            "tf_min_s": o.tf_min_s,
            "tf_max_s": o.tf_max_s,
            "objective": match o.objective {
                Objective::AvgPower => "avg_power",
                Objective::CycleEnergy => "cycle_energy",
            },
            "free_heading": o.free_heading,
            "thrust_max_n": o.thrust_max_n,
            "v_min_mps": o.v_min_mps,
            "v_max_mps": o.v_max_mps,
            "h_max_m": o.h_max_m,
            "gamma_max_rad": o.gamma_max_rad,
            "bank_max_rad": m.aircraft.bank_max_rad,
            "cl_max": m.aircraft.cl_max,
            "turn_sign": tr.turn_sign,
        },
        "transcription": {
            "n": tr.n(),
            "layout": "z = [x_0, u_0, x_1, u_1, ..., x_{M-1}, u_{M-1}, x_M, t_f]; x = [V, psi, gamma, h, x, y] at 9k..9k+6, u = [mu, C_L, T] at 9k+6..9k+9, t_f at 9M+6",
            "scale": tr.scale,
            "lb": tr.lb.iter().map(|&v| bound(v)).collect::<Vec<_>>(),
            "ub": tr.ub.iter().map(|&v| bound(v)).collect::<Vec<_>>(),
            "state_scale": STATE_SCALE,
            "power_scale_w": POWER_SCALE_W,
            "energy_scale_j": ENERGY_SCALE_J,
            "thrust_reg": tr.thrust_reg,
            "thrust_reg_scale_n": o.thrust_max_n.max(1.0),
            "control_rate_weight_w": o.control_rate_weight_w,
            "rate_coefs": tr.rate_coefs(),
            "n_eq": tr.n_eq(),
            "n_ineq": tr.n_ineq(),
            "objective_rule": "f = sum_k f_k, f_k = -(E_sp,k / t_f) / power_scale_w (avg_power) or -E_sp,k / energy_scale_j (cycle_energy), plus thrust_reg / M * (T_k / thrust_reg_scale_n)^2; plus the control-smoothness penalty sum_k sum_j rate_coefs[j] ((u_{(k+1) mod M, j} - u_{k, j}) / scale_u_j)^2 (zero when control_rate_weight_w = 0); E_sp,k = E_sun,k - E_T,k over interval k (RK4 of the augmented eq. 7 with substeps steps of t_f / (M substeps))",
            "eq_rows": "1. defects (x_{k+1} - F(x_k, u_k, t_f)) / state_scale, 6M rows; 2. periodicity (x_M - x_0) / state_scale for V, gamma, h, x, y, then (psi_M - psi_0 - turn_sign 2 pi) / state_scale[1]; 3. x_0 / state_scale[4], y_0 / state_scale[5], psi_0 / state_scale[1]",
            "ineq_rows": "g >= 0: 1. unless free_heading: turn_sign (psi_{k+1} - psi_k) / state_scale[1], M rows; 2. for k, for j in (k, k+1): (h_j + b/2 sin mu_k - h_min) / state_scale[3], (h_j - b/2 sin mu_k - h_min) / state_scale[3]; 3. for k: (h_mid,k + b/2 sin mu_k - h_min) / state_scale[3], (h_mid,k - b/2 sin mu_k - h_min) / state_scale[3], h_mid,k = (h_k + h_{k+1}) / 2 + t_f / (8 M) (V_k sin gamma_k - V_{k+1} sin gamma_{k+1})",
        },
        "start": {
            "label": start.label,
            "v_mps": start.v_mps,
            "bank_rad": start.bank_rad,
            "h_mid_m": start.h_mid_m,
            "tilt_m": start.tilt_m,
        },
        "z0": z0,
        "reference": [reference_at(&tr, "z0", &z0), reference_at(&tr, "z1 (perturbed z0)", &z1)],
    })
}
