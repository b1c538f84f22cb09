//! Aircraft identification from an ordinary flight: the eq. 6 drag polar (`C_D0`, `K_D`), the
//! lift curve (`C_L = a (alpha - alpha_0)`) and the thrust per unit throttle, by linear least
//! squares on the point-mass balances of eq. 7 along and normal to the air velocity.
//!
//! # The model
//! In still air or a uniform wind (no shear, no vertical wind), with airspeed `V`, height
//! `h`, air-relative flight path `gamma` (`sin gamma = hdot / V`), heading `psi` and bank
//! `mu`:
//!
//! - **Energy** (eq. 7's tangential equation times `V`, the eq. 14 power balance):
//!   `m (V Vdot + g hdot) = (T - D) V`, so with `T = c_T delta` (throttle `delta` in 0..1) and
//!   `D = q S (C_D0 + K_D C_L^2)`, `q = rho V^2 / 2`:
//!   `m (V Vdot + g hdot) / V = c_T delta - q S C_D0 - q S C_L^2 K_D`: linear in
//!   `(c_T, C_D0, K_D)`.
//! - **Lift** (eq. 7's normal equations): `L cos mu = m (V gammadot + g cos gamma)` and
//!   `L sin mu = m V cos gamma psidot`, so `L = m sqrt((V gammadot + g cos gamma)^2 +
//!   (V cos gamma psidot)^2)` and `C_L = L / (q S)`.
//! - **Lift curve**: the angle of attack from the attitude,
//!   `sin theta = sin gamma cos alpha + cos gamma cos mu sin alpha`
//!   ([`crate::physics::attitude::alpha_from_pitch`]), and `C_L = a alpha - a alpha_0`: linear
//!   in `(a, a alpha_0)`.
//!
//! Values and rates come from a local quadratic fit over a centred window ([`FitSettings::window_s`]), so
//! the samples are correlated over about a window: the standard errors are the ordinary
//! least-squares ones inflated by the square root of the residuals' integrated
//! autocorrelation time (in samples). They are statistical errors only: the windowed rates
//! bias the estimates by a few per cent on their own (a synthetic flight of known
//! coefficients with autopilot-like lags is recovered within 2 % for `C_D0`, `c_T` and `a`
//! and 8 % for `K_D`, see the tests). A flight that does not determine a quantity (no
//! throttle variation, no turns, too short, no airspeed) is refused with an error that names
//! what is missing, and so is a fit whose relative standard error exceeds
//! [`FitSettings::max_rel_se`].

use crate::physics::attitude::alpha_from_pitch;
use crate::physics::constants::G_MPS2;

/// One time sample of a flight log (the autopilot's own clock).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Autopilot time, s.
    pub t_s: f64,
    /// Airspeed (equivalent airspeed, as autopilots report it), m/s.
    pub airspeed_mps: f64,
    /// Throttle, 0..1.
    pub throttle: f64,
    /// Height (any datum), m.
    pub h_m: f64,
    /// Roll, rad.
    pub roll_rad: f64,
    /// Pitch, rad.
    pub pitch_rad: f64,
    /// Heading (yaw), rad.
    pub yaw_rad: f64,
}

/// Known quantities and settings of a fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitSettings {
    /// Mass, kg.
    pub mass_kg: f64,
    /// Wing area, m^2.
    pub wing_area_m2: f64,
    /// Air density that turns the (equivalent) airspeed into dynamic pressure, kg/m^3.
    pub rho_kg_m3: f64,
    /// Half-width of the window of the local fits that give rates, s.
    pub window_s: f64,
    /// Least usable flight (airborne, airspeed above `min_airspeed_mps`), s.
    pub min_duration_s: f64,
    /// Samples below this airspeed (ground roll, launch) are left out, m/s.
    pub min_airspeed_mps: f64,
    /// Least throttle spread (5th to 95th percentile), 0..1.
    pub min_throttle_span: f64,
    /// Bank beyond which a sample counts as turning, rad.
    pub turn_bank_rad: f64,
    /// Least turning time, s.
    pub min_turn_s: f64,
    /// Largest accepted relative standard error of `C_D0`, `K_D`, `a` and `c_T`.
    pub max_rel_se: f64,
}

