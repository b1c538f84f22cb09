//! The autopilot's limits (read with PARAM_REQUEST_READ at link-up and again before
//! engaging) and the envelope the planner and the tracker use inside them.
//!
//! ArduPlane's parameter names changed over releases; each limit is read under every name
//! it has had, and the first answer counts: roll `ROLL_LIMIT_DEG` (deg) or `LIM_ROLL_CD`
//! (cdeg); pitch `PTCH_LIM_MAX_DEG` / `PTCH_LIM_MIN_DEG` (deg) or `LIM_PITCH_MAX` /
//! `LIM_PITCH_MIN` (cdeg); airspeed `AIRSPEED_MIN` or `ARSPD_FBW_MIN` (m/s); cruise
//! `AIRSPEED_CRUISE` (m/s) or `TRIM_ARSPD_CM` (cm/s); throttle `THR_MAX` (%).

use crate::config::aircraft::AircraftFile;
use crate::config::companion::EnvelopeFile;

/// One limit of the autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Limit {
    /// Largest bank, deg.
    Roll,
    /// Highest pitch, deg.
    PitchMax,
    /// Lowest pitch, deg (negative).
    PitchMin,
    /// Lowest airspeed, m/s.
    AirspeedMin,
    /// Cruise airspeed, m/s (its loiter speed).
    AirspeedCruise,
    /// Largest throttle, %.
    ThrottleMax,
    /// Loiter radius, m (negative: counter-clockwise).
    LoiterRadius,
}

impl Limit {
    /// Every limit.
    pub const ALL: [Limit; 7] = [
        Limit::Roll,
        Limit::PitchMax,
        Limit::PitchMin,
        Limit::AirspeedMin,
        Limit::AirspeedCruise,
        Limit::ThrottleMax,
        Limit::LoiterRadius,
    ];

    /// Must be known to engage (the others have safe defaults: 100 % throttle, no cruise).
    pub fn required(self) -> bool {
        matches!(
            self,
            Limit::Roll | Limit::PitchMax | Limit::PitchMin | Limit::AirspeedMin
        )
    }

    /// Name for tables.
    pub fn label(self) -> &'static str {
        match self {
            Limit::Roll => "roll limit",
            Limit::PitchMax => "pitch max",
            Limit::PitchMin => "pitch min",
            Limit::AirspeedMin => "airspeed min",
            Limit::AirspeedCruise => "airspeed cruise",
            Limit::ThrottleMax => "throttle max",
            Limit::LoiterRadius => "loiter radius",
        }
    }

    /// Plausible range in its unit (deg, m/s, %): values outside are refused.
    fn range(self) -> (f64, f64) {
        match self {
            Limit::Roll => (5.0, 90.0),
            Limit::PitchMax => (1.0, 90.0),
            Limit::PitchMin => (-90.0, -1.0),
            Limit::AirspeedMin => (1.0, 100.0),
            Limit::AirspeedCruise => (1.0, 150.0),
            Limit::ThrottleMax => (1.0, 100.0),
            Limit::LoiterRadius => (-32767.0, 32767.0),
        }
    }

    /// Every parameter name it has had, with the factor to its unit.
    pub fn names(self) -> &'static [(&'static str, f64)] {
        match self {
            Limit::Roll => &[("ROLL_LIMIT_DEG", 1.0), ("LIM_ROLL_CD", 0.01)],
            Limit::PitchMax => &[("PTCH_LIM_MAX_DEG", 1.0), ("LIM_PITCH_MAX", 0.01)],
            Limit::PitchMin => &[("PTCH_LIM_MIN_DEG", 1.0), ("LIM_PITCH_MIN", 0.01)],
            Limit::AirspeedMin => &[("AIRSPEED_MIN", 1.0), ("ARSPD_FBW_MIN", 1.0)],
            Limit::AirspeedCruise => &[("AIRSPEED_CRUISE", 1.0), ("TRIM_ARSPD_CM", 0.01)],
            Limit::ThrottleMax => &[("THR_MAX", 1.0)],
            Limit::LoiterRadius => &[("WP_LOITER_RAD", 1.0)],
        }
    }

    /// The limit a parameter name belongs to, with its factor.
    pub fn of_name(name: &str) -> Option<(Limit, f64)> {
        Limit::ALL.into_iter().find_map(|l| {
            l.names()
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(_, f)| (l, *f))
        })
    }
}

/// One value read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// Value in the limit's unit.
    pub value: f64,
    /// The parameter it came from.
    pub name: &'static str,
    /// Flight time read, s.
    pub at_s: f64,
}

/// What the autopilot said about its limits.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AutopilotLimits {
    readings: std::collections::HashMap<Limit, Reading>,
    /// Flight time of the last request, s.
    pub requested_s: Option<f64>,
}

/// ArduPlane's default `WP_LOITER_RAD`, m (clockwise), used when the autopilot does not say.
pub const DEFAULT_LOITER_RADIUS_M: f64 = 60.0;

/// A read older than this, s of flight time, is read again before engaging.
pub const MAX_AGE_S: f64 = 60.0;

