//! Aircraft identification from an ordinary flight: the eq. 6 drag polar (`C_D0`, `K_D`), the
//! lift curve (`C_L = a (alpha - alpha_0)`) and the thrust per unit throttle, by linear least
//! squares on the point-mass force balance of eq. 7 along and normal to the air velocity.
//!
//! # The model
//! In still air or a uniform horizontal wind `w` (no shear, no vertical wind), with the
//! ground velocity `v_g` (NED, m/s) of the navigation solution and the attitude (roll, pitch,
//! yaw: the body frame):
//!
//! - **Air velocity and angle of attack**: `v_a = v_g - w`; in the body frame
//!   `v_a = (u, v, w_b)` and `alpha = atan2(w_b, u)`, the body-frame angle of the air velocity
//!   (sideslip does not enter it, as it would an angle of attack taken from pitch minus flight
//!   path).
//! - **Force**: the aerodynamic and thrust force `F = m (dv_g/dt - g)` (NED, `g = (0, 0, G)`),
//!   along the air velocity `F_D = F . v_a / |v_a| = T cos alpha cos beta - D` (no attitude
//!   needed, so an error in alpha does not turn lift into drag) and along the lift direction
//!   of the body x-z plane, `(sin alpha, 0, -cos alpha)` in body axes:
//!   `F_L = F_x sin alpha - F_z cos alpha = T sin alpha + L`, with the thrust `T` along the
//!   body x axis.
//! - **Drag polar**: with `T = c_T delta` (throttle `delta` in 0..1) and
//!   `D = q S (C_D0 + K_D C_L^2)`:
//!   `F_D = c_T delta cos alpha cos beta - q S C_D0 - q S C_L^2 K_D`, linear in
//!   `(c_T, C_D0, K_D)`; `C_L = (F_L - c_T delta sin alpha) / (q S)` (the thrust's share of the
//!   normal force removed, iterated with `c_T`; for an aircraft whose thrust is along the air
//!   velocity instead, as in the point-mass eq. 7, this misplaces at most
//!   `c_T sin alpha / (m g)` of the lift at full throttle).
//! - **Lift curve**: `C_L = a alpha - a alpha_0`: linear in `(a, a alpha_0)`.
//!
//! # What comes from which message
//! - The wind `w` and the airspeed scale `k` (logged airspeed per kinematic true airspeed) by
//!   least squares on the wind triangle `k |v_g - w| = V_logged` over the flight (turns make
//!   both observable; in still air `w` comes out near zero).
//! - The dynamic pressure `q = rho (k |v_a|)^2 / 2`, with `rho` [`FitSettings::rho_kg_m3`]: the
//!   logged airspeed sets its scale (density, calibration) and the navigation velocity its
//!   timing, so the airspeed filter's lag (0.2 s on ArduPlane SITL's VFR_HUD) and noise do
//!   not enter it.
//! - The throttle drives the thrust through a first-order lag (motor, ESC and the autopilot's
//!   output chain); its time constant is the one in `0..=`[`FitSettings::max_thrust_lag_s`]
//!   that minimises the residual of the drag balance, and its profile uncertainty is carried
//!   into the standard errors.
//!
//! Values and rates come from a local quadratic fit over a centred window
//! ([`FitSettings::window_s`]), so the samples are correlated over about a window: the
//! standard errors are the ordinary least-squares ones inflated by the square root of the
//! residuals' integrated autocorrelation time (in samples). They are statistical errors only:
//! the windowed rates bias the estimates by a few per cent on their own (a synthetic flight of
//! known coefficients with autopilot-like lags is recovered within 1.5 % for `C_D0` and `c_T`,
//! 2.5 % for `a` and 7 % for `K_D`, see the tests), and errors in the logged attitude and
//! velocity attenuate the lift slope (errors in variables: about the ratio of the angle of
//! attack's error variance to its spread over the flight). A flight that does not determine a quantity (no
//! throttle variation, no turns, too short, no airspeed, no velocity) is refused with an error
//! that names what is missing, and so is a fit whose relative standard error exceeds
//! [`FitSettings::max_rel_se`].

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
    /// Height above the take-off point, m (samples below [`FitSettings::min_height_m`] are
    /// left out: ground roll, landing).
    pub h_m: f64,
    /// Ground velocity north, east and down (NED, the navigation solution), m/s.
    pub v_ned_mps: [f64; 3],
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
    /// Air density that turns the logged (equivalent) airspeed into dynamic pressure, kg/m^3.
    pub rho_kg_m3: f64,
    /// Half-width of the window of the local fits that give rates, s.
    pub window_s: f64,
    /// Least usable flight (airborne, airspeed above `min_airspeed_mps`), s.
    pub min_duration_s: f64,
    /// Samples below this airspeed (ground roll, launch) are left out, m/s.
    pub min_airspeed_mps: f64,
    /// Samples below this height above the take-off point (ground roll, landing) are left
    /// out, m.
    pub min_height_m: f64,
    /// Longest thrust lag behind the logged throttle searched (first-order time constant), s.
    pub max_thrust_lag_s: f64,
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
            min_height_m: 5.0,
            max_thrust_lag_s: 0.5,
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
    /// Uniform wind (north, east), m/s, from the wind triangle (blowing toward, NED).
    pub wind_ne_mps: (f64, f64),
    /// Logged airspeed per kinematic true airspeed (`|v_g - w|`): the airspeed's scale.
    pub airspeed_scale: f64,
    /// Thrust lag behind the logged throttle (first-order time constant), s.
    pub thrust_lag_s: Estimate,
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

