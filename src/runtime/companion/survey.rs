//! The wind-profile survey: when the fit cannot identify the shape of the profile (the
//! aircraft has loitered at one height), fly down and up through the height band a cycle
//! would use, so the wind triangle samples every height of it.
//!
//! # Pattern
//! A steady turn at `bank_rad` (so the aircraft stays near its loiter point while the
//! attitude targets are forced) with three legs: climb to the top of the band if below
//! it, descend to the bottom at `descent_mps`, climb back to the top at `climb_mps`. Then
//! the survey is done.
//!
//! # Attitude targets
//! - Roll: the turn's bank (clipped to the autopilot's roll limit).
//! - Pitch: the pitch that gives the lift coefficient of a steady turn,
//!   `C_L = m g / (q S cos(phi))`, on the commanded flight path `gamma_c = asin(w_c / V)`
//!   ([`crate::physics::attitude::attitude_from_controls`]), plus a climb-rate feedback
//!   `k_w (w_c - w) / V`; near the speed limits the pitch gives way
//!   (`k_v` rad per m/s below `v_min + speed_margin` or above `v_max - speed_margin`).
//!   Clipped to the autopilot's pitch limits.
//! - Throttle: full while climbing; while descending, a speed hold toward `v_target`
//!   between 0 and `descent_throttle_max`.
//!
//! # Safety
//! The band's bottom is raised to `floor + floor_clearance_m`; a band thinner than
//! `min_band_m` is not surveyed. The descent turns into the climb as soon as the height or
//! the predicted pull-out (given by the caller) reaches the bottom. The survey aborts below
//! the floor, after `stall_s` below `v_min`, or after `timeout_s`.

use crate::physics::attitude::attitude_from_controls;
use crate::physics::constants::RHO_SEA_LEVEL_KG_M3;
use crate::physics::dynamics::Aircraft;

/// Settings of the survey.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurveySettings {
    /// Bank of the turn, rad (sign: turn direction, positive right).
    pub bank_rad: f64,
    /// Descent rate, m/s.
    pub descent_mps: f64,
    /// Climb rate, m/s.
    pub climb_mps: f64,
    /// Airspeed held while descending, m/s.
    pub v_target_mps: f64,
    /// Climb-rate feedback `k_w`: pitch `k_w (w_c - w) / V`, dimensionless.
    pub k_climb: f64,
    /// Pitch given way per m/s beyond the speed margin, rad s/m.
    pub k_speed_rad_per_mps: f64,
    /// Speed margin inside `v_min..v_max`, m/s.
    pub speed_margin_mps: f64,
    /// Highest throttle while descending.
    pub descent_throttle_max: f64,
    /// Clearance of the band's bottom above the floor, m.
    pub floor_clearance_m: f64,
    /// Thinnest band worth surveying, m.
    pub min_band_m: f64,
    /// Longest survey, s.
    pub timeout_s: f64,
    /// Longest time below `v_min` before aborting, s.
    pub stall_s: f64,
}

impl Default for SurveySettings {
    fn default() -> Self {
        SurveySettings {
            bank_rad: 0.35,
            descent_mps: 2.0,
            climb_mps: 1.5,
            v_target_mps: 15.0,
            k_climb: 1.0,
            k_speed_rad_per_mps: 0.03,
            speed_margin_mps: 2.0,
            descent_throttle_max: 0.5,
            floor_clearance_m: 3.0,
            min_band_m: 4.0,
            timeout_s: 180.0,
            stall_s: 2.0,
        }
    }
}

/// The limits the survey stays inside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurveyLimits {
    /// Steering floor, m.
    pub floor_m: f64,
    /// Lowest and highest airspeed, m/s.
    pub v_min_mps: f64,
    /// See `v_min_mps`.
    pub v_max_mps: f64,
    /// The autopilot's roll limit, rad.
    pub roll_max_rad: f64,
    /// The autopilot's pitch limits, rad.
    pub pitch_min_rad: f64,
    /// See `pitch_min_rad`.
    pub pitch_max_rad: f64,
}

