//! `params/aircraft/*.toml`: the aircraft (Table 1) and its power system.

use super::{read_toml, Checker, ConfigError};
use crate::physics::battery::PowerSystem;
use crate::physics::dynamics::Aircraft;
use crate::physics::solar::SolarChain;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The paper's glider with Table 1's solar reading, embedded (same as
/// `params/aircraft/paper_glider.toml`).
pub const PAPER_GLIDER_TOML: &str = include_str!("../../params/aircraft/paper_glider.toml");
/// The paper's glider with the 0.64 solar reading that gives `I_1 = 553.8 W` (docs/paper-notes.md).
pub const PAPER_GLIDER_I1_TOML: &str =
    include_str!("../../params/aircraft/paper_glider_i1_553.toml");

/// An aircraft parameter file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AircraftFile {
    /// Name shown in results.
    pub name: String,
    /// Mass `m`, kg. Range 0.1-100.
    pub mass_kg: f64,
    /// Wingspan `b`, m. Range 0.2-30.
    pub wing_span_m: f64,
    /// Wing area `S_w`, m^2. Range 0.01-50.
    pub wing_area_m2: f64,
    /// Parasitic drag coefficient `C_D0`. Range 0.001-0.2.
    pub cd0: f64,
    /// Induced drag factor `K_D`. Range 0.001-0.5.
    pub k_d: f64,
    /// Aspect ratio `AR` (informative; must agree with `b^2/S_w` within 5 %).
    pub aspect_ratio: f64,
    /// Maximum lift coefficient. Range 0.3-3.
    pub cl_max: f64,
    /// Bank limit `mu_max`, deg. Range 5-85.
    pub bank_max_deg: f64,
    /// Minimum airspeed (stall margin), m/s. Range 1-100.
    pub v_min_mps: f64,
    /// Maximum thrust, N. Range 0-1000.
    pub thrust_max_n: f64,
    /// Lift-curve slope, 1/rad. Range 1-7.
    #[serde(default = "default_lift_slope")]
    pub lift_slope_per_rad: f64,
    /// Zero-lift angle of attack, deg. Range -10-5.
    #[serde(default = "default_alpha0")]
    pub alpha_zero_lift_deg: f64,
    /// Solar chain.
    pub solar: SolarChain,
    /// Power system for sizing (eqs. 18-19) and the flying battery.
    pub power_system: PowerSystemFile,
}

fn default_lift_slope() -> f64 {
    5.5
}
fn default_alpha0() -> f64 {
    -2.0
}

/// `[power_system]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PowerSystemFile {
    /// `kappa_bat`, Wh/kg. Range 10-1000.
    pub kappa_bat_wh_per_kg: f64,
    /// `xi_T`. Range 0.1-20.
    pub xi_t: f64,
    /// `sigma_T`, W/kg. Range 10-10000.
    pub sigma_t_w_per_kg: f64,
    /// `m_sp0`, kg. Range 0-50.
    pub m_sp0_kg: f64,
    /// Battery capacity flown, electrical Wh. Range 0-100000.
    pub battery_wh: f64,
}

