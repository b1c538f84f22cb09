//! The battery and the solar-power-system mass sizing: eqs. 16, 18, 19.
//!
//! # Energy chain
//! The battery stores electrical energy `E_e` (J). Solar panels deliver
//! `P_panel = I_0 S_w eta_sc eta_asc cos<n_s,n_w>` at the MPPT input; the energy-management
//! system (`eta_m`) and propulsion (`eta_T`) turn electrical energy into shaft power. So the
//! paper's mechanical-equivalent solar-system energy of eq. 8 is `E_sp = eta_m eta_T E_e`,
//! and eq. 16's usable capacity is `eta_m eta_T m_bat kappa_bat`.

use super::constants::J_PER_WH;
use serde::{Deserialize, Serialize};

/// Mass-sizing constants of eqs. 18-19 (Table 1 plus docs/paper-notes.md's `m_sp0`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PowerSystem {
    /// Battery energy density `kappa_bat`, Wh/kg.
    pub kappa_bat_wh_per_kg: f64,
    /// Propulsion power output factor `xi_T`.
    pub xi_t: f64,
    /// Propulsion power-to-weight ratio `sigma_T`, W/kg.
    pub sigma_t_w_per_kg: f64,
    /// Other mass of the solar power system `m_sp0`, kg (0.2 kg from Tables 3-6,
    /// docs/paper-notes.md).
    pub m_sp0_kg: f64,
}

impl PowerSystem {
    /// Table 1 values and `m_sp0 = 0.2 kg`.
    pub const PAPER: PowerSystem = PowerSystem {
        kappa_bat_wh_per_kg: 200.0,
        xi_t: 2.5,
        sigma_t_w_per_kg: 400.0,
        m_sp0_kg: 0.2,
    };
}

/// Result of the eqs. 18-19 sizing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MassSizing {
    /// `E_charge`, Wh (mechanical-equivalent, eq. 16).
    pub e_charge_wh: f64,
    /// `P_T_max`, W.
    pub p_thrust_max_w: f64,
    /// Eq. 19: `m_bat = E_charge / (eta_m eta_T kappa_bat)`, kg.
    pub m_bat_kg: f64,
    /// Eq. 19: `m_T = P_T_max xi_T / (eta_T sigma_T)`, kg.
    pub m_t_kg: f64,
    /// Eq. 18: `m_sp = m_sp0 + m_bat + m_T`, kg.
    pub m_sp_kg: f64,
}

/// Eqs. 18-19 on `E_charge` (Wh) and `P_T_max` (W).
pub fn size_power_system(
    e_charge_wh: f64,
    p_thrust_max_w: f64,
    eta_m: f64,
    eta_t: f64,
    ps: &PowerSystem,
) -> MassSizing {
    let m_bat_kg = e_charge_wh.max(0.0) / (eta_m * eta_t * ps.kappa_bat_wh_per_kg);
    let m_t_kg = p_thrust_max_w.max(0.0) * ps.xi_t / (eta_t * ps.sigma_t_w_per_kg);
    MassSizing {
        e_charge_wh,
        p_thrust_max_w,
        m_bat_kg,
        m_t_kg,
        m_sp_kg: ps.m_sp0_kg + m_bat_kg + m_t_kg,
    }
}

/// A battery with a state of energy, in electrical joules.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Battery {
    /// Capacity, electrical J.
    pub capacity_j: f64,
    /// Stored energy, electrical J, in `[0, capacity]`.
    pub energy_j: f64,
    /// Energy-management efficiency `eta_m` (electrical -> motor controller).
    pub eta_m: f64,
    /// Propulsion efficiency `eta_T` (electrical -> shaft).
    pub eta_t: f64,
    /// Energy that could not be stored because the battery was full, J (for honesty in logs).
    pub spilled_j: f64,
}

impl Battery {
    /// Eq. 16: a battery of mass `m_bat` (kg) and density `kappa_bat` (Wh/kg), at state of
    /// charge `soc` (0..1).
    pub fn from_mass(mass_kg: f64, kappa_wh_per_kg: f64, eta_m: f64, eta_t: f64, soc: f64) -> Self {
        Self::from_capacity_wh(mass_kg * kappa_wh_per_kg, eta_m, eta_t, soc)
    }

    /// A battery of `capacity_wh` electrical Wh at state of charge `soc` (0..1).
    pub fn from_capacity_wh(capacity_wh: f64, eta_m: f64, eta_t: f64, soc: f64) -> Self {
        let capacity_j = capacity_wh.max(0.0) * J_PER_WH;
        Battery {
            capacity_j,
            energy_j: capacity_j * soc.clamp(0.0, 1.0),
            eta_m,
            eta_t,
            spilled_j: 0.0,
        }
    }

    /// Eq. 16: usable mechanical-equivalent capacity `eta_m eta_T m_bat kappa_bat`, J.
    pub fn usable_mechanical_j(&self) -> f64 {
        self.capacity_j * self.eta_m * self.eta_t
    }

    /// State of charge, 0..1.
    pub fn soc(&self) -> f64 {
        if self.capacity_j > 0.0 {
            (self.energy_j / self.capacity_j).clamp(0.0, 1.0)
        } else {
            0.0
        }
    }

    /// Net electrical power into the battery for a panel power `panel_w` (MPPT input) and a
    /// shaft thrust power `thrust_w`: `panel_w eta_m - thrust_w / eta_T`... expressed so that
    /// `eta_m eta_T dE_e/dt = P_sun - P_T` (eq. 8's rate). W, positive when charging.
    pub fn net_charge_w(&self, panel_w: f64, thrust_w: f64) -> f64 {
        // P_sun = eta_m eta_T P_panel, so dE_e/dt = P_panel - P_T / (eta_m eta_T).
        panel_w - thrust_w / (self.eta_m * self.eta_t)
    }

    /// Advance by `dt_s` with net electrical power `net_w` (positive charges). Returns the
    /// energy actually moved, J; the battery saturates at empty and full.
    pub fn step(&mut self, net_w: f64, dt_s: f64) -> f64 {
        if !net_w.is_finite() || !dt_s.is_finite() {
            return 0.0;
        }
        let before = self.energy_j;
        let target = before + net_w * dt_s;
        if target > self.capacity_j {
            self.spilled_j += target - self.capacity_j;
        }
        self.energy_j = target.clamp(0.0, self.capacity_j);
        self.energy_j - before
    }

    /// True when the battery is empty.
    pub fn is_empty(&self) -> bool {
        self.energy_j <= 0.0
    }
}
