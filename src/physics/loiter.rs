//! What the aircraft does when nothing steers it: the autopilot's loiter, a level circle of
//! fixed radius over the ground, flown at constant airspeed and height in the wind at that
//! height. Its average net power (eq. 8's `(E_sun - E_T) / t`) is the baseline a dynamic-
//! soaring cycle has to beat.
//!
//! Paper (wind-aligned) frame: the air velocity is `V (sin psi, cos psi)` and the wind
//! `(V_w, 0)`. For the ground course `chi` (the track direction, measured like `psi`) the
//! heading follows from the crosswind balance `V sin(psi - chi) = -V_w cos(chi)` and the
//! ground speed is `V_g = V cos(psi - chi) + V_w sin(chi)`. Around a circle of radius `R`
//! the course turns at `chi_dot = V_g / R`, so the heading turns at
//! `psi_dot = (dpsi/dchi) chi_dot`, and a level turn needs the bank `tan(mu) = V psi_dot / g`
//! (eq. 7 with `gamma = 0`, `V_dot = 0` and no height change, so no wind-gradient power).
//! The lift `L = m g / cos(mu)` sets `C_L`, the drag `D = q S (C_D0 + K_D C_L^2)`, and the
//! thrust `T = D`; the sun power is eq. 5 at `(psi, 0, mu)`. Time averages weight each course
//! by `dt = R dchi / V_g`.

use super::dynamics::FlightModel;
use super::solar::solar_power_w;

/// The loiter's powers, time-averaged over one circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoiterPower {
    /// Average net power `P_sun - P_T` (eq. 8's rate), W.
    pub avg_net_power_w: f64,
    /// Average solar power (mechanical equivalent), W.
    pub sun_w: f64,
    /// Average thrust power `T V`, W.
    pub thrust_w: f64,
    /// Largest bank around the circle, rad.
    pub bank_max_rad: f64,
    /// Largest lift coefficient around the circle.
    pub cl_max: f64,
    /// Time for one circle, s.
    pub period_s: f64,
}

/// The autopilot's loiter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Loiter {
    /// Airspeed, m/s.
    pub v_mps: f64,
    /// Height, m.
    pub h_m: f64,
    /// Radius over the ground, m.
    pub radius_m: f64,
    /// +1 when the course increases (clockwise seen from above, as `psi` does), -1 otherwise.
    pub turn_sign: f64,
}