impl AircraftFile {
    /// Check every value against its physical range.
    pub fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let c = Checker::new(path);
        c.range("mass_kg", self.mass_kg, 0.1, 100.0, " kg")?;
        c.range("wing_span_m", self.wing_span_m, 0.2, 30.0, " m")?;
        c.range("wing_area_m2", self.wing_area_m2, 0.01, 50.0, " m^2")?;
        c.range("cd0", self.cd0, 0.001, 0.2, "")?;
        c.range("k_d", self.k_d, 0.001, 0.5, "")?;
        c.range("aspect_ratio", self.aspect_ratio, 1.0, 60.0, "")?;
        let ar = self.wing_span_m.powi(2) / self.wing_area_m2;
        if (ar - self.aspect_ratio).abs() > 0.05 * ar {
            return Err(c.invalid(
                "aspect_ratio",
                format!(
                    "{} disagrees with wing_span_m^2 / wing_area_m2 = {ar:.2} by more than 5 %",
                    self.aspect_ratio
                ),
            ));
        }
        c.range("cl_max", self.cl_max, 0.3, 3.0, "")?;
        c.range("bank_max_deg", self.bank_max_deg, 5.0, 85.0, " deg")?;
        c.range("v_min_mps", self.v_min_mps, 1.0, 100.0, " m/s")?;
        c.range("thrust_max_n", self.thrust_max_n, 0.0, 1000.0, " N")?;
        c.range(
            "lift_slope_per_rad",
            self.lift_slope_per_rad,
            1.0,
            7.0,
            " /rad",
        )?;
        c.range(
            "alpha_zero_lift_deg",
            self.alpha_zero_lift_deg,
            -10.0,
            5.0,
            " deg",
        )?;
        c.range("solar.eta_sc", self.solar.eta_sc, 0.0, 1.0, "")?;
        c.range("solar.eta_asc", self.solar.eta_asc, 0.0, 1.0, "")?;
        c.range("solar.eta_m", self.solar.eta_m, 0.01, 1.0, "")?;
        c.range("solar.eta_t", self.solar.eta_t, 0.01, 1.0, "")?;
        let p = &self.power_system;
        c.range(
            "power_system.kappa_bat_wh_per_kg",
            p.kappa_bat_wh_per_kg,
            10.0,
            1000.0,
            " Wh/kg",
        )?;
        c.range("power_system.xi_t", p.xi_t, 0.1, 20.0, "")?;
        c.range(
            "power_system.sigma_t_w_per_kg",
            p.sigma_t_w_per_kg,
            10.0,
            10000.0,
            " W/kg",
        )?;
        c.range("power_system.m_sp0_kg", p.m_sp0_kg, 0.0, 50.0, " kg")?;
        c.range(
            "power_system.battery_wh",
            p.battery_wh,
            0.0,
            100000.0,
            " Wh",
        )?;
        Ok(())
    }

    /// The model's aircraft, SI units.
    pub fn aircraft(&self) -> Aircraft {
        Aircraft {
            mass_kg: self.mass_kg,
            wing_span_m: self.wing_span_m,
            wing_area_m2: self.wing_area_m2,
            cd0: self.cd0,
            k_d: self.k_d,
            cl_max: self.cl_max,
            bank_max_rad: self.bank_max_deg.to_radians(),
            v_min_mps: self.v_min_mps,
            thrust_max_n: self.thrust_max_n,
            lift_slope_per_rad: self.lift_slope_per_rad,
            alpha_zero_lift_rad: self.alpha_zero_lift_deg.to_radians(),
            solar: self.solar,
        }
    }

    /// The sizing constants.
    pub fn power_system(&self) -> PowerSystem {
        PowerSystem {
            kappa_bat_wh_per_kg: self.power_system.kappa_bat_wh_per_kg,
            xi_t: self.power_system.xi_t,
            sigma_t_w_per_kg: self.power_system.sigma_t_w_per_kg,
            m_sp0_kg: self.power_system.m_sp0_kg,
        }
    }
}

/// Load and validate an aircraft file.
pub fn load(path: &Path) -> Result<AircraftFile, ConfigError> {
    let f: AircraftFile = read_toml(path)?;
    f.validate(path)?;
    Ok(f)
}

/// Parse and validate aircraft TOML text (named `name` in messages).
pub fn from_str(name: &str, text: &str) -> Result<AircraftFile, ConfigError> {
    let path = Path::new(name);
    let f: AircraftFile = super::parse_toml(path, text)?;
    f.validate(path)?;
    Ok(f)
}

/// Load `path`, or the embedded paper glider when `None`.
pub fn load_or_default(path: Option<&Path>) -> Result<AircraftFile, ConfigError> {
    match path {
        Some(p) => load(p),
        None => from_str(
            "params/aircraft/paper_glider.toml (embedded)",
            PAPER_GLIDER_TOML,
        ),
    }
}
