//! Height above ground and the steering floor, on any airframe and any height source.
//!
//! # Height sources
//! - **Autopilot height**: GLOBAL_POSITION_INT `relative_alt`, the autopilot's navigation
//!   height above home. Its accuracy depends on what the autopilot fuses (barometer by
//!   default on ArduPilot, or GPS), set by [`HeightSettings::source`] with a 1-sigma error
//!   each (`baro_sigma_m`: drift over a flight; `gps_sigma_m`: vertical GPS error). It is a
//!   height above *home*, not above the ground under the aircraft.
//! - **Rangefinder**: DISTANCE_SENSOR facing down (`MAV_SENSOR_ROTATION_PITCH_270`), when
//!   its reading is valid ([`rangefinder_agl`]): inside its own `min..max` distance (a
//!   reading at `max` is "no return"), signal quality not 1 ("invalid"), the aircraft
//!   tilted less than [`MAX_TILT_RAD`] (beyond, the beam meets the ground far off-nadir).
//!   Slant range to height over flat ground: `h = d cos(roll) cos(pitch)`.
//!
//! # Fusion
//! While the rangefinder is valid, the height is the autopilot height minus a low-passed
//! offset `relative_alt - h_rangefinder` (time constant `offset_tau_s`): the offset holds
//! the terrain under home and the barometer's drift, the autopilot height carries the fast
//! motion. When the rangefinder stops (out of range, tilted, stale) the last offset is kept
//! and the uncertainty grows back to the autopilot source's. Without a rangefinder the
//! height is the autopilot height.
//!
//! # Floor margin
//! The steering floor is `DS_HMIN + margin` with
//!
//! $$ margin = \max(DS\_HMARGIN,\; k_\sigma \sigma_h + e_{track}) $$
//!
//! - `sigma_h`: the height source's 1-sigma error now;
//! - `e_track`: the tracking error actually observed, a running statistic of the height
//!   *below* the plan while engaged: `mean + 2 std` of `max(0, h_plan - h)` with forgetting
//!   ([`TrackingStat`]).
//!
//! The approach (the autopilot's guided loiter before joining) never targets a height below
//! `safe_join_m` ([`approach_height_m`]). A plan that loiter seldom meets in height and
//! airspeed ([`near_fraction`]) is joined from above ([`join_offset_m`]): the tracker's height
//! reference is the plan's raised by an offset that starts at the aircraft's height above
//! the plan and runs down to zero at a bounded rate ([`descend_offset_m`]).

/// `MAV_SENSOR_ROTATION_PITCH_270`: facing down.
pub const ORIENTATION_DOWN: u8 = 25;
/// Largest tilt `acos(cos(roll) cos(pitch))` at which a rangefinder reading is used, rad
/// (35 deg).
pub const MAX_TILT_RAD: f64 = 0.61;
/// A rangefinder reading older than this is stale, s.
pub const RANGEFINDER_STALE_S: f64 = 0.5;

pub use crate::config::companion::AutopilotHeight;

/// The source of the height in use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HeightSource {
    /// Autopilot height, barometric.
    Baro,
    /// Autopilot height, GPS.
    Gps,
    /// Autopilot height corrected by a valid downward rangefinder.
    Rangefinder,
}

impl HeightSource {
    /// Short name for STATUSTEXT.
    pub fn name(self) -> &'static str {
        match self {
            HeightSource::Baro => "baro",
            HeightSource::Gps => "GPS",
            HeightSource::Rangefinder => "rangefinder",
        }
    }

    /// Code for telemetry (`DS_HSRC`): 0 baro, 1 GPS, 2 rangefinder.
    pub fn code(self) -> u8 {
        match self {
            HeightSource::Baro => 0,
            HeightSource::Gps => 1,
            HeightSource::Rangefinder => 2,
        }
    }
}

