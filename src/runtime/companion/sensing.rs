//! What the companion measures for itself, in one place the core feeds with decoded
//! messages (time passed in, no I/O): the wind triangle and its source
//! ([`super::wind_estimate`]), the height above ground and the floor margin
//! ([`super::height`]), the aircraft's measured response and the pull-out it allows
//! ([`super::response`]), and which solar input is in use.
//!
//! Status changes (wind source, height source, solar source) are queued as text for the
//! core to send as STATUSTEXT ([`Sensing::take_events`]).

use super::height::{
    floor_margin_m, HeightEstimate, HeightFusion, HeightSettings, RangeReading, TrackingStat,
};
use super::response::{
    pull_out_min_height_m, AttitudeLimits, PullOutStart, Response, ResponseId, ResponseSample,
};
use super::wind_estimate::{
    wind_triangle, SourceSelector, TriangleInput, TriangleRefusal, WindSource, WindVector,
    WindVectorSettings,
};
use crate::physics::dynamics::Aircraft;

/// Nominal rate the fit's sample weight is counted in, Hz (one WIND message at 10 Hz is
/// weight 1).
pub const WEIGHT_RATE_HZ: f64 = 10.0;
/// ATTITUDE and VFR_HUD older than this do not form a triangle sample, s.
pub const TRIANGLE_MAX_AGE_S: f64 = 0.2;
/// Without a triangle sample for this long the autopilot's WIND feeds the fit, s.
pub const SOURCE_STALE_S: f64 = 1.0;
/// Without an MPPT instance for this long after the battery's, the sun model is in use, s.
pub const MPPT_WAIT_S: f64 = 5.0;
/// A target sent within this long is in force for the response identification, s.
pub const TARGET_IN_FORCE_S: f64 = 0.3;

/// Where the solar input comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolarSource {
    /// Not known yet.
    Unknown,
    /// The MPPT's BATTERY_STATUS instance (panel-side V x I).
    Mppt,
    /// No MPPT instance: the sun model (ephemeris and panel model) alone.
    SunModel,
}

impl SolarSource {
    /// Code for telemetry (`DS_PSRC`): 0 unknown, 1 MPPT, 2 sun model.
    pub fn code(self) -> u8 {
        match self {
            SolarSource::Unknown => 0,
            SolarSource::Mppt => 1,
            SolarSource::SunModel => 2,
        }
    }
}

/// A sample for the wind-profile fit: height (m), speed (m/s), FROM direction (rad),
/// weight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitSample {
    /// Height above ground, m.
    pub h_m: f64,
    /// Horizontal wind speed, m/s.
    pub speed_mps: f64,
    /// FROM direction, rad clockwise from north.
    pub from_rad: f64,
    /// Weight (see [`WEIGHT_RATE_HZ`]).
    pub weight: f64,
}

/// The companion's own measurements.
#[derive(Debug, Clone)]
pub struct Sensing {
    vector: WindVector,
    source: SourceSelector,
    height: HeightFusion,
    tracking: TrackingStat,
    response: ResponseId,
    limits: AttitudeLimits,
    /// Air density of the flight, kg/m^3 (sea level until set).
    rho_kg_m3: f64,
    attitude: Option<(f64, f64, f64, f64)>,
    airspeed: Option<(f64, f64)>,
    /// The last position: flight time, AMSL altitude (m), NED ground velocity (m/s).
    position: Option<(f64, f64, [f64; 3])>,
    /// Which of attitude (1), airspeed (2) and position (4) arrived since the last triangle.
    fresh: u8,
    climb_mps: f64,
    last_triangle_s: f64,
    last_wind_msg_s: f64,
    last_track_s: f64,
    target: Option<(f64, f64, f64)>,
    solar: SolarSource,
    battery_since_s: Option<f64>,
    height_source: Option<super::height::HeightSource>,
    events: Vec<String>,
}

impl Sensing {
    /// A new set of measurements; `attitude_tau_s` is the assumed response until measured.
    pub fn new(height: HeightSettings, attitude_tau_s: f64) -> Self {
        Sensing {
            vector: WindVector::new(WindVectorSettings::default()),
            source: SourceSelector::new(SOURCE_STALE_S),
            height: HeightFusion::new(height),
            tracking: TrackingStat::default(),
            response: ResponseId::new(0.999, attitude_tau_s),
            limits: AttitudeLimits::NONE,
            rho_kg_m3: crate::physics::constants::RHO_SEA_LEVEL_KG_M3,
            attitude: None,
            airspeed: None,
            position: None,
            fresh: 0,
            climb_mps: 0.0,
            last_triangle_s: f64::NAN,
            last_wind_msg_s: f64::NAN,
            last_track_s: f64::NAN,
            target: None,
            solar: SolarSource::Unknown,
            battery_since_s: None,
            height_source: None,
            events: Vec::new(),
        }
    }

