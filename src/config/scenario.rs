//! `params/sitl/*.toml`: a SITL scenario for `dynsoar-sitl` (the simulated solar glider and
//! its ArduPlane-like autopilot).
//!
//! | table | what |
//! |---|---|
//! | top level | `name`, `aircraft` (a name under `params/aircraft/` or a path relative to the scenario file) |
//! | `[time]` | `start_utc` (ISO 8601 `...Z`): the simulated UTC clock at `t = 0` |
//! | `[home]` | `lat_deg`, `lon_deg`, `alt_msl_m`: the origin of the local frame (ground level) |
//! | `[wind]` | eq. 1 power law or log law: `model`, `v_ref_mps` (`V_R`), `h_ref_m` (`H_R`), `exponent` (`p`), `roughness_m`, `from_deg` (FROM, clockwise from north), `h_floor_m`; `[wind.gusts]`: `sigma_mps`, `tau_s`, `seed` |
//! | `[solar]` | `attenuation` (0..1 on the top-of-atmosphere irradiance) and an optional `panel_efficiency` override of `eta_sc eta_asc` (the "solar reading") |
//! | `[initial]` | `v_mps`, `heading_deg` (true, of the air velocity), `gamma_deg`, `h_m`, `north_m`, `east_m` |
//! | `[battery]` | `capacity_wh` (electrical; default the aircraft's `battery_wh`), `soc`, `v_empty_v`, `v_full_v`, `panel_v` (MPPT input voltage) |
//! | `[autopilot]` | `mode` (the mode at start), `guided_after_s` (switch to GUIDED then), `armed`, the attitude response (`attitude_tau_s`, `roll_rate_max_dps`, `pitch_rate_max_dps`), the limits (`roll_limit_deg`, `pitch_min_deg`, `pitch_max_deg`, `airspeed_min_mps`), `guid_timeout_s`, loiter radius/height/speed, throttle limits |
//! | `[sensors]` | what the autopilot reports: `wind` (`exact` or `ekf`, the lagged estimate), `wind_lag_s`, baro drift and noise, GPS position/velocity noise, airspeed and attitude noise, `seed`; `[sensors.rangefinder]`: `max_range_m`, `min_range_m`, `sigma_m`, `interval_s` |
//! | `[sim]` | `rate_hz` (fixed physics step), `seed` |
//! | `[[link]]` | fault injection per endpoint (`endpoint` index as given on the command line): `loss`, `latency_ms`, `duplicate`, `corrupt`, `seed` |

use super::{read_toml, Checker, ConfigError};
use crate::config::aircraft::{self, AircraftFile};
use crate::config::environment::{WindFile, WindModel};
use crate::physics::wind::WindField;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A SITL scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Name shown in logs.
    pub name: String,
    /// Aircraft: a file name under `params/aircraft/` without `.toml` (e.g. `paper_glider`)
    /// or a path relative to the scenario file. Default `paper_glider`.
    #[serde(default = "default_aircraft")]
    pub aircraft: String,
    /// Simulated clock.
    pub time: TimeFile,
    /// Home (origin of the local frame, on the ground).
    pub home: HomeFile,
    /// Wind field (same keys as `params/environment/`), plus optional gusts.
    pub wind: ScenarioWind,
    /// Solar settings.
    #[serde(default)]
    pub solar: SolarFile,
    /// Initial flight state.
    pub initial: InitialFile,
    /// Battery.
    #[serde(default)]
    pub battery: BatteryFile,
    /// Autopilot settings.
    #[serde(default)]
    pub autopilot: AutopilotFile,
    /// What the autopilot measures and reports.
    #[serde(default)]
    pub sensors: SensorsFile,
    /// Simulation settings.
    #[serde(default)]
    pub sim: SimFile,
    /// Fault injection per endpoint.
    #[serde(default)]
    pub link: Vec<LinkFaultFile>,
}

fn default_aircraft() -> String {
    "paper_glider".to_string()
}