impl AutopilotLimits {
    /// Every parameter name to request.
    pub fn request_names() -> Vec<&'static str> {
        Limit::ALL
            .into_iter()
            .flat_map(|l| l.names().iter().map(|(n, _)| *n))
            .collect()
    }

    /// A PARAM_VALUE from the autopilot: `Ok(Some(limit))` when it was one of ours and
    /// accepted, `Ok(None)` when it is not a limit, `Err` when refused (not finite, out of
    /// range).
    pub fn accept(&mut self, name: &str, value: f64, at_s: f64) -> Result<Option<Limit>, String> {
        let Some((lim, f)) = Limit::of_name(name) else {
            return Ok(None);
        };
        let v = value * f;
        let (lo, hi) = lim.range();
        let tiny_radius = lim == Limit::LoiterRadius && v.abs() < 1.0;
        if !(v.is_finite() && v >= lo && v <= hi) || tiny_radius {
            return Err(format!("{name} = {value} outside {lo}..{hi}"));
        }
        // The name listed first is the current one: an older alias never overrides it.
        let static_name = lim
            .names()
            .iter()
            .map(|(n, _)| *n)
            .find(|n| *n == name)
            .unwrap_or("?");
        let rank = |n: &str| lim.names().iter().position(|(m, _)| *m == n);
        if let Some(old) = self.readings.get(&lim) {
            if rank(old.name) < rank(static_name) && at_s - old.at_s < MAX_AGE_S {
                return Ok(Some(lim));
            }
        }
        self.readings.insert(
            lim,
            Reading {
                value: v,
                name: static_name,
                at_s,
            },
        );
        Ok(Some(lim))
    }

    /// The reading of a limit.
    pub fn get(&self, l: Limit) -> Option<Reading> {
        self.readings.get(&l).copied()
    }

    /// Required limits not read.
    pub fn missing(&self) -> Vec<Limit> {
        Limit::ALL
            .into_iter()
            .filter(|l| l.required() && !self.readings.contains_key(l))
            .collect()
    }

    /// Required limits read at least once and none older than [`MAX_AGE_S`] at `t_s`.
    pub fn fresh(&self, t_s: f64) -> bool {
        self.missing().is_empty()
            && Limit::ALL
                .into_iter()
                .filter(|l| l.required())
                .filter_map(|l| self.get(l))
                .all(|r| t_s - r.at_s <= MAX_AGE_S)
    }
}

/// The envelope the companion plans and flies in: the aircraft file's own bounds and the
/// settings, tightened to the autopilot's limits where it reported them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    /// Largest bank, deg.
    pub bank_max_deg: f64,
    /// Lowest pitch, deg.
    pub pitch_min_deg: f64,
    /// Highest pitch, deg.
    pub pitch_max_deg: f64,
    /// Lowest airspeed of a plan, m/s (the aircraft's and the autopilot's minimum).
    pub v_min_mps: f64,
    /// Airspeed range in which the companion engages, m/s.
    pub v_engage_mps: (f64, f64),
    /// Largest throttle fraction (`THR_MAX`).
    pub throttle_max: f64,
    /// Largest thrust, N (the aircraft's times `THR_MAX`).
    pub thrust_max_n: f64,
    /// The autopilot's cruise (loiter) airspeed, m/s, when reported.
    pub v_cruise_mps: Option<f64>,
}

impl Envelope {
    /// The envelope for `ac` and `env` inside `limits`.
    pub fn new(limits: &AutopilotLimits, ac: &AircraftFile, env: &EnvelopeFile) -> Envelope {
        let val = |l: Limit| limits.get(l).map(|r| r.value);
        let bank = val(Limit::Roll)
            .map(|r| r.min(ac.bank_max_deg))
            .unwrap_or(ac.bank_max_deg);
        let v_min = val(Limit::AirspeedMin)
            .map(|v| v.max(ac.v_min_mps))
            .unwrap_or(ac.v_min_mps);
        let thr = val(Limit::ThrottleMax).unwrap_or(100.0).clamp(0.0, 100.0) / 100.0;
        Envelope {
            bank_max_deg: bank,
            pitch_min_deg: val(Limit::PitchMin).unwrap_or(-90.0),
            pitch_max_deg: val(Limit::PitchMax).unwrap_or(90.0),
            v_min_mps: v_min,
            v_engage_mps: (env.v_min_mps.max(v_min), env.v_max_mps),
            throttle_max: thr,
            thrust_max_n: ac.thrust_max_n * thr,
            v_cruise_mps: val(Limit::AirspeedCruise),
        }
    }

    /// The aircraft as the planner sees it inside this envelope (bank, stall-margin speed
    /// and thrust bounds of the optimal-control problem).
    pub fn aircraft_for_planner(&self, ac: &AircraftFile) -> AircraftFile {
        let mut a = ac.clone();
        a.bank_max_deg = self.bank_max_deg.min(ac.bank_max_deg);
        a.v_min_mps = self.v_min_mps.max(ac.v_min_mps);
        a.thrust_max_n = self.thrust_max_n.min(ac.thrust_max_n);
        a
    }