    /// The air density of the flight, kg/m^3 (the response and the pull-out work with the
    /// true airspeed and `rho V^2 / 2`); a non-finite or non-positive value is ignored.
    pub fn set_air_density(&mut self, rho_kg_m3: f64) {
        if rho_kg_m3.is_finite() && rho_kg_m3 > 0.0 {
            self.rho_kg_m3 = rho_kg_m3;
        }
    }

    /// The autopilot's attitude limits (targets beyond them are clipped by it).
    pub fn set_limits(&mut self, limits: AttitudeLimits) {
        self.limits = limits;
    }

    /// The attitude limits in use.
    pub fn limits(&self) -> AttitudeLimits {
        self.limits
    }

    /// Status lines queued since the last call.
    pub fn take_events(&mut self) -> Vec<String> {
        std::mem::take(&mut self.events)
    }

    /// ATTITUDE at flight time `t_s`, with the airframe for the response identification.
    /// Returns a wind-triangle sample when this completes a set (see [`Self::on_position`]).
    pub fn on_attitude(
        &mut self,
        ac: &Aircraft,
        g_mps2: f64,
        t_s: f64,
        roll_rad: f64,
        pitch_rad: f64,
        yaw_rad: f64,
    ) -> Option<FitSample> {
        self.attitude = Some((t_s, roll_rad, pitch_rad, yaw_rad));
        let cmd = self
            .target
            .filter(|(t, _, _)| t_s - t <= TARGET_IN_FORCE_S && t_s >= *t);
        if let Some((_, eas)) = self.airspeed {
            self.response.add(
                ac,
                g_mps2,
                &self.limits,
                &ResponseSample {
                    t_s,
                    roll_rad,
                    pitch_rad,
                    airspeed_mps: crate::physics::atmosphere::tas_from_eas_in_mps(
                        eas,
                        self.rho_kg_m3,
                    ),
                    rho_kg_m3: self.rho_kg_m3,
                    climb_mps: self.climb_mps,
                    roll_cmd_rad: cmd.map(|c| c.1),
                    pitch_cmd_rad: cmd.map(|c| c.2),
                },
            );
        }
        self.fresh |= 1;
        self.triangle()
    }

    /// VFR_HUD airspeed at `t_s`, m/s. Returns a wind-triangle sample when this completes a
    /// set (see [`Self::on_position`]).
    pub fn on_airspeed(&mut self, t_s: f64, airspeed_mps: f64) -> Option<FitSample> {
        self.airspeed = Some((t_s, airspeed_mps));
        self.fresh |= 2;
        self.triangle()
    }

    /// An attitude target the companion sent at `t_s`.
    pub fn on_target(&mut self, t_s: f64, roll_rad: f64, pitch_rad: f64) {
        self.target = Some((t_s, roll_rad, pitch_rad));
    }

    /// GLOBAL_POSITION_INT at `t_s`: relative height, AMSL altitude (m) and NED velocity
    /// (m/s). Returns a wind-triangle sample for the profile fit when one was formed.
    ///
    /// One triangle is formed per set of ATTITUDE, VFR_HUD and GLOBAL_POSITION_INT, when the
    /// last of the three arrives, so the three are of the same moment whatever order the
    /// autopilot sends them in (an airspeed one stream period old is a bias along the air
    /// velocity that follows the cycle's phase, and so its height).
    pub fn on_position(
        &mut self,
        t_s: f64,
        rel_alt_m: f64,
        alt_msl_m: f64,
        v_ned_mps: [f64; 3],
    ) -> Option<FitSample> {
        self.height.on_autopilot(rel_alt_m);
        if v_ned_mps[2].is_finite() {
            self.climb_mps = -v_ned_mps[2];
        }
        self.note_height_source(t_s);
        self.position = Some((t_s, alt_msl_m, v_ned_mps));
        self.fresh |= 4;
        self.triangle()
    }

