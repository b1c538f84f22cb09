//! The wind-profile fit from the companion's samples (power law or log law, chosen by
//! residual over the cycle's band).
//!
//! # Samples
//! Each sample is a horizontal wind speed at the aircraft's height: the companion's own wind
//! triangle ([`super::wind_estimate`], at the state rate) or, while that is unavailable, the
//! autopilot's WIND message. Samples carry a weight (1 for a WIND message at its 10 Hz
//! rate; the sample interval times 10 Hz for the triangle), so the memory is the same in
//! flight time whatever the source's rate.
//!
//! # Memory, drift and a kept shape
//! Samples go into bins of `ln h` (width [`BIN_LOG_WIDTH`], about 4 % of the height), each
//! holding forgotten sums (forgetting `lambda` per unit weight) of weight, `h`, `V`, `V^2`
//! and of the sample's age `tau` (`tau`, `tau^2`, `tau V`). The strength is allowed to drift
//! linearly over the memory, `V = (V_R + b tau) f(h)`, so a wind that strengthens while the
//! aircraft loiters at one height is not read as a shape.
//!
//! The last *identified* shape (model, `p` or `z0`) is kept while the data cannot identify
//! one (a loiter after a survey), its confidence decaying with a memory
//! [`SHAPE_MEMORY_FACTOR`] times the data's; a fit at least as confident as the decayed
//! one replaces it. A shape in use stays in use until its confidence falls below
//! [`TRUST_HOLD_FRACTION`] of `trust_confidence`. `V_R` always comes from the current data
//! with the shape in use (their weighted mean over the memory, without the drift term).
//!
//! # Two profile models, chosen by residual
//! - Eq. 1's power law `V_w = V_R (h/H_R)^p`;
//! - the log law `V_w = V_* ln(h/z0) / kappa`, written `V_w = V_R ln(h/z0) / ln(H_R/z0)`.
//!
//! Both are linear in `V_R` for a fixed shape parameter, so the fit is a one-dimensional
//! search over `p` (or `ln z0`) of the residual sum of squares in speed,
//!
//! $$ RSS(s) = \sum_b S_{VV,b} - \frac{(\sum_b n_b \bar V_b f_s(h_b))^2}{\sum_b n_b f_s(h_b)^2} $$
//!
//! over the bins `b` inside the height band the cycle uses ([`WindEstimator::set_band`];
//! all bins while the band holds fewer than three). The log law is chosen when its residual
//! is below [`LOG_PREFERENCE`] times the power law's (eq. 1 is the planner's model and the
//! default).
//!
//! # What the planner gets
//! The planner takes eq. 1. For a log-law fit the estimate carries the **best power-law
//! equivalent over the band**: `(V_R, p)` minimising the squared speed difference to the
//! fitted log law at [`EQUIV_POINTS`] heights evenly spread over the band (the band the
//! cycle flies through; outside it the two differ more). Its rms difference over the band is
//! reported (`equiv_rms_mps`).
//!
//! # Confidence of `p`
//! The product of three factors in `0..1`: the height spread (std of `ln(h/H_R)` over the
//! band's remembered samples against `min_log_height_spread`), the sample count against
//! `min_samples`, and the precision `1 / (1 + (se_p / 0.02)^2)` with `se_p` from the
//! curvature of `RSS(p)`. Without height spread it stays low whatever the sample count;
//! below `trust_confidence` only `V_R` is fitted (weak prior on the configured `V_R`,
//! `prior_weight` samples) with the last identified `p` (the power-law equivalent of a log
//! law), or the configured `p` before any was identified: a fit whose confidence dips (old
//! and new samples mixed after the wind changed, heights forgotten in a loiter) keeps the
//! shape it knew rather than jumping back to the configuration.
//!
//! # Wind direction
//! A forgetting mean of the unit vector of the FROM direction (MAVLink WIND convention).

use crate::physics::wind::{WindField, WindProfile};