/// `[time]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeFile {
    /// UTC at simulation start, ISO 8601 with `Z` (e.g. `2026-06-29T18:03:00Z`).
    pub start_utc: String,
}

/// `[home]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HomeFile {
    /// Latitude, deg. Range -85-85.
    pub lat_deg: f64,
    /// Longitude, deg (east positive). Range -180-180.
    pub lon_deg: f64,
    /// Ground altitude above mean sea level, m. Range -500-9000.
    #[serde(default)]
    pub alt_msl_m: f64,
}

/// `[wind]`: the environment file's wind table plus gusts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioWind {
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
    /// Optional gusts along the wind.
    #[serde(default)]
    pub gusts: Option<GustFile>,
}

impl ScenarioWind {
    /// The profile keys as an environment `[wind]` table (everything but the gusts), so both
    /// files share one validation and one conversion.
    pub fn as_wind_file(&self) -> WindFile {
        WindFile {
            model: self.model,
            v_ref_mps: self.v_ref_mps,
            h_ref_m: self.h_ref_m,
            exponent: self.exponent,
            roughness_m: self.roughness_m,
            from_deg: self.from_deg,
            h_floor_m: self.h_floor_m,
        }
    }
}

fn default_h_ref() -> f64 {
    20.0
}
fn default_floor() -> f64 {
    WindField::DEFAULT_FLOOR_M
}

/// `[wind.gusts]`: a first-order Gauss-Markov gust `u_g` added to `V_w(h)` along the wind.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GustFile {
    /// Standard deviation of `u_g`, m/s. Range 0-10.
    pub sigma_mps: f64,
    /// Correlation time, s. Range 0.1-600.
    #[serde(default = "default_gust_tau")]
    pub tau_s: f64,
    /// Random seed (the gust sequence is a pure function of it).
    #[serde(default)]
    pub seed: u64,
}

fn default_gust_tau() -> f64 {
    5.0
}

/// `[solar]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolarFile {
    /// Factor on the top-of-atmosphere irradiance (cloud, atmosphere). Range 0-1.
    #[serde(default = "one")]
    pub attenuation: f64,
    /// Override of the aircraft's `eta_sc eta_asc` (the solar reading, docs/paper-notes.md:
    /// 0.16 from Table 1, 0.64 for the text's `I_1 = 553.8 W`). Range 0-1.
    #[serde(default)]
    pub panel_efficiency: Option<f64>,
}

impl Default for SolarFile {
    fn default() -> Self {
        SolarFile {
            attenuation: 1.0,
            panel_efficiency: None,
        }
    }
}

fn one() -> f64 {
    1.0
}

/// `[initial]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialFile {
    /// Airspeed, m/s. Range 1-100.
    pub v_mps: f64,
    /// True heading of the air velocity, deg clockwise from north. Range -360-360.
    #[serde(default)]
    pub heading_deg: f64,
    /// Flight-path angle, deg. Range -60-60.
    #[serde(default)]
    pub gamma_deg: f64,
    /// Height above ground, m. Range 0.5-5000.
    pub h_m: f64,
    /// Offset north of home, m. Range -1e5-1e5.
    #[serde(default)]
    pub north_m: f64,
    /// Offset east of home, m. Range -1e5-1e5.
    #[serde(default)]
    pub east_m: f64,
    /// Initial bank angle, deg. Range -85-85.
    #[serde(default)]
    pub roll_deg: f64,
}

/// `[battery]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatteryFile {
    /// Electrical capacity, Wh (default: the aircraft's `power_system.battery_wh`).
    /// Range 0.001-100000.
    #[serde(default)]
    pub capacity_wh: Option<f64>,
    /// Initial state of charge. Range 0-1.
    #[serde(default = "default_soc")]
    pub soc: f64,
    /// Terminal voltage when empty, V. Range 1-1000.
    #[serde(default = "default_v_empty")]
    pub v_empty_v: f64,
    /// Terminal voltage when full, V (> `v_empty_v`). Range 1-1000.
    #[serde(default = "default_v_full")]
    pub v_full_v: f64,
    /// MPPT input (panel) voltage, V. Range 1-1000.
    #[serde(default = "default_panel_v")]
    pub panel_v: f64,
}

