//! `params/environment/*.toml`: wind field, air and site/time (Table 2, section 2.1).

use super::aircraft::AircraftFile;
use super::{read_toml, Checker, ConfigError};
use crate::optim::{problem_with_sun, CycleProblem, OcpSettings};
use crate::physics::constants::{G_MPS2, RHO_SEA_LEVEL_KG_M3};
use crate::physics::sun::{paper_sun, Sun};
use crate::physics::wind::{WindField, WindProfile};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The paper's environment (dusk case), embedded (same as `params/environment/paper_dusk.toml`).
pub const PAPER_DUSK_TOML: &str = include_str!("../../params/environment/paper_dusk.toml");

/// An environment parameter file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvironmentFile {
    /// Name shown in results.
    pub name: String,
    /// Wind field.
    pub wind: WindFile,
    /// Air.
    #[serde(default)]
    pub air: AirFile,
    /// Place and time.
    pub site: SiteFile,
}

/// Wind profile model names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WindModel {
    /// Eq. 1.
    PowerLaw,
    /// Logarithmic.
    Log,
    /// No wind.
    Calm,
}

/// `[wind]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindFile {
    /// `power_law`, `log` or `calm`.
    pub model: WindModel,
    /// `V_R`, m/s. Range 0-40.
    #[serde(default)]
    pub v_ref_mps: f64,
    /// `H_R`, m. Range 0.5-500.
    #[serde(default = "default_h_ref")]
    pub h_ref_m: f64,
    /// `p` (power law). Range 0.01-2.
    #[serde(default)]
    pub exponent: Option<f64>,
    /// `z0` (log law), m. Range 1e-4-2.
    #[serde(default)]
    pub roughness_m: Option<f64>,
    /// Direction the wind comes FROM, deg clockwise from true north. Range -360-360.
    #[serde(default)]
    pub from_deg: f64,
    /// Floor of the near-ground continuation, m. Range 0.01-10.
    #[serde(default = "default_floor")]
    pub h_floor_m: f64,
}

impl WindFile {
    /// Check the wind keys (named `wind.*`) against their ranges and the model's required keys.
    pub fn validate(&self, c: &Checker) -> Result<(), ConfigError> {
        let w = self;
        c.range("wind.v_ref_mps", w.v_ref_mps, 0.0, 40.0, " m/s")?;
        c.range("wind.h_ref_m", w.h_ref_m, 0.5, 500.0, " m")?;
        c.range("wind.from_deg", w.from_deg, -360.0, 360.0, " deg")?;
        c.range("wind.h_floor_m", w.h_floor_m, 0.01, 10.0, " m")?;
        match w.model {
            WindModel::PowerLaw => {
                let p = w.exponent.ok_or_else(|| {
                    c.invalid("wind.exponent", "required for model = \"power_law\"")
                })?;
                c.range("wind.exponent", p, 0.01, 2.0, "")?;
            }
            WindModel::Log => {
                let z0 = w
                    .roughness_m
                    .ok_or_else(|| c.invalid("wind.roughness_m", "required for model = \"log\""))?;
                c.range("wind.roughness_m", z0, 1e-4, 2.0, " m")?;
                if z0 >= w.h_floor_m {
                    return Err(c.invalid("wind.h_floor_m", "must be above wind.roughness_m"));
                }
            }
            WindModel::Calm => {}
        }
        Ok(())
    }

    /// The wind field in model form (eq. 1 or the log law).
    pub fn field(&self) -> WindField {
        let w = self;
        let profile = match w.model {
            WindModel::PowerLaw => WindProfile::PowerLaw {
                v_ref_mps: w.v_ref_mps,
                h_ref_m: w.h_ref_m,
                exponent: w.exponent.unwrap_or(0.25),
            },
            WindModel::Log => WindProfile::Log {
                v_ref_mps: w.v_ref_mps,
                h_ref_m: w.h_ref_m,
                roughness_m: w.roughness_m.unwrap_or(0.03),
            },
            WindModel::Calm => WindProfile::Calm,
        };
        WindField {
            profile,
            from_rad: w.from_deg.to_radians(),
            h_floor_m: w.h_floor_m,
        }
    }
}

fn default_h_ref() -> f64 {
    20.0
}
fn default_floor() -> f64 {
    WindField::DEFAULT_FLOOR_M
}

/// `[air]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirFile {
    /// Air density, kg/m^3. Range 0.1-1.5.
    pub rho_kg_m3: f64,
    /// Gravity, m/s^2. Range 9-10.5.
    pub g_mps2: f64,
}

