//! Flying the plan: the attitude setpoint at the current phase of the cycle.
//!
//! **Phase.** Over a loiter cycle the heading `psi` turns monotonically through `2 pi`, so the
//! phase is the plan time at which the planned `psi` equals the measured one (the aircraft's
//! true yaw rotated into the wind-aligned frame with the current wind FROM direction; see
//! [`crate::physics::frames::true_heading_to_paper_rad`]). Joining at the nearest point and
//! staying in phase despite speed errors both follow from this.
//!
//! **Why not the plan's controls.** The optimiser's `(mu, C_L)` are piecewise constant and
//! often switch every interval between a zero-lift arc banked toward the sun and a pull-up
//! with wings level (the bank is free while `C_L = 0`). An autopilot whose roll and pitch
//! follow their commands with a first-order lag (`tau` about 0.25 s, about one interval)
//! cannot fly those switches: the lift comes out at the wrong bank, the aircraft turns where
//! the plan does not, and the loop it flies collects much less sun. So the tracker flies the
//! plan's *flight path* instead.
//!
//! **Lift vector.** From eq. 7, the lift that gives the pitch-up rate `gamma_dot_c` and the
//! turn rate `psi_dot_c` at the measured state is
//!
//! $$ L\cos\mu = m (V \dot\gamma_c - \dot V_w \sin\gamma \sin\psi + g \cos\gamma) $$
//! $$ L\sin\mu = m (V \cos\gamma\, \dot\psi_c + \dot V_w \cos\psi) $$
//!
//! with `dV_w/dt = dV_w/dh V sin(gamma)` from the plan's wind profile, and
//!
//! $$ \dot\gamma_c = \overline{\dot\gamma}_{plan} + (k_h e_h + k_{climb} e_{\dot h}) / V, \qquad
//!    \dot\psi_c = \overline{\dot\psi}_{plan} + k_\psi e_\psi $$
//!
//! (plan rates averaged over `+- rate_window_s`; `e_h = h_plan - h`, `e_hdot` the climb-rate
//! error, `e_psi` the heading error; the height feedback's share of `C_L` is limited to
//! `max_cl_correction`).
//!
//! **Roll, pitch, thrust.** The roll command is the lift direction `mu`; when the demanded
//! `C_L` is small (below `free_roll_cl`) it blends toward the plan's bank `lead_s` ahead
//! (the bank the plan chose for the sun). `C_L` is the lift projected on the bank the
//! aircraft actually has (the measured roll), and the pitch is the one that gives that
//! `C_L` ([`crate::physics::attitude::attitude_from_controls`]) on the flight path
//! `tau` ahead (`gamma + tau gamma_dot_c`, which inverts the autopilot's lag for a ramp).
//! Throttle is the plan's `T / T_max` plus the specific-energy feedback
//!
//! $$ T = T_{plan} + m\, k_E\, (g e_h + V e_V) / V $$
//!
//! **Phase.** The phase runs with flight time and is corrected toward the heading phase at
//! most `phase_slew` s per s, so it stays locked to the loop without following every
//! heading wobble.

use super::plan::Plan;
use crate::physics::attitude::attitude_from_controls;
use crate::physics::dynamics::Aircraft;
use crate::physics::frames::{true_heading_to_paper_rad, wrap_pi};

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
    /// Largest correction of `C_L` by the height feedback.
    pub max_cl_correction: f64,
    /// The autopilot's attitude time constant, s.
    pub attitude_tau_s: f64,
    /// Turn-rate feedback per rad of heading error, 1/s.
    pub k_heading_per_s: f64,
    /// Largest phase correction toward the heading phase, s per s.
    pub phase_slew: f64,
    /// Demanded `C_L` below which the roll blends toward the plan's bank.
    pub free_roll_cl: f64,
    /// Half-width of the window the plan's rates are averaged over, s.
    pub rate_window_s: f64,
}

impl Gains {
    /// The gains of the shipped settings (`params/companion/default.toml`).
    pub fn default_settings() -> Gains {
        Gains {
            k_height_per_s2: 2.0,
            k_climb_per_s: 1.0,
            lead_s: 0.2,
            k_energy_per_s: 0.3,
            max_cl_correction: 0.6,
            attitude_tau_s: 0.25,
            k_heading_per_s: 0.05,
            phase_slew: 0.02,
            free_roll_cl: 1.0,
            rate_window_s: 0.12,
        }
    }
}