    /// The triangle of the latest set, once all three inputs arrived since the last one.
    fn triangle(&mut self) -> Option<FitSample> {
        if self.fresh != 7 {
            return None;
        }
        self.fresh = 0;
        let (t_s, alt_msl_m, v_ned_mps) = self.position?;
        let (ta, roll, pitch, yaw) = self.attitude?;
        let (tv, eas) = self.airspeed?;
        if (t_s - ta).abs() > TRIANGLE_MAX_AGE_S || (t_s - tv).abs() > TRIANGLE_MAX_AGE_S {
            return None;
        }
        let w = match wind_triangle(&TriangleInput {
            v_ground_ned_mps: v_ned_mps,
            eas_mps: eas,
            alt_msl_m,
            roll_rad: roll,
            pitch_rad: pitch,
            yaw_rad: yaw,
        }) {
            Ok((w, _alpha)) => w,
            Err(why) => {
                // A refused sample's interval is not credited to the next one (it would
                // weigh the samples just after a steep dive several times over).
                self.last_triangle_s = t_s;
                // An ill-conditioned attitude (the cycle's steep dive) gives no sample but
                // the triangle still works: the autopilot's WIND does not take over for it.
                if why == TriangleRefusal::IllConditioned {
                    if let Some(s) = self.source.on_triangle(t_s) {
                        self.say_source(s);
                    }
                }
                return None;
            }
        };
        if !self.vector.add(t_s, w) {
            return None;
        }
        let dt = if self.last_triangle_s.is_finite() {
            (t_s - self.last_triangle_s).clamp(0.0, 0.5)
        } else {
            1.0 / WEIGHT_RATE_HZ
        };
        self.last_triangle_s = t_s;
        if let Some(s) = self.source.on_triangle(t_s) {
            self.say_source(s);
        }
        let h = self.height.estimate(t_s)?.h_m;
        (dt > 0.0).then(|| FitSample {
            h_m: h,
            speed_mps: w[0].hypot(w[1]),
            from_rad: super::wind_estimate::from_rad_of_ned(w),
            weight: dt * WEIGHT_RATE_HZ,
        })
    }

    /// The autopilot's WIND (NED TO vector, m/s) at `t_s`: a sample for the fit while the
    /// triangle is unavailable, else only the cross-check.
    pub fn on_autopilot_wind(&mut self, t_s: f64, w_ned_mps: [f64; 2]) -> Option<FitSample> {
        let dt = if self.last_wind_msg_s.is_finite() {
            (t_s - self.last_wind_msg_s).clamp(0.0, 2.0)
        } else {
            1.0 / WEIGHT_RATE_HZ
        };
        self.last_wind_msg_s = t_s;
        let (use_fit, changed) = self.source.on_autopilot(t_s, w_ned_mps);
        if let Some(s) = changed {
            self.say_source(s);
        }
        let h = self.height.estimate(t_s)?.h_m;
        (use_fit && dt > 0.0).then(|| FitSample {
            h_m: h,
            speed_mps: w_ned_mps[0].hypot(w_ned_mps[1]),
            from_rad: super::wind_estimate::from_rad_of_ned(w_ned_mps),
            weight: (dt * WEIGHT_RATE_HZ).clamp(0.05, 10.0),
        })
    }

    /// Re-evaluate the wind source at `t_s` (a triangle that stopped falls back).
    pub fn tick(&mut self, t_s: f64) {
        if let Some(s) = self.source.tick(t_s) {
            self.say_source(s);
        }
    }

    fn say_source(&mut self, s: WindSource) {
        self.events.push(format!("DS wind source: {}", s.name()));
    }

    fn note_height_source(&mut self, t_s: f64) {
        let Some(e) = self.height.estimate(t_s) else {
            return;
        };
        if self.height_source != Some(e.source) {
            self.height_source = Some(e.source);
            self.events.push(format!(
                "DS height: {} (1-sigma {:.2} m)",
                e.source.name(),
                e.sigma_m
            ));
        }
    }

    /// The wind source in use.
    pub fn wind_source(&self) -> WindSource {
        self.source.current()
    }

    /// The filtered measured wind: speed (m/s) and FROM direction (rad).
    pub fn measured_wind(&self) -> Option<(f64, f64)> {
        self.vector.speed_from()
    }

    /// Autopilot WIND minus the measured wind, m/s (the cross-check).
    pub fn wind_disagreement_mps(&self) -> Option<f64> {
        self.source.disagreement_mps(self.vector.ned_mps())
    }

    /// DISTANCE_SENSOR at `t_s`.
    pub fn on_rangefinder(&mut self, t_s: f64, r: &RangeReading) {
        let (roll, pitch) = self.attitude.map(|a| (a.1, a.2)).unwrap_or((0.0, 0.0));
        let _ = self.height.on_rangefinder(t_s, r, roll, pitch);
        self.note_height_source(t_s);
    }

