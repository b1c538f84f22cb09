//! Wind-field and solar-state estimation from MAVLink samples.
//!
//! # Wind profile (eq. 1)
//! Taking logarithms of `V_w(h) = V_R (h / H_R)^p` gives a model linear in `(ln V_R, p)`:
//!
//! $$ \ln V_w = \ln V_R + p \ln(h / H_R) $$
//!
//! Each WIND sample (speed at the aircraft's height) is one observation. The fit is recursive
//! least squares with exponential forgetting `lambda`, kept in information form (forgotten
//! sums of `1, x, y, x^2, x y, y^2` with `x = ln(h/H_R)`, `y = ln V_w`), plus a weak prior on
//! the configured `(V_R, p)`. The slope `p` is only identifiable when the remembered heights
//! spread enough; below that the configured `p` is kept and only `V_R` is fitted.
//!
//! # Wind direction
//! A forgetting mean of the unit vector of the FROM direction (MAVLink WIND convention).
//!
//! # Solar attenuation
//! The panel model (eqs. 4-5 on the MPPT input side, `I_0 S_w eta_sc eta_asc cos<n_s,n_w>`)
//! against the measured MPPT input power `V x I`: a forgetting least-squares ratio
//! `k = sum(P_meas P_model) / sum(P_model^2)`, clamped to `0..1.2`.

use crate::physics::wind::{WindField, WindProfile};

/// The current wind-profile estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindEstimate {
    /// `V_R`, m/s.
    pub v_ref_mps: f64,
    /// `p`.
    pub exponent: f64,
    /// `H_R`, m (configured, fixed).
    pub h_ref_m: f64,
    /// Direction the wind comes FROM, rad clockwise from north.
    pub from_rad: f64,
    /// Confidence of the fitted `p`, 0..1.
    pub confidence: f64,
    /// Standard deviation of remembered `ln(h/H_R)`.
    pub log_height_spread: f64,
    /// Effective number of remembered samples.
    pub samples: f64,
    /// True when `p` comes from the fit (otherwise the configured `p`).
    pub fitted_exponent: bool,
}

impl WindEstimate {
    /// The estimate as a model wind field (power law, eq. 1).
    pub fn field(&self) -> WindField {
        WindField {
            profile: WindProfile::PowerLaw {
                v_ref_mps: self.v_ref_mps.max(0.0),
                h_ref_m: self.h_ref_m,
                exponent: self.exponent,
            },
            from_rad: self.from_rad,
            h_floor_m: WindField::DEFAULT_FLOOR_M,
        }
    }
}

/// Settings of the wind estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindEstimatorSettings {
    /// Forgetting factor per sample.
    pub forgetting: f64,
    /// Prior weight (samples).
    pub prior_weight: f64,
    /// Height spread (std of `ln(h/H_R)`) for `p` to be identifiable.
    pub min_log_height_spread: f64,
    /// Effective samples needed.
    pub min_samples: f64,
    /// Confidence from which the fitted `p` is used.
    pub trust_confidence: f64,
}

/// Recursive least squares with forgetting on `ln V_w = ln V_R + p ln(h/H_R)`.
#[derive(Debug, Clone)]
pub struct WindEstimator {
    set: WindEstimatorSettings,
    h_ref_m: f64,
    prior_ln_vr: f64,
    prior_p: f64,
    // Forgotten sums.
    s0: f64,
    sx: f64,
    sy: f64,
    sxx: f64,
    sxy: f64,
    syy: f64,
    // Direction: forgotten sum of unit vectors (north, east).
    dir_n: f64,
    dir_e: f64,
    accepted: u64,
    rejected: u64,
}

/// Smallest wind speed whose logarithm is used, m/s (calm air has no usable log).
const MIN_FIT_SPEED_MPS: f64 = 0.3;
/// Lowest height of a usable sample, m (the power law is not meant for the ground layer).
const MIN_FIT_HEIGHT_M: f64 = 0.5;