/// Width of a height bin in `ln h`.
pub const BIN_LOG_WIDTH: f64 = 0.04;
/// Lowest height of a usable sample, m (the profile is not meant for the ground layer).
pub const MIN_FIT_HEIGHT_M: f64 = 0.5;
/// Highest height of a binned sample, m.
pub const MAX_FIT_HEIGHT_M: f64 = 1000.0;
/// A kept shape's confidence decays this many times slower than the data are forgotten.
pub const SHAPE_MEMORY_FACTOR: f64 = 10.0;
/// Hysteresis of the trust in a fitted shape: once trusted, it stays trusted until its
/// confidence falls below this fraction of `trust_confidence` (a confidence hovering at the
/// threshold does not switch `p` between the fit and the configured value).
pub const TRUST_HOLD_FRACTION: f64 = 0.8;
/// The log law is chosen when its band residual is below this fraction of the power law's.
pub const LOG_PREFERENCE: f64 = 0.95;
/// Heights over the band at which the power-law equivalent of a log law is matched.
pub const EQUIV_POINTS: usize = 24;
/// Search range of the power-law exponent.
const P_RANGE: (f64, f64) = (0.0, 1.2);
/// Smallest roughness length searched, m.
const Z0_MIN_M: f64 = 1e-5;

/// Which profile model the data fit best.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FittedModel {
    /// Eq. 1 (or the configured profile when the fit is not trusted).
    PowerLaw,
    /// The log law, with its roughness length `z0` (m) and `V_R` at `H_R` (m/s).
    Log {
        /// `z0`, m.
        roughness_m: f64,
        /// `V_R` of the log law, m/s.
        v_ref_mps: f64,
    },
}

/// The current wind-profile estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindEstimate {
    /// `V_R` of eq. 1 (for a log-law fit: of its power-law equivalent over the band), m/s.
    pub v_ref_mps: f64,
    /// `p` of eq. 1 (for a log-law fit: of its power-law equivalent over the band).
    pub exponent: f64,
    /// `H_R`, m (configured, fixed).
    pub h_ref_m: f64,
    /// Direction the wind comes FROM, rad clockwise from north.
    pub from_rad: f64,
    /// Confidence of the fitted shape, 0..1.
    pub confidence: f64,
    /// Standard deviation of remembered `ln(h/H_R)` (shape memory, band).
    pub log_height_spread: f64,
    /// Effective number of remembered samples (shape memory, band).
    pub samples: f64,
    /// True when the shape comes from the fit now (otherwise the last identified `p`, or the
    /// configured one before any).
    pub fitted_exponent: bool,
    /// The model chosen by residual.
    pub model: FittedModel,
    /// Rms speed difference between the log law and its power-law equivalent over the band,
    /// m/s (0 for a power-law fit).
    pub equiv_rms_mps: f64,
    /// Rms residual of the power-law and log-law fits over the band, m/s (NaN before a fit).
    pub rms_power_mps: f64,
    /// See `rms_power_mps`.
    pub rms_log_mps: f64,
    /// Height band the fit was evaluated on, m (lowest and highest remembered height when
    /// no band is set).
    pub band_m: (f64, f64),
}

impl WindEstimate {
    /// The estimate as a model wind field for the planner: eq. 1 (the power-law equivalent
    /// of a log-law fit).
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

    /// The fitted profile as it is (a log law when that fits better).
    pub fn fitted_field(&self) -> WindField {
        let profile = match self.model {
            FittedModel::Log {
                roughness_m,
                v_ref_mps,
            } if self.fitted_exponent => WindProfile::Log {
                v_ref_mps: v_ref_mps.max(0.0),
                h_ref_m: self.h_ref_m,
                roughness_m,
            },
            _ => return self.field(),
        };
        WindField {
            profile,
            from_rad: self.from_rad,
            h_floor_m: WindField::DEFAULT_FLOOR_M,
        }
    }

    /// Name of the model in use, for status lines.
    pub fn model_name(&self) -> &'static str {
        match (self.fitted_exponent, self.model) {
            (false, _) => "configured p",
            (true, FittedModel::PowerLaw) => "power law",
            (true, FittedModel::Log { .. }) => "log law",
        }
    }
}

/// Settings of the wind estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WindEstimatorSettings {
    /// Forgetting factor per unit sample weight (strength memory).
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

#[derive(Debug, Clone, Copy, Default)]
struct Bin {
    w: f64,
    wh: f64,
    wv: f64,
    wvv: f64,
    // Age tau (<= 0, in units of sample weight) sums for the strength drift.
    wt: f64,
    wtt: f64,
    wtv: f64,
}