impl FitSettings {
    /// Defaults for a small UAV of this mass and wing area.
    pub fn new(mass_kg: f64, wing_area_m2: f64) -> FitSettings {
        FitSettings {
            mass_kg,
            wing_area_m2,
            rho_kg_m3: crate::physics::constants::RHO_SEA_LEVEL_KG_M3,
            window_s: 0.5,
            min_duration_s: 120.0,
            min_airspeed_mps: 5.0,
            min_throttle_span: 0.25,
            turn_bank_rad: 15f64.to_radians(),
            min_turn_s: 30.0,
            max_rel_se: 0.2,
        }
    }
}

/// A fitted value and its standard error.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Estimate {
    /// The estimate.
    pub value: f64,
    /// Its standard error.
    pub se: f64,
}

impl Estimate {
    /// `se / |value|`.
    pub fn rel_se(&self) -> f64 {
        self.se / self.value.abs().max(1e-12)
    }
}

/// The identified aircraft.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Fit {
    /// Parasitic drag coefficient `C_D0`.
    pub cd0: Estimate,
    /// Induced drag factor `K_D`.
    pub k_d: Estimate,
    /// Thrust at full throttle `c_T`, N (thrust per unit throttle).
    pub thrust_per_throttle_n: Estimate,
    /// Lift-curve slope `a`, 1/rad.
    pub lift_slope_per_rad: Estimate,
    /// Zero-lift angle of attack `alpha_0`, rad.
    pub alpha_zero_lift_rad: Estimate,
    /// Samples used.
    pub samples: usize,
    /// Usable flight time, s.
    pub duration_s: f64,
    /// Time banked beyond the turn threshold, s.
    pub turning_s: f64,
    /// Throttle spread (5th to 95th percentile), 0..1.
    pub throttle_span: f64,
    /// Lift coefficients seen (5th, 95th percentile).
    pub cl_range: (f64, f64),
    /// Airspeeds seen (5th, 95th percentile), m/s.
    pub airspeed_range_mps: (f64, f64),
    /// RMS residual of the energy balance, N.
    pub force_rms_n: f64,
    /// RMS residual of the lift curve.
    pub cl_rms: f64,
}

/// What the log lacks for a fit.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum IdentError {
    /// Something the fit needs is absent from the log, or too little of it.
    #[error("the log lacks {0}")]
    Missing(String),
    /// The data do not determine the estimates well enough.
    #[error("the fit is poorly determined: {0}")]
    PoorlyDetermined(String),
}

/// One sample with its rates and derived forces.
#[derive(Debug, Clone, Copy)]
struct Derived {
    throttle: f64,
    qs: f64,
    cl: f64,
    alpha: f64,
    /// `m (V Vdot + g hdot) / V`, N.
    y_force: f64,
}

/// Value and slope at `t0 = ts[i]` of a quadratic fitted to `(t, y)` in `[t0 - w, t0 + w]`
/// (a quadratic, not a line, so that curvature biases neither).
fn local_line(ts: &[f64], ys: &[f64], i: usize, w: f64) -> Option<(f64, f64)> {
    let t0 = ts[i];
    let (mut lo, mut hi) = (i, i);
    while lo > 0 && t0 - ts[lo - 1] <= w {
        lo -= 1;
    }
    while hi + 1 < ts.len() && ts[hi + 1] - t0 <= w {
        hi += 1;
    }
    // Both sides covered, at least 7 points.
    if hi - lo + 1 < 7 || t0 - ts[lo] < 0.5 * w || ts[hi] - t0 < 0.5 * w {
        return None;
    }
    let mut a = nalgebra::Matrix3::<f64>::zeros();
    let mut b = nalgebra::Vector3::<f64>::zeros();
    for k in lo..=hi {
        let x = (ts[k] - t0) / w;
        let row = [1.0, x, x * x];
        for r in 0..3 {
            b[r] += row[r] * ys[k];
            for c in 0..3 {
                a[(r, c)] += row[r] * row[c];
            }
        }
    }
    let c = a.lu().solve(&b)?;
    (c[0].is_finite() && c[1].is_finite()).then_some((c[0], c[1] / w))
}

fn percentile(v: &[f64], p: f64) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(|a, b| a.total_cmp(b));
    let k = ((s.len() - 1) as f64 * p).round() as usize;
    s[k.min(s.len() - 1)]
}