fn default_soc() -> f64 {
    0.8
}
fn default_v_empty() -> f64 {
    19.8
}
fn default_v_full() -> f64 {
    25.2
}
fn default_panel_v() -> f64 {
    18.0
}

impl Default for BatteryFile {
    fn default() -> Self {
        BatteryFile {
            capacity_wh: None,
            soc: default_soc(),
            v_empty_v: default_v_empty(),
            v_full_v: default_v_full(),
            panel_v: default_panel_v(),
        }
    }
}

/// ArduPlane mode names a scenario may start in.
pub const MODE_NAMES: [&str; 10] = [
    "MANUAL",
    "CIRCLE",
    "STABILIZE",
    "FBWA",
    "FBWB",
    "CRUISE",
    "AUTO",
    "RTL",
    "LOITER",
    "GUIDED",
];

/// `[autopilot]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AutopilotFile {
    /// Mode at start (`GUIDED`, `LOITER`, `RTL`, `CIRCLE`, `AUTO`, `FBWA`, `MANUAL`, ...).
    #[serde(default = "default_mode")]
    pub mode: String,
    /// Switch to GUIDED at this simulated time, s (as a ground station would; none = stay in
    /// `mode` until a MAVLink client changes it). Range 0-1e6.
    #[serde(default)]
    pub guided_after_s: Option<f64>,
    /// Armed at start (the glider starts in the air).
    #[serde(default = "yes")]
    pub armed: bool,
    /// First-order time constant of the roll and pitch response, s. Range 0.01-5.
    #[serde(default = "default_tau")]
    pub attitude_tau_s: f64,
    /// Largest roll rate of the attitude response, deg/s (0 = no limit). Range 0-1000.
    #[serde(default = "default_roll_rate")]
    pub roll_rate_max_dps: f64,
    /// Largest pitch rate of the attitude response, deg/s (0 = no limit). Range 0-1000.
    #[serde(default = "default_pitch_rate")]
    pub pitch_rate_max_dps: f64,
    /// Bank limit (`ROLL_LIMIT_DEG`; ArduPlane's default 65), deg; the aircraft's
    /// `bank_max_deg` still applies. Range 5-89.
    #[serde(default = "default_roll_limit")]
    pub roll_limit_deg: f64,
    /// Lowest pitch the autopilot flies (`PTCH_LIM_MIN_DEG`; ArduPlane's default -20), deg.
    /// Range -89-0.
    #[serde(default = "default_pitch_min")]
    pub pitch_min_deg: f64,
    /// Highest pitch the autopilot flies (`PTCH_LIM_MAX_DEG`; ArduPlane's default 25), deg.
    /// Range 0-89.
    #[serde(default = "default_pitch_max")]
    pub pitch_max_deg: f64,
    /// `AIRSPEED_MIN` as reported to a companion (ArduPlane's default 10), m/s. The SITL's
    /// navigation holds `cruise_speed_mps`; GUIDED attitude targets are not speed-limited.
    /// Range 1-100.
    #[serde(default = "default_airspeed_min")]
    pub airspeed_min_mps: f64,
    /// Smallest lift coefficient the attitude can produce (negative lift allowed). Range -2-0.
    #[serde(default = "default_cl_min")]
    pub cl_min: f64,
    /// `GUID_TIMEOUT`: seconds without a new attitude target before an axis returns to the
    /// guided loiter. Range 0.1-60.
    #[serde(default = "default_guid_timeout")]
    pub guid_timeout_s: f64,
    /// Default loiter radius, m (positive clockwise). Range 10-5000.
    #[serde(default = "default_radius")]
    pub loiter_radius_m: f64,
    /// Height of the loiter and RTL circles above home, m. Range 1-5000.
    #[serde(default = "default_loiter_h")]
    pub loiter_height_m: f64,
    /// Airspeed the navigation controller holds, m/s. Range 1-100.
    #[serde(default = "default_cruise")]
    pub cruise_speed_mps: f64,
    /// Largest throttle fraction the navigation controller uses (0 = glide). Range 0-1.
    #[serde(default = "one")]
    pub throttle_max: f64,
}

