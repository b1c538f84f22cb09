//! The battery side of the mission: the cycle-average solar-system power through the day,
//! its periodic interpolation, the multi-day battery integration (Fig. 19), `E_charge` and the
//! minimum-mass sizing of eqs. 16-19 (Table 3, Fig. 20).
//!
//! # Conventions
//! - Powers are mechanical-equivalent (eq. 5: `P_sun` includes `eta_m eta_T`). The net power of
//!   the solar power system is `P_sp = E_sp / t_f = (E_sun - E_T) / t_f` of the optimal cycle
//!   (eq. 8), positive when the battery charges. The battery output of eq. 17 is
//!   `P_bat = P_need - P_sun - P_wind = -P_sp` for a closed cycle (`E_wind - E_D + E_T = 0`).
//! - Between optimised times `P_sp(t)` is interpolated linearly, periodically over 24 h.
//! - The flying battery stores electrical energy: `dE_e/dt = P_sp / (eta_m eta_T)` (eq. 16),
//!   saturating at empty and full ([`crate::physics::battery::Battery`]).
//! - **`E_charge`** (eq. 16, mechanical-equivalent Wh) is the deepest discharge of a periodic
//!   day in steady state: the largest drop `C(t1) - C(t2)`, `t1 <= t2`, of the cumulative
//!   energy `C(t) = int_0^t P_sp dt` over two consecutive identical days. It is the smallest
//!   capacity (counted at the shaft) that, started full, never runs empty when every excess is
//!   spilled. If the daily net energy `C(24 h)` is negative no battery closes the loop: the
//!   energy falls by that much every day whatever the capacity.

use crate::physics::battery::{size_power_system, Battery, MassSizing, PowerSystem};
use crate::physics::constants::J_PER_WH;
use serde::Serialize;

/// Seconds per hour.
const S_PER_H: f64 = 3600.0;

/// The net solar-system power at a set of solar times of one day (periodic over 24 h).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PowerTable {
    /// Solar times, h, strictly increasing in `[0, 24)`.
    pub t_h: Vec<f64>,
    /// `P_sp = E_sp / t_f` at each time, W (mechanical-equivalent, positive charges).
    pub p_sp_w: Vec<f64>,
}

/// Why a power table or a mission was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BudgetError {
    /// Empty table, unsorted times, times outside `[0, 24)` or non-finite values.
    #[error("invalid power table: {0}")]
    InvalidTable(String),
    /// A non-finite or non-positive setting.
    #[error("invalid setting `{0}`")]
    InvalidSetting(&'static str),
}

impl PowerTable {
    /// Build and check a table.
    pub fn new(t_h: Vec<f64>, p_sp_w: Vec<f64>) -> Result<Self, BudgetError> {
        if t_h.is_empty() || t_h.len() != p_sp_w.len() {
            return Err(BudgetError::InvalidTable(format!(
                "{} times and {} powers",
                t_h.len(),
                p_sp_w.len()
            )));
        }
        if t_h.iter().chain(&p_sp_w).any(|v| !v.is_finite()) {
            return Err(BudgetError::InvalidTable("non-finite value".into()));
        }
        if t_h.iter().any(|&t| !(0.0..24.0).contains(&t)) {
            return Err(BudgetError::InvalidTable("time outside [0, 24) h".into()));
        }
        if t_h.windows(2).any(|w| w[1] <= w[0]) {
            return Err(BudgetError::InvalidTable(
                "times not strictly increasing".into(),
            ));
        }
        Ok(PowerTable { t_h, p_sp_w })
    }

    /// `P_sp` at solar time `t_h` (any real, taken modulo 24 h), linear between the table's
    /// times and across midnight, W.
    pub fn p_sp_at(&self, t_h: f64) -> f64 {
        let n = self.t_h.len();
        if n == 1 {
            return self.p_sp_w[0];
        }
        let t = t_h.rem_euclid(24.0);
        // Index of the last node at or before t (wrapping to the last node before midnight).
        let k = self.t_h.partition_point(|&x| x <= t);
        let (i0, i1) = if k == 0 { (n - 1, 0) } else { (k - 1, k % n) };
        let t0 = self.t_h[i0];
        let mut t1 = self.t_h[i1];
        let mut tt = t;
        if t1 <= t0 {
            t1 += 24.0;
        }
        if tt < t0 {
            tt += 24.0;
        }
        let w = ((tt - t0) / (t1 - t0)).clamp(0.0, 1.0);
        self.p_sp_w[i0] * (1.0 - w) + self.p_sp_w[i1] * w
    }

    /// Exact integral of the interpolant over one day, mechanical-equivalent Wh.
    pub fn daily_net_wh(&self) -> f64 {
        let n = self.t_h.len();
        let mut e = 0.0;
        for i in 0..n {
            let j = (i + 1) % n;
            let mut dt = self.t_h[j] - self.t_h[i];
            if dt <= 0.0 {
                dt += 24.0;
            }
            e += 0.5 * (self.p_sp_w[i] + self.p_sp_w[j]) * dt;
        }
        e
    }