/// The measured state the survey needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurveyState {
    /// Flight time, s.
    pub t_s: f64,
    /// Height, m.
    pub h_m: f64,
    /// Climb rate, m/s.
    pub climb_mps: f64,
    /// Equivalent airspeed, m/s (the survey works with `rho_0 EAS^2 / 2` and the
    /// autopilot's limits, both in equivalent airspeed).
    pub airspeed_mps: f64,
    /// Lowest height of a pull-out started now, m.
    pub pull_out_m: f64,
}

/// The leg being flown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Leg {
    /// Climbing to the top before the descent.
    ToTop,
    /// Descending through the band.
    Down,
    /// Climbing back through the band.
    Up,
}

/// What the survey asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SurveyStep {
    /// Fly this attitude target: roll, pitch (rad), throttle 0..1.
    Fly {
        /// Roll, rad.
        roll_rad: f64,
        /// Pitch, rad.
        pitch_rad: f64,
        /// Throttle 0..1.
        thrust: f64,
        /// The leg.
        leg: Leg,
    },
    /// The band was flown down and up.
    Done,
    /// Stopped, with the reason.
    Abort(&'static str),
}

/// Throttle of the level-off target at the end of a survey.
pub const LEVEL_THROTTLE: f64 = 0.3;

/// The target that ends a survey: the survey's turn at `bank_rad` on a level flight path
/// (`gamma = 0`), with the pitch of the steady turn's `C_L = m g / (q S cos(phi))`
/// ([`attitude_from_controls`]) and [`LEVEL_THROTTLE`]: roll, pitch (rad), throttle 0..1.
pub fn level_target(
    ac: &Aircraft,
    g_mps2: f64,
    airspeed_mps: f64,
    bank_rad: f64,
) -> (f64, f64, f64) {
    let v = if airspeed_mps.is_finite() {
        airspeed_mps.max(3.0)
    } else {
        3.0
    };
    let bank = if bank_rad.is_finite() {
        bank_rad.clamp(-1.0, 1.0)
    } else {
        0.0
    };
    let q_s = 0.5 * RHO_SEA_LEVEL_KG_M3 * v * v * ac.wing_area_m2;
    let cl = (ac.mass_kg * g_mps2 / (q_s * bank.cos().max(0.3))).clamp(0.0, 0.9 * ac.cl_max);
    let (_, pitch) = attitude_from_controls(ac, 0.0, bank, cl);
    (bank, pitch, LEVEL_THROTTLE)
}

/// A survey in progress.
#[derive(Debug, Clone, PartialEq)]
pub struct Survey {
    set: SurveySettings,
    lo_m: f64,
    hi_m: f64,
    leg: Leg,
    started_s: Option<f64>,
    slow_since_s: Option<f64>,
    /// Lowest and highest height flown, m.
    pub flown_m: (f64, f64),
}

impl Survey {
    /// A survey of the band `band_m` (m) above `floor_m`; None when the band, raised above
    /// the floor, is thinner than `min_band_m`.
    pub fn new(set: SurveySettings, band_m: (f64, f64), floor_m: f64) -> Option<Survey> {
        if !(band_m.0.is_finite() && band_m.1.is_finite() && floor_m.is_finite()) {
            return None;
        }
        let lo = band_m.0.max(floor_m + set.floor_clearance_m);
        let hi = band_m.1;
        if hi - lo < set.min_band_m {
            return None;
        }
        Some(Survey {
            set,
            lo_m: lo,
            hi_m: hi,
            leg: Leg::ToTop,
            started_s: None,
            slow_since_s: None,
            flown_m: (f64::INFINITY, f64::NEG_INFINITY),
        })
    }

    /// The band flown, m.
    pub fn band_m(&self) -> (f64, f64) {
        (self.lo_m, self.hi_m)
    }

    /// The leg being flown.
    pub fn leg(&self) -> Leg {
        self.leg
    }