fn default_mode() -> String {
    "GUIDED".to_string()
}
fn yes() -> bool {
    true
}
fn default_tau() -> f64 {
    0.25
}
fn default_pitch_min() -> f64 {
    -20.0
}
fn default_pitch_max() -> f64 {
    25.0
}
fn default_roll_limit() -> f64 {
    65.0
}
fn default_roll_rate() -> f64 {
    90.0
}
fn default_pitch_rate() -> f64 {
    45.0
}
fn default_airspeed_min() -> f64 {
    10.0
}
fn default_cl_min() -> f64 {
    -0.5
}
fn default_guid_timeout() -> f64 {
    3.0
}
fn default_radius() -> f64 {
    60.0
}
fn default_loiter_h() -> f64 {
    40.0
}
fn default_cruise() -> f64 {
    12.0
}

impl Default for AutopilotFile {
    fn default() -> Self {
        AutopilotFile {
            mode: default_mode(),
            guided_after_s: None,
            armed: true,
            attitude_tau_s: default_tau(),
            roll_rate_max_dps: default_roll_rate(),
            pitch_rate_max_dps: default_pitch_rate(),
            roll_limit_deg: default_roll_limit(),
            pitch_min_deg: default_pitch_min(),
            pitch_max_deg: default_pitch_max(),
            airspeed_min_mps: default_airspeed_min(),
            cl_min: default_cl_min(),
            guid_timeout_s: default_guid_timeout(),
            loiter_radius_m: default_radius(),
            loiter_height_m: default_loiter_h(),
            cruise_speed_mps: default_cruise(),
            throttle_max: 1.0,
        }
    }
}

/// What the WIND message reports.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WindMessage {
    /// The wind at the aircraft's height, gust included (a perfect sensor).
    #[default]
    Exact,
    /// An EKF-like estimate: one horizontal vector that follows the wind at the aircraft
    /// with a first-order lag of `wind_lag_s`, whatever the height (ArduPlane's estimate
    /// lags the truth by 10-20 s after a height change); `speed_z` 0.
    Ekf,
}

impl std::str::FromStr for WindMessage {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "exact" => Ok(WindMessage::Exact),
            "ekf" => Ok(WindMessage::Ekf),
            _ => Err(format!("`{s}` is not a WIND source (exact or ekf)")),
        }
    }
}

/// `[sensors]`: what the autopilot measures. Every default is a perfect sensor, so a
/// scenario opts into each imperfection. All noise is seeded (`seed` with `[sim] seed`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorsFile {
    /// WIND message source.
    #[serde(default)]
    pub wind: WindMessage,
    /// Time constant of the `ekf` wind estimate, s. Range 0.1-600.
    #[serde(default = "default_wind_lag")]
    pub wind_lag_s: f64,
    /// Standard deviation of the slowly drifting baro height offset (first-order
    /// Gauss-Markov), m: GLOBAL_POSITION_INT and VFR_HUD heights. Range 0-50.
    #[serde(default)]
    pub baro_drift_sigma_m: f64,
    /// Correlation time of the baro drift, s. Range 1-1e5.
    #[serde(default = "default_baro_tau")]
    pub baro_drift_tau_s: f64,
    /// White noise on the baro height, m. Range 0-10.
    #[serde(default)]
    pub baro_noise_m: f64,
    /// Standard deviation of the GPS position error per axis (Gauss-Markov, correlation
    /// time `gps_pos_tau_s`), m: lat/lon of GLOBAL_POSITION_INT and GPS_RAW_INT, and the
    /// GPS altitude (1.5 times it). Range 0-50.
    #[serde(default)]
    pub gps_pos_sigma_m: f64,
    /// Correlation time of the GPS position error, s. Range 0.1-1e4.
    #[serde(default = "default_gps_tau")]
    pub gps_pos_tau_s: f64,
    /// White noise on each GPS velocity component (GLOBAL_POSITION_INT `vx vy vz`,
    /// GPS_RAW_INT `vel cog`, VFR_HUD ground speed and climb), m/s. Range 0-10.
    #[serde(default)]
    pub gps_vel_sigma_mps: f64,
    /// White noise on the airspeed (VFR_HUD), m/s. Range 0-10.
    #[serde(default)]
    pub airspeed_sigma_mps: f64,
    /// White noise on roll, pitch and yaw (ATTITUDE), deg. Range 0-10.
    #[serde(default)]
    pub attitude_sigma_deg: f64,
    /// Seed of the sensor noise (combined with `[sim] seed`).
    #[serde(default)]
    pub seed: u64,
    /// A downward rangefinder (DISTANCE_SENSOR, orientation PITCH_270); none = absent.
    #[serde(default)]
    pub rangefinder: Option<RangefinderFile>,
}