/// Ordinary least squares `y ~ X b` with standard errors inflated for correlated residuals.
/// Returns `(b, se, rms residual)`.
fn ols(x: &[Vec<f64>], y: &[f64]) -> Option<(Vec<f64>, Vec<f64>, f64)> {
    let n = y.len();
    let p = x.first()?.len();
    if n <= p + 2 {
        return None;
    }
    let mut xtx = nalgebra::DMatrix::<f64>::zeros(p, p);
    let mut xty = nalgebra::DVector::<f64>::zeros(p);
    for (row, &yi) in x.iter().zip(y) {
        for a in 0..p {
            xty[a] += row[a] * yi;
            for b in 0..p {
                xtx[(a, b)] += row[a] * row[b];
            }
        }
    }
    // Column scaling keeps the normal equations well conditioned.
    let scale: Vec<f64> = (0..p).map(|a| xtx[(a, a)].sqrt().max(1e-300)).collect();
    let mut xs = xtx.clone();
    for a in 0..p {
        for b in 0..p {
            xs[(a, b)] /= scale[a] * scale[b];
        }
    }
    let inv = xs.try_inverse()?;
    let mut beta = vec![0.0; p];
    for a in 0..p {
        for b in 0..p {
            beta[a] += inv[(a, b)] * xty[b] / (scale[a] * scale[b]);
        }
    }
    let resid: Vec<f64> = x
        .iter()
        .zip(y)
        .map(|(row, &yi)| yi - row.iter().zip(&beta).map(|(r, b)| r * b).sum::<f64>())
        .collect();
    let rss: f64 = resid.iter().map(|r| r * r).sum();
    let sigma2 = rss / (n - p) as f64;
    // Integrated autocorrelation time of the residuals, summed up to the first negative lag.
    let mut tau = 1.0;
    if rss > 0.0 {
        for lag in 1..n.min(2000) {
            let c: f64 = resid[lag..]
                .iter()
                .zip(&resid[..n - lag])
                .map(|(a, b)| a * b)
                .sum::<f64>()
                / rss;
            if c <= 0.0 {
                break;
            }
            tau += 2.0 * c;
        }
    }
    let se = (0..p)
        .map(|a| (sigma2 * tau * inv[(a, a)]).sqrt() / scale[a])
        .collect();
    Some((beta, se, (rss / n as f64).sqrt()))
}