impl Bin {
    /// Forget by `l` and age every remembered sample by `d` weight units.
    fn decay_and_age(&mut self, l: f64, d: f64) {
        // tau -> tau - d: sums of tau and tau^2 shift.
        self.wtt = l * (self.wtt - 2.0 * d * self.wt + d * d * self.w);
        self.wt = l * (self.wt - d * self.w);
        self.wtv = l * (self.wtv - d * self.wv);
        self.w *= l;
        self.wh *= l;
        self.wv *= l;
        self.wvv *= l;
    }
    fn add(&mut self, w: f64, h: f64, v: f64) {
        self.w += w;
        self.wh += w * h;
        self.wv += w * v;
        self.wvv += w * v * v;
    }
}

/// One bin as the fit sees it.
#[derive(Debug, Clone, Copy)]
struct Obs {
    n: f64,
    h: f64,
    sv: f64,
    svv: f64,
    st: f64,
    stt: f64,
    stv: f64,
}

impl Obs {
    fn plain(h: f64, v: f64) -> Obs {
        Obs {
            n: 1.0,
            h,
            sv: v,
            svv: v * v,
            st: 0.0,
            stt: 0.0,
            stv: 0.0,
        }
    }
}

/// A fitted shape, kept while later data cannot identify one.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Shape {
    model: FittedModel,
    p: f64,
    confidence: f64,
    spread: f64,
    samples: f64,
    rms_power: f64,
    rms_log: f64,
    at_weight: f64,
    trusted: bool,
}

/// The wind-profile estimator (see the module documentation).
#[derive(Debug, Clone)]
pub struct WindEstimator {
    set: WindEstimatorSettings,
    h_ref_m: f64,
    prior_v_ref: f64,
    prior_p: f64,
    bins: Vec<Bin>,
    band: Option<(f64, f64)>,
    total_weight: f64,
    kept: Option<Shape>,
    /// The exponent of the last trusted estimate (the fallback below the trust threshold).
    identified_p: Option<f64>,
    // Direction: forgotten sum of unit vectors (north, east).
    dir_n: f64,
    dir_e: f64,
    accepted: u64,
    rejected: u64,
    cached: WindEstimate,
}

fn bin_count() -> usize {
    ((MAX_FIT_HEIGHT_M / MIN_FIT_HEIGHT_M).ln() / BIN_LOG_WIDTH).ceil() as usize + 1
}

fn bin_index(h_m: f64) -> Option<usize> {
    if !(MIN_FIT_HEIGHT_M..MAX_FIT_HEIGHT_M).contains(&h_m) {
        return None;
    }
    Some(((h_m / MIN_FIT_HEIGHT_M).ln() / BIN_LOG_WIDTH).floor() as usize)
}

/// Least squares `V = (a + b tau) f(h)` for the shape values `f(h_b)`, with an optional
/// prior `(a0, w0)` on `a`: returns `(a, rss)`. `a` is the strength now (`tau = 0`).
fn scale_and_rss(
    obs: &[Obs],
    drift: bool,
    prior: (f64, f64),
    f: impl Fn(f64) -> f64,
) -> (f64, f64) {
    let (mut a11, mut a12, mut a22, mut b1, mut b2, mut svv) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for o in obs {
        let fv = f(o.h);
        let ff = fv * fv;
        a11 += o.n * ff;
        a12 += o.st * ff;
        a22 += o.stt * ff;
        b1 += o.sv * fv;
        b2 += o.stv * fv;
        svv += o.svv;
    }
    let (a0, w0) = prior;
    a11 += w0;
    b1 += w0 * a0;
    svv += w0 * a0 * a0;
    if a11 <= 1e-12 || !a11.is_finite() {
        return (a0, svv);
    }
    if drift {
        // A weak ridge on the drift keeps the 2x2 system regular at one age.
        let a22r = a22 + 1e-9 * a11 + 1e-12;
        let det = a11 * a22r - a12 * a12;
        if det > 1e-12 * a11 * a22r {
            let a = (a22r * b1 - a12 * b2) / det;
            let b = (a11 * b2 - a12 * b1) / det;
            return (a, (svv - a * b1 - b * b2).max(0.0));
        }
    }
    let a = b1 / a11;
    (a, (svv - a * b1).max(0.0))
}