    /// The height above ground at `t_s`.
    pub fn height(&self, t_s: f64) -> Option<HeightEstimate> {
        self.height.estimate(t_s)
    }

    /// Whether a downward rangefinder has reported.
    pub fn rangefinder_present(&self) -> bool {
        self.height.rangefinder_present()
    }

    /// While engaged: the height below the plan `h_plan - h` at `t_s`.
    pub fn on_tracking(&mut self, t_s: f64, below_plan_m: f64) {
        let dt = if self.last_track_s.is_finite() {
            (t_s - self.last_track_s).clamp(0.0, 0.5)
        } else {
            0.0
        };
        self.last_track_s = t_s;
        let f = self.height.settings().tracking_forgetting_per_s;
        self.tracking.add(below_plan_m, dt, f);
    }

    /// The running statistic of the height below the plan, m.
    pub fn tracking_margin_m(&self) -> f64 {
        self.tracking.margin_m()
    }

    /// The floor margin at `t_s` for the configured `DS_HMARGIN` (see
    /// [`super::height::floor_margin_m`]).
    pub fn floor_margin_m(&self, t_s: f64, h_margin_param_m: f64) -> f64 {
        let sigma = self.height(t_s).map(|e| e.sigma_m).unwrap_or(f64::NAN);
        floor_margin_m(
            h_margin_param_m,
            self.height.settings().k_sigma,
            sigma,
            self.tracking.margin_m(),
        )
    }

    /// The measured response.
    pub fn response(&self) -> Response {
        self.response.response()
    }

    /// Lowest height of a recovery started from this state (`airspeed_mps` the true
    /// airspeed), through the measured response, m.
    pub fn pull_out_m(
        &self,
        ac: &Aircraft,
        g_mps2: f64,
        h_m: f64,
        airspeed_mps: f64,
        climb_mps: f64,
        roll_rad: f64,
    ) -> f64 {
        let pitch = self.attitude.map(|a| a.2).unwrap_or(0.0);
        pull_out_min_height_m(
            ac,
            g_mps2,
            &self.response(),
            &self.limits,
            &PullOutStart {
                h_m,
                airspeed_mps,
                rho_kg_m3: self.rho_kg_m3,
                climb_mps,
                roll_rad,
                pitch_rad: pitch,
            },
        )
    }

    /// BATTERY_STATUS instance `id` at `t_s`: decides the solar source (an MPPT instance
    /// 1, or the sun model when only the battery's instance reports).
    pub fn on_battery(&mut self, t_s: f64, id: u8) {
        let before = self.solar;
        if id == 1 {
            self.solar = SolarSource::Mppt;
        } else if self.solar == SolarSource::Unknown {
            let since = *self.battery_since_s.get_or_insert(t_s);
            if t_s - since >= MPPT_WAIT_S {
                self.solar = SolarSource::SunModel;
            }
        }
        if self.solar != before {
            self.events.push(match self.solar {
                SolarSource::Mppt => "DS solar: MPPT input measured".to_string(),
                _ => "DS solar: no MPPT BATTERY_STATUS, sun model".to_string(),
            });
        }
    }