/// The measured state the tracker needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// True airspeed, m/s.
    pub airspeed_mps: f64,
    /// Air density, kg/m^3 (the lift's dynamic pressure is `rho V^2 / 2` with the true
    /// airspeed).
    pub rho_kg_m3: f64,
    /// True yaw (heading), rad clockwise from north.
    pub yaw_rad: f64,
    /// Height above ground, m.
    pub h_m: f64,
    /// Climb rate, m/s (up positive).
    pub climb_mps: f64,
    /// Roll, rad (positive right wing down), as the autopilot reports it.
    pub roll_rad: f64,
}

impl Measured {
    /// Equivalent airspeed (what the autopilot's airspeed limits are in), m/s.
    pub fn eas_mps(&self) -> f64 {
        crate::physics::atmosphere::eas_from_tas_mps(self.airspeed_mps, self.rho_kg_m3)
    }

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

/// Wind speed at the reference height below which the estimated wind direction is noise, m/s
/// (the autopilot's and the triangle's direction of a near-calm wind wanders).
pub const CALM_FRAME_MPS: f64 = 1.0;

/// The wind FROM direction the plan is flown in (its wind-aligned frame mapped to the
/// ground), rad: the current estimate's, so that the cycle turns with the wind; in air calmer
/// than [`CALM_FRAME_MPS`] the direction the plan was solved in (`plan_from_rad`), since a
/// wandering direction would turn the cycle against the sun it was solved for (a calm
/// cycle's gain is the sun on its banked wing).
pub fn frame_from_rad(estimate_from_rad: f64, estimate_v_ref_mps: f64, plan_from_rad: f64) -> f64 {
    if estimate_v_ref_mps < CALM_FRAME_MPS && plan_from_rad.is_finite() {
        plan_from_rad
    } else {
        estimate_from_rad
    }
}

/// Phase of the cycle for a measured true yaw and a wind FROM direction.
pub fn phase(plan: &Plan, yaw_rad: f64, wind_from_rad: f64, near_t_s: Option<f64>) -> Option<f64> {
    let psi = true_heading_to_paper_rad(yaw_rad, wind_from_rad);
    plan.phase_from_heading(psi, near_t_s)
}

/// Join the cycle: among the phases whose planned heading matches the measured one, the one
/// whose planned height and airspeed are closest to the measured (1 m counts as 1 m/s; a
/// straight segment of the plan has one heading over several seconds, so the heading alone
/// is ambiguous), also weighing the distance to `near_s` (a phase carried over from the
/// previous plan, 1 s counting as 2 m) when given.
pub fn join_phase(
    plan: &Plan,
    m: &Measured,
    wind_from_rad: f64,
    near_s: Option<f64>,
) -> Option<f64> {
    let psi = true_heading_to_paper_rad(m.yaw_rad, wind_from_rad);
    let cost = |t: f64| {
        let (x, _) = plan.sample(t);
        let mut c = (x.h_m - m.h_m).abs() + (x.v_mps - m.airspeed_mps).abs();
        if let Some(n) = near_s {
            let d = (t - n.rem_euclid(plan.tf_s)).abs();
            c += 2.0 * d.min(plan.tf_s - d);
        }
        c
    };
    plan.heading_crossings(psi)
        .into_iter()
        .map(|t| (cost(t), t))
        .filter(|(c, _)| c.is_finite())
        .fold(None, |best: Option<(f64, f64)>, (c, t)| match best {
            Some((bc, _)) if bc <= c => best,
            _ => Some((c, t)),
        })
        .map(|(_, t)| t)
}

/// Lowest height the aircraft would reach if it started pulling out now: the descent during
/// the attitude lag `tau` plus the pull-out `w^2 / (2 a)` with the upward acceleration of
/// `0.9 C_Lmax` at the measured airspeed (wings level) less gravity, m. Equal to `h` when
/// climbing.
pub fn pull_out_height_m(ac: &Aircraft, g_mps2: f64, tau_s: f64, m: &Measured) -> f64 {
    let w = (-m.climb_mps).max(0.0);
    let v = m.airspeed_mps.max(1.0);
    let q_s = 0.5 * m.rho_kg_m3 * v * v * ac.wing_area_m2;
    let a_up = (0.9 * ac.cl_max * q_s / ac.mass_kg - g_mps2).max(0.5 * g_mps2);
    m.h_m - w * tau_s - w * w / (2.0 * a_up)
}

/// Flight-path angle the recovery climbs at once the pull-out is done, rad (5 deg).
pub const RECOVERY_CLIMB_RAD: f64 = 0.087;

/// The recovery attitude after a disengagement in GUIDED: wings level and full throttle;
/// while the flight path is below [`RECOVERY_CLIMB_RAD`], the pitch that gives `0.9 C_Lmax`
/// (the pull-out [`pull_out_height_m`] assumes) on the flight path `tau` ahead, so the
/// attitude lag does not eat the angle of attack while `gamma` rises; then the pitch of a
/// shallow climb at the lift coefficient that carries the weight at the measured airspeed.
/// The autopilot holds the last attitude target for its `GUID_TIMEOUT` once the stream
/// stops, so the last target the companion sends must be a safe one, not a point of a dive.
/// Returns `(roll, pitch, throttle)` in rad, rad and 0..1.
pub fn recovery_setpoint(ac: &Aircraft, g_mps2: f64, tau_s: f64, m: &Measured) -> (f64, f64, f64) {
    let v = m.airspeed_mps.max(1.0);
    let q_s = 0.5 * m.rho_kg_m3 * v * v * ac.wing_area_m2;
    let cl_pull = 0.9 * ac.cl_max;
    let gamma = m.gamma_rad();
    let pitch = if gamma < RECOVERY_CLIMB_RAD {
        let bank = if m.roll_rad.is_finite() {
            m.roll_rad
        } else {
            0.0
        };
        let gamma_dot = (cl_pull * q_s * bank.cos() / ac.mass_kg - g_mps2 * gamma.cos()) / v;
        let ahead = (gamma + tau_s.max(0.0) * gamma_dot.max(0.0)).min(RECOVERY_CLIMB_RAD);
        attitude_from_controls(ac, ahead, 0.0, cl_pull).1
    } else {
        let cl = (ac.mass_kg * g_mps2 / q_s).clamp(0.0, cl_pull);
        attitude_from_controls(ac, RECOVERY_CLIMB_RAD, 0.0, cl).1
    };
    let pitch = if pitch.is_finite() { pitch } else { 0.0 };
    (0.0, pitch.clamp(-1.3, 1.3), 1.0)
}

/// Advance the phase: by flight time `dt` from the predicted phase (so it moves through the
/// plan's straight segments, where the heading says little), corrected toward the heading
/// phase at most `slew dt` (the phase runs between `1 - slew` and `1 + slew` times flight
/// time); with no previous phase (joining), the heading phase.
/// The result is wrapped into `[0, t_f)` only by the caller's cycle logic (it may exceed
/// `t_f` by less than one step).
pub fn advance_phase(
    plan: &Plan,
    predicted_s: Option<f64>,
    dt_s: f64,
    yaw_rad: f64,
    wind_from_rad: f64,
    slew: f64,
) -> Option<f64> {
    let from_heading = phase(plan, yaw_rad, wind_from_rad, predicted_s);
    let Some(pred) = predicted_s else {
        return from_heading;
    };
    let pred = pred.rem_euclid(plan.tf_s);
    let Some(h) = from_heading else {
        return Some(pred);
    };
    let d = cycle_diff_s(h, pred, plan.tf_s);
    let lim = slew.max(0.0) * dt_s;
    Some((pred + d.clamp(-lim, lim)).rem_euclid(plan.tf_s))
}

/// Signed shortest difference `a - b` of two phases in `[0, t_f)` on the cycle, s.
fn cycle_diff_s(a_s: f64, b_s: f64, tf_s: f64) -> f64 {
    let d = a_s - b_s;
    if d > 0.5 * tf_s {
        d - tf_s
    } else if d < -0.5 * tf_s {
        d + tf_s
    } else {
        d
    }
}

/// Cycle ends crossed by a re-join: the phase `hint_s` carried over from the previous plan
/// (already scaled to this plan's period `tf_s`) moves to the joined phase `joined_s` by the
/// shortest way round the cycle. `1` when that way crosses `t_f` forward (a cycle completed
/// in the jump), `-1` when it crosses back over `0` (the wrap just counted will be flown
/// again), `0` otherwise.
pub fn rejoin_wraps(hint_s: f64, joined_s: f64, tf_s: f64) -> i32 {
    if !(tf_s > 0.0 && hint_s.is_finite() && joined_s.is_finite()) {
        return 0;
    }
    let from = hint_s.rem_euclid(tf_s);
    let to = from + cycle_diff_s(joined_s.rem_euclid(tf_s), from, tf_s);
    if to >= tf_s {
        1
    } else if to < 0.0 {
        -1
    } else {
        0
    }
}

/// The plan's mean `(gamma_dot, psi_dot)` over `phase +- w`, rad/s.
pub fn plan_rates(plan: &Plan, phase_s: f64, w_s: f64) -> (f64, f64) {
    let w = w_s.clamp(1e-3, 0.25 * plan.tf_s);
    let (a, _) = plan.sample(phase_s - w);
    let (b, _) = plan.sample(phase_s + w);
    (
        (b.gamma_rad - a.gamma_rad) / (2.0 * w),
        wrap_pi(b.psi_rad - a.psi_rad) / (2.0 * w),
    )
}

/// The setpoint at phase `phase_s` for the measured state, with the wind FROM direction
/// the heading is rotated by (see the module doc).
pub fn setpoint(
    plan: &Plan,
    ac: &Aircraft,
    g_mps2: f64,
    gains: &Gains,
    phase_s: f64,
    wind_from_rad: f64,
    m: &Measured,
) -> Setpoint {
    setpoint_raised(plan, ac, g_mps2, gains, phase_s, wind_from_rad, m, 0.0, 0.0)
}

/// [`setpoint`] with the plan's height reference raised by `offset_m` (a join from above,
/// [`super::height::join_offset_m`]) that descends at `descent_mps` while it is positive:
/// the height and climb errors are taken from the raised reference (so the tracker flies
/// the plan's shape on a gentle descent onto it), and so is the energy error of the thrust.
#[allow(clippy::too_many_arguments)]
pub fn setpoint_raised(
    plan: &Plan,
    ac: &Aircraft,
    g_mps2: f64,
    gains: &Gains,
    phase_s: f64,
    wind_from_rad: f64,
    m: &Measured,
    offset_m: f64,
    descent_mps: f64,
) -> Setpoint {
    let (mut xs, u) = plan.sample(phase_s);
    let (offset_m, descent_mps) = if offset_m.is_finite() && offset_m > 0.0 {
        (offset_m, descent_mps.max(0.0))
    } else {
        (0.0, 0.0)
    };
    xs.h_m += offset_m;
    // The plan's bank a little ahead, for the autopilot's attitude lag.
    let (_, u_lead) = plan.sample(phase_s + gains.lead_s);
    let (gd_plan, pd_plan) = plan_rates(plan, phase_s, gains.rate_window_s);
    let v = m.airspeed_mps.max(1.0);
    let gamma = m.gamma_rad();
    let psi = true_heading_to_paper_rad(m.yaw_rad, wind_from_rad);
    let e_h = xs.h_m - m.h_m;
    let e_v = xs.v_mps - m.airspeed_mps;
    let e_climb = xs.v_mps * xs.gamma_rad.sin() - descent_mps - m.climb_mps;
    let e_psi = wrap_pi(xs.psi_rad - psi);
    let q_s = 0.5 * m.rho_kg_m3 * v * v * ac.wing_area_m2;
    let mass = ac.mass_kg;
    // Height PD as a vertical acceleration, its C_L share limited.
    let a_max = gains.max_cl_correction * q_s / mass;
    let a_z = (gains.k_height_per_s2 * e_h + gains.k_climb_per_s * e_climb).clamp(-a_max, a_max);
    let gd = gd_plan + a_z / v;
    let pd = pd_plan + gains.k_heading_per_s * e_psi;
    // Eq. 7 solved for the lift vector.
    let (_, grad) = plan.wind.speed_and_gradient(m.h_m.max(0.0));
    let vw_dot = if grad.is_finite() {
        grad * v * gamma.sin()
    } else {
        0.0
    };
    let (sg, cg) = gamma.sin_cos();
    let (sp, cp) = psi.sin_cos();
    let cl_v = mass * (v * gd - vw_dot * sg * sp + g_mps2 * cg) / q_s;
    let cl_h = mass * (v * cg * pd + vw_dot * cp) / q_s;
    let cl_demand = cl_v.hypot(cl_h);
    let bank_max = ac.bank_max_rad;
    let mu_lift = cl_h.atan2(cl_v).clamp(-bank_max, bank_max);
    let w = (cl_demand / gains.free_roll_cl.max(1e-3)).clamp(0.0, 1.0);
    let roll = (w * mu_lift + (1.0 - w) * u_lead.mu_rad).clamp(-bank_max, bank_max);
    let roll = if roll.is_finite() { roll } else { u.mu_rad };
    // C_L on the bank the aircraft has now, pitch on the flight path tau ahead.
    let phi = if m.roll_rad.is_finite() {
        m.roll_rad
    } else {
        roll
    };
    let cl = (cl_v * phi.cos() + cl_h * phi.sin()).clamp(0.0, ac.cl_max);
    let gamma_ahead = gamma + gains.attitude_tau_s * gd;
    let (_, pitch) = attitude_from_controls(ac, gamma_ahead, phi, cl);
    let t = u.thrust_n + mass * gains.k_energy_per_s * (g_mps2 * e_h + v * e_v) / v;
    let thrust = if ac.thrust_max_n > 0.0 {
        (t / ac.thrust_max_n).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let pitch = if pitch.is_finite() { pitch } else { 0.0 };
    Setpoint {
        roll_rad: roll,
        pitch_rad: pitch.clamp(-1.3, 1.3),
        thrust: if thrust.is_finite() { thrust } else { 0.0 },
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

    #[test]
    fn in_calm_air_the_plan_keeps_the_frame_it_was_solved_in() {
        // A wind worth the name turns the cycle with it.
        assert_eq!(frame_from_rad(1.2, 6.0, 0.3), 1.2);
        assert_eq!(frame_from_rad(1.2, CALM_FRAME_MPS, 0.3), 1.2);
        // A near-calm direction is noise: the plan's own frame (and its sun) stays.
        assert_eq!(frame_from_rad(1.2, 0.2, 0.3), 0.3);
        // A plan without a finite frame falls back to the estimate.
        assert_eq!(frame_from_rad(1.2, 0.2, f64::NAN), 1.2);
        // The same heading maps to different phases of the plan in the two frames.
        let model = FlightModel::new(Aircraft::paper(), WindField::new(WindProfile::PAPER));
        let plan = super::super::plan::steady_circle(&model, 12.0, 20.0, 0.4, 40);
        let a = phase(&plan, 0.5, frame_from_rad(2.0, 0.2, 0.0), None);
        let b = phase(&plan, 0.5, 2.0, None);
        assert!(
            a.zip(b).is_some_and(|(a, b)| (a - b).abs() > 0.5),
            "{a:?} {b:?}"
        );
    }

    fn gains() -> Gains {
        Gains {
            lead_s: 0.0,
            ..Gains::default_settings()
        }
    }

    #[test]
    fn a_raised_reference_flies_the_plan_above_it_and_descends_onto_it() {
        let ac = Aircraft::paper();
        let model = FlightModel::new(ac, WindField::new(WindProfile::PAPER));
        let plan = super::super::plan::steady_circle(&model, 12.0, 20.0, 0.4, 40);
        let (x, _) = plan.sample(3.0);
        let from = 1.0;
        let g = crate::physics::constants::G_MPS2;
        let at = |h_m: f64| Measured {
            airspeed_mps: 12.0,
            rho_kg_m3: crate::physics::constants::RHO_SEA_LEVEL_KG_M3,
            yaw_rad: paper_heading_to_true_rad(x.psi_rad, from),
            h_m,
            climb_mps: 0.0,
            roll_rad: 0.4,
        };
        let on_plan = setpoint(&plan, &ac, g, &gains(), 3.0, from, &at(20.0));
        // 7 m above the plan with the reference raised 7 m: the plan's own setpoint.
        let raised = setpoint_raised(&plan, &ac, g, &gains(), 3.0, from, &at(27.0), 7.0, 0.0);
        assert!(
            (raised.pitch_rad - on_plan.pitch_rad).abs() < 1e-9,
            "{raised:?}"
        );
        assert!((raised.thrust - on_plan.thrust).abs() < 1e-9);
        assert!(raised.e_h_m.abs() < 1e-12 && (raised.h_plan_m - 27.0).abs() < 1e-12);
        // Descending at 1 m/s: less lift, a lower pitch, the same bank.
        let down = setpoint_raised(&plan, &ac, g, &gains(), 3.0, from, &at(27.0), 7.0, 1.0);
        assert!(down.pitch_rad < on_plan.pitch_rad - 0.01, "{down:?}");
        assert!((down.roll_rad - on_plan.roll_rad).abs() < 0.05);
        // No offset (or a non-finite one): the plain setpoint.
        for o in [0.0, -3.0, f64::NAN] {
            let p = setpoint_raised(&plan, &ac, g, &gains(), 3.0, from, &at(20.0), o, 1.0);
            assert_eq!(p, on_plan);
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
            rho_kg_m3: crate::physics::constants::RHO_SEA_LEVEL_KG_M3,
            yaw_rad: yaw,
            h_m: 20.0,
            climb_mps: 0.0,
            roll_rad: 0.4,
        };
        let g = crate::physics::constants::G_MPS2;
        let sp = setpoint(&plan, &ac, g, &gains(), ph, from, &m);
        // On a steady circle the lift vector eq. 7 asks for is the plan's (mu, C_L).
        assert!((sp.roll_rad - 0.4).abs() < 1e-6, "{sp:?}");
        assert!((sp.thrust - u.thrust_n / ac.thrust_max_n).abs() < 1e-9);
        let (_, pitch) = attitude_from_controls(&ac, 0.0, u.mu_rad, u.cl);
        assert!((sp.pitch_rad - pitch).abs() < 1e-6);
        // Heading behind the plan (less psi): bank further into the turn.
        let behind = Measured {
            yaw_rad: paper_heading_to_true_rad(x.psi_rad - 0.3, from),
            ..m
        };
        let sp3 = setpoint(&plan, &ac, g, &gains(), ph, from, &behind);
        assert!(sp3.roll_rad > sp.roll_rad + 0.01, "{sp3:?}");
        // Too low and slow: nose up and more thrust.
        let low = Measured {
            h_m: 17.0,
            airspeed_mps: 11.0,
            rho_kg_m3: crate::physics::constants::RHO_SEA_LEVEL_KG_M3,
            ..m
        };
        let sp2 = setpoint(&plan, &ac, g, &gains(), ph, from, &low);
        assert!(sp2.thrust > sp.thrust);
        assert!(sp2.pitch_rad > sp.pitch_rad + 0.01);
    }

    #[test]
    fn default_gains_are_the_shipped_settings() {
        let t = crate::config::companion::load_or_default(None)
            .unwrap()
            .tracker;
        let g = Gains::default_settings();
        assert_eq!(
            g,
            Gains {
                k_height_per_s2: t.k_height_per_s2,
                k_climb_per_s: t.k_climb_per_s,
                lead_s: t.lead_s,
                k_energy_per_s: t.k_energy_per_s,
                max_cl_correction: t.max_cl_correction,
                attitude_tau_s: t.attitude_tau_s,
                k_heading_per_s: t.k_heading_per_s,
                phase_slew: t.phase_slew,
                free_roll_cl: t.free_roll_cl,
                rate_window_s: t.rate_window_s,
            }
        );
    }

    #[test]
    fn join_picks_the_heading_crossing_at_the_measured_height() {
        // A heading that swings back and forth before the turn: three crossings of 0.55 rad
        // (near nodes 5.5, 14.5 and 21.75) at three heights.
        let ac = Aircraft::paper();
        let model = FlightModel::new(ac, WindField::new(WindProfile::PAPER));
        let mut plan = super::super::plan::steady_circle(&model, 12.0, 20.0, 0.4, 40);
        for (k, x) in plan.states.iter_mut().enumerate() {
            let kf = k as f64;
            x.h_m = 10.0 + kf;
            x.psi_rad = if k <= 10 {
                0.1 * kf
            } else if k <= 20 {
                1.0 - 0.1 * (kf - 10.0)
            } else {
                (kf - 20.0) * std::f64::consts::TAU / 20.0
            };
        }
        assert_eq!(plan.heading_crossings(0.55).len(), 3);
        let from = 0.3;
        let m = Measured {
            airspeed_mps: 12.0,
            rho_kg_m3: crate::physics::constants::RHO_SEA_LEVEL_KG_M3,
            yaw_rad: paper_heading_to_true_rad(0.55, from),
            h_m: 25.0,
            climb_mps: 0.0,
            roll_rad: 0.0,
        };
        let t = join_phase(&plan, &m, from, None).unwrap();
        let (x, _) = plan.sample(t);
        assert!((x.h_m - 25.0).abs() < 1.5, "joined at h {}", x.h_m);
    }

    #[test]
    fn rejoin_across_the_cycle_end_is_counted_once() {
        // Just after the wrap, re-joined just before it: the next wrap is not a new cycle.
        assert_eq!(rejoin_wraps(0.05, 9.15, 9.2), -1);
        // Just before the end, re-joined just after it: a cycle completed in the jump.
        assert_eq!(rejoin_wraps(9.15, 0.05, 9.2), 1);
        // Mid-cycle jumps either way, and nonsense, cross nothing.
        assert_eq!(rejoin_wraps(4.0, 4.6, 9.2), 0);
        assert_eq!(rejoin_wraps(4.6, 4.0, 9.2), 0);
        assert_eq!(rejoin_wraps(f64::NAN, 4.0, 9.2), 0);
        assert_eq!(rejoin_wraps(1.0, 4.0, 0.0), 0);
    }

    #[test]
    fn a_fast_dive_pulls_out_below_its_height() {
        let ac = Aircraft::paper();
        let g = crate::physics::constants::G_MPS2;
        let level = Measured {
            airspeed_mps: 20.0,
            rho_kg_m3: crate::physics::constants::RHO_SEA_LEVEL_KG_M3,
            yaw_rad: 0.0,
            h_m: 10.0,
            climb_mps: 0.0,
            roll_rad: 0.0,
        };
        assert_eq!(pull_out_height_m(&ac, g, 0.25, &level), 10.0);
        let dive = Measured {
            airspeed_mps: 28.0,
            rho_kg_m3: crate::physics::constants::RHO_SEA_LEVEL_KG_M3,
            climb_mps: -20.0,
            ..level
        };
        let h = pull_out_height_m(&ac, g, 0.25, &dive);
        assert!(h < 10.0 - 5.0 && h > 10.0 - 12.0, "{h}");
    }

    #[test]
    fn recovery_pulls_out_wings_level_then_climbs_at_the_weight_carrying_lift() {
        let ac = Aircraft::paper();
        let g = crate::physics::constants::G_MPS2;
        let tau = 0.25;
        let dive = Measured {
            airspeed_mps: 14.0,
            rho_kg_m3: crate::physics::constants::RHO_SEA_LEVEL_KG_M3,
            yaw_rad: 1.0,
            h_m: 6.0,
            climb_mps: -9.0,
            roll_rad: 0.9,
        };
        let (roll, pitch, thr) = recovery_setpoint(&ac, g, tau, &dive);
        assert_eq!((roll, thr), (0.0, 1.0));
        // The nose above the flight path by the pull-out's angle of attack and the lead.
        let gamma = dive.gamma_rad();
        let cl = crate::physics::attitude::cl_from_attitude(&ac, pitch, gamma, 0.0);
        assert!(
            cl > 0.9 * ac.cl_max,
            "C_L {cl} at the commanded pitch on the present path"
        );
        assert!(
            pitch > gamma && pitch < RECOVERY_CLIMB_RAD + 0.5,
            "{pitch} vs {gamma}"
        );
        // Without the lead (tau = 0) exactly 0.9 C_Lmax on the present flight path.
        let (_, p0, _) = recovery_setpoint(&ac, g, 0.0, &dive);
        let cl0 = crate::physics::attitude::cl_from_attitude(&ac, p0, gamma, 0.0);
        assert!((cl0 - 0.9 * ac.cl_max).abs() < 1e-9, "{cl0}");
        // Climbing past the target angle: the climb pitch at the weight-carrying C_L.
        let up = Measured {
            climb_mps: 3.0,
            roll_rad: 0.0,
            ..dive
        };
        let (_, pu, _) = recovery_setpoint(&ac, g, tau, &up);
        let q_s =
            0.5 * crate::physics::constants::RHO_SEA_LEVEL_KG_M3 * 14.0 * 14.0 * ac.wing_area_m2;
        let cl_w = ac.mass_kg * g / q_s;
        let cl_u = crate::physics::attitude::cl_from_attitude(&ac, pu, RECOVERY_CLIMB_RAD, 0.0);
        assert!(
            (cl_u - cl_w.min(0.9 * ac.cl_max)).abs() < 1e-9,
            "{cl_u} vs {cl_w}"
        );
    }

    #[test]
    fn quaternion_of_pure_roll() {
        let q = quaternion(0.5, 0.0, 0.0);
        assert!((q[0] as f64 - 0.25f64.cos()).abs() < 1e-6);
        assert!((q[1] as f64 - 0.25f64.sin()).abs() < 1e-6);
    }
}