/// Average powers of `loiter` flown by `model`'s aircraft in its wind, with the sun unit
/// vector `sun_dir` in the wind frame and eq. 22's `I_1` (W). `None` when the wind at that
/// height is at least the airspeed (the circle cannot be held) or the inputs are not finite
/// and positive.
pub fn loiter_power(
    model: &FlightModel,
    sun_dir: [f64; 3],
    i1_w: f64,
    loiter: &Loiter,
    samples: usize,
) -> Option<LoiterPower> {
    let Loiter {
        v_mps: v,
        h_m,
        radius_m: r,
        turn_sign,
    } = *loiter;
    if !(v.is_finite() && v > 0.0 && r.is_finite() && r > 0.0 && h_m.is_finite()) {
        return None;
    }
    let w = model.wind.speed_mps(h_m.max(0.0));
    if !(w.is_finite() && w >= 0.0 && w < v) {
        return None;
    }
    let ac = &model.aircraft;
    let g = model.g_mps2;
    let q_s = 0.5 * model.rho_kg_m3 * v * v * ac.wing_area_m2;
    let s = if turn_sign < 0.0 { -1.0 } else { 1.0 };
    let n = samples.max(16);
    let dchi = std::f64::consts::TAU / n as f64;
    let (mut t_sum, mut sun_sum, mut thr_sum) = (0.0, 0.0, 0.0);
    let (mut bank_max, mut cl_max) = (0.0f64, 0.0f64);
    for k in 0..n {
        // Midpoint rule over the course; the course runs with the turn sense.
        let chi = s * (k as f64 + 0.5) * dchi;
        let sin_d = -(w / v) * chi.cos();
        let d = sin_d.asin();
        let psi = chi + d;
        let vg = v * d.cos() + w * chi.sin();
        if vg <= 0.0 {
            return None;
        }
        // d(psi)/d(chi) = 1 + d(delta)/d(chi), delta = asin(-(w/v) cos chi).
        let dpsi_dchi = 1.0 + (w / v) * chi.sin() / d.cos();
        let psi_dot = s * dpsi_dchi * vg / r;
        let mu = (v * psi_dot / g).atan();
        let cl = ac.mass_kg * g / (q_s * mu.cos());
        let drag = q_s * (ac.cd0 + ac.k_d * cl * cl);
        let dt = r * dchi / vg;
        t_sum += dt;
        thr_sum += drag * v * dt;
        sun_sum += solar_power_w(i1_w, sun_dir, psi, 0.0, mu) * dt;
        bank_max = bank_max.max(mu.abs());
        cl_max = cl_max.max(cl);
    }
    let sun_w = sun_sum / t_sum;
    let thrust_w = thr_sum / t_sum;
    Some(LoiterPower {
        avg_net_power_w: sun_w - thrust_w,
        sun_w,
        thrust_w,
        bank_max_rad: bank_max,
        cl_max,
        period_s: t_sum,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::physics::dynamics::Aircraft;
    use crate::physics::wind::{WindField, WindProfile};

    fn calm() -> FlightModel {
        FlightModel::new(Aircraft::paper(), WindField::new(WindProfile::Calm))
    }

    #[test]
    fn in_calm_air_the_loiter_is_a_steady_level_turn_at_night() {
        let m = calm();
        let l = Loiter {
            v_mps: 12.0,
            h_m: 40.0,
            radius_m: 60.0,
            turn_sign: 1.0,
        };
        let p = loiter_power(&m, [0.0, 0.0, -1.0], 0.0, &l, 360).unwrap();
        // Level turn: tan(mu) = V^2 / (g R), L = m g / cos(mu), T = D.
        let ac = m.aircraft;
        let mu = (12.0f64 * 12.0 / (m.g_mps2 * 60.0)).atan();
        let q_s = 0.5 * m.rho_kg_m3 * 144.0 * ac.wing_area_m2;
        let cl = ac.mass_kg * m.g_mps2 / (q_s * mu.cos());
        let d = q_s * (ac.cd0 + ac.k_d * cl * cl);
        assert!((p.thrust_w - d * 12.0).abs() < 1e-9 * d, "{p:?}");
        assert!((p.bank_max_rad - mu).abs() < 1e-12);
        assert!((p.period_s - std::f64::consts::TAU * 60.0 / 12.0).abs() < 1e-9);
        assert_eq!(p.sun_w, 0.0);
        assert!((p.avg_net_power_w + d * 12.0).abs() < 1e-9 * d);
    }

    #[test]
    fn wind_makes_the_ground_circle_cost_more_and_too_much_wind_has_no_loiter() {
        let wind = |v: f64| {
            FlightModel::new(
                Aircraft::paper(),
                WindField::new(WindProfile::PowerLaw {
                    v_ref_mps: v,
                    h_ref_m: 20.0,
                    exponent: 0.25,
                }),
            )
        };
        let l = Loiter {
            v_mps: 12.0,
            h_m: 20.0,
            radius_m: 60.0,
            turn_sign: 1.0,
        };
        let p0 = loiter_power(&calm(), [0.0, 0.0, -1.0], 0.0, &l, 720).unwrap();
        let p6 = loiter_power(&wind(6.0), [0.0, 0.0, -1.0], 0.0, &l, 720).unwrap();
        // Downwind the course turns fast over the ground: steeper banks, more induced drag.
        assert!(p6.bank_max_rad > p0.bank_max_rad + 0.1, "{p0:?} {p6:?}");
        assert!(p6.thrust_w > p0.thrust_w, "{p0:?} {p6:?}");
        // The circle takes longer than in calm air (upwind leg slow over the ground).
        assert!(p6.period_s > p0.period_s);
        assert!(loiter_power(&wind(12.5), [0.0, 0.0, -1.0], 0.0, &l, 720).is_none());
    }

    #[test]
    fn overhead_sun_in_a_flat_turn_gives_nearly_i1() {
        let l = Loiter {
            v_mps: 15.0,
            h_m: 40.0,
            radius_m: 500.0,
            turn_sign: -1.0,
        };
        let p = loiter_power(&calm(), [0.0, 0.0, 1.0], 100.0, &l, 360).unwrap();
        // cos(mu) of a gentle bank.
        assert!(p.sun_w > 99.0 && p.sun_w <= 100.0, "{p:?}");
        assert!(p.avg_net_power_w < p.sun_w);
    }
}