impl Default for AirFile {
    fn default() -> Self {
        AirFile {
            rho_kg_m3: RHO_SEA_LEVEL_KG_M3,
            g_mps2: G_MPS2,
        }
    }
}

/// `[site]` table: where and when. The paper's model uses `day` and `solar_time_h`; the
/// accurate ephemeris uses `lon_deg` and `utc`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteFile {
    /// Latitude, deg. Range -90-90.
    pub lat_deg: f64,
    /// Longitude, deg. Range -180-180.
    #[serde(default)]
    pub lon_deg: f64,
    /// Day of the year `nd` from January 1 (eq. 2). Range 0-366.
    #[serde(default = "default_day")]
    pub day: f64,
    /// Local solar time, hours (eq. 3). Range 0-24.
    #[serde(default = "default_time")]
    pub solar_time_h: f64,
    /// Optional UTC time (ISO 8601, `...Z`); when given, the accurate ephemeris is used.
    #[serde(default)]
    pub utc: Option<String>,
    /// Irradiance attenuation factor (cloud, soiling, atmosphere). Range 0-1.
    #[serde(default = "default_att")]
    pub attenuation: f64,
}

fn default_day() -> f64 {
    180.0
}
fn default_time() -> f64 {
    18.0
}
fn default_att() -> f64 {
    1.0
}

impl EnvironmentFile {
    /// Check every value against its range and the model's required keys.
    pub fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let c = Checker::new(path);
        self.wind.validate(&c)?;
        c.range("air.rho_kg_m3", self.air.rho_kg_m3, 0.1, 1.5, " kg/m^3")?;
        c.range("air.g_mps2", self.air.g_mps2, 9.0, 10.5, " m/s^2")?;
        let s = &self.site;
        c.range("site.lat_deg", s.lat_deg, -90.0, 90.0, " deg")?;
        c.range("site.lon_deg", s.lon_deg, -180.0, 180.0, " deg")?;
        c.range("site.day", s.day, 0.0, 366.0, "")?;
        c.range("site.solar_time_h", s.solar_time_h, 0.0, 24.0, " h")?;
        c.range("site.attenuation", s.attenuation, 0.0, 1.0, "")?;
        if let Some(u) = &s.utc {
            if crate::physics::ephemeris::parse_utc_iso8601(u).is_none() {
                return Err(c.invalid(
                    "site.utc",
                    format!("`{u}` is not an ISO 8601 UTC time like 2026-06-29T18:00:00Z"),
                ));
            }
        }
        Ok(())
    }

    /// The wind field in model form.
    pub fn wind_field(&self) -> WindField {
        self.wind.field()
    }
}

/// Load and validate an environment file.
pub fn load(path: &Path) -> Result<EnvironmentFile, ConfigError> {
    let f: EnvironmentFile = read_toml(path)?;
    f.validate(path)?;
    Ok(f)
}

/// Parse and validate environment TOML text.
pub fn from_str(name: &str, text: &str) -> Result<EnvironmentFile, ConfigError> {
    let path = Path::new(name);
    let f: EnvironmentFile = super::parse_toml(path, text)?;
    f.validate(path)?;
    Ok(f)
}

/// Load `path`, or the embedded paper dusk environment when `None`.
pub fn load_or_default(path: Option<&Path>) -> Result<EnvironmentFile, ConfigError> {
    match path {
        Some(p) => load(p),
        None => from_str(
            "params/environment/paper_dusk.toml (embedded)",
            PAPER_DUSK_TOML,
        ),
    }
}

/// The cycle problem of an aircraft file in an environment file (wind + air + site; the
/// paper's sun model from day and solar time, or SPA when `site.utc` is set) with settings
/// `ocp`. The sun is rotated into the wind-aligned frame and `I_1` (eq. 22) includes the
/// site's attenuation.
pub fn problem_from_files(
    ac: &AircraftFile,
    env: &EnvironmentFile,
    ocp: OcpSettings,
) -> CycleProblem {
    let s = &env.site;
    let sun = s
        .utc
        .as_deref()
        .and_then(crate::physics::ephemeris::parse_utc_iso8601)
        .and_then(|t| crate::physics::ephemeris::sun_position(s.lat_deg, s.lon_deg, t))
        .map(|p| Sun::from_ephemeris(&p))
        .unwrap_or_else(|| paper_sun(s.lat_deg, s.day, s.solar_time_h));
    let mut p = problem_with_sun(ac.aircraft(), env.wind_field(), &sun, s.attenuation, ocp);
    p.model.rho_kg_m3 = env.air.rho_kg_m3;
    p.model.g_mps2 = env.air.g_mps2;
    p
}