    /// Cumulative energy `C(t)` (Wh, mechanical-equivalent) from `t0_h` at a step `dt_h`
    /// for `hours`, by the trapezoid rule on the interpolant: `(t_h, C)` samples.
    pub fn cumulative_wh(&self, t0_h: f64, hours: f64, dt_h: f64) -> Vec<(f64, f64)> {
        let n = ((hours / dt_h).ceil().max(1.0)) as usize;
        let dt = hours / n as f64;
        let mut out = Vec::with_capacity(n + 1);
        let mut c = 0.0;
        out.push((0.0, 0.0));
        for k in 0..n {
            let a = t0_h + k as f64 * dt;
            c += 0.5 * (self.p_sp_at(a) + self.p_sp_at(a + dt)) * dt;
            out.push(((k + 1) as f64 * dt, c));
        }
        out
    }

    /// The deepest discharge of the periodic day (`E_charge` of the module doc), Wh
    /// mechanical-equivalent, evaluated at `dt_h` resolution over two days. With a negative
    /// daily net energy this is still the deepest drop within two days, but no capacity
    /// closes the loop (see [`size_from_table`]).
    pub fn deepest_discharge_wh(&self, dt_h: f64) -> f64 {
        let c = self.cumulative_wh(0.0, 48.0, dt_h);
        let mut peak = f64::NEG_INFINITY;
        let mut drop: f64 = 0.0;
        for &(_, e) in &c {
            peak = peak.max(e);
            drop = drop.max(peak - e);
        }
        drop
    }
}

/// The result of sizing a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sizing {
    /// True when a battery can close the all-day loop (daily net energy >= 0).
    pub closed_loop: bool,
    /// Daily net solar-system energy `int_0^24h P_sp dt`, Wh mechanical-equivalent.
    pub daily_net_wh: f64,
    /// Eq. 16's `E_charge`, Wh mechanical-equivalent (deepest steady-state discharge).
    pub e_charge_wh: f64,
    /// Eq. 19 battery mass, kg.
    pub m_bat_kg: f64,
    /// Eq. 19 propulsion mass from the peak thrust power, kg.
    pub m_t_kg: f64,
    /// Eq. 18 solar-power-system mass, kg.
    pub m_sp_kg: f64,
    /// Largest thrust power flown over the day's cycles, W.
    pub p_thrust_max_w: f64,
    /// The electrical battery capacity that `E_charge` needs, Wh (`E_charge / (eta_m eta_T)`).
    pub battery_electrical_wh: f64,
}

/// Eqs. 16-19 for a day's power table and the day's peak thrust power.
pub fn size_from_table(
    table: &PowerTable,
    p_thrust_max_w: f64,
    eta_m: f64,
    eta_t: f64,
    ps: &PowerSystem,
) -> Sizing {
    let daily = table.daily_net_wh();
    let e_charge = table.deepest_discharge_wh(1.0 / 60.0);
    let m: MassSizing = size_power_system(e_charge, p_thrust_max_w, eta_m, eta_t, ps);
    Sizing {
        closed_loop: daily >= 0.0,
        daily_net_wh: daily,
        e_charge_wh: e_charge,
        m_bat_kg: m.m_bat_kg,
        m_t_kg: m.m_t_kg,
        m_sp_kg: m.m_sp_kg,
        p_thrust_max_w,
        battery_electrical_wh: e_charge / (eta_m * eta_t),
    }
}

/// Settings of a multi-day battery integration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MissionSettings {
    /// Duration, h.
    pub hours: f64,
    /// Solar time at the start, h.
    pub start_h: f64,
    /// Electrical battery capacity, Wh.
    pub battery_wh: f64,
    /// State of charge at the start, 0..1.
    pub soc0: f64,
    /// Integration step, h.
    pub dt_h: f64,
    /// `eta_m`.
    pub eta_m: f64,
    /// `eta_T`.
    pub eta_t: f64,
}

/// One sample of the battery history.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MissionSample {
    /// Time since the start, h.
    pub t_h: f64,
    /// Solar time of day, h.
    pub solar_time_h: f64,
    /// Net solar-system power there, W (mechanical-equivalent).
    pub p_sp_w: f64,
    /// Stored battery energy, electrical Wh.
    pub energy_wh: f64,
    /// State of charge, 0..1.
    pub soc: f64,
}

/// Result of a mission integration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MissionRun {
    /// Hourly samples (plus the final one).
    pub hourly: Vec<MissionSample>,
    /// First time the battery ran empty, h since the start; `None` if it lasted.
    pub exhausted_at_h: Option<f64>,
    /// Energy spilled because the battery was full, electrical Wh.
    pub spilled_wh: f64,
    /// Lowest stored energy, electrical Wh.
    pub min_energy_wh: f64,
}