/// Settings of the height estimate and the floor margin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeightSettings {
    /// What the autopilot's `relative_alt` is.
    pub source: AutopilotHeight,
    /// 1-sigma error of a barometric height over a flight, m.
    pub baro_sigma_m: f64,
    /// 1-sigma vertical error of GPS, m.
    pub gps_sigma_m: f64,
    /// 1-sigma error of a rangefinder reading, m, plus `rangefinder_sigma_frac` of the range.
    pub rangefinder_sigma_m: f64,
    /// See `rangefinder_sigma_m`.
    pub rangefinder_sigma_frac: f64,
    /// Time constant of the rangefinder offset, s.
    pub offset_tau_s: f64,
    /// After the rangefinder stops, the error of the height with its held offset grows
    /// linearly back to the autopilot source's over this long, s (the offset holds the
    /// terrain under home and the baro drift, which is slow).
    pub rangefinder_hold_s: f64,
    /// Sigmas of height error in the floor margin.
    pub k_sigma: f64,
    /// Forgetting of the tracking statistic per second of engaged flight.
    pub tracking_forgetting_per_s: f64,
}

impl Default for HeightSettings {
    fn default() -> Self {
        HeightSettings {
            source: AutopilotHeight::Baro,
            baro_sigma_m: 1.0,
            gps_sigma_m: 3.0,
            rangefinder_sigma_m: 0.05,
            rangefinder_sigma_frac: 0.01,
            offset_tau_s: 1.0,
            rangefinder_hold_s: 30.0,
            k_sigma: 2.0,
            tracking_forgetting_per_s: 0.99,
        }
    }
}

/// One DISTANCE_SENSOR reading, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RangeReading {
    /// Measured distance, m.
    pub distance_m: f64,
    /// Sensor's minimum distance, m.
    pub min_m: f64,
    /// Sensor's maximum distance, m.
    pub max_m: f64,
    /// `MAV_SENSOR_ORIENTATION`.
    pub orientation: u8,
    /// Signal quality 0-100 (0 unknown, 1 invalid), when reported.
    pub quality: Option<u8>,
}

/// Why a rangefinder reading is not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RangeReject {
    /// Not facing down.
    Orientation,
    /// Outside `min..max` (or at `max`: no return) or not finite.
    OutOfRange,
    /// Signal quality 1 ("invalid").
    Quality,
    /// The aircraft is tilted too far for the beam to measure height.
    Tilt,
}

/// Height above flat ground from a rangefinder reading at attitude `(roll, pitch)`, and its
/// 1-sigma error, m.
pub fn rangefinder_agl(
    r: &RangeReading,
    roll_rad: f64,
    pitch_rad: f64,
    set: &HeightSettings,
) -> Result<(f64, f64), RangeReject> {
    if r.orientation != ORIENTATION_DOWN {
        return Err(RangeReject::Orientation);
    }
    let finite = r.distance_m.is_finite() && r.min_m.is_finite() && r.max_m.is_finite();
    if !finite || r.distance_m < r.min_m || r.distance_m >= r.max_m || r.distance_m <= 0.0 {
        return Err(RangeReject::OutOfRange);
    }
    if r.quality == Some(1) {
        return Err(RangeReject::Quality);
    }
    let c = roll_rad.cos() * pitch_rad.cos();
    if !(c.is_finite() && c >= MAX_TILT_RAD.cos()) {
        return Err(RangeReject::Tilt);
    }
    let h = r.distance_m * c;
    // Tilt uncertainty: a 3 deg attitude error at the current tilt.
    let tilt = c.clamp(-1.0, 1.0).acos();
    let tilt_err = r.distance_m * (tilt.sin() * 0.05);
    let sigma =
        (set.rangefinder_sigma_m + set.rangefinder_sigma_frac * r.distance_m).hypot(tilt_err);
    Ok((h, sigma))
}

/// The fused height above ground.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeightEstimate {
    /// Height above ground, m.
    pub h_m: f64,
    /// 1-sigma error, m.
    pub sigma_m: f64,
    /// Source.
    pub source: HeightSource,
}

/// Autopilot height corrected by a downward rangefinder (see the module documentation).
#[derive(Debug, Clone)]
pub struct HeightFusion {
    set: HeightSettings,
    rel_alt_m: Option<f64>,
    offset_m: Option<f64>,
    last_valid_rf_s: f64,
    last_rf_sigma_m: f64,
    last_reject: Option<RangeReject>,
    rf_seen: bool,
}