/// One sample with its rates and derived forces (the throttle is filled per thrust lag).
#[derive(Debug, Clone, Copy)]
struct Derived {
    /// Index into the usable samples.
    k: usize,
    /// `q S`, N.
    qs: f64,
    /// Angle of attack, rad.
    alpha: f64,
    /// `F_D = F . v_a / |v_a|`, N.
    f_d: f64,
    /// `x_b . v_a / |v_a|` (`cos alpha cos beta`): the thrust's share along the air velocity.
    thrust_axial: f64,
    /// `F_L = F_x sin alpha - F_z cos alpha`, N.
    f_l: f64,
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

/// A least-squares solution.
struct Ols {
    /// Coefficients.
    beta: Vec<f64>,
    /// Their standard errors (inflated for correlated residuals).
    se: Vec<f64>,
    /// RMS residual.
    rms: f64,
    /// Residual sum of squares.
    rss: f64,
    /// Integrated autocorrelation time of the residuals, samples.
    tau: f64,
}

/// Ordinary least squares `y ~ X b` with standard errors inflated for correlated residuals.
fn ols(x: &[Vec<f64>], y: &[f64]) -> Option<Ols> {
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
    Some(Ols {
        beta,
        se,
        rms: (rss / n as f64).sqrt(),
        rss,
        tau,
    })
}

/// Wind (north, east) and airspeed scale `k` by Gauss-Newton least squares on
/// `k |v_g - w| = V_logged` (horizontal wind only). `None` when it does not converge.
fn wind_triangle(v_g: &[[f64; 3]], airspeed: &[f64]) -> Option<((f64, f64), f64)> {
    let num: f64 = v_g.iter().zip(airspeed).map(|(v, a)| a * norm3(*v)).sum();
    let den: f64 = v_g.iter().map(|v| norm3(*v).powi(2)).sum();
    if den.is_nan() || den <= 0.0 {
        return None;
    }
    let (mut wn, mut we, mut k) = (0.0, 0.0, num / den);
    for _ in 0..20 {
        let mut jtj = nalgebra::Matrix3::<f64>::zeros();
        let mut jtr = nalgebra::Vector3::<f64>::zeros();
        for (v, a) in v_g.iter().zip(airspeed) {
            let va = [v[0] - wn, v[1] - we, v[2]];
            let n = norm3(va);
            if n < 1e-6 {
                continue;
            }
            let r = k * n - a;
            let j = [n, -k * va[0] / n, -k * va[1] / n];
            for p in 0..3 {
                jtr[p] += j[p] * r;
                for q in 0..3 {
                    jtj[(p, q)] += j[p] * j[q];
                }
            }
        }
        let step = jtj.lu().solve(&jtr)?;
        k -= step[0];
        wn -= step[1];
        we -= step[2];
        if step.norm() < 1e-9 {
            break;
        }
    }
    (k.is_finite() && wn.is_finite() && we.is_finite() && k > 0.0).then_some(((wn, we), k))
}

fn norm3(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// The drag and lift fits at one thrust lag.
struct Balances {
    /// `(c_T, C_D0, K_D)`, their standard errors, RMS residual (N), residual sum of squares
    /// (N^2) and the residuals' autocorrelation time (samples).
    be: Vec<f64>,
    se_e: Vec<f64>,
    rms_e: f64,
    rss_e: f64,
    tau_samples: f64,
    /// `(a, -a alpha_0, c_N)`, their standard errors, RMS residual and the lift coefficients.
    bl: Vec<f64>,
    se_l: Vec<f64>,
    rms_l: f64,
    cl: Vec<f64>,
}

/// Drag and lift least squares for throttles `thr` (one per derived sample), the thrust's
/// share of the normal force (`c_T delta sin alpha`, thrust along the body x axis) iterated
/// with `c_T`.
fn balances(d: &[Derived], thr: &[f64]) -> Option<Balances> {
    let mut c_t = 0.0;
    let mut out = None;
    for _ in 0..3 {
        let cl: Vec<f64> = d
            .iter()
            .zip(thr)
            .map(|(x, &dl)| (x.f_l - c_t * dl * x.alpha.sin()) / x.qs)
            .collect();
        let xe: Vec<Vec<f64>> = d
            .iter()
            .zip(thr)
            .zip(&cl)
            .map(|((x, &dl), &c)| vec![dl * x.thrust_axial, -x.qs, -x.qs * c * c])
            .collect();
        let ye: Vec<f64> = d.iter().map(|x| x.f_d).collect();
        let e = ols(&xe, &ye)?;
        c_t = e.beta[0];
        out = Some((e, cl));
    }
    let (e, cl) = out?;
    let xl: Vec<Vec<f64>> = d.iter().map(|x| vec![x.alpha, 1.0]).collect();
    let l = ols(&xl, &cl)?;
    Some(Balances {
        be: e.beta,
        se_e: e.se,
        rms_e: e.rms,
        rss_e: e.rss,
        tau_samples: e.tau,
        bl: l.beta,
        se_l: l.se,
        rms_l: l.rms,
        cl,
    })
}

/// First-order lag of `x` with time constant `tau_s` (restarted after gaps longer than
/// `gap_s`).
fn lag_filter(ts: &[f64], x: &[f64], tau_s: f64, gap_s: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(x.len());
    let mut y = 0.0;
    for k in 0..x.len() {
        let dt = if k == 0 {
            f64::INFINITY
        } else {
            ts[k] - ts[k - 1]
        };
        if dt > gap_s || tau_s <= 0.0 {
            y = x[k];
        } else {
            y += (x[k] - y) * (1.0 - (-dt / tau_s).exp());
        }
        out.push(y);
    }
    out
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
    if samples
        .iter()
        .all(|x| norm3(x.v_ned_mps) < s.min_airspeed_mps)
    {
        return Err(IdentError::Missing(format!(
            "velocity: no ground velocity above {} m/s (GLOBAL_POSITION_INT vx, vy, vz are \
             zero)",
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
            x.v_ned_mps[0],
            x.v_ned_mps[1],
            x.v_ned_mps[2],
        ]
        .iter()
        .all(|v| v.is_finite());
        if !finite
            || x.airspeed_mps < s.min_airspeed_mps
            || norm3(x.v_ned_mps) < s.min_airspeed_mps
            || x.h_m < s.min_height_m
        {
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
            "flight time: {duration:.0} s of flight above {} m/s and {} m with attitude, \
             airspeed, velocity and height, the fit needs at least {:.0} s (too short)",
            s.min_airspeed_mps, s.min_height_m, s.min_duration_s
        )));
    }
    let col = |f: &dyn Fn(&Sample) -> f64| -> Vec<f64> { u.iter().map(f).collect() };
    let thr_raw = col(&|x| x.throttle);
    let span = percentile(&thr_raw, 0.95) - percentile(&thr_raw, 0.05);
    let turning: f64 = (0..u.len())
        .filter(|&k| u[k].roll_rad.abs() > s.turn_bank_rad)
        .map(dt_of)
        .sum();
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
    let v_g: Vec<[f64; 3]> = u.iter().map(|x| x.v_ned_mps).collect();
    let ((wn, we), k_air) = wind_triangle(&v_g, &v).ok_or_else(|| {
        IdentError::PoorlyDetermined(
            "the wind triangle (airspeed against ground velocity) does not converge".into(),
        )
    })?;
    let vn = col(&|x| x.v_ned_mps[0] - wn);
    let ve = col(&|x| x.v_ned_mps[1] - we);
    let vd = col(&|x| x.v_ned_mps[2]);
    let roll = col(&|x| x.roll_rad);
    let pitch = col(&|x| x.pitch_rad);
    let m = s.mass_kg;
    let mut d: Vec<Derived> = Vec::new();
    for i in 0..u.len() {
        let (
            Some((n0, nd)),
            Some((e0, ed)),
            Some((d0, dd)),
            Some((phi, _)),
            Some((th, _)),
            Some((psi, _)),
        ) = (
            local_line(&ts, &vn, i, w),
            local_line(&ts, &ve, i, w),
            local_line(&ts, &vd, i, w),
            local_line(&ts, &roll, i, w),
            local_line(&ts, &pitch, i, w),
            local_line(&ts, &yaw, i, w),
        )
        else {
            continue;
        };
        // Body-to-NED rotation (yaw, pitch, roll).
        let (sr, cr) = phi.sin_cos();
        let (sp, cp) = th.sin_cos();
        let (sy, cy) = psi.sin_cos();
        let r = [
            [cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy],
            [cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy],
            [-sp, sr * cp, cr * cp],
        ];
        let to_body = |x: [f64; 3]| -> [f64; 3] {
            [
                r[0][0] * x[0] + r[1][0] * x[1] + r[2][0] * x[2],
                r[0][1] * x[0] + r[1][1] * x[1] + r[2][1] * x[2],
                r[0][2] * x[0] + r[1][2] * x[1] + r[2][2] * x[2],
            ]
        };
        let va = [n0, e0, d0];
        let tas = norm3(va);
        if tas < s.min_airspeed_mps {
            continue;
        }
        let vb = to_body(va);
        let fb = to_body([m * nd, m * ed, m * (dd - G_MPS2)]);
        let alpha = vb[2].atan2(vb[0]);
        let (sa, ca) = alpha.sin_cos();
        let vq = k_air * tas;
        d.push(Derived {
            k: i,
            qs: 0.5 * s.rho_kg_m3 * vq * vq * s.wing_area_m2,
            alpha,
            f_d: (fb[0] * vb[0] + fb[1] * vb[1] + fb[2] * vb[2]) / tas,
            thrust_axial: vb[0] / tas,
            f_l: fb[0] * sa - fb[2] * ca,
        });
    }
    // Local value of the throttle lagged by `tau`, per derived sample.
    let throttle_at = |tau: f64| -> Vec<f64> {
        let lagged = lag_filter(&ts, &thr_raw, tau, w);
        d.iter()
            .map(|x| {
                local_line(&ts, &lagged, x.k, w)
                    .map(|(v0, _)| v0)
                    .unwrap_or(lagged[x.k])
            })
            .collect()
    };
    // Thrust lag: the time constant of least drag-balance residual on a 10 ms grid.
    let singular =
        || IdentError::PoorlyDetermined("the force balances' normal equations are singular".into());
    let n_lag = (s.max_thrust_lag_s.max(0.0) / 0.01).round() as usize;
    let mut profile: Vec<(f64, Balances)> = Vec::with_capacity(n_lag + 1);
    for j in 0..=n_lag {
        let tau = j as f64 * 0.01;
        let b = balances(&d, &throttle_at(tau)).ok_or_else(singular)?;
        profile.push((tau, b));
    }
    let best = profile
        .iter()
        .enumerate()
        .min_by(|a, b| a.1 .1.rss_e.total_cmp(&b.1 .1.rss_e))
        .map(|(j, _)| j)
        .ok_or_else(singular)?;
    // Profile uncertainty of the lag: the lags whose residual sum exceeds the least by at most
    // one (correlation-inflated) residual variance; the estimates' spread over them is added
    // to their standard errors.
    let b0 = &profile[best].1;
    let dof = (d.len() as f64 - 3.0).max(1.0);
    let threshold = b0.rss_e + b0.rss_e / dof * b0.tau_samples;
    let inside: Vec<&(f64, Balances)> = profile
        .iter()
        .filter(|(_, b)| b.rss_e <= threshold)
        .collect();
    let spread = |f: &dyn Fn(&Balances) -> f64| -> f64 {
        let lo = inside
            .iter()
            .map(|(_, b)| f(b))
            .fold(f64::INFINITY, f64::min);
        let hi = inside
            .iter()
            .map(|(_, b)| f(b))
            .fold(f64::NEG_INFINITY, f64::max);
        0.5 * (hi - lo)
    };
    let tau_lo = inside.iter().map(|(t, _)| *t).fold(f64::INFINITY, f64::min);
    let tau_hi = inside
        .iter()
        .map(|(t, _)| *t)
        .fold(f64::NEG_INFINITY, f64::max);
    let at_edge = best == n_lag && n_lag > 0;
    let with = |se: f64, f: &dyn Fn(&Balances) -> f64| (se * se + spread(f).powi(2)).sqrt();
    let a = b0.bl[0];
    let alpha0 = -b0.bl[1] / a;
    let alpha0_of = |b: &Balances| -b.bl[1] / b.bl[0];
    // Delta method for alpha_0 = -c / a (correlation of a and c neglected: conservative
    // enough for the report, as both are well determined when this is reached).
    let se_alpha0 = ((b0.se_l[1] / a).powi(2) + (b0.bl[1] * b0.se_l[0] / (a * a)).powi(2)).sqrt();
    let fit = Fit {
        cd0: Estimate {
            value: b0.be[1],
            se: with(b0.se_e[1], &|b| b.be[1]),
        },
        k_d: Estimate {
            value: b0.be[2],
            se: with(b0.se_e[2], &|b| b.be[2]),
        },
        thrust_per_throttle_n: Estimate {
            value: b0.be[0],
            se: with(b0.se_e[0], &|b| b.be[0]),
        },
        lift_slope_per_rad: Estimate {
            value: a,
            se: with(b0.se_l[0], &|b| b.bl[0]),
        },
        alpha_zero_lift_rad: Estimate {
            value: alpha0,
            se: with(se_alpha0, &alpha0_of),
        },
        wind_ne_mps: (wn, we),
        airspeed_scale: k_air,
        thrust_lag_s: Estimate {
            value: profile[best].0,
            se: 0.5 * (tau_hi - tau_lo).max(0.01),
        },
        samples: d.len(),
        duration_s: duration,
        turning_s: turning,
        throttle_span: span,
        cl_range: (percentile(&b0.cl, 0.05), percentile(&b0.cl, 0.95)),
        airspeed_range_mps: (percentile(&v, 0.05), percentile(&v, 0.95)),
        force_rms_n: b0.rms_e,
        cl_rms: b0.rms_l,
    };
    let mut bad = Vec::new();
    if at_edge {
        bad.push(format!(
            "the thrust lag is at the searched limit {:.2} s",
            s.max_thrust_lag_s
        ));
    }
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
                // Body axes: the wind axes (heading, flight path, bank) pitched up by alpha
                // (no sideslip), as Euler angles.
                let rz = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), psi);
                let ry = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), gam);
                let rx = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), mu);
                let ra = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::y_axis(), alpha);
                let (roll, pitch, yaw) = (rz * ry * rx * ra).euler_angles();
                out.push(Sample {
                    t_s: t,
                    airspeed_mps: v,
                    throttle: thr,
                    h_m: h,
                    v_ned_mps: [
                        v * gam.cos() * psi.cos(),
                        v * gam.cos() * psi.sin(),
                        -v * gam.sin(),
                    ],
                    roll_rad: roll,
                    pitch_rad: pitch,
                    yaw_rad: yaw,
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