fn default_wind_lag() -> f64 {
    15.0
}
fn default_baro_tau() -> f64 {
    300.0
}
fn default_gps_tau() -> f64 {
    5.0
}

impl Default for SensorsFile {
    fn default() -> Self {
        SensorsFile {
            wind: WindMessage::Exact,
            wind_lag_s: default_wind_lag(),
            baro_drift_sigma_m: 0.0,
            baro_drift_tau_s: default_baro_tau(),
            baro_noise_m: 0.0,
            gps_pos_sigma_m: 0.0,
            gps_pos_tau_s: default_gps_tau(),
            gps_vel_sigma_mps: 0.0,
            airspeed_sigma_mps: 0.0,
            attitude_sigma_deg: 0.0,
            seed: 0,
            rangefinder: None,
        }
    }
}

/// `[sensors.rangefinder]`: a body-fixed downward rangefinder over flat ground. It measures
/// the slant range `h / (cos(roll) cos(pitch))`; outside `[min_range_m, max_range_m]` (or
/// beyond 60 deg of tilt) it reports `max_range_m + 1 cm`, as an out-of-range reading.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RangefinderFile {
    /// Largest range, m. Range 1-500.
    #[serde(default = "default_rf_max")]
    pub max_range_m: f64,
    /// Smallest range, m. Range 0-10.
    #[serde(default = "default_rf_min")]
    pub min_range_m: f64,
    /// White noise on the range, m. Range 0-5.
    #[serde(default = "default_rf_sigma")]
    pub sigma_m: f64,
    /// Interval of the DISTANCE_SENSOR stream, s. Range 0.01-10.
    #[serde(default = "default_rf_interval")]
    pub interval_s: f64,
}

fn default_rf_max() -> f64 {
    40.0
}
fn default_rf_min() -> f64 {
    0.2
}
fn default_rf_sigma() -> f64 {
    0.05
}
fn default_rf_interval() -> f64 {
    0.1
}