/// Golden-section minimum of `g` on `[a, b]` after a coarse grid of `n` points.
fn minimise_1d(a: f64, b: f64, n: usize, g: impl Fn(f64) -> f64) -> f64 {
    let n = n.max(3);
    let step = (b - a) / (n - 1) as f64;
    let mut best = (f64::INFINITY, a);
    for k in 0..n {
        let x = a + step * k as f64;
        let v = g(x);
        if v < best.0 {
            best = (v, x);
        }
    }
    let (mut lo, mut hi) = ((best.1 - step).max(a), (best.1 + step).min(b));
    let r = 0.618_033_988_749_895;
    let mut x1 = hi - r * (hi - lo);
    let mut x2 = lo + r * (hi - lo);
    let (mut g1, mut g2) = (g(x1), g(x2));
    for _ in 0..40 {
        if g1 <= g2 {
            hi = x2;
            x2 = x1;
            g2 = g1;
            x1 = hi - r * (hi - lo);
            g1 = g(x1);
        } else {
            lo = x1;
            x1 = x2;
            g1 = g2;
            x2 = lo + r * (hi - lo);
            g2 = g(x2);
        }
    }
    let x = 0.5 * (lo + hi);
    if g(x) <= best.0 {
        x
    } else {
        best.1
    }
}

/// Power-law shape `(h/H_R)^p`.
fn pow_shape(h: f64, h_ref: f64, p: f64) -> f64 {
    (h / h_ref).powf(p)
}

/// Log-law shape `ln(h/z0) / ln(H_R/z0)`.
fn log_shape(h: f64, h_ref: f64, z0: f64) -> f64 {
    (h / z0).ln() / (h_ref / z0).ln()
}

/// The best power-law equivalent `(V_R, p, rms)` over `band` of the profile `v(h)`: least
/// squares in speed at [`EQUIV_POINTS`] evenly spread heights.
pub fn power_law_equivalent(
    v_of_h: impl Fn(f64) -> f64,
    h_ref_m: f64,
    band_m: (f64, f64),
) -> (f64, f64, f64) {
    let (lo, hi) = (band_m.0.max(MIN_FIT_HEIGHT_M), band_m.1.max(band_m.0 + 0.5));
    let obs: Vec<Obs> = (0..EQUIV_POINTS)
        .map(|k| {
            let h = lo + (hi - lo) * k as f64 / (EQUIV_POINTS - 1) as f64;
            Obs::plain(h, v_of_h(h))
        })
        .collect();
    let fit = |p: f64| scale_and_rss(&obs, false, (0.0, 0.0), |h| pow_shape(h, h_ref_m, p));
    let p = minimise_1d(P_RANGE.0, P_RANGE.1, 49, |p| fit(p).1);
    let (k, rss) = fit(p);
    (k, p, (rss / EQUIV_POINTS as f64).sqrt())
}

impl WindEstimator {
    /// Start from the configured profile `V_R`, `H_R`, `p` and FROM direction.
    pub fn new(
        set: WindEstimatorSettings,
        v_ref_mps: f64,
        h_ref_m: f64,
        exponent: f64,
        from_rad: f64,
    ) -> Self {
        let mut e = WindEstimator {
            set,
            h_ref_m,
            prior_v_ref: v_ref_mps.max(0.0),
            prior_p: exponent,
            bins: vec![Bin::default(); bin_count()],
            band: None,
            total_weight: 0.0,
            kept: None,
            identified_p: None,
            dir_n: from_rad.cos() * 1e-3,
            dir_e: from_rad.sin() * 1e-3,
            accepted: 0,
            rejected: 0,
            cached: WindEstimate {
                v_ref_mps,
                exponent,
                h_ref_m,
                from_rad: crate::physics::frames::wrap_2pi(from_rad),
                confidence: 0.0,
                log_height_spread: 0.0,
                samples: 0.0,
                fitted_exponent: false,
                model: FittedModel::PowerLaw,
                equiv_rms_mps: 0.0,
                rms_power_mps: f64::NAN,
                rms_log_mps: f64::NAN,
                band_m: (f64::NAN, f64::NAN),
            },
        };
        e.refit();
        e
    }

    /// Samples accepted and rejected so far.
    pub fn counts(&self) -> (u64, u64) {
        (self.accepted, self.rejected)
    }

    /// The height band (m) the cycle uses: the models are fitted and compared over it, and
    /// the power-law equivalent is matched over it. None: all remembered heights.
    pub fn set_band(&mut self, band_m: Option<(f64, f64)>) {
        let band = band_m.filter(|(lo, hi)| lo.is_finite() && hi.is_finite() && hi > lo);
        if band != self.band {
            self.band = band;
            self.refit();
        }
    }