    /// One step: the attitude target for the measured state.
    pub fn step(
        &mut self,
        ac: &Aircraft,
        g_mps2: f64,
        lim: &SurveyLimits,
        m: &SurveyState,
    ) -> SurveyStep {
        let vals = [m.t_s, m.h_m, m.climb_mps, m.airspeed_mps];
        if vals.iter().any(|v| !v.is_finite()) {
            return SurveyStep::Abort("state not finite");
        }
        let t0 = *self.started_s.get_or_insert(m.t_s);
        if m.t_s - t0 > self.set.timeout_s {
            return SurveyStep::Abort("timeout");
        }
        if m.h_m < lim.floor_m {
            return SurveyStep::Abort("below the floor");
        }
        if m.airspeed_mps < lim.v_min_mps {
            let s = *self.slow_since_s.get_or_insert(m.t_s);
            if m.t_s - s > self.set.stall_s {
                return SurveyStep::Abort("airspeed below the minimum");
            }
        } else {
            self.slow_since_s = None;
        }
        self.flown_m = (self.flown_m.0.min(m.h_m), self.flown_m.1.max(m.h_m));
        // Leg changes.
        match self.leg {
            Leg::ToTop if m.h_m >= self.hi_m - 0.5 => self.leg = Leg::Down,
            Leg::Down if m.h_m <= self.lo_m || m.pull_out_m <= self.lo_m => self.leg = Leg::Up,
            Leg::Up if m.h_m >= self.hi_m => return SurveyStep::Done,
            _ => {}
        }
        let w_c = match self.leg {
            Leg::Down => -self.set.descent_mps.abs(),
            Leg::ToTop | Leg::Up => self.set.climb_mps.abs(),
        };
        let v = m.airspeed_mps.max(3.0);
        let bank = self.set.bank_rad.clamp(-lim.roll_max_rad, lim.roll_max_rad);
        let q_s = 0.5 * RHO_SEA_LEVEL_KG_M3 * v * v * ac.wing_area_m2;
        let cl = (ac.mass_kg * g_mps2 / (q_s * bank.cos().max(0.3))).clamp(0.0, 0.9 * ac.cl_max);
        let gamma_c = (w_c / v).clamp(-0.5, 0.5).asin();
        let (_, pitch_ff) = attitude_from_controls(ac, gamma_c, bank, cl);
        let mut pitch = pitch_ff + self.set.k_climb * (w_c - m.climb_mps) / v;
        let slow = lim.v_min_mps + self.set.speed_margin_mps - m.airspeed_mps;
        if slow > 0.0 {
            pitch -= self.set.k_speed_rad_per_mps * slow;
        }
        let fast = m.airspeed_mps - (lim.v_max_mps - self.set.speed_margin_mps);
        if fast > 0.0 {
            pitch += self.set.k_speed_rad_per_mps * fast;
        }
        let pitch = if pitch.is_finite() { pitch } else { 0.0 };
        let pitch = pitch.clamp(lim.pitch_min_rad, lim.pitch_max_rad.max(lim.pitch_min_rad));
        let thrust = match self.leg {
            Leg::Down => (0.1 * (self.set.v_target_mps - m.airspeed_mps))
                .clamp(0.0, self.set.descent_throttle_max),
            Leg::ToTop | Leg::Up => 1.0,
        };
        SurveyStep::Fly {
            roll_rad: bank,
            pitch_rad: pitch,
            thrust,
            leg: self.leg,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn the_survey_ends_on_a_level_turn() {
        let ac = Aircraft::paper();
        let (roll, pitch, thr) = level_target(&ac, 9.81, 14.0, 0.35);
        assert_eq!(roll, 0.35);
        // Level flight: the pitch is the angle of attack's share, a few degrees.
        assert!(pitch > -0.05 && pitch < 0.2, "{pitch}");
        assert_eq!(thr, LEVEL_THROTTLE);
        let (r, p, _) = level_target(&ac, 9.81, f64::NAN, f64::NAN);
        assert!(r == 0.0 && p.is_finite());
    }
    use crate::physics::attitude::cl_from_attitude;
    use crate::physics::constants::G_MPS2;

    fn lim() -> SurveyLimits {
        SurveyLimits {
            floor_m: 2.0,
            v_min_mps: 9.0,
            v_max_mps: 30.0,
            roll_max_rad: 0.8,
            pitch_min_rad: -0.35,
            pitch_max_rad: 0.44,
        }
    }

    /// Fly the survey on the point mass of eq. 7 in the vertical plane, the attitude
    /// following its target with a 0.3 s lag, and return the heights flown and the end.
    fn fly(band: (f64, f64), h0: f64) -> (Vec<f64>, Vec<f64>, SurveyStep) {
        let ac = Aircraft::paper();
        let mut s = Survey::new(SurveySettings::default(), band, lim().floor_m).unwrap();
        let (mut h, mut v, mut gamma, mut pitch, mut roll) = (h0, 14.0f64, 0.0f64, 0.05f64, 0.0f64);
        let dt = 0.04;
        let (mut hs, mut vs) = (Vec::new(), Vec::new());
        for k in 0..6000 {
            let st = SurveyState {
                t_s: k as f64 * dt,
                h_m: h,
                climb_mps: v * gamma.sin(),
                airspeed_mps: v,
                pull_out_m: h,
            };
            match s.step(&ac, G_MPS2, &lim(), &st) {
                SurveyStep::Fly {
                    roll_rad,
                    pitch_rad,
                    thrust,
                    ..
                } => {
                    assert!(pitch_rad >= lim().pitch_min_rad && pitch_rad <= lim().pitch_max_rad);
                    assert!(roll_rad.abs() <= lim().roll_max_rad);
                    let k_lag = 1.0 - (-dt / 0.3f64).exp();
                    roll += k_lag * (roll_rad - roll);
                    pitch += k_lag * (pitch_rad - pitch);
                    let cl = cl_from_attitude(&ac, pitch, gamma, roll).clamp(-0.5, ac.cl_max);
                    let q_s = 0.5 * RHO_SEA_LEVEL_KG_M3 * v * v * ac.wing_area_m2;
                    let (l, d) = (q_s * cl, q_s * (ac.cd0 + ac.k_d * cl * cl));
                    let vd = (thrust * ac.thrust_max_n - d) / ac.mass_kg - G_MPS2 * gamma.sin();
                    let gd = (l * roll.cos() / ac.mass_kg - G_MPS2 * gamma.cos()) / v;
                    h += v * gamma.sin() * dt;
                    v = (v + vd * dt).max(1.0);
                    gamma += gd * dt;
                    hs.push(h);
                    vs.push(v);
                }
                other => return (hs, vs, other),
            }
        }
        (hs, vs, SurveyStep::Abort("test: not finished"))
    }

    #[test]
    fn survey_flies_the_band_down_and_up_inside_the_envelope() {
        let (hs, vs, end) = fly((4.0, 25.0), 15.0);
        assert_eq!(end, SurveyStep::Done, "{:?}", hs.last());
        let lo = hs.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = hs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        // The bottom is raised to floor + clearance = 5 m; covered within 2 m each end.
        assert!(lo >= lim().floor_m && lo <= 7.0, "lowest {lo}");
        assert!(hi >= 24.0, "highest {hi}");
        let vmin = vs.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(vmin > lim().v_min_mps, "slowest {vmin}");
    }

    #[test]
    fn a_band_too_thin_above_the_floor_is_not_surveyed() {
        assert!(Survey::new(SurveySettings::default(), (1.0, 7.0), 2.0).is_none());
        assert!(Survey::new(SurveySettings::default(), (f64::NAN, 20.0), 2.0).is_none());
    }

    #[test]
    fn the_descent_turns_at_a_low_predicted_pull_out_and_aborts_below_the_floor() {
        let ac = Aircraft::paper();
        let mut s = Survey::new(SurveySettings::default(), (5.0, 25.0), 2.0).unwrap();
        let mut st = SurveyState {
            t_s: 0.0,
            h_m: 26.0,
            climb_mps: 0.0,
            airspeed_mps: 15.0,
            pull_out_m: 26.0,
        };
        assert!(matches!(
            s.step(&ac, G_MPS2, &lim(), &st),
            SurveyStep::Fly { leg: Leg::Down, .. }
        ));
        // Still at 12 m but diving so fast the pull-out reaches the bottom: climb now.
        st.t_s = 5.0;
        st.h_m = 12.0;
        st.pull_out_m = 4.0;
        assert!(
            matches!(s.step(&ac, G_MPS2, &lim(), &st), SurveyStep::Fly { leg: Leg::Up, thrust, .. } if thrust == 1.0)
        );
        st.h_m = 1.0;
        assert_eq!(
            s.step(&ac, G_MPS2, &lim(), &st),
            SurveyStep::Abort("below the floor")
        );
    }
}