impl SensorsFile {
    /// Range checks.
    pub fn validate(&self, c: &Checker) -> Result<(), ConfigError> {
        c.range("sensors.wind_lag_s", self.wind_lag_s, 0.1, 600.0, " s")?;
        c.range(
            "sensors.baro_drift_sigma_m",
            self.baro_drift_sigma_m,
            0.0,
            50.0,
            " m",
        )?;
        c.range(
            "sensors.baro_drift_tau_s",
            self.baro_drift_tau_s,
            1.0,
            1e5,
            " s",
        )?;
        c.range("sensors.baro_noise_m", self.baro_noise_m, 0.0, 10.0, " m")?;
        c.range(
            "sensors.gps_pos_sigma_m",
            self.gps_pos_sigma_m,
            0.0,
            50.0,
            " m",
        )?;
        c.range("sensors.gps_pos_tau_s", self.gps_pos_tau_s, 0.1, 1e4, " s")?;
        c.range(
            "sensors.gps_vel_sigma_mps",
            self.gps_vel_sigma_mps,
            0.0,
            10.0,
            " m/s",
        )?;
        c.range(
            "sensors.airspeed_sigma_mps",
            self.airspeed_sigma_mps,
            0.0,
            10.0,
            " m/s",
        )?;
        c.range(
            "sensors.attitude_sigma_deg",
            self.attitude_sigma_deg,
            0.0,
            10.0,
            " deg",
        )?;
        if let Some(r) = &self.rangefinder {
            c.range(
                "sensors.rangefinder.max_range_m",
                r.max_range_m,
                1.0,
                500.0,
                " m",
            )?;
            c.range(
                "sensors.rangefinder.min_range_m",
                r.min_range_m,
                0.0,
                10.0_f64.min(r.max_range_m),
                " m",
            )?;
            c.range("sensors.rangefinder.sigma_m", r.sigma_m, 0.0, 5.0, " m")?;
            c.range(
                "sensors.rangefinder.interval_s",
                r.interval_s,
                0.01,
                10.0,
                " s",
            )?;
        }
        Ok(())
    }
}

/// `[sim]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimFile {
    /// Fixed physics rate, Hz (one RK4 step of eq. 7 each). Range 20-2000.
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// Seed for everything random that the scenario does not seed itself.
    #[serde(default)]
    pub seed: u64,
}

fn default_rate() -> f64 {
    100.0
}

impl Default for SimFile {
    fn default() -> Self {
        SimFile {
            rate_hz: default_rate(),
            seed: 0,
        }
    }
}

/// `[[link]]`: faults injected on one endpoint, in both directions.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkFaultFile {
    /// Endpoint index in command-line order (0 = the first `--endpoint`, by default the GCS
    /// `udpout:127.0.0.1:14550`; 1 = the companion `udpin:127.0.0.1:14555`). Range 0-15.
    pub endpoint: usize,
    /// Fraction of datagrams dropped. Range 0-1.
    #[serde(default)]
    pub loss: f64,
    /// Added latency, simulated ms. Range 0-10000.
    #[serde(default)]
    pub latency_ms: f64,
    /// Fraction of datagrams sent twice. Range 0-1.
    #[serde(default)]
    pub duplicate: f64,
    /// Fraction of datagrams with one byte corrupted. Range 0-1.
    #[serde(default)]
    pub corrupt: f64,
    /// Random seed of this link's faults.
    #[serde(default)]
    pub seed: u64,
}

impl LinkFaultFile {
    /// Range checks, keys prefixed by `prefix` (e.g. `link[1]`).
    pub fn validate(&self, c: &Checker, prefix: &str) -> Result<(), ConfigError> {
        c.range(
            &format!("{prefix}.endpoint"),
            self.endpoint as f64,
            0.0,
            15.0,
            "",
        )?;
        c.range(&format!("{prefix}.loss"), self.loss, 0.0, 1.0, "")?;
        c.range(
            &format!("{prefix}.latency_ms"),
            self.latency_ms,
            0.0,
            10000.0,
            " ms",
        )?;
        c.range(&format!("{prefix}.duplicate"), self.duplicate, 0.0, 1.0, "")?;
        c.range(&format!("{prefix}.corrupt"), self.corrupt, 0.0, 1.0, "")?;
        Ok(())
    }
}