/// Integrate the battery through `settings.hours` with `P_sp(t)` from `table` (explicit
/// trapezoid per step; the battery saturates at empty and full). The run continues after the
/// battery empties (at 0 Wh, the energy is then only what the sun puts back) so the plot shows
/// the whole history; `exhausted_at_h` is the first time it reached 0.
pub fn integrate_mission(
    table: &PowerTable,
    s: &MissionSettings,
) -> Result<MissionRun, BudgetError> {
    if !(s.hours.is_finite() && s.hours > 0.0) {
        return Err(BudgetError::InvalidSetting("hours"));
    }
    if !(s.dt_h.is_finite() && s.dt_h > 0.0 && s.dt_h <= 1.0) {
        return Err(BudgetError::InvalidSetting("dt_h"));
    }
    if !(s.battery_wh.is_finite() && s.battery_wh >= 0.0) {
        return Err(BudgetError::InvalidSetting("battery_wh"));
    }
    if !(s.eta_m > 0.0 && s.eta_t > 0.0 && s.start_h.is_finite() && s.soc0.is_finite()) {
        return Err(BudgetError::InvalidSetting("eta_m/eta_t/start_h/soc0"));
    }
    let mut bat = Battery::from_capacity_wh(s.battery_wh, s.eta_m, s.eta_t, s.soc0);
    let eta = s.eta_m * s.eta_t;
    // An integer number of steps per hour so hourly samples fall on steps.
    let per_h = (1.0 / s.dt_h).round().max(1.0) as usize;
    let dt_h = 1.0 / per_h as f64;
    let n = (s.hours * per_h as f64).round() as usize;
    let sample = |k: usize, bat: &Battery| {
        let t_h = k as f64 * dt_h;
        let st = (s.start_h + t_h).rem_euclid(24.0);
        MissionSample {
            t_h,
            solar_time_h: st,
            p_sp_w: table.p_sp_at(st),
            energy_wh: bat.energy_j / J_PER_WH,
            soc: bat.soc(),
        }
    };
    let mut hourly = vec![sample(0, &bat)];
    let mut exhausted = if bat.is_empty() { Some(0.0) } else { None };
    let mut min_e = bat.energy_j;
    for k in 0..n {
        let a = s.start_h + k as f64 * dt_h;
        let p_mech = 0.5 * (table.p_sp_at(a) + table.p_sp_at(a + dt_h));
        let before = bat.energy_j;
        bat.step(p_mech / eta, dt_h * S_PER_H);
        min_e = min_e.min(bat.energy_j);
        if exhausted.is_none() && bat.is_empty() {
            // Linear interpolation of the crossing inside the step.
            let drop = before - (before + p_mech / eta * dt_h * S_PER_H);
            let frac = if drop > 0.0 {
                (before / drop).clamp(0.0, 1.0)
            } else {
                1.0
            };
            exhausted = Some((k as f64 + frac) * dt_h);
        }
        if (k + 1) % per_h == 0 || k + 1 == n {
            hourly.push(sample(k + 1, &bat));
        }
    }
    Ok(MissionRun {
        hourly,
        exhausted_at_h: exhausted,
        spilled_wh: bat.spilled_j / J_PER_WH,
        min_energy_wh: min_e / J_PER_WH,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn square_day() -> PowerTable {
        // -10 W from 18 to 6, +20 W from 6 to 18 (nodes on the hour, linear in between).
        let t: Vec<f64> = (0..24).map(|h| h as f64).collect();
        let p = t
            .iter()
            .map(|&h| {
                if (6.0..=18.0).contains(&h) {
                    20.0
                } else {
                    -10.0
                }
            })
            .collect();
        PowerTable::new(t, p).unwrap()
    }

    #[test]
    fn interpolation_is_periodic_and_linear() {
        let tb = PowerTable::new(vec![6.0, 18.0], vec![10.0, -14.0]).unwrap();
        assert!((tb.p_sp_at(12.0) - (-2.0)).abs() < 1e-12);
        assert!((tb.p_sp_at(0.0) - (-2.0)).abs() < 1e-12);
        assert!((tb.p_sp_at(24.0 + 6.0) - 10.0).abs() < 1e-12);
        assert!((tb.p_sp_at(-6.0) - tb.p_sp_at(18.0)).abs() < 1e-12);
        assert!((tb.daily_net_wh() - (-48.0)).abs() < 1e-9);
    }

    #[test]
    fn deepest_discharge_of_a_square_day() {
        let tb = square_day();
        // Nodes 6..=18 at +20 (13 nodes), 11 nodes at -10; linear ramps 5-6 and 18-19.
        // Night drop: from 18.667 h (zero crossing of the ramp) to 5.333 h the next morning.
        let d = tb.deepest_discharge_wh(1.0 / 600.0);
        let night = 10.0 * (5.0 - 19.0 + 24.0) + 2.0 * 0.5 * (1.0 / 3.0) * 10.0;
        assert!((d - night).abs() < 0.05, "{d} vs {night}");
        assert!(tb.daily_net_wh() > 0.0);
    }
}