impl WindEstimator {
    /// Start from the configured profile `V_R`, `H_R`, `p` and FROM direction.
    pub fn new(
        set: WindEstimatorSettings,
        v_ref_mps: f64,
        h_ref_m: f64,
        exponent: f64,
        from_rad: f64,
    ) -> Self {
        WindEstimator {
            set,
            h_ref_m,
            prior_ln_vr: v_ref_mps.max(MIN_FIT_SPEED_MPS).ln(),
            prior_p: exponent,
            s0: 0.0,
            sx: 0.0,
            sy: 0.0,
            sxx: 0.0,
            sxy: 0.0,
            syy: 0.0,
            dir_n: from_rad.cos() * 1e-3,
            dir_e: from_rad.sin() * 1e-3,
            accepted: 0,
            rejected: 0,
        }
    }

    /// Samples accepted and rejected so far.
    pub fn counts(&self) -> (u64, u64) {
        (self.accepted, self.rejected)
    }

    /// Add one sample: horizontal wind `speed_mps` FROM `from_rad` at height `h_m`.
    /// Non-finite or out-of-range values are rejected (returns false) and change nothing.
    pub fn add(&mut self, h_m: f64, speed_mps: f64, from_rad: f64) -> bool {
        let ok = h_m.is_finite()
            && speed_mps.is_finite()
            && from_rad.is_finite()
            && (0.0..80.0).contains(&speed_mps)
            && (-1.0..5000.0).contains(&h_m);
        if !ok {
            self.rejected += 1;
            return false;
        }
        self.accepted += 1;
        let lam = self.set.forgetting;
        if speed_mps >= 0.5 {
            self.dir_n = lam * self.dir_n + from_rad.cos();
            self.dir_e = lam * self.dir_e + from_rad.sin();
        }
        if h_m < MIN_FIT_HEIGHT_M {
            return true;
        }
        let x = (h_m / self.h_ref_m).ln();
        let y = speed_mps.max(MIN_FIT_SPEED_MPS).ln();
        self.s0 = lam * self.s0 + 1.0;
        self.sx = lam * self.sx + x;
        self.sy = lam * self.sy + y;
        self.sxx = lam * self.sxx + x * x;
        self.sxy = lam * self.sxy + x * y;
        self.syy = lam * self.syy + y * y;
        true
    }

    /// Add a WIND_COV-style NED velocity (the direction the air moves TO), m/s.
    pub fn add_ned(&mut self, h_m: f64, wind_n_mps: f64, wind_e_mps: f64) -> bool {
        let speed = wind_n_mps.hypot(wind_e_mps);
        // FROM = TO + 180 deg.
        let from = (-wind_e_mps).atan2(-wind_n_mps);
        self.add(h_m, speed, from)
    }