/// Identify the aircraft from time-ordered samples.
pub fn fit(samples: &[Sample], s: &FitSettings) -> Result<Fit, IdentError> {
    if samples.is_empty() {
        return Err(IdentError::Missing(
            "samples: no attitude, airspeed and height together".into(),
        ));
    }
    if samples.iter().all(|x| x.airspeed_mps < s.min_airspeed_mps) {
        return Err(IdentError::Missing(format!(
            "airspeed: no sample above {} m/s (VFR_HUD.airspeed is zero or absent)",
            s.min_airspeed_mps
        )));
    }
    // Usable samples, in time order, without repeated times.
    let mut u: Vec<Sample> = Vec::with_capacity(samples.len());
    for x in samples {
        let finite = [
            x.t_s,
            x.airspeed_mps,
            x.throttle,
            x.h_m,
            x.roll_rad,
            x.pitch_rad,
            x.yaw_rad,
        ]
        .iter()
        .all(|v| v.is_finite());
        if !finite || x.airspeed_mps < s.min_airspeed_mps {
            continue;
        }
        if u.last().map(|l| x.t_s <= l.t_s).unwrap_or(false) {
            continue;
        }
        u.push(*x);
    }
    // Unwrapped heading.
    let mut yaw = Vec::with_capacity(u.len());
    let mut acc = 0.0;
    for (k, x) in u.iter().enumerate() {
        if k == 0 {
            acc = x.yaw_rad;
        } else {
            let mut d = x.yaw_rad - u[k - 1].yaw_rad;
            d = (d + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                - std::f64::consts::PI;
            acc += d;
        }
        yaw.push(acc);
    }
    let ts: Vec<f64> = u.iter().map(|x| x.t_s).collect();
    let v: Vec<f64> = u.iter().map(|x| x.airspeed_mps).collect();
    let h: Vec<f64> = u.iter().map(|x| x.h_m).collect();
    let w = s.window_s;
    // Durations count only gaps shorter than a window (a log with holes is not longer).
    let dt_of = |k: usize| -> f64 {
        if k == 0 {
            0.0
        } else {
            let d = ts[k] - ts[k - 1];
            if d <= w {
                d
            } else {
                0.0
            }
        }
    };
    let duration: f64 = (0..u.len()).map(dt_of).sum();
    if duration < s.min_duration_s {
        return Err(IdentError::Missing(format!(
            "flight time: {duration:.0} s of flight above {} m/s with attitude, airspeed and \
             height, the fit needs at least {:.0} s (too short)",
            s.min_airspeed_mps, s.min_duration_s
        )));
    }
    // First pass: climb and flight path.
    let mut hdot = vec![f64::NAN; u.len()];
    let mut vs = vec![f64::NAN; u.len()];
    let mut vdot = vec![f64::NAN; u.len()];
    let mut psidot = vec![f64::NAN; u.len()];
    for i in 0..u.len() {
        if let (Some((_, hd)), Some((v0, vd)), Some((_, pd))) = (
            local_line(&ts, &h, i, w),
            local_line(&ts, &v, i, w),
            local_line(&ts, &yaw, i, w),
        ) {
            hdot[i] = hd;
            vs[i] = v0;
            vdot[i] = vd;
            psidot[i] = pd;
        }
    }
    let gamma: Vec<f64> = (0..u.len())
        .map(|i| (hdot[i] / vs[i]).clamp(-1.0, 1.0).asin())
        .collect();
    let roll: Vec<f64> = u.iter().map(|x| x.roll_rad).collect();
    let pitch: Vec<f64> = u.iter().map(|x| x.pitch_rad).collect();
    let thr: Vec<f64> = u.iter().map(|x| x.throttle).collect();
    let m = s.mass_kg;
    let mut d: Vec<Derived> = Vec::new();
    let mut turning = 0.0;
    for i in 0..u.len() {
        if !(gamma[i].is_finite() && vs[i].is_finite()) {
            continue;
        }
        let (Some((g0, gd)), Some((mu, _)), Some((th, _)), Some((dl, _))) = (
            local_line(&ts, &gamma, i, w),
            local_line(&ts, &roll, i, w),
            local_line(&ts, &pitch, i, w),
            local_line(&ts, &thr, i, w),
        ) else {
            continue;
        };
        if !(g0.is_finite() && gd.is_finite()) {
            continue;
        }
        let vv = vs[i];
        let qs = 0.5 * s.rho_kg_m3 * vv * vv * s.wing_area_m2;
        let an = vv * gd + G_MPS2 * g0.cos();
        let al = vv * g0.cos() * psidot[i];
        let lift = m * (an * an + al * al).sqrt();
        if mu.abs() > s.turn_bank_rad {
            turning += dt_of(i);
        }
        d.push(Derived {
            throttle: dl,
            qs,
            cl: lift / qs,
            alpha: alpha_from_pitch(th, g0, mu),
            y_force: m * (vv * vdot[i] + G_MPS2 * hdot[i]) / vv,
        });
    }
    let thr_d: Vec<f64> = d.iter().map(|x| x.throttle).collect();
    let span = percentile(&thr_d, 0.95) - percentile(&thr_d, 0.05);
    if span.is_nan() || span < s.min_throttle_span {
        return Err(IdentError::Missing(format!(
            "throttle variation: the throttle spans {:.0} % (5th to 95th percentile), the fit \
             needs throttle steps or glides spanning at least {:.0} % to separate thrust from \
             drag",
            100.0 * span.max(0.0),
            100.0 * s.min_throttle_span
        )));
    }
    if turning < s.min_turn_s {
        return Err(IdentError::Missing(format!(
            "turns: {turning:.0} s banked beyond {:.0} deg, the fit needs at least {:.0} s of \
             turns to separate induced from parasitic drag (too few turns)",
            s.turn_bank_rad.to_degrees(),
            s.min_turn_s
        )));
    }
    // Energy balance: y = c_T delta - qS C_D0 - qS C_L^2 K_D.
    let xe: Vec<Vec<f64>> = d
        .iter()
        .map(|x| vec![x.throttle, -x.qs, -x.qs * x.cl * x.cl])
        .collect();
    let ye: Vec<f64> = d.iter().map(|x| x.y_force).collect();
    let (be, se_e, rms_e) = ols(&xe, &ye).ok_or_else(|| {
        IdentError::PoorlyDetermined("the energy balance's normal equations are singular".into())
    })?;
    // Lift curve: C_L = a alpha + c, c = -a alpha_0.
    let xl: Vec<Vec<f64>> = d.iter().map(|x| vec![x.alpha, 1.0]).collect();
    let yl: Vec<f64> = d.iter().map(|x| x.cl).collect();
    let (bl, se_l, rms_l) = ols(&xl, &yl).ok_or_else(|| {
        IdentError::PoorlyDetermined("the lift curve's normal equations are singular".into())
    })?;
    let a = bl[0];
    let alpha0 = -bl[1] / a;
    // Delta method for alpha_0 = -c / a (correlation of a and c neglected: conservative
    // enough for the report, as both are well determined when this is reached).
    let se_alpha0 = ((se_l[1] / a).powi(2) + (bl[1] * se_l[0] / (a * a)).powi(2)).sqrt();
    let fit = Fit {
        cd0: Estimate {
            value: be[1],
            se: se_e[1],
        },
        k_d: Estimate {
            value: be[2],
            se: se_e[2],
        },
        thrust_per_throttle_n: Estimate {
            value: be[0],
            se: se_e[0],
        },
        lift_slope_per_rad: Estimate {
            value: a,
            se: se_l[0],
        },
        alpha_zero_lift_rad: Estimate {
            value: alpha0,
            se: se_alpha0,
        },
        samples: d.len(),
        duration_s: duration,
        turning_s: turning,
        throttle_span: span,
        cl_range: (percentile(&yl, 0.05), percentile(&yl, 0.95)),
        airspeed_range_mps: (percentile(&v, 0.05), percentile(&v, 0.95)),
        force_rms_n: rms_e,
        cl_rms: rms_l,
    };
    let mut bad = Vec::new();
    for (name, e) in [
        ("C_D0", fit.cd0),
        ("K_D", fit.k_d),
        ("thrust per throttle", fit.thrust_per_throttle_n),
        ("lift slope", fit.lift_slope_per_rad),
    ] {
        if e.value.is_nan() || e.value <= 0.0 {
            bad.push(format!("{name} = {:.4} is not positive", e.value));
        } else if e.rel_se().is_nan() || e.rel_se() > s.max_rel_se {
            bad.push(format!(
                "{name} = {:.4} +- {:.4} ({:.0} % > {:.0} %)",
                e.value,
                e.se,
                100.0 * e.rel_se(),
                100.0 * s.max_rel_se
            ));
        }
    }
    if !bad.is_empty() {
        return Err(IdentError::PoorlyDetermined(format!(
            "{} (C_L spans {:.2}..{:.2}, airspeed {:.1}..{:.1} m/s, throttle {:.0} %, {:.0} s of \
             turns: fly more turns, speeds or throttle steps)",
            bad.join("; "),
            fit.cl_range.0,
            fit.cl_range.1,
            fit.airspeed_range_mps.0,
            fit.airspeed_range_mps.1,
            100.0 * fit.throttle_span,
            fit.turning_s
        )));
    }
    Ok(fit)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    /// A synthetic flight of a known aircraft: eq. 7 integrated in still air under a schedule
    /// of throttle steps, glides, speed changes and turns.
    fn synthetic(
        cd0: f64,
        k: f64,
        a: f64,
        alpha0: f64,
        ct: f64,
        turns: bool,
        steps: bool,
    ) -> Vec<Sample> {
        let (m, sw, rho) = (2.0, 0.45, 1.225);
        let (mut v, mut gam, mut psi, mut h, mut t) = (20.0f64, 0.0f64, 0.0f64, 100.0, 0.0);
        let (mut thr, mut mu) = (0.5f64, 0.0f64);
        let dt = 0.01;
        let mut out = Vec::new();
        let mut k_out = 0;
        while t < 400.0 {
            let phase = (t / 25.0) as usize;
            let thr_cmd: f64 = if steps {
                [0.5, 0.9, 0.0, 0.6, 0.3, 1.0, 0.45, 0.0][phase % 8]
            } else {
                0.5
            };
            let mu_cmd: f64 = if turns {
                [0.0, 0.5, -0.7, 0.3, 0.0, 0.8, -0.4, 0.6][(phase + 3) % 8]
            } else {
                0.0
            };
            // An autopilot's roll and throttle follow their commands with a lag.
            thr += (thr_cmd - thr) * dt / 0.5;
            mu += (mu_cmd - mu) * dt / 0.5;
            let (thr, mu) = (thr, mu);
            // Lift: hold a speed-dependent flight path gently (a simple pitch law).
            let q = 0.5 * rho * v * v * sw;
            let v_ref = [18.0, 24.0, 15.0, 21.0][(phase / 2) % 4];
            // Flight path toward a climb when fast and a descent when slow.
            let gam_ref = (0.05 * (v - v_ref)).clamp(-0.25, 0.25);
            let n_vert = gam.cos() + v / G_MPS2 * 0.5 * (gam_ref - gam);
            let n_target = (n_vert / mu.cos()).clamp(0.3, 2.5);
            let cl = (m * G_MPS2 * n_target / q).min(1.4);
            let lift = q * cl;
            let drag = q * (cd0 + k * cl * cl);
            let tt = ct * thr;
            let vdot = (tt - drag) / m - G_MPS2 * gam.sin();
            let gdot = (lift * mu.cos() / m - G_MPS2 * gam.cos()) / v;
            let pdot = lift * mu.sin() / (m * v * gam.cos());
            v += vdot * dt;
            gam += gdot * dt;
            psi += pdot * dt;
            h += v * gam.sin() * dt;
            t += dt;
            k_out += 1;
            if k_out % 10 == 0 {
                let alpha = cl / a + alpha0;
                let sp = gam.sin() * alpha.cos() + gam.cos() * mu.cos() * alpha.sin();
                out.push(Sample {
                    t_s: t,
                    airspeed_mps: v,
                    throttle: thr,
                    h_m: h,
                    roll_rad: mu,
                    pitch_rad: sp.asin(),
                    yaw_rad: (psi + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                        - std::f64::consts::PI,
                });
            }
        }
        out
    }

    #[test]
    fn recovers_a_known_polar_lift_curve_and_thrust() {
        let s = synthetic(0.1, 0.045, 6.9, -0.081, 28.0, true, true);
        let f = fit(&s, &FitSettings::new(2.0, 0.45)).unwrap();
        let close = |e: Estimate, truth: f64, rel: f64, name: &str| {
            assert!(
                (e.value - truth).abs() <= rel * truth.abs(),
                "{name}: {} +- {} vs {truth}",
                e.value,
                e.se
            );
        };
        close(f.cd0, 0.1, 0.05, "cd0");
        close(f.k_d, 0.045, 0.12, "k");
        close(f.thrust_per_throttle_n, 28.0, 0.05, "c_T");
        close(f.lift_slope_per_rad, 6.9, 0.05, "a");
        close(f.alpha_zero_lift_rad, -0.081, 0.1, "alpha0");
        assert!(f.cd0.se > 0.0 && f.cd0.se < 0.01);
    }

    #[test]
    fn refuses_a_flight_without_throttle_steps_or_turns_or_airspeed() {
        let st = FitSettings::new(2.0, 0.45);
        let e = fit(&synthetic(0.1, 0.045, 6.9, -0.08, 28.0, true, false), &st).unwrap_err();
        assert!(e.to_string().contains("throttle variation"), "{e}");
        let e = fit(&synthetic(0.1, 0.045, 6.9, -0.08, 28.0, false, true), &st).unwrap_err();
        assert!(e.to_string().contains("turns"), "{e}");
        let mut s = synthetic(0.1, 0.045, 6.9, -0.08, 28.0, true, true);
        for x in &mut s {
            x.airspeed_mps = 0.0;
        }
        let e = fit(&s, &st).unwrap_err();
        assert!(e.to_string().contains("airspeed"), "{e}");
        let s = synthetic(0.1, 0.045, 6.9, -0.08, 28.0, true, true);
        let e = fit(&s[..600], &st).unwrap_err();
        assert!(e.to_string().contains("too short"), "{e}");
    }
}