impl ScenarioFile {
    /// Check every value against its range.
    pub fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let c = Checker::new(path);
        let t = crate::physics::ephemeris::parse_utc_iso8601(&self.time.start_utc);
        if t.is_none() {
            return Err(c.invalid(
                "time.start_utc",
                format!(
                    "`{}` is not an ISO 8601 UTC time like 2026-06-29T18:03:00Z",
                    self.time.start_utc
                ),
            ));
        }
        c.range("home.lat_deg", self.home.lat_deg, -85.0, 85.0, " deg")?;
        c.range("home.lon_deg", self.home.lon_deg, -180.0, 180.0, " deg")?;
        c.range("home.alt_msl_m", self.home.alt_msl_m, -500.0, 9000.0, " m")?;
        self.wind.as_wind_file().validate(&c)?;
        let w = &self.wind;
        if let Some(g) = &w.gusts {
            c.range("wind.gusts.sigma_mps", g.sigma_mps, 0.0, 10.0, " m/s")?;
            c.range("wind.gusts.tau_s", g.tau_s, 0.1, 600.0, " s")?;
        }
        c.range("solar.attenuation", self.solar.attenuation, 0.0, 1.0, "")?;
        if let Some(e) = self.solar.panel_efficiency {
            c.range("solar.panel_efficiency", e, 0.0, 1.0, "")?;
        }
        let i = &self.initial;
        c.range("initial.v_mps", i.v_mps, 1.0, 100.0, " m/s")?;
        c.range("initial.heading_deg", i.heading_deg, -360.0, 360.0, " deg")?;
        c.range("initial.gamma_deg", i.gamma_deg, -60.0, 60.0, " deg")?;
        c.range("initial.h_m", i.h_m, 0.5, 5000.0, " m")?;
        c.range("initial.north_m", i.north_m, -1e5, 1e5, " m")?;
        c.range("initial.east_m", i.east_m, -1e5, 1e5, " m")?;
        c.range("initial.roll_deg", i.roll_deg, -85.0, 85.0, " deg")?;
        let b = &self.battery;
        if let Some(cap) = b.capacity_wh {
            c.range("battery.capacity_wh", cap, 0.001, 100000.0, " Wh")?;
        }
        c.range("battery.soc", b.soc, 0.0, 1.0, "")?;
        c.range("battery.v_empty_v", b.v_empty_v, 1.0, 1000.0, " V")?;
        c.range("battery.v_full_v", b.v_full_v, b.v_empty_v, 1000.0, " V")?;
        c.range("battery.panel_v", b.panel_v, 1.0, 1000.0, " V")?;
        let a = &self.autopilot;
        if !MODE_NAMES.iter().any(|m| m.eq_ignore_ascii_case(&a.mode)) {
            return Err(c.invalid(
                "autopilot.mode",
                format!(
                    "`{}` is not one of MANUAL, CIRCLE, STABILIZE, FBWA, FBWB, CRUISE, AUTO, RTL, LOITER, GUIDED",
                    a.mode
                ),
            ));
        }
        if let Some(t) = a.guided_after_s {
            c.range("autopilot.guided_after_s", t, 0.0, 1e6, " s")?;
        }
        c.range(
            "autopilot.attitude_tau_s",
            a.attitude_tau_s,
            0.01,
            5.0,
            " s",
        )?;
        c.range(
            "autopilot.roll_rate_max_dps",
            a.roll_rate_max_dps,
            0.0,
            1000.0,
            " deg/s",
        )?;
        c.range(
            "autopilot.pitch_rate_max_dps",
            a.pitch_rate_max_dps,
            0.0,
            1000.0,
            " deg/s",
        )?;
        c.range(
            "autopilot.roll_limit_deg",
            a.roll_limit_deg,
            5.0,
            89.0,
            " deg",
        )?;
        c.range(
            "autopilot.airspeed_min_mps",
            a.airspeed_min_mps,
            1.0,
            100.0,
            " m/s",
        )?;
        c.range(
            "autopilot.pitch_min_deg",
            a.pitch_min_deg,
            -89.0,
            0.0,
            " deg",
        )?;
        c.range(
            "autopilot.pitch_max_deg",
            a.pitch_max_deg,
            0.0,
            89.0,
            " deg",
        )?;
        c.range("autopilot.cl_min", a.cl_min, -2.0, 0.0, "")?;
        c.range(
            "autopilot.guid_timeout_s",
            a.guid_timeout_s,
            0.1,
            60.0,
            " s",
        )?;
        c.range(
            "autopilot.loiter_radius_m",
            a.loiter_radius_m,
            10.0,
            5000.0,
            " m",
        )?;
        c.range(
            "autopilot.loiter_height_m",
            a.loiter_height_m,
            1.0,
            5000.0,
            " m",
        )?;
        c.range(
            "autopilot.cruise_speed_mps",
            a.cruise_speed_mps,
            1.0,
            100.0,
            " m/s",
        )?;
        c.range("autopilot.throttle_max", a.throttle_max, 0.0, 1.0, "")?;
        self.sensors.validate(&c)?;
        c.range("sim.rate_hz", self.sim.rate_hz, 20.0, 2000.0, " Hz")?;
        for (k, l) in self.link.iter().enumerate() {
            l.validate(&c, &format!("link[{k}]"))?;
        }
        Ok(())
    }

    /// Unix time of `time.start_utc`, s (validated by [`load`]).
    pub fn start_unix_s(&self) -> f64 {
        crate::physics::ephemeris::parse_utc_iso8601(&self.time.start_utc).unwrap_or(0.0)
    }

    /// The wind field of eq. 1 (without gusts).
    pub fn wind_field(&self) -> WindField {
        self.wind.as_wind_file().field()
    }

    /// Where the aircraft file is: `aircraft` as a path relative to the scenario file if it
    /// has a `/` or ends in `.toml`, else `<scenario dir>/../aircraft/<name>.toml`.
    pub fn aircraft_path(&self, scenario_path: &Path) -> PathBuf {
        let dir = scenario_path.parent().unwrap_or_else(|| Path::new("."));
        if self.aircraft.contains('/') || self.aircraft.ends_with(".toml") {
            dir.join(&self.aircraft)
        } else {
            dir.join("..")
                .join("aircraft")
                .join(format!("{}.toml", self.aircraft))
        }
    }

    /// Load the aircraft this scenario names (falls back to the repository's
    /// `params/aircraft/` when the scenario sits elsewhere).
    pub fn load_aircraft(&self, scenario_path: &Path) -> Result<AircraftFile, ConfigError> {
        let p = self.aircraft_path(scenario_path);
        if p.exists() {
            return aircraft::load(&p);
        }
        let fallback = super::repo_params_dir()
            .join("aircraft")
            .join(format!("{}.toml", self.aircraft));
        if fallback.exists() {
            return aircraft::load(&fallback);
        }
        Err(Checker::new(scenario_path).invalid(
            "aircraft",
            format!(
                "no aircraft file `{}` (looked at {} and {})",
                self.aircraft,
                p.display(),
                fallback.display()
            ),
        ))
    }
}