impl HeightFusion {
    /// No height yet.
    pub fn new(set: HeightSettings) -> Self {
        HeightFusion {
            set,
            rel_alt_m: None,
            offset_m: None,
            last_valid_rf_s: f64::NEG_INFINITY,
            last_rf_sigma_m: f64::NAN,
            last_reject: None,
            rf_seen: false,
        }
    }

    /// The settings.
    pub fn settings(&self) -> &HeightSettings {
        &self.set
    }

    /// The autopilot height (GLOBAL_POSITION_INT `relative_alt`), m.
    pub fn on_autopilot(&mut self, rel_alt_m: f64) {
        if rel_alt_m.is_finite() {
            self.rel_alt_m = Some(rel_alt_m);
        }
    }

    /// A DISTANCE_SENSOR reading at flight time `t_s` and attitude `(roll, pitch)`; the
    /// interval since the previous valid reading is `dt_s`. Returns why it was refused.
    pub fn on_rangefinder(
        &mut self,
        t_s: f64,
        r: &RangeReading,
        roll_rad: f64,
        pitch_rad: f64,
    ) -> Result<(), RangeReject> {
        if r.orientation == ORIENTATION_DOWN {
            self.rf_seen = true;
        }
        let res = rangefinder_agl(r, roll_rad, pitch_rad, &self.set);
        let (h, sigma) = match res {
            Ok(v) => v,
            Err(e) => {
                self.last_reject = Some(e);
                return Err(e);
            }
        };
        self.last_reject = None;
        let Some(rel) = self.rel_alt_m else {
            return Ok(());
        };
        let d = rel - h;
        let dt = (t_s - self.last_valid_rf_s).clamp(0.0, 10.0);
        self.offset_m = Some(match self.offset_m {
            Some(o) if dt < self.set.rangefinder_hold_s && self.set.offset_tau_s > 0.0 => {
                o + (1.0 - (-dt / self.set.offset_tau_s).exp()) * (d - o)
            }
            _ => d,
        });
        self.last_valid_rf_s = t_s;
        self.last_rf_sigma_m = sigma;
        Ok(())
    }

    /// Whether a downward rangefinder has reported at all.
    pub fn rangefinder_present(&self) -> bool {
        self.rf_seen
    }

    /// Why the last rangefinder reading was refused (None when it was used).
    pub fn last_reject(&self) -> Option<RangeReject> {
        self.last_reject
    }

    fn autopilot_sigma(&self) -> (f64, HeightSource) {
        match self.set.source {
            AutopilotHeight::Baro => (self.set.baro_sigma_m, HeightSource::Baro),
            AutopilotHeight::Gps => (self.set.gps_sigma_m, HeightSource::Gps),
        }
    }

    /// The height at flight time `t_s`.
    pub fn estimate(&self, t_s: f64) -> Option<HeightEstimate> {
        let rel = self.rel_alt_m?;
        let (ap_sigma, ap_src) = self.autopilot_sigma();
        let Some(off) = self.offset_m else {
            return Some(HeightEstimate {
                h_m: rel,
                sigma_m: ap_sigma,
                source: ap_src,
            });
        };
        let age = t_s - self.last_valid_rf_s;
        if age <= RANGEFINDER_STALE_S {
            return Some(HeightEstimate {
                h_m: rel - off,
                sigma_m: self.last_rf_sigma_m.max(0.01),
                source: HeightSource::Rangefinder,
            });
        }
        // Stale: keep the offset (it holds the terrain under home and the slow baro drift);
        // the error grows back to the autopilot source's over the hold, and the height counts
        // as the rangefinder's until then.
        let f =
            ((age - RANGEFINDER_STALE_S) / self.set.rangefinder_hold_s.max(1e-3)).clamp(0.0, 1.0);
        Some(HeightEstimate {
            h_m: rel - off,
            sigma_m: self.last_rf_sigma_m + f * (ap_sigma - self.last_rf_sigma_m).max(0.0),
            source: if f < 1.0 {
                HeightSource::Rangefinder
            } else {
                ap_src
            },
        })
    }
}

/// Running statistic of the height below the plan while engaged: forgetting mean and mean
/// square of `e = max(0, h_plan - h)`, giving `mean + 2 std`.
#[derive(Debug, Clone, Default)]
pub struct TrackingStat {
    w: f64,
    s1: f64,
    s2: f64,
    worst_m: f64,
}

