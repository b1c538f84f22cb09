//! Solar power on the wing: eqs. 4-5 and 22-25.

use super::Scalar;
use serde::{Deserialize, Serialize};

/// Efficiencies of the solar power chain (Table 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolarChain {
    /// `eta_sc`, solar-cell conversion efficiency.
    pub eta_sc: f64,
    /// `eta_asc`, panel area / wing area.
    pub eta_asc: f64,
    /// `eta_m`, energy-management (MPPT, charger) efficiency.
    pub eta_m: f64,
    /// `eta_T`, propulsion efficiency.
    pub eta_t: f64,
}

impl SolarChain {
    /// Electrical panel output per unit of normal irradiance on the wing, m^2:
    /// `S_w eta_sc eta_asc` (the MPPT input side).
    pub fn panel_area_eff_m2(&self, wing_area_m2: f64) -> f64 {
        wing_area_m2 * self.eta_sc * self.eta_asc
    }

    /// Eq. 22's `I_1 = I_0 S_w eta_sc eta_asc eta_m eta_T`, W: the mechanical-equivalent solar
    /// power with the wing normal to the sun.
    pub fn i1_w(&self, irradiance_w_m2: f64, wing_area_m2: f64) -> f64 {
        irradiance_w_m2 * self.panel_area_eff_m2(wing_area_m2) * self.eta_m * self.eta_t
    }
}

/// Eq. 23: unit normal of the wing (upper surface) in the paper frame, for heading `psi`,
/// flight-path angle `gamma` and bank `mu`.
pub fn wing_normal<S: Scalar>(psi_rad: S, gamma_rad: S, mu_rad: S) -> [S; 3] {
    let (sp, cp) = psi_rad.sin_cos();
    let (sg, cg) = gamma_rad.sin_cos();
    let (sm, cm) = mu_rad.sin_cos();
    [sm * cp - sg * cm * sp, -(sm * sp) - sg * cm * cp, cm * cg]
}

/// Eq. 4 / eq. 24: `cos <n_s, n_w>` for a sun unit vector in the paper frame.
pub fn cos_incidence<S: Scalar>(sun_dir: [f64; 3], psi_rad: S, gamma_rad: S, mu_rad: S) -> S {
    let n = wing_normal(psi_rad, gamma_rad, mu_rad);
    n[0] * sun_dir[0] + n[1] * sun_dir[1] + n[2] * sun_dir[2]
}

/// Eqs. 5 / 22: mechanical-equivalent solar power `P_sun = I_1 cos<n_s, n_w>`, W, zero when
/// the sun is below the horizon (`n_s3 <= 0`) or behind the panel (`cos <= 0`).
///
/// The `max(0, .)` makes it piecewise smooth; derivatives are those of the active branch.
pub fn solar_power_w<S: Scalar>(
    i1_w: f64,
    sun_dir: [f64; 3],
    psi_rad: S,
    gamma_rad: S,
    mu_rad: S,
) -> S {
    if i1_w <= 0.0 || sun_dir[2] <= 0.0 {
        return S::from(0.0);
    }
    let c = cos_incidence(sun_dir, psi_rad, gamma_rad, mu_rad);
    if c.re() <= 0.0 {
        S::from(0.0)
    } else {
        c * i1_w
    }
}

/// Eq. 24's `A` and `B` of `cos<n_s,n_w> = A sin(mu) + B cos(mu)`.
pub fn incidence_ab(sun_dir: [f64; 3], psi_rad: f64, gamma_rad: f64) -> (f64, f64) {
    let (sp, cp) = psi_rad.sin_cos();
    let (sg, cg) = gamma_rad.sin_cos();
    let [n1, n2, n3] = sun_dir;
    let a = cp * n1 - sp * n2;
    let b = -sg * sp * n1 - sg * cp * n2 + cg * n3;
    (a, b)
}

/// Eq. 25: the best-bank solar factor `max_mu cos<n_s,n_w> = sqrt(A^2 + B^2)` and the bank
/// that reaches it (`sin mu = A / sqrt(A^2+B^2)`, `cos mu = B / sqrt(A^2+B^2)`), rad.
pub fn best_bank_factor(sun_dir: [f64; 3], psi_rad: f64, gamma_rad: f64) -> (f64, f64) {
    let (a, b) = incidence_ab(sun_dir, psi_rad, gamma_rad);
    ((a * a + b * b).sqrt(), a.atan2(b))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn wing_normal_is_unit_and_level_wing_points_up() {
        let n = wing_normal(0.3f64, 0.0, 0.0);
        assert!((n[2] - 1.0).abs() < 1e-12);
        for (p, g, m) in [(0.1, 0.2, 0.3), (-2.0, 0.7, -1.0), (3.0, -0.5, 0.9)] {
            let n = wing_normal(p, g, m);
            let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((l - 1.0f64).abs() < 1e-12);
        }
    }

    #[test]
    fn zero_below_horizon_or_behind_panel() {
        assert_eq!(
            solar_power_w(100.0, [0.0, 0.6, -0.8], 0.0f64, 0.0, 0.0),
            0.0
        );
        // Sun up, wing rolled so its normal points away from the sun.
        let s = [0.0, 0.995, 0.0998];
        let p = solar_power_w(100.0, s, std::f64::consts::FRAC_PI_2, 0.0, 1.5);
        assert_eq!(p, 0.0);
        // Rolled the other way the panel faces the low sun.
        let p = solar_power_w(100.0, s, std::f64::consts::FRAC_PI_2, 0.0, -1.5);
        assert!(p > 90.0, "{p}");
    }
}
