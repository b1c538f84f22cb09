//! Initial guesses: banked circles sized from the aircraft and the wind, flat or tilted
//! (climbing into the wind, diving downwind), both turn senses; and resampling of a previous
//! solution (warm start, also from another node count).

use super::transcription::Transcription;
use super::{CycleProblem, CycleSolution, OptimError};
use std::f64::consts::TAU;

/// One initial guess of the multistart.
#[derive(Clone, Debug)]
pub struct Start {
    /// Name shown in reports.
    pub label: String,
    /// Turn sign `s`.
    pub turn_sign: f64,
    /// Airspeed at the circle's mean height, m/s.
    pub v_mps: f64,
    /// Bank angle, rad (magnitude).
    pub bank_rad: f64,
    /// Mean height, m.
    pub h_mid_m: f64,
    /// Height amplitude of the tilt, m (0 = flat).
    pub tilt_m: f64,
}

/// Speed of minimum power in level flight, `sqrt(2 m g / (rho S)) (K_D / (3 C_D0))^(1/4)`.
pub fn v_min_power_mps(problem: &CycleProblem) -> f64 {
    let a = &problem.model.aircraft;
    let w = a.mass_kg * problem.model.g_mps2;
    let q = 2.0 * w / (problem.model.rho_kg_m3 * a.wing_area_m2);
    q.sqrt() * (a.k_d / (3.0 * a.cd0)).powf(0.25)
}

/// The default starts: both senses; a flat circle at moderate bank and tilted circles whose
/// height swing is sized from the wind. `multistart == false`: one start (tilted, `s = +1`).
pub fn default_starts(problem: &CycleProblem, multistart: bool) -> Vec<Start> {
    let o = &problem.ocp;
    let a = &problem.model.aircraft;
    let vw = problem.model.wind.profile.v_ref_mps();
    let v_mp = v_min_power_mps(problem);
    let v0 = (v_mp * 1.25).max(o.v_min_mps * 1.3).min(o.v_max_mps * 0.8);
    let bank = 35f64.to_radians().min(0.8 * a.bank_max_rad);
    let h_low = o.h_min_m + 0.5 * a.wing_span_m * bank.sin() + 1.0;
    // Tilt: a swing that exchanges a fraction of the wind speed in airspeed.
    let tilt = (0.6 * vw * v0 / problem.model.g_mps2).clamp(1.0, 25.0);
    let flat = Start {
        label: String::new(),
        turn_sign: 1.0,
        v_mps: v0,
        bank_rad: bank,
        h_mid_m: h_low + 4.0,
        tilt_m: 0.0,
    };
    let tilted = Start {
        tilt_m: tilt,
        h_mid_m: h_low + tilt,
        ..flat.clone()
    };
    let wide = Start {
        tilt_m: 0.6 * tilt,
        h_mid_m: h_low + 0.6 * tilt,
        bank_rad: 0.75 * bank,
        v_mps: v0 * 1.15,
        ..flat.clone()
    };
    let mut out = Vec::new();
    let shapes: Vec<(&str, Start)> = if multistart {
        let _ = flat;
        vec![("tilted", tilted), ("wide", wide)]
    } else {
        vec![("tilted", tilted)]
    };
    let senses: &[f64] = if multistart { &[1.0, -1.0] } else { &[1.0] };
    for &s in senses {
        for (name, st) in &shapes {
            let mut st = st.clone();
            st.turn_sign = s;
            st.label = format!("{name} {}", if s > 0.0 { "+" } else { "-" });
            out.push(st);
        }
    }
    out
}

/// A circle (flat or tilted) as a full initial point `z` for the transcription.
pub fn circle(tr: &Transcription, st: &Start) -> Vec<f64> {
    let p = tr.problem;
    let a = &p.model.aircraft;
    let g = p.model.g_mps2;
    let m = tr.m;
    let s = tr.turn_sign;
    let v0 = st.v_mps;
    let radius = v0 * v0 / (g * st.bank_rad.tan().max(0.05));
    let tf = (TAU * radius / v0).clamp(p.ocp.tf_min_s, p.ocp.tf_max_s);
    let mut z = vec![0.0; tr.n()];
    let qs = 0.5 * p.model.rho_kg_m3 * a.wing_area_m2;
    for k in 0..=m {
        let psi = s * TAU * k as f64 / m as f64;
        // Climb while heading upwind (sin psi < 0): h = h_mid + s A cos(psi).
        let h = st.h_mid_m + s * st.tilt_m * psi.cos();
        let v = (v0 * v0 - 2.0 * g * (h - st.h_mid_m))
            .max(p.ocp.v_min_mps.powi(2))
            .sqrt();
        let gamma = (-st.tilt_m * psi.sin() / radius).clamp(-0.9, 0.9).asin();
        let i = tr.ix(k);
        z[i] = v;
        z[i + 1] = psi;
        z[i + 2] = gamma;
        z[i + 3] = h;
        z[i + 4] = s * radius * (1.0 - psi.cos());
        z[i + 5] = s * radius * psi.sin();
        if k < m {
            let mu = s * st.bank_rad;
            let cl = (a.mass_kg * g / (qs * v * v * st.bank_rad.cos())).clamp(0.05, a.cl_max);
            let drag = qs * v * v * (a.cd0 + a.k_d * cl * cl);
            let j = tr.iu(k);
            z[j] = mu;
            z[j + 1] = cl;
            z[j + 2] = drag.clamp(0.0, p.ocp.thrust_max_n);
        }
    }
    z[tr.itf()] = tf;
    z
}

/// Resample a previous solution onto the transcription's node count (linear in normalised
/// time, controls piecewise constant), with its own turn sign; `t_f` clamped to the bounds.
pub fn resample(tr: &Transcription, w: &CycleSolution) -> Result<Vec<f64>, OptimError> {
    let mw = w.controls.len();
    if w.states.len() != mw + 1 || mw == 0 {
        return Err(OptimError::Dimension(
            "warm start with inconsistent lengths".into(),
        ));
    }
    if !w.tf_s.is_finite() {
        return Err(OptimError::NonFinite);
    }
    let m = tr.m;
    let mut z = vec![0.0; tr.n()];
    for k in 0..=m {
        let tau = k as f64 / m as f64 * mw as f64;
        let j = (tau.floor() as usize).min(mw - 1);
        let a = tau - j as f64;
        let x0 = w.states[j].to_array();
        let x1 = w.states[j + 1].to_array();
        let i = tr.ix(k);
        for q in 0..6 {
            z[i + q] = x0[q] + a * (x1[q] - x0[q]);
        }
        if k < m {
            let tc = (k as f64 + 0.5) / m as f64 * mw as f64;
            let jc = (tc.floor() as usize).min(mw - 1);
            let u = w.controls[jc].to_array();
            let iu = tr.iu(k);
            z[iu..iu + 3].copy_from_slice(&u);
        }
    }
    z[tr.itf()] = w.tf_s;
    if z.iter().any(|v| !v.is_finite()) {
        return Err(OptimError::NonFinite);
    }
    Ok(z)
}