    /// The band set with [`Self::set_band`].
    pub fn band(&self) -> Option<(f64, f64)> {
        self.band
    }

    /// Add one sample of weight 1: horizontal wind `speed_mps` FROM `from_rad` at height
    /// `h_m`. Non-finite or out-of-range values are rejected (returns false) and change
    /// nothing.
    pub fn add(&mut self, h_m: f64, speed_mps: f64, from_rad: f64) -> bool {
        self.add_weighted(h_m, speed_mps, from_rad, 1.0)
    }

    /// Add one sample of weight `weight` (see the module documentation).
    pub fn add_weighted(&mut self, h_m: f64, speed_mps: f64, from_rad: f64, weight: f64) -> bool {
        let ok = h_m.is_finite()
            && speed_mps.is_finite()
            && from_rad.is_finite()
            && weight.is_finite()
            && weight > 0.0
            && weight <= 100.0
            && (0.0..80.0).contains(&speed_mps)
            && (-1.0..5000.0).contains(&h_m);
        if !ok {
            self.rejected += 1;
            return false;
        }
        self.accepted += 1;
        let lam = self.set.forgetting.powf(weight);
        if speed_mps >= 0.5 {
            self.dir_n = lam * self.dir_n + weight * from_rad.cos();
            self.dir_e = lam * self.dir_e + weight * from_rad.sin();
        }
        for b in self.bins.iter_mut() {
            if b.w > 1e-12 {
                b.decay_and_age(lam, weight);
            } else {
                *b = Bin::default();
            }
        }
        self.total_weight += weight;
        if let Some(i) = bin_index(h_m) {
            self.bins[i].add(weight, h_m, speed_mps);
        }
        self.refit();
        true
    }

    /// Add a WIND_COV-style NED velocity (the direction the air moves TO), m/s.
    pub fn add_ned(&mut self, h_m: f64, wind_n_mps: f64, wind_e_mps: f64) -> bool {
        self.add_ned_weighted(h_m, wind_n_mps, wind_e_mps, 1.0)
    }

    /// [`Self::add_ned`] with a weight.
    pub fn add_ned_weighted(
        &mut self,
        h_m: f64,
        wind_n_mps: f64,
        wind_e_mps: f64,
        weight: f64,
    ) -> bool {
        let speed = wind_n_mps.hypot(wind_e_mps);
        // FROM = TO + 180 deg.
        let from = (-wind_e_mps).atan2(-wind_n_mps);
        self.add_weighted(h_m, speed, from, weight)
    }

    /// The current estimate.
    pub fn estimate(&self) -> WindEstimate {
        self.cached
    }

    fn observations(&self, band: Option<(f64, f64)>) -> Vec<Obs> {
        self.bins
            .iter()
            .filter(|b| b.w > 1e-6)
            .map(|b| Obs {
                n: b.w,
                h: b.wh / b.w,
                sv: b.wv,
                svv: b.wvv,
                st: b.wt,
                stt: b.wtt,
                stv: b.wtv,
            })
            .filter(|o| band.map(|(lo, hi)| o.h >= lo && o.h <= hi).unwrap_or(true))
            .collect()
    }

    /// Confidence a kept shape still has after `age_weight` more sample weight.
    fn decayed(&self, k: &Shape) -> f64 {
        let memory = SHAPE_MEMORY_FACTOR / (1.0 - self.set.forgetting).max(1e-9);
        k.confidence * (-(self.total_weight - k.at_weight).max(0.0) / memory).exp()
    }

