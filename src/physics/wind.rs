//! Wind shear profiles: the power law of eq. 1 and a logarithmic profile.
//!
//! Both give the horizontal wind speed `V_w(h)` (m/s, blowing along the wind-aligned `+x`)
//! and its gradient `dV_w/dh` (1/s) that drives dynamic soaring (eqs. 13, 14, 20).
//!
//! # Behaviour near the ground
//! `dV_w/dh` of the power law grows without bound as `h -> 0` (docs/paper-notes.md). Below
//! the floor height `h_floor_m` each profile is continued by the quadratic `a h + c h^2` that matches
//! the profile's value and gradient at the floor (C1), and at or below `h = 0` the speed is 0
//! with the finite gradient `a`. No NaN or infinity for any finite `h`.

use super::Scalar;
use serde::{Deserialize, Serialize};

/// Shape of the wind profile.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum WindProfile {
    /// Eq. 1: `V_w(h) = V_R (h / H_R)^p`.
    PowerLaw {
        /// `V_R`, wind speed at the reference height, m/s.
        v_ref_mps: f64,
        /// `H_R`, reference height, m.
        h_ref_m: f64,
        /// `p`, power-law exponent (gradient intensity), dimensionless.
        exponent: f64,
    },
    /// Logarithmic profile `V_w(h) = V_R ln(h / z0) / ln(H_R / z0)`.
    Log {
        /// `V_R`, wind speed at the reference height, m/s.
        v_ref_mps: f64,
        /// `H_R`, reference height, m.
        h_ref_m: f64,
        /// Surface roughness length `z0`, m.
        roughness_m: f64,
    },
    /// No wind at all (the "no dynamic soaring" comparisons of the paper).
    Calm,
}

impl WindProfile {
    /// The paper's default field: `H_R = 20 m`, `p = 0.25`, `V_R = 8 m/s` (section 2.1).
    pub const PAPER: WindProfile = WindProfile::PowerLaw {
        v_ref_mps: 8.0,
        h_ref_m: 20.0,
        exponent: 0.25,
    };

    /// Reference speed `V_R`, m/s (0 for calm).
    pub fn v_ref_mps(&self) -> f64 {
        match *self {
            WindProfile::PowerLaw { v_ref_mps, .. } | WindProfile::Log { v_ref_mps, .. } => {
                v_ref_mps
            }
            WindProfile::Calm => 0.0,
        }
    }

    /// A copy with another reference speed (calm stays calm).
    pub fn with_v_ref(&self, v: f64) -> WindProfile {
        match *self {
            WindProfile::PowerLaw {
                h_ref_m, exponent, ..
            } => WindProfile::PowerLaw {
                v_ref_mps: v,
                h_ref_m,
                exponent,
            },
            WindProfile::Log {
                h_ref_m,
                roughness_m,
                ..
            } => WindProfile::Log {
                v_ref_mps: v,
                h_ref_m,
                roughness_m,
            },
            WindProfile::Calm => WindProfile::Calm,
        }
    }

    /// Speed and gradient of the unblended profile at `h > 0`.
    fn raw<S: Scalar>(&self, h_m: S) -> (S, S) {
        match *self {
            WindProfile::PowerLaw {
                v_ref_mps,
                h_ref_m,
                exponent,
            } => {
                let ratio = h_m * (1.0 / h_ref_m);
                let v = ratio.powf(exponent) * v_ref_mps;
                let g = v * exponent / h_m;
                (v, g)
            }
            WindProfile::Log {
                v_ref_mps,
                h_ref_m,
                roughness_m,
            } => {
                let k = v_ref_mps / (h_ref_m / roughness_m).ln();
                let v = (h_m * (1.0 / roughness_m)).ln() * k;
                let g = h_m.recip() * k;
                (v, g)
            }
            WindProfile::Calm => (S::from(0.0), S::from(0.0)),
        }
    }
}