    /// Clip an attitude setpoint into the envelope: `(roll, pitch, thrust)`.
    pub fn clip(&self, roll_rad: f64, pitch_rad: f64, thrust: f64) -> (f64, f64, f64) {
        let b = self.bank_max_deg.to_radians();
        (
            roll_rad.clamp(-b, b),
            pitch_rad.clamp(
                self.pitch_min_deg.to_radians(),
                self.pitch_max_deg.to_radians(),
            ),
            thrust.clamp(0.0, self.throttle_max),
        )
    }

    /// One line for the console and the log.
    pub fn line(&self) -> String {
        format!(
            "envelope: bank {:.0} deg, pitch {:.0}..{:.0} deg, plan airspeed >= {:.1} m/s, engage at {:.1}..{:.1} m/s, throttle <= {:.0} % ({:.1} N){}",
            self.bank_max_deg,
            self.pitch_min_deg,
            self.pitch_max_deg,
            self.v_min_mps,
            self.v_engage_mps.0,
            self.v_engage_mps.1,
            100.0 * self.throttle_max,
            self.thrust_max_n,
            self.v_cruise_mps
                .map(|v| format!(", cruise {v:.1} m/s"))
                .unwrap_or_default()
        )
    }

    /// At most 50 characters, for STATUSTEXT.
    pub fn short(&self) -> String {
        format!(
            "env bank{:.0} pitch{:.0}/{:.0} v{:.1} T{:.0}N",
            self.bank_max_deg,
            self.pitch_min_deg,
            self.pitch_max_deg,
            self.v_min_mps,
            self.thrust_max_n
        )
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn new_and_old_names_in_their_units_and_the_current_name_wins() {
        let mut l = AutopilotLimits::default();
        assert_eq!(l.accept("LIM_ROLL_CD", 4500.0, 0.0), Ok(Some(Limit::Roll)));
        assert_eq!(l.get(Limit::Roll).unwrap().value, 45.0);
        l.accept("ROLL_LIMIT_DEG", 65.0, 1.0).unwrap();
        l.accept("LIM_ROLL_CD", 4500.0, 2.0).unwrap();
        assert_eq!(l.get(Limit::Roll).unwrap().value, 65.0);
        assert_eq!(l.get(Limit::Roll).unwrap().name, "ROLL_LIMIT_DEG");
        l.accept("LIM_PITCH_MIN", -2000.0, 0.0).unwrap();
        assert_eq!(l.get(Limit::PitchMin).unwrap().value, -20.0);
        assert_eq!(l.accept("SIM_WIND_SPD", 3.0, 0.0), Ok(None));
        for bad in [f64::NAN, f64::INFINITY, 1000.0, -5.0] {
            assert!(l.accept("AIRSPEED_MIN", bad, 0.0).is_err(), "{bad}");
        }
        assert_eq!(l.missing(), vec![Limit::PitchMax, Limit::AirspeedMin]);
        assert!(!l.fresh(3.0));
        l.accept("PTCH_LIM_MAX_DEG", 25.0, 3.0).unwrap();
        l.accept("AIRSPEED_MIN", 10.0, 3.0).unwrap();
        assert!(l.fresh(3.0));
        assert!(!l.fresh(3.0 + MAX_AGE_S + 1.0));
    }

    #[test]
    fn the_envelope_is_the_tighter_of_the_aircraft_and_the_autopilot() {
        let ac = crate::config::aircraft::load_or_default(None).unwrap();
        let cfg = crate::config::companion::load_or_default(None).unwrap();
        let mut l = AutopilotLimits::default();
        for (n, v) in [
            ("ROLL_LIMIT_DEG", 45.0),
            ("PTCH_LIM_MAX_DEG", 25.0),
            ("PTCH_LIM_MIN_DEG", -20.0),
            ("AIRSPEED_MIN", 10.0),
            ("THR_MAX", 50.0),
        ] {
            l.accept(n, v, 0.0).unwrap();
        }
        let e = Envelope::new(&l, &ac, &cfg.envelope);
        assert_eq!(e.bank_max_deg, 45.0_f64.min(ac.bank_max_deg));
        assert_eq!(e.v_min_mps, 10.0_f64.max(ac.v_min_mps));
        assert!(e.v_engage_mps.0 >= 10.0);
        assert!((e.thrust_max_n - 0.5 * ac.thrust_max_n).abs() < 1e-9);
        let a = e.aircraft_for_planner(&ac);
        assert!(a.bank_max_deg <= 45.0 && a.v_min_mps >= 10.0);
        let (r, p, t) = e.clip(1.5, -0.6, 0.9);
        assert!((r - 45f64.to_radians()).abs() < 1e-12);
        assert_eq!(t, 0.5);
        assert!((p - (-20f64).to_radians()).abs() < 1e-12);
        assert!(e.short().len() <= 50, "{}", e.short());
        // Nothing reported: the aircraft's own bounds.
        let e0 = Envelope::new(&AutopilotLimits::default(), &ac, &cfg.envelope);
        assert_eq!(e0.bank_max_deg, ac.bank_max_deg);
        assert_eq!(e0.thrust_max_n, ac.thrust_max_n);
    }
}
