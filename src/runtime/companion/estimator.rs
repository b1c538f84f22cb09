//! Solar-state estimation from MAVLink samples (the wind profile is fitted in
//! [`super::profile_fit`]).
//!
//! # Solar attenuation
//! The panel model (eqs. 4-5 on the MPPT input side, `I_0 S_w eta_sc eta_asc cos<n_s,n_w>`)
//! against the measured MPPT input power `V x I`: a forgetting least-squares ratio
//! `k = sum(P_meas P_model) / sum(P_model^2)`, clamped to `0..1.2`.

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