    /// The current estimate.
    pub fn estimate(&self) -> WindEstimate {
        let from_rad = crate::physics::frames::wrap_2pi(self.dir_e.atan2(self.dir_n));
        let n = self.s0;
        let (mean_x, var_x) = if n > 1e-9 {
            let m = self.sx / n;
            (m, (self.sxx / n - m * m).max(0.0))
        } else {
            (0.0, 0.0)
        };
        let spread = var_x.sqrt();
        let w0 = self.set.prior_weight;
        // Full 2-parameter fit with a prior of weight w0 on each parameter:
        // minimise sum (y - a - p x)^2 + w0 (a - a0)^2 + w0 (p - p0)^2.
        let a11 = n + w0;
        let a12 = self.sx;
        let a22 = self.sxx + w0;
        let b1 = self.sy + w0 * self.prior_ln_vr;
        let b2 = self.sxy + w0 * self.prior_p;
        let det = a11 * a22 - a12 * a12;
        let (a_full, p_full) = if det.abs() > 1e-12 {
            ((a22 * b1 - a12 * b2) / det, (a11 * b2 - a12 * b1) / det)
        } else {
            (self.prior_ln_vr, self.prior_p)
        };
        // Residual variance of the full fit and the standard error of p.
        let rss = (self.syy - 2.0 * a_full * self.sy - 2.0 * p_full * self.sxy
            + a_full * a_full * n
            + 2.0 * a_full * p_full * self.sx
            + p_full * p_full * self.sxx)
            .max(0.0);
        let sigma2 = if n > 2.5 { rss / (n - 2.0) } else { 1.0 };
        let se_p = if n * var_x > 1e-12 {
            (sigma2.max(1e-6) / (n * var_x)).sqrt()
        } else {
            f64::INFINITY
        };
        let spread_ok = (spread / self.set.min_log_height_spread).min(1.0);
        let samples_ok = (n / self.set.min_samples).min(1.0);
        let precision = 1.0 / (1.0 + (se_p / 0.02).powi(2));
        let confidence = if se_p.is_finite() {
            (spread_ok * samples_ok * precision).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let trusted = confidence >= self.set.trust_confidence
            && spread >= self.set.min_log_height_spread
            && p_full.is_finite()
            && (0.01..=1.0).contains(&p_full);
        let (ln_vr, p) = if trusted {
            (a_full, p_full)
        } else if n > 1e-9 {
            // Only V_R with the configured p: a = mean(y - p0 x).
            let p0 = self.prior_p;
            let a = (self.sy - p0 * self.sx + w0 * self.prior_ln_vr) / (n + w0);
            let _ = mean_x;
            (a, p0)
        } else {
            (self.prior_ln_vr, self.prior_p)
        };
        let v_ref = ln_vr.exp();
        WindEstimate {
            v_ref_mps: if v_ref.is_finite() { v_ref } else { 0.0 },
            exponent: p,
            h_ref_m: self.h_ref_m,
            from_rad,
            confidence,
            log_height_spread: spread,
            samples: n,
            fitted_exponent: trusted,
        }
    }
}

/// Solar attenuation: measured MPPT input power against the panel model.
#[derive(Debug, Clone)]
pub struct SolarEstimator {
    forgetting: f64,
    min_model_w: f64,
    smm: f64,
    smp: f64,
    n: f64,
}

impl SolarEstimator {
    /// A new estimator (factor 1 until fed).
    pub fn new(forgetting: f64, min_model_w: f64) -> Self {
        SolarEstimator {
            forgetting,
            min_model_w,
            smm: 0.0,
            smp: 0.0,
            n: 0.0,
        }
    }

    /// One pair of modelled and measured panel power, W. Returns false when unused.
    pub fn add(&mut self, model_w: f64, measured_w: f64) -> bool {
        if !(model_w.is_finite() && measured_w.is_finite())
            || model_w < self.min_model_w
            || !(0.0..1e5).contains(&measured_w)
        {
            return false;
        }
        let l = self.forgetting;
        self.smm = l * self.smm + model_w * model_w;
        self.smp = l * self.smp + model_w * measured_w;
        self.n = l * self.n + 1.0;
        true
    }

