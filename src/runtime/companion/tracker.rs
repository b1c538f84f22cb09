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
    /// Vertical acceleration per metre of height error, 1/s^2.
    pub k_height_per_s2: f64,
    /// Vertical acceleration per m/s of climb-rate error, 1/s.
    pub k_climb_per_s: f64,
    /// Look-ahead on the plan's controls, s (the autopilot's attitude lag).
    pub lead_s: f64,
    /// Thrust per specific-energy error, 1/s.
    pub k_energy_per_s: f64,
    /// Largest correction of `C_L`.
    pub max_cl_correction: f64,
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

/// Largest rate of the phase correction toward the heading phase, s per s: the phase runs
/// between `1 - PHASE_SLEW` and `1 + PHASE_SLEW` times flight time.
pub const PHASE_SLEW: f64 = 0.5;

/// Advance the phase: by flight time `dt` from the predicted phase (so it moves through the
/// plan's straight segments, where the heading says little), corrected toward the heading
/// phase at most [`PHASE_SLEW`] `dt`; with no previous phase (joining), the heading phase.
/// The result is wrapped into `[0, t_f)` only by the caller's cycle logic (it may exceed
/// `t_f` by less than one step).
pub fn advance_phase(
    plan: &Plan,
    predicted_s: Option<f64>,
    dt_s: f64,
    yaw_rad: f64,
    wind_from_rad: f64,
) -> Option<f64> {
    let from_heading = phase(plan, yaw_rad, wind_from_rad, predicted_s);
    let Some(pred) = predicted_s else {
        return from_heading;
    };
    let pred = pred.rem_euclid(plan.tf_s);
    let Some(h) = from_heading else {
        return Some(pred);
    };
    // Signed shortest difference on the cycle.
    let mut d = h - pred;
    if d > 0.5 * plan.tf_s {
        d -= plan.tf_s;
    } else if d < -0.5 * plan.tf_s {
        d += plan.tf_s;
    }
    let lim = PHASE_SLEW * dt_s;
    Some((pred + d.clamp(-lim, lim)).rem_euclid(plan.tf_s))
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
    let (xs, _) = plan.sample(phase_s);
    // Controls a little ahead, for the autopilot's attitude lag.
    let (_, u) = plan.sample(phase_s + gains.lead_s);
    let e_h = xs.h_m - m.h_m;
    let e_v = xs.v_mps - m.airspeed_mps;
    let e_climb = xs.v_mps * xs.gamma_rad.sin() - m.climb_mps;
    // PD on height as a vertical acceleration, turned into lift: dL cos(mu) = m a.
    let a_z = gains.k_height_per_s2 * e_h + gains.k_climb_per_s * e_climb;
    let v = m.airspeed_mps.max(1.0);
    let q_s = 0.5 * crate::physics::constants::RHO_SEA_LEVEL_KG_M3 * v * v * ac.wing_area_m2;
    let cos_mu = u.mu_rad.cos().max(0.3);
    let d_cl = (ac.mass_kg * a_z / (q_s * cos_mu))
        .clamp(-gains.max_cl_correction, gains.max_cl_correction);
    let cl = (u.cl + d_cl).clamp(0.0, ac.cl_max);
    let roll = u.mu_rad.clamp(-ac.bank_max_rad, ac.bank_max_rad);
    // Pitch that gives this C_L on the flight path actually flown (the relation the
    // autopilot's attitude and the aircraft's angle of attack obey).
    let (_, pitch) = attitude_from_controls(ac, m.gamma_rad(), roll, cl);
    let t = u.thrust_n + ac.mass_kg * gains.k_energy_per_s * (g_mps2 * e_h + v * e_v) / v;
    let thrust = if ac.thrust_max_n > 0.0 {
        (t / ac.thrust_max_n).clamp(0.0, 1.0)
    } else {
        0.0
    };
    Setpoint {
        roll_rad: roll,
        pitch_rad: pitch.clamp(-1.3, 1.3),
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
            k_height_per_s2: 1.0,
            k_climb_per_s: 1.4,
            lead_s: 0.0,
            k_energy_per_s: 0.3,
            max_cl_correction: 0.6,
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
        assert!(sp2.pitch_rad > sp.pitch_rad + 0.01);
    }

    #[test]
    fn quaternion_of_pure_roll() {
        let q = quaternion(0.5, 0.0, 0.0);
        assert!((q[0] as f64 - 0.25f64.cos()).abs() < 1e-6);
        assert!((q[1] as f64 - 0.25f64.sin()).abs() < 1e-6);
    }
}