/// A wind field: a profile, the direction it blows FROM, and the floor height for the
/// near-ground continuation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WindField {
    /// Profile shape and strength.
    pub profile: WindProfile,
    /// Direction the wind comes FROM, rad clockwise from true north (MAVLink WIND convention).
    pub from_rad: f64,
    /// Height below which the profile is continued quadratically, m (> 0).
    pub h_floor_m: f64,
}

impl WindField {
    /// Default floor height for the near-ground continuation, m. Below the smallest clearance
    /// `h_min` the optimiser is used with (0.5 m in the robustness grid): the continuation is
    /// only C1, and a jump of `d2V_w/dh2` right at the clearance, where an optimal cycle's
    /// lowest point rests, makes the SQP zigzag (with the floor at 0.5 m, conditions with
    /// `h_min = 0.5 m` end at the iteration limit).
    pub const DEFAULT_FLOOR_M: f64 = 0.25;

    /// A field from the north (the paper's case) with the default floor.
    pub fn new(profile: WindProfile) -> Self {
        WindField {
            profile,
            from_rad: 0.0,
            h_floor_m: Self::DEFAULT_FLOOR_M,
        }
    }

    /// Wind speed `V_w(h)`, m/s, and gradient `dV_w/dh`, 1/s (eq. 1 and eq. 13's factor).
    pub fn speed_and_gradient<S: Scalar>(&self, h_m: S) -> (S, S) {
        let hf = self.h_floor_m.max(1e-3);
        if h_m.re() >= hf {
            return self.profile.raw(h_m);
        }
        let (vf, gf): (f64, f64) = self.profile.raw(hf);
        let c = (gf - vf / hf) / hf;
        let a = 2.0 * vf / hf - gf;
        if h_m.re() <= 0.0 {
            (S::from(0.0), S::from(a))
        } else {
            (h_m * a + h_m * h_m * c, S::from(a) + h_m * (2.0 * c))
        }
    }

    /// Wind speed at height `h`, m/s.
    pub fn speed_mps(&self, h_m: f64) -> f64 {
        self.speed_and_gradient(h_m).0
    }

    /// Wind gradient at height `h`, 1/s.
    pub fn gradient_per_s(&self, h_m: f64) -> f64 {
        self.speed_and_gradient(h_m).1
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn power_law_matches_eq1_and_its_derivative() {
        let w = WindField::new(WindProfile::PAPER);
        assert!((w.speed_mps(20.0) - 8.0).abs() < 1e-12);
        assert!((w.speed_mps(12.0) - 8.0 * (0.6f64).powf(0.25)).abs() < 1e-12);
        for h in [1.0, 3.0, 12.0, 40.0] {
            let d = 1e-6;
            let fd = (w.speed_mps(h + d) - w.speed_mps(h - d)) / (2.0 * d);
            assert!((fd - w.gradient_per_s(h)).abs() < 1e-6);
        }
    }

    #[test]
    fn finite_at_and_below_ground_and_continuous_at_floor() {
        for profile in [
            WindProfile::PAPER,
            WindProfile::Log {
                v_ref_mps: 8.0,
                h_ref_m: 20.0,
                roughness_m: 0.03,
            },
        ] {
            let w = WindField::new(profile);
            for h in [-5.0, -1e-9, 0.0, 1e-12, 0.1, 0.49] {
                let (v, g) = w.speed_and_gradient(h);
                assert!(v.is_finite() && g.is_finite() && v >= 0.0, "{h} {v} {g}");
            }
            let hf = w.h_floor_m;
            let (v0, g0) = w.speed_and_gradient(hf - 1e-9);
            let (v1, g1) = w.speed_and_gradient(hf + 1e-9);
            assert!((v0 - v1).abs() < 1e-6 && (g0 - g1).abs() < 1e-5);
        }
    }

    #[test]
    fn log_profile_hits_reference() {
        let w = WindField::new(WindProfile::Log {
            v_ref_mps: 6.0,
            h_ref_m: 10.0,
            roughness_m: 0.1,
        });
        assert!((w.speed_mps(10.0) - 6.0).abs() < 1e-12);
        assert!(w.speed_mps(5.0) < 6.0);
    }
}