/// Load and validate a scenario file (and check that its aircraft file loads).
pub fn load(path: &Path) -> Result<ScenarioFile, ConfigError> {
    let f: ScenarioFile = read_toml(path)?;
    f.validate(path)?;
    f.load_aircraft(path)?;
    Ok(f)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::panic)]
    use super::*;

    #[test]
    fn shipped_scenarios_load_and_bad_values_are_refused() {
        let dir = crate::config::repo_params_dir().join("sitl");
        let mut n = 0;
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().map(|x| x == "toml").unwrap_or(false) {
                let s = load(&p).unwrap_or_else(|e| panic!("{e}"));
                assert!(s.start_unix_s() > 1.7e9);
                n += 1;
            }
        }
        assert!(n >= 4, "{n} scenarios");
        let text = std::fs::read_to_string(dir.join("paper_dusk.toml")).unwrap();
        let bad = text.replace("v_ref_mps = 8.0", "v_ref_mps = 99.0");
        let p = Path::new("x/sitl/bad.toml");
        let f: ScenarioFile = super::super::parse_toml(p, &bad).unwrap();
        let e = f.validate(p).unwrap_err().to_string();
        assert!(
            e.contains("wind.v_ref_mps") && e.contains("0 ..= 40"),
            "{e}"
        );
        let unknown = format!("{text}\nbogus = 1\n");
        assert!(super::super::parse_toml::<ScenarioFile>(p, &unknown).is_err());
    }
}
