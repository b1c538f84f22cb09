//! Flying the plan: the attitude setpoint at the current phase of the cycle.
//!
//! **Phase.** Over a loiter cycle the heading `psi` turns monotonically through `2 pi`, so the
//! phase is the plan time at which the planned `psi` equals the measured one (the aircraft's
//! true yaw rotated into the wind-aligned frame with the current wind FROM direction; see
//! [`crate::physics::frames::true_heading_to_paper_rad`]). Joining at the nearest point and
//! staying in phase despite speed errors both follow from this.
//!
//! **Feed-forward.** The plan's controls at that phase: roll = `mu` (positive `mu` turns
//! toward increasing `psi`, which is clockwise from above, a right bank), pitch from
//! [`crate::physics::attitude::attitude_from_controls`] with the planned `gamma`, and
//! throttle = `T / T_max`.
//!
//! **Feedback.** Height error `e_h = h_plan - h`, flight-path-angle error `e_gamma` and
//! airspeed error `e_V = V_plan - V`:
//!
//! $$ \theta = \theta_{ff} + k_h e_h + k_\gamma e_\gamma - k_V e_V $$
//! $$ T = T_{plan} + m\, k_E\, (g e_h + V e_V) / V $$
//!
//! (pitch moves energy between height and speed, thrust corrects the total specific energy),
//! with the pitch correction and the throttle clamped.

use super::plan::Plan;
use crate::physics::attitude::attitude_from_controls;
use crate::physics::dynamics::Aircraft;
use crate::physics::frames::true_heading_to_paper_rad;

/// Feedback gains.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Pitch per metre of height error, rad/m.
    pub k_height_rad_per_m: f64,
    /// Pitch per rad of flight-path-angle error.
    pub k_gamma: f64,
    /// Pitch per m/s of airspeed error, rad s/m.
    pub k_speed_rad_s_per_m: f64,
    /// Thrust per specific-energy error, 1/s.
    pub k_energy_per_s: f64,
    /// Largest pitch correction, rad.
    pub max_pitch_correction_rad: f64,
}

/// The measured state the tracker needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// Airspeed, m/s.
    pub airspeed_mps: f64,
    /// True yaw (heading), rad clockwise from north.
    pub yaw_rad: f64,
    /// Height above ground, m.
    pub h_m: f64,
    /// Climb rate, m/s (up positive).
    pub climb_mps: f64,
}

impl Measured {
    /// Air-relative flight-path angle `gamma`, rad.
    pub fn gamma_rad(&self) -> f64 {
        (self.climb_mps / self.airspeed_mps.max(1.0))
            .clamp(-1.0, 1.0)
            .asin()
    }
}

/// One setpoint with its diagnostics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setpoint {
    /// Roll, rad.
    pub roll_rad: f64,
    /// Pitch, rad.
    pub pitch_rad: f64,
    /// Throttle fraction 0..1.
    pub thrust: f64,
    /// Phase (plan time), s.
    pub phase_s: f64,
    /// Height error `h_plan - h`, m.
    pub e_h_m: f64,
    /// Airspeed error `V_plan - V`, m/s.
    pub e_v_mps: f64,
    /// Planned height at this phase, m.
    pub h_plan_m: f64,
    /// Planned airspeed at this phase, m/s.
    pub v_plan_mps: f64,
}

/// Phase of the cycle for a measured true yaw and a wind FROM direction.
pub fn phase(plan: &Plan, yaw_rad: f64, wind_from_rad: f64, near_t_s: Option<f64>) -> Option<f64> {
    let psi = true_heading_to_paper_rad(yaw_rad, wind_from_rad);
    plan.phase_from_heading(psi, near_t_s)
}