    fn refit(&mut self) {
        let from_rad = crate::physics::frames::wrap_2pi(self.dir_e.atan2(self.dir_n));
        let h_ref = self.h_ref_m;
        let all = self.observations(None);
        let mut obs = self.observations(self.band);
        let mut used_band = self.band.is_some();
        if obs.len() < 3 {
            obs = all.clone();
            used_band = false;
        }
        let n: f64 = obs.iter().map(|o| o.n).sum();
        let band_m = match self.band {
            Some(b) if used_band => b,
            _ => (
                obs.iter().map(|o| o.h).fold(f64::INFINITY, f64::min),
                obs.iter().map(|o| o.h).fold(f64::NEG_INFINITY, f64::max),
            ),
        };
        let var_x = if n > 1e-9 {
            let m = obs.iter().map(|o| o.n * (o.h / h_ref).ln()).sum::<f64>() / n;
            obs.iter()
                .map(|o| o.n * ((o.h / h_ref).ln() - m).powi(2))
                .sum::<f64>()
                / n
        } else {
            0.0
        };
        let spread = var_x.max(0.0).sqrt();
        // Power law over the band, with the weak prior on p (relative to the speed scale).
        let w0 = self.set.prior_weight;
        let mean_vv = if n > 1e-9 {
            obs.iter().map(|o| o.svv).sum::<f64>() / n
        } else {
            0.0
        };
        let p0 = self.prior_p;
        let none = (0.0, 0.0);
        let pow_rss = |p: f64| scale_and_rss(&obs, true, none, |h| pow_shape(h, h_ref, p)).1;
        let pow_obj = |p: f64| pow_rss(p) + w0 * mean_vv * (p - p0).powi(2);
        let (p_fit, rss_pow) = if obs.len() >= 2 {
            let p = minimise_1d(P_RANGE.0, P_RANGE.1, 49, pow_obj);
            (p, pow_rss(p))
        } else {
            (p0, f64::NAN)
        };
        // se of p from the curvature of RSS(p).
        let se_p = if obs.len() >= 2 && n > 3.5 {
            let d = 0.01;
            let c = pow_obj(p_fit);
            let curv = (pow_obj(p_fit + d) - 2.0 * c + pow_obj(p_fit - d)) / (d * d);
            let sigma2 = (rss_pow / (n - 3.0)).max(1e-6);
            if curv > 1e-12 {
                (2.0 * sigma2 / curv).sqrt()
            } else {
                f64::INFINITY
            }
        } else {
            f64::INFINITY
        };
        // Log law over the band.
        let h_min = obs.iter().map(|o| o.h).fold(f64::INFINITY, f64::min);
        let z_hi = (0.8 * h_min).min(0.5 * h_ref);
        let log_rss = |u: f64| scale_and_rss(&obs, true, none, |h| log_shape(h, h_ref, u.exp())).1;
        let (z0_fit, rss_log) = if obs.len() >= 2 && z_hi > Z0_MIN_M * 10.0 {
            let u = minimise_1d(Z0_MIN_M.ln(), z_hi.ln(), 41, log_rss);
            (u.exp(), log_rss(u))
        } else {
            (f64::NAN, f64::NAN)
        };
        let spread_ok = (spread / self.set.min_log_height_spread).min(1.0);
        let samples_ok = (n / self.set.min_samples).min(1.0);
        let precision = 1.0 / (1.0 + (se_p / 0.02).powi(2));
        let confidence = if se_p.is_finite() {
            (spread_ok * samples_ok * precision).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let rms = |rss: f64| {
            if n > 1e-9 {
                (rss / n).sqrt()
            } else {
                f64::NAN
            }
        };
        let threshold = if self.cached.fitted_exponent {
            TRUST_HOLD_FRACTION * self.set.trust_confidence
        } else {
            self.set.trust_confidence
        };
        let trusted_now = confidence >= threshold
            && spread >= self.set.min_log_height_spread
            && p_fit.is_finite()
            && (0.01..=1.0).contains(&p_fit);
        let use_log = trusted_now && rss_log.is_finite() && rss_log < LOG_PREFERENCE * rss_pow;
        let now_shape = Shape {
            model: if use_log {
                FittedModel::Log {
                    roughness_m: z0_fit,
                    v_ref_mps: f64::NAN,
                }
            } else {
                FittedModel::PowerLaw
            },
            p: p_fit,
            confidence,
            spread,
            samples: n,
            rms_power: rms(rss_pow),
            rms_log: rms(rss_log),
            at_weight: self.total_weight,
            trusted: trusted_now,
        };
        // Keep the most confident identified shape, its confidence decaying, while the
        // data identify one less confidently (a loiter after a survey, as its heights are
        // forgotten); a fit at least as confident as the decayed one replaces it.
        let keep_old = self
            .kept
            .map(|k| confidence < self.decayed(&k))
            .unwrap_or(false);
        if !keep_old {
            self.kept = Some(now_shape);
        }
        let shape = self.kept.unwrap_or(now_shape);
        let shape_conf = if keep_old {
            self.decayed(&shape)
        } else {
            confidence
        };
        let trusted = shape.trusted && shape_conf >= threshold;
        // Strength with the chosen shape, from all remembered heights: the memory's mean
        // (the drift term serves the shape; extrapolated to now it is noisier).
        let (v_ref, p, model, equiv_rms) = match (trusted, shape.model) {
            (true, FittedModel::Log { roughness_m, .. }) => {
                let (vr_log, _) =
                    scale_and_rss(&all, false, none, |h| log_shape(h, h_ref, roughness_m));
                let (vr, p, rms) = power_law_equivalent(
                    |h| vr_log * log_shape(h, h_ref, roughness_m),
                    h_ref,
                    band_m,
                );
                (
                    vr,
                    p,
                    FittedModel::Log {
                        roughness_m,
                        v_ref_mps: vr_log,
                    },
                    rms,
                )
            }
            (true, FittedModel::PowerLaw) => {
                let (vr, _) = scale_and_rss(&all, false, none, |h| pow_shape(h, h_ref, shape.p));
                (vr, shape.p, FittedModel::PowerLaw, 0.0)
            }
            (false, _) => {
                let pf = self.identified_p.unwrap_or(p0);
                let (vr, _) = scale_and_rss(&all, false, (self.prior_v_ref, w0), |h| {
                    pow_shape(h, h_ref, pf)
                });
                (vr, pf, FittedModel::PowerLaw, 0.0)
            }
        };
        if trusted && p.is_finite() {
            self.identified_p = Some(p);
        }
        self.cached = WindEstimate {
            v_ref_mps: if v_ref.is_finite() {
                v_ref.max(0.0)
            } else {
                0.0
            },
            exponent: p,
            h_ref_m: h_ref,
            from_rad,
            confidence: shape_conf,
            log_height_spread: if keep_old { shape.spread } else { spread },
            samples: if keep_old { shape.samples } else { n },
            fitted_exponent: trusted,
            model,
            equiv_rms_mps: equiv_rms,
            rms_power_mps: if keep_old {
                shape.rms_power
            } else {
                rms(rss_pow)
            },
            rms_log_mps: if keep_old {
                shape.rms_log
            } else {
                rms(rss_log)
            },
            band_m,
        };
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]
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
    fn a_log_law_is_recognised_and_given_its_power_law_equivalent_over_the_band() {
        let mut e = WindEstimator::new(set(), 8.0, 20.0, 0.25, 0.0);
        let (vr, z0) = (7.0, 0.05);
        let truth = |h: f64| vr * (h / z0).ln() / (20.0f64 / z0).ln();
        e.set_band(Some((3.0, 25.0)));
        for k in 0..4000 {
            let h = 14.0 + 11.0 * (k as f64 * 0.03).sin();
            e.add(h, truth(h), 0.0);
        }
        let w = e.estimate();
        assert!(w.fitted_exponent, "{w:?}");
        let FittedModel::Log {
            roughness_m,
            v_ref_mps,
        } = w.model
        else {
            panic!("not a log law: {w:?}");
        };
        assert!((roughness_m / z0 - 1.0).abs() < 0.1, "{w:?}");
        assert!((v_ref_mps - vr).abs() < 0.05, "{w:?}");
        assert!(w.rms_log_mps < 0.5 * w.rms_power_mps, "{w:?}");
        // The equivalent power law matches the log law over the band within its rms, and
        // that rms is small against the wind.
        assert!(w.equiv_rms_mps < 0.15, "{w:?}");
        let f = w.field();
        for h in [3.0, 8.0, 14.0, 20.0, 25.0] {
            assert!((f.speed_mps(h) - truth(h)).abs() < 0.4, "{h}: {w:?}");
        }
        // The fitted field is the log law itself.
        let ff = w.fitted_field();
        assert!((ff.speed_mps(5.0) - truth(5.0)).abs() < 0.05);
    }

    #[test]
    fn a_power_law_stays_a_power_law() {
        let mut e = WindEstimator::new(set(), 8.0, 20.0, 0.25, 0.0);
        for k in 0..3000 {
            let h = 14.0 + 11.0 * (k as f64 * 0.03).sin();
            // Noise of +-0.3 m/s, deterministic.
            let n = 0.3 * ((k * 7919) % 13) as f64 / 6.0 - 0.3;
            e.add(h, 8.0 * (h / 20.0f64).powf(0.18) + n, 0.0);
        }
        let w = e.estimate();
        assert!(
            w.fitted_exponent && w.model == FittedModel::PowerLaw,
            "{w:?}"
        );
        assert!((w.exponent - 0.18).abs() < 0.03, "{w:?}");
    }

    #[test]
    fn without_height_spread_confidence_stays_low_whatever_the_sample_count() {
        let mut e = WindEstimator::new(set(), 8.0, 20.0, 0.25, 0.0);
        for k in 0..20000 {
            // A loiter at 20 +- 0.5 m.
            let h = 20.0 + 0.5 * (k as f64 * 0.1).sin();
            e.add(h, 7.3 * (h / 20.0f64).powf(0.18), 0.0);
        }
        let w = e.estimate();
        assert!(w.confidence < 0.2, "{w:?}");
        assert!(!w.fitted_exponent);
        assert_eq!(w.exponent, 0.25);
    }

    #[test]
    fn a_survey_keeps_identifying_p_while_the_aircraft_then_loiters() {
        let mut e = WindEstimator::new(set(), 8.0, 20.0, 0.25, 0.0);
        let truth = |h: f64| 7.9 * (h / 20.0f64).powf(0.18);
        // Survey: one descent 30 -> 5 m and climb back, 10 Hz, 2 m/s.
        let mut h = 30.0;
        for _ in 0..125 {
            e.add(h, truth(h), 0.0);
            h -= 0.2;
        }
        for _ in 0..125 {
            e.add(h, truth(h), 0.0);
            h += 0.2;
        }
        assert!(e.estimate().fitted_exponent, "{:?}", e.estimate());
        // Then a minute of loitering at 30 m (the data's memory is 33 s).
        // The wind strengthens by 5 % meanwhile.
        for k in 0..600 {
            e.add(
                30.0,
                truth(30.0) * (1.0 + 0.05 * (k + 1) as f64 / 600.0),
                0.0,
            );
        }
        let w = e.estimate();
        assert!(w.fitted_exponent, "{w:?}");
        assert!((w.exponent - 0.18).abs() < 0.03, "{w:?}");
        // The strength follows the recent 5 % increase.
        assert!((w.v_ref_mps / 7.9 - 1.05).abs() < 0.02, "{w:?}");
    }

    #[test]
    fn an_identified_shape_stays_in_use_down_to_the_hold_fraction_of_the_trust() {
        let mut e = WindEstimator::new(set(), 8.0, 20.0, 0.25, 0.0);
        let truth = |h: f64| 7.9 * (h / 20.0f64).powf(0.18);
        let mut h = 30.0;
        for k in 0..250 {
            e.add(h, truth(h), 0.0);
            h += if k < 125 { -0.2 } else { 0.2 };
        }
        assert!(e.estimate().fitted_exponent, "{:?}", e.estimate());
        // A long loiter at one height: the kept shape's confidence decays through the trust
        // threshold (0.5) to below the hold (0.4).
        let (mut seen_between, mut seen_below) = (false, false);
        for _ in 0..200_000 {
            e.add(30.0, truth(30.0), 0.0);
            let w = e.estimate();
            let trust = set().trust_confidence;
            if w.confidence < trust && w.confidence >= TRUST_HOLD_FRACTION * trust {
                seen_between = true;
                assert!(w.fitted_exponent, "dropped above the hold: {w:?}");
                assert!((w.exponent - 0.18).abs() < 0.03, "{w:?}");
            }
            if w.confidence < TRUST_HOLD_FRACTION * trust - 0.01 {
                seen_below = true;
                assert!(!w.fitted_exponent, "kept below the hold: {w:?}");
                // Untrusted, the estimate keeps the last identified exponent, not the
                // configured 0.25.
                assert!((w.exponent - 0.18).abs() < 0.03, "{w:?}");
                break;
            }
        }
        assert!(seen_between && seen_below, "{:?}", e.estimate());
        // Untrusted again, a shape needs the full threshold: the same loiter does not bring
        // it back.
        for _ in 0..1000 {
            e.add(30.0, truth(30.0), 0.0);
            assert!(!e.estimate().fitted_exponent);
        }
    }

    #[test]
    fn power_law_equivalent_of_a_power_law_is_itself() {
        let (vr, p, rms) =
            power_law_equivalent(|h| 6.0 * (h / 20.0f64).powf(0.3), 20.0, (2.0, 30.0));
        assert!((vr - 6.0).abs() < 1e-4 && (p - 0.3).abs() < 1e-4 && rms < 1e-6);
    }
}