impl TrackingStat {
    /// Add one sample of `h_plan - h` (m) after `dt_s` of engaged flight, forgetting
    /// `forgetting_per_s` per second.
    pub fn add(&mut self, below_plan_m: f64, dt_s: f64, forgetting_per_s: f64) {
        if !(below_plan_m.is_finite() && dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        let e = below_plan_m.max(0.0);
        let l = forgetting_per_s.clamp(0.0, 1.0).powf(dt_s);
        self.w = l * self.w + dt_s;
        self.s1 = l * self.s1 + dt_s * e;
        self.s2 = l * self.s2 + dt_s * e * e;
        self.worst_m = self.worst_m.max(e);
    }

    /// `mean + 2 std` of the shortfall, m (0 before any sample).
    pub fn margin_m(&self) -> f64 {
        if self.w <= 1e-9 {
            return 0.0;
        }
        let m = self.s1 / self.w;
        let v = (self.s2 / self.w - m * m).max(0.0);
        m + 2.0 * v.sqrt()
    }

    /// The largest shortfall seen, m.
    pub fn worst_m(&self) -> f64 {
        self.worst_m
    }
}

/// The floor margin `max(DS_HMARGIN, k_sigma sigma_h + e_track)`, m.
pub fn floor_margin_m(h_margin_param_m: f64, k_sigma: f64, sigma_h_m: f64, tracking_m: f64) -> f64 {
    let adaptive = k_sigma.max(0.0) * sigma_h_m.max(0.0) + tracking_m.max(0.0);
    if adaptive.is_finite() {
        h_margin_param_m.max(adaptive)
    } else {
        h_margin_param_m
    }
}

/// The height the approach brings the autopilot's guided loiter to: the plan's mean height,
/// at least 3 m above the floor, and never below `safe_join_m`, m.
pub fn approach_height_m(plan_mean_h_m: f64, floor_m: f64, safe_join_m: f64) -> f64 {
    let h = plan_mean_h_m.max(floor_m + 3.0).max(safe_join_m);
    if h.is_finite() {
        h
    } else {
        safe_join_m.max(floor_m + 3.0)
    }
}

/// Largest share of a plan's nodes within the join tolerances of the aircraft's height and
/// airspeed ([`near_fraction`]) at which the plan is joined from above ([`join_offset_m`]):
/// a cycle that seldom passes the height and speed the approach's loiter holds is not
/// waited for.
pub const JOIN_ABOVE_NEAR_FRACTION: f64 = 0.1;

/// Height offset to join the plan with, m, or None when it cannot be joined from here.
///
/// Within `join_height_m` of the plan's height at the join phase: joined as it is (offset 0,
/// the tracker's height feedback takes the difference). Above that, only when at most
/// [`JOIN_ABOVE_NEAR_FRACTION`] of the plan could be joined as it is from the approach's
/// loiter (`near_fraction`, [`near_fraction`] at the approach height and the airspeed
/// flown: a cycle wholly or mostly below that loiter, or much slower than it, which a
/// heading-matched join would wait for in vain; a taller cycle is joined where it passes
/// the loiter), and from at most
/// `join_height_m + above_max_m` over the plan: the offset is the aircraft's height above
/// the plan, so the reference starts where the aircraft is. Below the plan (or non-finite
/// inputs): None.
pub fn join_offset_m(
    plan_h_m: f64,
    h_m: f64,
    near_fraction: f64,
    join_height_m: f64,
    above_max_m: f64,
) -> Option<f64> {
    let above = h_m - plan_h_m;
    if !(above.is_finite() && near_fraction.is_finite()) {
        return None;
    }
    if above.abs() <= join_height_m {
        return Some(0.0);
    }
    let seldom_near = near_fraction <= JOIN_ABOVE_NEAR_FRACTION;
    (seldom_near && above > 0.0 && above <= join_height_m + above_max_m.max(0.0)).then_some(above)
}

/// Whether the airspeed allows the join: within `join_speed_mps` of the plan's, or, joining
/// from above (`offset_m > 0`), faster than the plan as long as the whole excess of
/// specific energy, the offset plus `(V^2 - V_plan^2) / 2g`, stays within
/// `join_height_m + above_max_m` (the autopilot's loiter flies at its cruise speed, above a
/// slow cycle's; the tracker's energy feedback takes the thrust off). A much faster aircraft
/// (after a climb at full throttle) waits for the autopilot to slow it down.
pub fn join_speed_ok(
    plan_v_mps: f64,
    v_mps: f64,
    offset_m: f64,
    join_speed_mps: f64,
    join_height_m: f64,
    above_max_m: f64,
) -> bool {
    let dv = v_mps - plan_v_mps;
    if dv.abs() <= join_speed_mps {
        return true;
    }
    let g = crate::physics::constants::G_MPS2;
    let excess_m = offset_m + (v_mps * v_mps - plan_v_mps * plan_v_mps) / (2.0 * g);
    offset_m > 0.0 && dv > 0.0 && excess_m <= join_height_m + above_max_m.max(0.0)
}

/// Share of the plan's nodes `(height m, airspeed m/s)` at which a join as it is would be
/// accepted from height `h_m` and airspeed `v_mps`: within `join_height_m` and
/// `join_speed_mps` of them.
pub fn near_fraction(
    plan_hv: impl IntoIterator<Item = (f64, f64)>,
    h_m: f64,
    v_mps: f64,
    join_height_m: f64,
    join_speed_mps: f64,
) -> f64 {
    let (mut n, mut near) = (0usize, 0usize);
    for (h, v) in plan_hv {
        n += 1;
        if (h - h_m).abs() <= join_height_m && (v - v_mps).abs() <= join_speed_mps {
            near += 1;
        }
    }
    near as f64 / n.max(1) as f64
}

/// The join offset after `dt_s` more of flight: down at `rate_mps`, never below zero, m.
pub fn descend_offset_m(offset_m: f64, rate_mps: f64, dt_s: f64) -> f64 {
    let o = offset_m - rate_mps.max(0.0) * dt_s.max(0.0);
    if o.is_finite() {
        o.max(0.0)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_plan_below_the_approach_is_joined_from_above_and_the_offset_runs_down() {
        let ring = |mean: f64, amp: f64, v: f64| -> Vec<(f64, f64)> {
            (0..40)
                .map(|i| {
                    (
                        mean - amp * (i as f64 * std::f64::consts::TAU / 40.0).cos(),
                        v,
                    )
                })
                .collect()
        };
        // A cycle 4-8 m up and the approach's loiter at 12 m: only its top comes within 4 m.
        let low = ring(6.0, 2.0, 10.0);
        let f_low = near_fraction(low.iter().copied(), 12.0, 10.0, 4.0, 5.0);
        assert!(f_low > 0.0 && f_low <= JOIN_ABOVE_NEAR_FRACTION, "{f_low}");
        // Flown slowly, 8.5 m/s against the loiter's 14: no node where a join as it is would
        // be accepted.
        let slow = ring(7.0, 1.0, 8.5);
        assert!(near_fraction(slow.iter().copied(), 8.0, 14.0, 4.0, 5.0) == 0.0);
        assert!(near_fraction(slow.iter().copied(), 8.0, 12.0, 4.0, 5.0) == 1.0);
        // A dynamic-soaring cycle 3-25 m: much of it passes 12 m +- 4.
        let tall = ring(14.0, 11.0, 12.0);
        let f_tall = near_fraction(tall.iter().copied(), 14.0, 12.0, 4.0, 5.0);
        assert!(f_tall > JOIN_ABOVE_NEAR_FRACTION, "{f_tall}");
        // Near the plan at the join phase: joined as it is, whatever the rest of the plan.
        assert_eq!(join_offset_m(12.0, 14.5, f_tall, 4.0, 12.0), Some(0.0));
        assert_eq!(join_offset_m(9.0, 12.0, f_low, 4.0, 12.0), Some(0.0));
        // At a low phase of the low cycle: joined from above, the reference starting at the
        // aircraft's height.
        let o = join_offset_m(5.0, 12.0, f_low, 4.0, 12.0).unwrap();
        assert!((o - 7.0).abs() < 1e-12);
        // The tall cycle is waited for (a phase near the aircraft's height comes round).
        assert_eq!(join_offset_m(5.0, 14.0, f_tall, 4.0, 12.0), None);
        // Too far above, below the plan, disabled, NaN.
        assert_eq!(join_offset_m(5.0, 30.0, 0.0, 4.0, 12.0), None);
        assert_eq!(join_offset_m(10.0, 5.0, 0.0, 4.0, 12.0), None);
        assert_eq!(join_offset_m(5.0, 12.0, f_low, 4.0, 0.0), None);
        assert_eq!(join_offset_m(5.0, f64::NAN, f_low, 4.0, 12.0), None);
        assert_eq!(near_fraction([], 12.0, 12.0, 4.0, 5.0), 0.0);
        // The loiter's 14 m/s against a slow cycle's 8.5 m/s, 7 m above it: 13.3 m of excess
        // specific energy, within 4 + 12 m, so only joining from above.
        assert!(join_speed_ok(8.5, 14.0, 7.0, 5.0, 4.0, 12.0));
        assert!(!join_speed_ok(8.5, 14.0, 0.0, 5.0, 4.0, 12.0));
        assert!(join_speed_ok(12.0, 14.0, 0.0, 5.0, 4.0, 12.0));
        // 10 m above at 14 m/s: 16.3 m, too much.
        assert!(!join_speed_ok(8.5, 14.0, 10.0, 5.0, 4.0, 12.0));
        // Fast after a full-throttle climb, 30 against 15 m/s: waits.
        assert!(!join_speed_ok(15.0, 30.0, 4.5, 5.0, 4.0, 12.0));
        // Slower than the plan beyond the tolerance: never.
        assert!(!join_speed_ok(14.0, 8.5, 7.0, 5.0, 4.0, 12.0));
        assert!(!join_speed_ok(8.5, f64::NAN, 7.0, 5.0, 4.0, 12.0));
        // The descent: bounded rate, down to zero and no further.
        assert!((descend_offset_m(7.0, 1.0, 0.5) - 6.5).abs() < 1e-12);
        assert_eq!(descend_offset_m(0.3, 1.0, 0.5), 0.0);
        assert_eq!(descend_offset_m(7.0, 1.0, -1.0), 7.0);
        assert_eq!(descend_offset_m(f64::NAN, 1.0, 0.1), 0.0);
    }

    fn reading(d: f64) -> RangeReading {
        RangeReading {
            distance_m: d,
            min_m: 0.2,
            max_m: 40.0,
            orientation: ORIENTATION_DOWN,
            quality: Some(90),
        }
    }

    #[test]
    fn rangefinder_readings_are_validated() {
        let s = HeightSettings::default();
        let (h, sig) = rangefinder_agl(&reading(10.0), 0.0, 0.0, &s).unwrap();
        assert!((h - 10.0).abs() < 1e-12 && sig < 0.2);
        // Banked 30 deg: slant range 10 m is 8.66 m of height.
        let (h, _) = rangefinder_agl(&reading(10.0), 30f64.to_radians(), 0.0, &s).unwrap();
        assert!((h - 10.0 * 30f64.to_radians().cos()).abs() < 1e-9);
        assert_eq!(
            rangefinder_agl(&reading(40.0), 0.0, 0.0, &s),
            Err(RangeReject::OutOfRange)
        );
        assert_eq!(
            rangefinder_agl(&reading(0.1), 0.0, 0.0, &s),
            Err(RangeReject::OutOfRange)
        );
        assert_eq!(
            rangefinder_agl(&reading(f64::NAN), 0.0, 0.0, &s),
            Err(RangeReject::OutOfRange)
        );
        let mut fwd = reading(10.0);
        fwd.orientation = 0;
        assert_eq!(
            rangefinder_agl(&fwd, 0.0, 0.0, &s),
            Err(RangeReject::Orientation)
        );
        let mut bad = reading(10.0);
        bad.quality = Some(1);
        assert_eq!(
            rangefinder_agl(&bad, 0.0, 0.0, &s),
            Err(RangeReject::Quality)
        );
        bad.quality = Some(0);
        assert!(rangefinder_agl(&bad, 0.0, 0.0, &s).is_ok());
        assert_eq!(
            rangefinder_agl(&reading(10.0), 50f64.to_radians(), 0.0, &s),
            Err(RangeReject::Tilt)
        );
    }

    #[test]
    fn without_rangefinder_the_autopilot_height_and_its_source_accuracy() {
        let mut f = HeightFusion::new(HeightSettings::default());
        assert!(f.estimate(0.0).is_none());
        f.on_autopilot(12.0);
        let e = f.estimate(0.0).unwrap();
        assert_eq!(e.source, HeightSource::Baro);
        assert_eq!(e.h_m, 12.0);
        assert_eq!(e.sigma_m, 1.0);
        let mut g = HeightFusion::new(HeightSettings {
            source: AutopilotHeight::Gps,
            ..Default::default()
        });
        g.on_autopilot(12.0);
        assert_eq!(g.estimate(0.0).unwrap().sigma_m, 3.0);
        assert!(!g.rangefinder_present());
    }

    #[test]
    fn rangefinder_corrects_a_drifted_baro_and_holds_the_offset_when_out_of_range() {
        let mut f = HeightFusion::new(HeightSettings::default());
        // Baro reads 2.5 m high (drift, or home above this ground).
        let mut t = 0.0;
        for k in 0..200 {
            let h_true = 8.0 + 0.02 * k as f64;
            f.on_autopilot(h_true + 2.5);
            f.on_rangefinder(t, &reading(h_true), 0.0, 0.0).unwrap();
            t += 0.04;
        }
        let e = f.estimate(t).unwrap();
        assert_eq!(e.source, HeightSource::Rangefinder);
        assert!((e.h_m - (8.0 + 0.02 * 199.0)).abs() < 0.05, "{e:?}");
        assert!(e.sigma_m < 0.3);
        // Climbs above the sensor's range: the offset is kept, the accuracy decays.
        f.on_autopilot(60.0 + 2.5);
        assert!(f.on_rangefinder(t, &reading(45.0), 0.0, 0.0).is_err());
        let held = f.estimate(t + 10.0).unwrap();
        assert_eq!(held.source, HeightSource::Rangefinder);
        assert!(held.sigma_m > 0.3 && held.sigma_m < 1.0, "{held:?}");
        let later = f.estimate(t + 40.0).unwrap();
        assert!((later.h_m - 60.0).abs() < 0.05);
        assert_eq!(later.source, HeightSource::Baro);
        assert!((later.sigma_m - 1.0).abs() < 1e-9);
    }

    #[test]
    fn the_margin_grows_with_source_error_and_observed_shortfall() {
        // Rangefinder-accurate height and good tracking: the configured margin.
        assert_eq!(floor_margin_m(0.5, 2.0, 0.1, 0.0), 0.5);
        // Baro: 2 sigma = 2 m.
        assert_eq!(floor_margin_m(0.5, 2.0, 1.0, 0.0), 2.0);
        let mut st = TrackingStat::default();
        for k in 0..2000 {
            // Dips 3 m below the plan a fifth of the time.
            let e = if k % 5 == 0 { 3.0 } else { -1.0 };
            st.add(e, 0.04, 0.99);
        }
        let m = st.margin_m();
        // mean 0.6, std 1.2: 3.0.
        assert!((m - 3.0).abs() < 0.1, "{m}");
        assert_eq!(st.worst_m(), 3.0);
        assert!((floor_margin_m(0.5, 2.0, 1.0, m) - 5.0).abs() < 0.1);
        // An unknown source error counts as none; the observed shortfall still counts.
        assert_eq!(floor_margin_m(0.5, 2.0, f64::NAN, 1.0), 1.0);
    }

    #[test]
    fn approach_never_goes_below_the_safe_join_height() {
        // A plan whose mean height is 9 m and a floor of 1.5 m: the join loiter at 20 m.
        assert_eq!(approach_height_m(9.0, 1.5, 20.0), 20.0);
        assert_eq!(approach_height_m(30.0, 1.5, 20.0), 30.0);
        assert_eq!(approach_height_m(f64::NAN, 25.0, 20.0), 28.0);
    }
}