    /// The solar source in use.
    pub fn solar_source(&self) -> SolarSource {
        self.solar
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::physics::constants::G_MPS2;

    #[test]
    fn triangle_samples_feed_the_fit_and_the_autopilot_wind_is_the_fallback() {
        let ac = Aircraft::paper();
        let mut s = Sensing::new(HeightSettings::default(), 0.25);
        // Heading north at 15 m/s air, wind 5 m/s to the east: ground (15, 5, 0).
        let mut fed = 0;
        for k in 0..50 {
            let t = k as f64 * 0.04;
            let pitch = 0.05;
            s.on_attitude(&ac, G_MPS2, t, 0.0, pitch, 0.0);
            s.on_airspeed(t, 15.0);
            let va = super::super::wind_estimate::air_velocity_ned(15.0, 0.0, pitch, 0.0, pitch);
            if let Some(f) = s.on_position(t, 20.0, 0.0, [va[0], va[1] + 5.0, va[2]]) {
                assert!((f.speed_mps - 5.0).abs() < 1e-6 && f.h_m == 20.0);
                // From the west.
                assert!((f.from_rad - 1.5 * std::f64::consts::PI).abs() < 1e-6);
                fed += 1;
            }
            assert!(s.on_autopilot_wind(t, [0.0, 7.0]).is_none());
        }
        assert!(fed >= 49);
        assert_eq!(s.wind_source(), WindSource::Triangle);
        assert!((s.wind_disagreement_mps().unwrap() - 2.0).abs() < 0.05);
        // No airspeed any more: after a second the WIND message feeds the fit.
        let mut t = 2.0;
        let mut got = None;
        while t < 4.0 {
            s.on_position(t, 20.0, 120.0, [15.0, 5.0, 0.0]);
            if let Some(f) = s.on_autopilot_wind(t, [0.0, 7.0]) {
                got = Some(f);
            }
            t += 0.1;
        }
        assert!((got.unwrap().speed_mps - 7.0).abs() < 1e-9);
        assert_eq!(s.wind_source(), WindSource::Autopilot);
        let ev = s.take_events();
        assert!(ev.iter().any(|e| e.contains("measured GPS-air")), "{ev:?}");
        assert!(ev.iter().any(|e| e.contains("autopilot WIND")), "{ev:?}");
    }

    #[test]
    fn a_steep_dive_gives_no_samples_but_keeps_the_triangle_as_the_source() {
        use super::super::wind_estimate::{air_velocity_ned, alpha_conditioning};
        let ac = Aircraft::paper();
        let mut s = Sensing::new(HeightSettings::default(), 0.25);
        let wind = [0.0, 5.0];
        let feed = |s: &mut Sensing, t: f64, roll: f64, pitch: f64, alpha: f64| {
            s.on_attitude(&ac, G_MPS2, t, roll, pitch, 0.0);
            s.on_airspeed(t, 15.0);
            let va = air_velocity_ned(15.0, roll, pitch, 0.0, alpha);
            let f = s.on_position(t, 20.0, 0.0, [va[0] + wind[0], va[1] + wind[1], va[2]]);
            let _ = s.on_autopilot_wind(t, [0.0, 7.0]);
            f
        };
        let mut t = 0.0;
        while t < 1.0 {
            assert!(feed(&mut s, t, 0.0, 0.05, 0.05).is_some());
            t += 0.04;
        }
        // Banked 60 deg, pitched 40 deg down: ill-conditioned for 2 s.
        let (roll, pitch, alpha) = (1.05, -0.70, 0.15);
        let va = air_velocity_ned(15.0, roll, pitch, 0.0, alpha);
        assert!(alpha_conditioning(15.0, roll, pitch, va[2]) < 0.4);
        while t < 3.0 {
            assert!(feed(&mut s, t, roll, pitch, alpha).is_none());
            t += 0.04;
        }
        assert_eq!(s.wind_source(), WindSource::Triangle);
        assert!(!s.take_events().iter().any(|e| e.contains("autopilot WIND")));
        // The first level sample after it weighs one interval, not the dive's 2 s.
        let f = feed(&mut s, t, 0.0, 0.05, 0.05).unwrap();
        assert!(
            (f.weight - 0.04 * WEIGHT_RATE_HZ).abs() < 1e-6,
            "{}",
            f.weight
        );
    }

    #[test]
    fn no_mppt_instance_means_the_sun_model() {
        let mut s = Sensing::new(HeightSettings::default(), 0.25);
        s.on_battery(0.0, 0);
        assert_eq!(s.solar_source(), SolarSource::Unknown);
        s.on_battery(6.0, 0);
        assert_eq!(s.solar_source(), SolarSource::SunModel);
        assert!(s.take_events()[0].contains("sun model"));
        s.on_battery(7.0, 1);
        assert_eq!(s.solar_source(), SolarSource::Mppt);
    }

    #[test]
    fn floor_margin_with_and_without_rangefinder() {
        let mut s = Sensing::new(HeightSettings::default(), 0.25);
        s.on_position(0.0, 10.0, 110.0, [15.0, 0.0, 0.0]);
        // Baro: 2 sigma = 2 m over the configured 0.5 m.
        assert!((s.floor_margin_m(0.0, 0.5) - 2.0).abs() < 1e-9);
        assert!(!s.rangefinder_present());
        let r = RangeReading {
            distance_m: 9.0,
            min_m: 0.2,
            max_m: 40.0,
            orientation: super::super::height::ORIENTATION_DOWN,
            quality: None,
        };
        s.on_rangefinder(0.0, &r);
        assert!(s.rangefinder_present());
        let h = s.height(0.0).unwrap();
        assert!((h.h_m - 9.0).abs() < 1e-9);
        assert!((s.floor_margin_m(0.0, 0.5) - 0.5).abs() < 1e-9);
        // Observed shortfall counts.
        for k in 0..500 {
            s.on_tracking(k as f64 * 0.04, 2.0);
        }
        assert!((s.floor_margin_m(0.0, 0.5) - 2.0).abs() < 0.4);
    }
}
