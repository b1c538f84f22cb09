//! The paper's sun model (eqs. 2-3) in local solar time, and the common [`Sun`] description
//! used by the solar-power model.
//!
//! Eq. 3 takes the azimuth from an arcsine, which cannot tell morning from afternoon, and its
//! hour angle `omega_s = pi - pi t / 12` is positive in the morning (docs/paper-notes.md).
//! Here the sun vector is computed directly from declination, latitude and the standard hour angle
//! `H = pi (t - 12) / 12` (negative in the morning), which puts the morning sun in the east;
//! the elevation is exactly eq. 3's `beta_s` (`cos H = cos omega_s`).

use super::constants::{EARTH_ECCENTRICITY, SOLAR_CONSTANT_W_M2};
use super::frames::{enu_to_wind, WindFrameVec};

/// The sun as the solar-power model needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sun {
    /// Unit vector toward the sun, ENU (east, north, up).
    pub dir_enu: [f64; 3],
    /// Top-of-atmosphere irradiance normal to the sun direction, W/m^2 (eq. 2's `I_0`).
    pub irradiance_w_m2: f64,
}

impl Sun {
    /// No sun (night, or the "no sun" test cases).
    pub const NONE: Sun = Sun {
        dir_enu: [0.0, 0.0, -1.0],
        irradiance_w_m2: 0.0,
    };

    /// Elevation above the horizon, rad.
    pub fn elevation_rad(&self) -> f64 {
        self.dir_enu[2].clamp(-1.0, 1.0).asin()
    }

    /// Azimuth clockwise from true north, rad in `[0, 2 pi)`.
    pub fn azimuth_rad(&self) -> f64 {
        super::frames::wrap_2pi(self.dir_enu[0].atan2(self.dir_enu[1]))
    }

    /// The sun vector in the wind-aligned paper frame for a wind from `wind_from_rad`.
    pub fn dir_wind_frame(&self, wind_from_rad: f64) -> WindFrameVec {
        enu_to_wind(self.dir_enu, wind_from_rad)
    }

    /// The same sun with its irradiance scaled by `factor` (cloud, soiling; clamped to >= 0).
    pub fn attenuated(&self, factor: f64) -> Sun {
        Sun {
            dir_enu: self.dir_enu,
            irradiance_w_m2: self.irradiance_w_m2 * factor.max(0.0),
        }
    }

    /// From the accurate ephemeris.
    pub fn from_ephemeris(p: &super::ephemeris::SunPosition) -> Sun {
        Sun {
            dir_enu: p.dir_enu,
            irradiance_w_m2: p.extra_w_m2,
        }
    }
}

/// Eq. 2: top-of-atmosphere irradiance `I_0` on day `nd` (days from January 1), W/m^2.
pub fn paper_irradiance_w_m2(day: f64) -> f64 {
    let alpha = std::f64::consts::TAU * (day - 4.0) / 365.0;
    let e = EARTH_ECCENTRICITY;
    SOLAR_CONSTANT_W_M2 * ((1.0 + e * alpha.cos()) / (1.0 - e * e)).powi(2)
}

/// Eq. 3: declination `phi_s` on day `nd`, rad.
pub fn paper_declination_rad(day: f64) -> f64 {
    (23.45 * (std::f64::consts::TAU * (284.0 + day) / 365.0).sin()).to_radians()
}

/// Eqs. 2-3: the paper's sun at latitude `lat_deg`, day `nd` and local solar time
/// `solar_time_h` (hours, 12 = solar noon), with the morning/afternoon ambiguity fixed.
pub fn paper_sun(lat_deg: f64, day: f64, solar_time_h: f64) -> Sun {
    let lat = lat_deg.to_radians();
    let decl = paper_declination_rad(day);
    let hour_angle = std::f64::consts::PI * (solar_time_h - 12.0) / 12.0;
    let east = -decl.cos() * hour_angle.sin();
    let north = lat.cos() * decl.sin() - lat.sin() * decl.cos() * hour_angle.cos();
    let up = lat.sin() * decl.sin() + lat.cos() * decl.cos() * hour_angle.cos();
    Sun {
        dir_enu: [east, north, up],
        irradiance_w_m2: paper_irradiance_w_m2(day),
    }
}
