//! Energy bookkeeping: eqs. 8, 14, 15, 17, 20.
//!
//! All powers are *mechanical-equivalent* as in the paper: `P_sun` already includes
//! `eta_m eta_T` (eq. 5), so `E_sp = E_sun - E_T` (eq. 8) is the energy of the solar power
//! system counted at the propeller shaft.

use super::Scalar;
use serde::{Deserialize, Serialize};

/// Power terms at one instant, W.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Powers<S> {
    /// Eq. 5 / 22: solar power (mechanical equivalent), W.
    pub sun_w: S,
    /// Thrust power `P_T = T V`, W.
    pub thrust_w: S,
    /// Eq. 20: power from the wind gradient `P_wind`, W.
    pub wind_w: S,
    /// Drag power `P_D = D V`, W (eq. 17's `P_need`).
    pub drag_w: S,
}

impl<S: Scalar> Powers<S> {
    /// Eq. 14: rate of mechanical energy `P_wind - P_D + P_T`, W.
    pub fn mechanical_rate_w(&self) -> S {
        self.wind_w - self.drag_w + self.thrust_w
    }

    /// Eq. 8's rate: `dE_sp/dt = P_sun - P_T`, W.
    pub fn solar_system_rate_w(&self) -> S {
        self.sun_w - self.thrust_w
    }
}

/// Energy integrals over a flight segment, J (eqs. 8, 15).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct EnergyTotals {
    /// `E_sun`, J.
    pub sun_j: f64,
    /// `E_T`, J.
    pub thrust_j: f64,
    /// `E_wind`, J.
    pub wind_j: f64,
    /// `E_D`, J.
    pub drag_j: f64,
}

impl EnergyTotals {
    /// Eq. 8: `E_sp = E_sun - E_T`, J.
    pub fn sp_j(&self) -> f64 {
        self.sun_j - self.thrust_j
    }

    /// Eq. 15: change of mechanical energy `E_wind - E_D + E_T`, J.
    pub fn mechanical_j(&self) -> f64 {
        self.wind_j - self.drag_j + self.thrust_j
    }

    /// As an array `[sun, thrust, wind, drag]`.
    pub fn to_array(&self) -> [f64; 4] {
        [self.sun_j, self.thrust_j, self.wind_j, self.drag_j]
    }

    /// From an array `[sun, thrust, wind, drag]`.
    pub fn from_array(a: [f64; 4]) -> Self {
        EnergyTotals {
            sun_j: a[0],
            thrust_j: a[1],
            wind_j: a[2],
            drag_j: a[3],
        }
    }
}

/// Eq. 17: battery output power `P_bat_out = P_need - P_sun - P_wind` with `P_need = P_D`, W.
pub fn battery_output_w(drag_w: f64, sun_w: f64, wind_w: f64) -> f64 {
    drag_w - sun_w - wind_w
}