    /// Attenuation factor (1 until enough data), and its confidence 0..1.
    pub fn factor(&self) -> (f64, f64) {
        if self.n < 3.0 || self.smm <= 0.0 {
            return (1.0, 0.0);
        }
        let k = (self.smp / self.smm).clamp(0.0, 1.2);
        (k, (self.n / 20.0).min(1.0))
    }
}

/// Modelled panel (MPPT input) power, W: `I_0 S_w eta_sc eta_asc cos<n_s, n_w>` (eqs. 4-5
/// without `eta_m eta_T`), with the wing normal from the body attitude (roll, pitch, true
/// yaw; NED Euler angles) and the sun's ENU unit vector and irradiance.
pub fn panel_model_w(
    ac: &crate::physics::dynamics::Aircraft,
    sun: &crate::physics::sun::Sun,
    roll_rad: f64,
    pitch_rad: f64,
    yaw_rad: f64,
) -> f64 {
    if sun.dir_enu[2] <= 0.0 || sun.irradiance_w_m2 <= 0.0 {
        return 0.0;
    }
    let (sr, cr) = roll_rad.sin_cos();
    let (sp, cp) = pitch_rad.sin_cos();
    let (sy, cy) = yaw_rad.sin_cos();
    // Body z (down) axis in NED for ZYX Euler angles; the upper-surface normal is -z_b.
    let zb = [cr * sp * cy + sr * sy, cr * sp * sy - sr * cy, cr * cp];
    let n_enu = [-zb[1], -zb[0], zb[2]];
    let c = n_enu[0] * sun.dir_enu[0] + n_enu[1] * sun.dir_enu[1] + n_enu[2] * sun.dir_enu[2];
    if c <= 0.0 {
        return 0.0;
    }
    sun.irradiance_w_m2 * ac.solar.panel_area_eff_m2(ac.wing_area_m2) * c
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn set() -> WindEstimatorSettings {
        WindEstimatorSettings {
            forgetting: 0.997,
            prior_weight: 5.0,
            min_log_height_spread: 0.25,
            min_samples: 40.0,
            trust_confidence: 0.5,
        }
    }

    #[test]
    fn converges_to_a_changed_profile_from_heights_of_a_cycle() {
        let mut e = WindEstimator::new(set(), 8.0, 20.0, 0.25, 0.0);
        let truth = |h: f64, vr: f64, p: f64| vr * (h / 20.0f64).powf(p);
        for k in 0..3000 {
            let h = 12.0 + 10.0 * (k as f64 * 0.05).sin();
            e.add(h, truth(h, 6.0, 0.4), 0.3);
        }
        let w = e.estimate();
        assert!(w.fitted_exponent, "{w:?}");
        assert!((w.v_ref_mps - 6.0).abs() < 0.05, "{w:?}");
        assert!((w.exponent - 0.4).abs() < 0.01, "{w:?}");
        assert!((w.from_rad - 0.3).abs() < 1e-6);
        assert!(w.confidence > 0.5);
    }

    #[test]
    fn one_height_fits_only_v_ref_and_keeps_configured_p() {
        let mut e = WindEstimator::new(set(), 8.0, 20.0, 0.25, 0.0);
        for _ in 0..500 {
            e.add(30.0, 7.0, 0.0);
        }
        let w = e.estimate();
        assert!(!w.fitted_exponent);
        assert_eq!(w.exponent, 0.25);
        // V_R so that V_R (30/20)^0.25 = 7.
        assert!(
            (w.v_ref_mps - 7.0 / 1.5f64.powf(0.25)).abs() < 0.05,
            "{w:?}"
        );
    }

    #[test]
    fn nan_and_absurd_samples_change_nothing() {
        let mut e = WindEstimator::new(set(), 8.0, 20.0, 0.25, 0.0);
        for k in 0..200 {
            let h = 10.0 + k as f64 * 0.05;
            e.add(h, 8.0 * (h / 20.0f64).powf(0.25), 0.1);
        }
        let before = e.estimate();
        assert!(!e.add(10.0, f64::NAN, 0.1));
        assert!(!e.add(f64::INFINITY, 5.0, 0.1));
        assert!(!e.add(10.0, 5.0, f64::NAN));
        assert!(!e.add(10.0, -3.0, 0.1));
        assert_eq!(before, e.estimate());
    }

    #[test]
    fn solar_factor_recovers_attenuation() {
        let mut s = SolarEstimator::new(0.99, 5.0);
        for k in 0..100 {
            let m = 50.0 + k as f64;
            s.add(m, 0.7 * m);
        }
        assert!((s.factor().0 - 0.7).abs() < 1e-9);
        assert!(!s.add(f64::NAN, 1.0));
    }

    #[test]
    fn level_wing_under_zenith_sun_sees_full_irradiance() {
        let ac = crate::physics::dynamics::Aircraft::paper();
        let sun = crate::physics::sun::Sun {
            dir_enu: [0.0, 0.0, 1.0],
            irradiance_w_m2: 1000.0,
        };
        let p = panel_model_w(&ac, &sun, 0.0, 0.0, 1.0);
        assert!((p - 1000.0 * ac.solar.panel_area_eff_m2(ac.wing_area_m2)).abs() < 1e-9);
        // Rolled 60 deg: cos 60.
        let p60 = panel_model_w(&ac, &sun, 60f64.to_radians(), 0.0, 1.0);
        assert!((p60 - 0.5 * p).abs() < 1e-9);
    }
}