/// The setpoint at phase `phase_s` for the measured state.
pub fn setpoint(
    plan: &Plan,
    ac: &Aircraft,
    g_mps2: f64,
    gains: &Gains,
    phase_s: f64,
    m: &Measured,
) -> Setpoint {
    let (xs, u) = plan.sample(phase_s);
    let (roll_ff, pitch_ff) = attitude_from_controls(ac, xs.gamma_rad, u.mu_rad, u.cl);
    let e_h = xs.h_m - m.h_m;
    let e_v = xs.v_mps - m.airspeed_mps;
    let e_g = xs.gamma_rad - m.gamma_rad();
    let corr = (gains.k_height_rad_per_m * e_h + gains.k_gamma * e_g
        - gains.k_speed_rad_s_per_m * e_v)
        .clamp(
            -gains.max_pitch_correction_rad,
            gains.max_pitch_correction_rad,
        );
    let v = m.airspeed_mps.max(1.0);
    let t = u.thrust_n + ac.mass_kg * gains.k_energy_per_s * (g_mps2 * e_h + v * e_v) / v;
    let thrust = if ac.thrust_max_n > 0.0 {
        (t / ac.thrust_max_n).clamp(0.0, 1.0)
    } else {
        0.0
    };
    Setpoint {
        roll_rad: roll_ff.clamp(-ac.bank_max_rad, ac.bank_max_rad),
        pitch_rad: (pitch_ff + corr).clamp(-0.7, 0.7),
        thrust,
        phase_s,
        e_h_m: e_h,
        e_v_mps: e_v,
        h_plan_m: xs.h_m,
        v_plan_mps: xs.v_mps,
    }
}

/// Quaternion `[w, x, y, z]` of NED Euler angles roll, pitch, yaw (ZYX), as MAVLink wants.
pub fn quaternion(roll_rad: f64, pitch_rad: f64, yaw_rad: f64) -> [f32; 4] {
    let (sr, cr) = (0.5 * roll_rad).sin_cos();
    let (sp, cp) = (0.5 * pitch_rad).sin_cos();
    let (sy, cy) = (0.5 * yaw_rad).sin_cos();
    [
        (cr * cp * cy + sr * sp * sy) as f32,
        (sr * cp * cy - cr * sp * sy) as f32,
        (cr * sp * cy + sr * cp * sy) as f32,
        (cr * cp * sy - sr * sp * cy) as f32,
    ]
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::physics::dynamics::FlightModel;
    use crate::physics::frames::paper_heading_to_true_rad;
    use crate::physics::wind::{WindField, WindProfile};

    fn gains() -> Gains {
        Gains {
            k_height_rad_per_m: 0.03,
            k_gamma: 0.6,
            k_speed_rad_s_per_m: 0.01,
            k_energy_per_s: 0.3,
            max_pitch_correction_rad: 0.25,
        }
    }

    #[test]
    fn on_plan_the_setpoint_is_the_feed_forward() {
        let ac = Aircraft::paper();
        let model = FlightModel::new(ac, WindField::new(WindProfile::PAPER));
        let plan = super::super::plan::steady_circle(&model, 12.0, 20.0, 0.4, 40);
        let (x, u) = plan.sample(3.0);
        let from = 1.0;
        let yaw = paper_heading_to_true_rad(x.psi_rad, from);
        let ph = phase(&plan, yaw, from, Some(2.9)).unwrap();
        assert!((ph - 3.0).abs() < 1e-6);
        let m = Measured {
            airspeed_mps: 12.0,
            yaw_rad: yaw,
            h_m: 20.0,
            climb_mps: 0.0,
        };
        let sp = setpoint(&plan, &ac, 9.81, &gains(), ph, &m);
        assert!((sp.roll_rad - 0.4).abs() < 1e-12);
        assert!((sp.thrust - u.thrust_n / ac.thrust_max_n).abs() < 1e-9);
        let (_, pitch) = attitude_from_controls(&ac, 0.0, u.mu_rad, u.cl);
        assert!((sp.pitch_rad - pitch).abs() < 1e-12);
        // Too low and slow: nose up and more thrust.
        let low = Measured {
            h_m: 17.0,
            airspeed_mps: 11.0,
            ..m
        };
        let sp2 = setpoint(&plan, &ac, 9.81, &gains(), ph, &low);
        assert!(sp2.thrust > sp.thrust);
        assert!(sp2.pitch_rad > sp.pitch_rad - 0.02);
    }

    #[test]
    fn quaternion_of_pure_roll() {
        let q = quaternion(0.5, 0.0, 0.0);
        assert!((q[0] as f64 - 0.25f64.cos()).abs() < 1e-6);
        assert!((q[1] as f64 - 0.25f64.sin()).abs() < 1e-6);
    }
}
