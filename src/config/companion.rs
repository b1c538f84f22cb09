//! `params/companion/*.toml`: settings of the on-board companion (`dynsoar companion`).
//!
//! The values here are the start-up defaults. The ones a pilot tunes in flight are also
//! companion MAVLink parameters (`DS_ENABLE`, `DS_HMIN`, ...); those persist to the
//! parameter file named in `[params]` and, once set there, override this file.

use super::{read_toml, Checker, ConfigError};
use crate::optim::quality::CompanionSettings;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The default companion settings, embedded (same as `params/companion/default.toml`).
pub const DEFAULT_TOML: &str = include_str!("../../params/companion/default.toml");

/// A companion settings file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompanionFile {
    /// MAVLink identity and link health.
    pub link: LinkFile,
    /// The wind field assumed until the estimator is trusted.
    pub wind: InitialWindFile,
    /// Wind and solar estimation.
    pub estimator: EstimatorFile,
    /// Engagement envelope and safety limits.
    pub envelope: EnvelopeFile,
    /// The on-board cycle planner.
    pub planner: PlannerFile,
    /// Feedback gains of the cycle tracker.
    pub tracker: TrackerFile,
    /// Persistence of the MAVLink parameters.
    #[serde(default)]
    pub params: ParamsFile,
    /// Rotation of the session tlogs.
    #[serde(default)]
    pub tlog: TlogFile,
    /// The height source's accuracy, the floor margin and the safe join height.
    #[serde(default)]
    pub height: HeightFile,
    /// The wind-profile survey.
    #[serde(default)]
    pub survey: SurveyFile,
}

/// What the autopilot's height (GLOBAL_POSITION_INT `relative_alt`) is: what it fuses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AutopilotHeight {
    /// Barometric (ArduPilot's default `EK3_SRC1_POSZ = 1`).
    Baro,
    /// GPS.
    Gps,
}

/// `[height]` table: the height above ground and the steering floor.
///
/// The steering floor is `DS_HMIN + max(DS_HMARGIN, k_sigma sigma_h + e_track)`, with
/// `sigma_h` the 1-sigma error of the height in use (the autopilot's, or a valid downward
/// rangefinder's) and `e_track` the height below the plan observed while engaged.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HeightFile {
    /// What the autopilot's height (`relative_alt`) is: `"baro"` or `"gps"`.
    pub source: AutopilotHeight,
    /// 1-sigma error of a barometric height over a flight, m. Range 0-50.
    pub baro_sigma_m: f64,
    /// 1-sigma vertical GPS error, m. Range 0-50.
    pub gps_sigma_m: f64,
    /// Sigmas of height error in the floor margin. Range 0-10.
    pub k_sigma: f64,
    /// The approach's guided loiter is never below this height, m. Range 0-500.
    pub safe_join_m: f64,
    /// A plan that seldom comes within the join tolerances of the aircraft's height and
    /// airspeed (a nearly level, slow cycle near the floor, below the approach's loiter) is
    /// joined from above: from
    /// at most this far above the plan (beyond the tolerance), its height reference starting
    /// at the aircraft's and descending to the plan's, m; faster than the plan by more than
    /// the join tolerance is then accepted (only slower is refused). Range 0-100 (0: never).
    pub join_above_max_m: f64,
    /// Rate of that descent, m/s. Range 0.1-5.
    pub join_descent_mps: f64,
}

impl Default for HeightFile {
    fn default() -> Self {
        HeightFile {
            source: AutopilotHeight::Baro,
            baro_sigma_m: 1.0,
            gps_sigma_m: 3.0,
            k_sigma: 2.0,
            safe_join_m: 12.0,
            join_above_max_m: 12.0,
            join_descent_mps: 1.0,
        }
    }
}

/// `[survey]` table: when the wind fit cannot identify the profile's shape (too little
/// height spread), the companion flies down and up through the band a cycle uses, in
/// GUIDED, before it decides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SurveyFile {
    /// Fly a survey when the fit cannot identify the profile.
    pub enabled: bool,
    /// Height span surveyed above the floor while there is no plan (with a plan: the
    /// plan's band), m. Range 4-200.
    pub span_m: f64,
    /// Bank of the survey's turn, rad (sign: turn direction, positive right). Range -1-1.
    pub bank_rad: f64,
    /// Descent rate through the band, m/s. Range 0.5-10.
    pub descent_mps: f64,
    /// Climb rate back through the band, m/s. Range 0.3-10.
    pub climb_mps: f64,
    /// Longest survey, s of flight time. Range 10-1800.
    pub timeout_s: f64,
}

impl Default for SurveyFile {
    fn default() -> Self {
        SurveyFile {
            enabled: true,
            span_m: 25.0,
            bank_rad: 0.35,
            descent_mps: 2.0,
            climb_mps: 1.5,
            timeout_s: 180.0,
        }
    }
}

/// `[link]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkFile {
    /// Our system id; 0 takes the vehicle's (from its heartbeat). Range 0-255.
    pub system_id: u8,
    /// Our component id (191 = `MAV_COMP_ID_ONBOARD_COMPUTER`). Range 1-255.
    pub component_id: u8,
    /// Autopilot heartbeat / link loss timeout, s of flight time. Range 0.5-30.
    pub heartbeat_timeout_s: f64,
    /// Rate requested for ATTITUDE, GLOBAL_POSITION_INT and VFR_HUD, Hz; every ATTITUDE
    /// produces one setpoint while engaged, so this is the setpoint rate. Range 20-100.
    pub state_rate_hz: f64,
    /// Rate requested for WIND, Hz. Range 0.5-50.
    pub wind_rate_hz: f64,
    /// Rate requested for BATTERY_STATUS and SYSTEM_TIME, Hz. Range 0.2-20.
    pub battery_rate_hz: f64,
    /// NAMED_VALUE_FLOAT telemetry rate, Hz (1-2 recommended). Range 0.1-10.
    pub telemetry_rate_hz: f64,
}

/// `[wind]` table: the configured wind profile (eq. 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialWindFile {
    /// `V_R`, m/s. Range 0-40.
    pub v_ref_mps: f64,
    /// `H_R`, m. Range 1-500.
    pub h_ref_m: f64,
    /// `p`. Range 0.01-1.
    pub exponent: f64,
}

/// `[estimator]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EstimatorFile {
    /// Forgetting factor of the wind-profile least squares, per sample. Range 0.9-1.
    pub forgetting: f64,
    /// Weight of the configured `(V_R, p)` as a prior, in samples. Range 0-1000.
    pub prior_weight: f64,
    /// Standard deviation of `ln(h / H_R)` over the remembered samples needed to fit `p`.
    /// Range 0.01-5.
    pub min_log_height_spread: f64,
    /// Effective number of samples needed before the fit is trusted. Range 3-100000.
    pub min_samples: f64,
    /// Confidence (0..1) from which the fitted `p` replaces the configured one. Range 0-1.
    pub trust_confidence: f64,
    /// Forgetting factor of the solar attenuation fit, per sample. Range 0.5-1.
    pub solar_forgetting: f64,
    /// Smallest modelled panel power used for the attenuation fit, W. Range 0-1000.
    pub solar_min_model_w: f64,
}

/// `[envelope]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvelopeFile {
    /// `DS_HMIN`: height floor, m; steering stops below `h_min + h_margin`. Range 0.2-100.
    pub h_min_m: f64,
    /// `DS_HMARGIN`: margin above the floor, m. Range 0-50.
    pub h_margin_m: f64,
    /// Extra wingtip clearance the planner keeps above `h_min + h_margin`, m. Range 0-50.
    pub plan_clearance_m: f64,
    /// Airspeed range in which DS may engage, m/s.
    pub v_min_mps: f64,
    /// Upper airspeed for engaging, m/s. Range 1-100.
    pub v_max_mps: f64,
    /// `DS_WMIN`: smallest `V_R` for DS, m/s. Range 0-40.
    pub wind_min_mps: f64,
    /// Largest `V_R` for DS, m/s. Range 0-60.
    pub wind_max_mps: f64,
    /// Joining tolerance on height against the plan at the current phase, m. Range 0.1-100.
    pub join_height_m: f64,
    /// Joining tolerance on airspeed, m/s. Range 0.1-50.
    pub join_speed_mps: f64,
    /// `DS_GAINMIN`: smallest gain of average net power over the no-wind plan for DS, W.
    /// Range -1000-1000.
    pub min_gain_w: f64,
}

/// `[planner]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlannerFile {
    /// Collocation nodes `M`. Range 10-400.
    pub nodes: usize,
    /// Wall-clock deadline of one solve, s. Range 0.1-600.
    pub deadline_s: f64,
    /// SQP iteration limit. Range 1-10000.
    pub max_iter: usize,
    /// `DS_OBJ`: `avg_power` (`E_sp / t_f`, code 0) or `cycle_energy` (`E_sp`, eq. 32,
    /// code 1).
    pub objective: crate::optim::Objective,
    /// `DS_RP_CYC`: re-plan at least every this many cycles. Range 1-1000.
    pub replan_cycles: f64,
    /// `DS_RP_VR`: re-plan when `V_R` moved by this much, m/s. Range 0.01-20.
    pub replan_v_ref_mps: f64,
    /// `DS_RP_P`: re-plan when `p` moved by this much. Range 0.001-1.
    pub replan_exponent: f64,
    /// `DS_RP_SUN`: re-plan when `I_1` moved by this fraction. Range 0.001-10.
    pub replan_sun_frac: f64,
    /// `DS_RP_SOC`: re-plan when the battery's state of charge moved by this fraction.
    /// Range 0.001-1.
    pub replan_soc: f64,
    /// Shortest interval between two solves, s of flight time. Range 0-600.
    pub min_interval_s: f64,
    /// Control-smoothness penalty of the optimiser (`ocp.control_rate_weight_w`), W: a few
    /// watts make the plan's bank and lift smooth enough for an autopilot whose attitude lags
    /// its commands; 0 is the paper's problem (bang-bang, chattering). Range 0-1000.
    #[serde(default = "default_control_rate_weight")]
    pub control_rate_weight_w: f64,
    /// A re-plan runs the full search (the cold multistart, with the flown plan and the atlas
    /// among its starts) when the last one is this old, s of flight; 0 (the default): only for
    /// the first plan and to check a re-plan that gains nothing. A full search may switch to
    /// a cycle of another basin, with a steeper dive than the one being flown. Range 0-86400.
    #[serde(default = "default_full_search_s")]
    pub full_search_s: f64,
}

fn default_control_rate_weight() -> f64 {
    10.0
}

fn default_full_search_s() -> f64 {
    0.0
}

/// `[tracker]` table: feed-forward from the plan plus these feedback gains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackerFile {
    /// `DS_KH`: vertical acceleration per metre of height error, 1/s^2. Range 0-10.
    pub k_height_per_s2: f64,
    /// Vertical acceleration per m/s of climb-rate error, 1/s. Range 0-10.
    pub k_climb_per_s: f64,
    /// Look-ahead on the plan's controls (autopilot attitude lag), s. Range 0-2.
    pub lead_s: f64,
    /// `DS_KE`: thrust per unit of specific-energy error, 1/s (T += m k e / V). Range 0-10.
    pub k_energy_per_s: f64,
    /// Largest feedback correction of `C_L`. Range 0-2.
    pub max_cl_correction: f64,
    /// The autopilot's roll/pitch time constant (first-order response), s: the pitch is
    /// led by this much along the commanded flight path. Range 0-2.
    #[serde(default = "default_attitude_tau")]
    pub attitude_tau_s: f64,
    /// Turn-rate feedback per rad of heading error, 1/s. Range 0-10.
    #[serde(default = "default_k_heading")]
    pub k_heading_per_s: f64,
    /// Largest phase correction toward the heading phase, s per s of flight. Range 0-1.
    #[serde(default = "default_phase_slew")]
    pub phase_slew: f64,
    /// Below this demanded `C_L` the lift direction is weak and the roll blends toward the
    /// plan's bank (which the plan chose for the sun). Range 0.01-2.
    #[serde(default = "default_free_roll_cl")]
    pub free_roll_cl: f64,
    /// Half-width of the window the plan's turn and pitch-up rates are averaged over, s.
    /// Range 0.01-2.
    #[serde(default = "default_rate_window")]
    pub rate_window_s: f64,
}

fn default_attitude_tau() -> f64 {
    0.25
}
fn default_k_heading() -> f64 {
    0.05
}
fn default_phase_slew() -> f64 {
    0.02
}
fn default_free_roll_cl() -> f64 {
    1.0
}
fn default_rate_window() -> f64 {
    0.12
}

/// `[params]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct ParamsFile {
    /// Where MAVLink parameter values persist; relative paths are taken from the working
    /// directory; none keeps them in memory only.
    #[serde(default)]
    pub file: Option<PathBuf>,
}

/// `[tlog]` table: the session tlogs rotate by size and count so an SD card never fills.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TlogFile {
    /// A new file is started once one holds this many MiB (0: no limit). Range 0-100000.
    #[serde(default = "TlogFile::default_max_file_mb")]
    pub max_file_mb: f64,
    /// At most this many tlog files are kept in the directory, the oldest deleted first
    /// (0: keep all). Range 0-100000.
    #[serde(default = "TlogFile::default_keep_files")]
    pub keep_files: u32,
}

impl TlogFile {
    fn default_max_file_mb() -> f64 {
        32.0
    }
    fn default_keep_files() -> u32 {
        20
    }
}

impl Default for TlogFile {
    fn default() -> Self {
        TlogFile {
            max_file_mb: Self::default_max_file_mb(),
            keep_files: Self::default_keep_files(),
        }
    }
}

impl CompanionFile {
    /// The planner settings that shape the companion's cycle problem: its `M`, its
    /// control-smoothness weight and its wingtip clearance `h_min + h_margin + plan_clearance`
    /// (m), as the quality set's `companion` cases pose them.
    pub fn cycle_settings(&self) -> CompanionSettings {
        CompanionSettings {
            nodes: self.planner.nodes,
            control_rate_weight_w: self.planner.control_rate_weight_w,
            h_clearance_m: self.envelope.h_min_m
                + self.envelope.h_margin_m
                + self.envelope.plan_clearance_m,
        }
    }

    /// Check every value against its range.
    pub fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let c = Checker::new(path);
        let l = &self.link;
        c.range("link.component_id", l.component_id as f64, 1.0, 255.0, "")?;
        c.range(
            "link.heartbeat_timeout_s",
            l.heartbeat_timeout_s,
            0.5,
            30.0,
            " s",
        )?;
        c.range("link.state_rate_hz", l.state_rate_hz, 20.0, 100.0, " Hz")?;
        c.range("link.wind_rate_hz", l.wind_rate_hz, 0.5, 50.0, " Hz")?;
        c.range("link.battery_rate_hz", l.battery_rate_hz, 0.2, 20.0, " Hz")?;
        c.range(
            "link.telemetry_rate_hz",
            l.telemetry_rate_hz,
            0.1,
            10.0,
            " Hz",
        )?;
        let w = &self.wind;
        c.range("wind.v_ref_mps", w.v_ref_mps, 0.0, 40.0, " m/s")?;
        c.range("wind.h_ref_m", w.h_ref_m, 1.0, 500.0, " m")?;
        c.range("wind.exponent", w.exponent, 0.01, 1.0, "")?;
        let e = &self.estimator;
        c.range("estimator.forgetting", e.forgetting, 0.9, 1.0, "")?;
        c.range("estimator.prior_weight", e.prior_weight, 0.0, 1000.0, "")?;
        c.range(
            "estimator.min_log_height_spread",
            e.min_log_height_spread,
            0.01,
            5.0,
            "",
        )?;
        c.range("estimator.min_samples", e.min_samples, 3.0, 100000.0, "")?;
        c.range(
            "estimator.trust_confidence",
            e.trust_confidence,
            0.0,
            1.0,
            "",
        )?;
        c.range(
            "estimator.solar_forgetting",
            e.solar_forgetting,
            0.5,
            1.0,
            "",
        )?;
        c.range(
            "estimator.solar_min_model_w",
            e.solar_min_model_w,
            0.0,
            1000.0,
            " W",
        )?;
        let v = &self.envelope;
        c.range("envelope.h_min_m", v.h_min_m, 0.2, 100.0, " m")?;
        c.range("envelope.h_margin_m", v.h_margin_m, 0.0, 50.0, " m")?;
        c.range(
            "envelope.plan_clearance_m",
            v.plan_clearance_m,
            0.0,
            50.0,
            " m",
        )?;
        c.range("envelope.v_min_mps", v.v_min_mps, 1.0, 100.0, " m/s")?;
        c.range(
            "envelope.v_max_mps",
            v.v_max_mps,
            v.v_min_mps,
            100.0,
            " m/s",
        )?;
        c.range("envelope.wind_min_mps", v.wind_min_mps, 0.0, 40.0, " m/s")?;
        c.range(
            "envelope.wind_max_mps",
            v.wind_max_mps,
            v.wind_min_mps,
            60.0,
            " m/s",
        )?;
        c.range("envelope.join_height_m", v.join_height_m, 0.1, 100.0, " m")?;
        c.range(
            "envelope.join_speed_mps",
            v.join_speed_mps,
            0.1,
            50.0,
            " m/s",
        )?;
        c.range("envelope.min_gain_w", v.min_gain_w, -1000.0, 1000.0, " W")?;
        let p = &self.planner;
        c.range("planner.nodes", p.nodes as f64, 10.0, 400.0, "")?;
        c.range("planner.deadline_s", p.deadline_s, 0.1, 600.0, " s")?;
        c.range("planner.max_iter", p.max_iter as f64, 1.0, 10000.0, "")?;
        c.range("planner.replan_cycles", p.replan_cycles, 1.0, 1000.0, "")?;
        c.range(
            "planner.replan_v_ref_mps",
            p.replan_v_ref_mps,
            0.01,
            20.0,
            " m/s",
        )?;
        c.range("planner.replan_exponent", p.replan_exponent, 0.001, 1.0, "")?;
        c.range(
            "planner.replan_sun_frac",
            p.replan_sun_frac,
            0.001,
            10.0,
            "",
        )?;
        c.range("planner.replan_soc", p.replan_soc, 0.001, 1.0, "")?;
        c.range("planner.min_interval_s", p.min_interval_s, 0.0, 600.0, " s")?;
        c.range(
            "planner.full_search_s",
            p.full_search_s,
            0.0,
            86_400.0,
            " s",
        )?;
        c.range(
            "planner.control_rate_weight_w",
            p.control_rate_weight_w,
            0.0,
            1000.0,
            " W",
        )?;
        let t = &self.tracker;
        c.range(
            "tracker.k_height_per_s2",
            t.k_height_per_s2,
            0.0,
            10.0,
            " 1/s^2",
        )?;
        c.range("tracker.k_climb_per_s", t.k_climb_per_s, 0.0, 10.0, " 1/s")?;
        c.range("tracker.lead_s", t.lead_s, 0.0, 2.0, " s")?;
        c.range(
            "tracker.k_energy_per_s",
            t.k_energy_per_s,
            0.0,
            10.0,
            " 1/s",
        )?;
        c.range(
            "tracker.max_cl_correction",
            t.max_cl_correction,
            0.0,
            2.0,
            "",
        )?;
        c.range("tracker.attitude_tau_s", t.attitude_tau_s, 0.0, 2.0, " s")?;
        c.range(
            "tracker.k_heading_per_s",
            t.k_heading_per_s,
            0.0,
            10.0,
            " 1/s",
        )?;
        c.range("tracker.phase_slew", t.phase_slew, 0.0, 1.0, "")?;
        c.range("tracker.free_roll_cl", t.free_roll_cl, 0.01, 2.0, "")?;
        c.range("tracker.rate_window_s", t.rate_window_s, 0.01, 2.0, " s")?;
        let h = &self.height;
        c.range("height.baro_sigma_m", h.baro_sigma_m, 0.0, 50.0, " m")?;
        c.range("height.gps_sigma_m", h.gps_sigma_m, 0.0, 50.0, " m")?;
        c.range("height.k_sigma", h.k_sigma, 0.0, 10.0, "")?;
        c.range("height.safe_join_m", h.safe_join_m, 0.0, 500.0, " m")?;
        c.range(
            "height.join_above_max_m",
            h.join_above_max_m,
            0.0,
            100.0,
            " m",
        )?;
        c.range(
            "height.join_descent_mps",
            h.join_descent_mps,
            0.1,
            5.0,
            " m/s",
        )?;
        let s = &self.survey;
        c.range("survey.span_m", s.span_m, 4.0, 200.0, " m")?;
        c.range("survey.bank_rad", s.bank_rad, -1.0, 1.0, " rad")?;
        c.range("survey.descent_mps", s.descent_mps, 0.5, 10.0, " m/s")?;
        c.range("survey.climb_mps", s.climb_mps, 0.3, 10.0, " m/s")?;
        c.range("survey.timeout_s", s.timeout_s, 10.0, 1800.0, " s")?;
        c.range("tlog.max_file_mb", self.tlog.max_file_mb, 0.0, 1e5, " MiB")?;
        c.range(
            "tlog.keep_files",
            f64::from(self.tlog.keep_files),
            0.0,
            1e5,
            "",
        )?;
        Ok(())
    }
}

/// Load and validate a companion settings file.
pub fn load(path: &Path) -> Result<CompanionFile, ConfigError> {
    let f: CompanionFile = read_toml(path)?;
    f.validate(path)?;
    Ok(f)
}

/// Parse and validate companion TOML text (named `name` in messages).
pub fn from_str(name: &str, text: &str) -> Result<CompanionFile, ConfigError> {
    let path = Path::new(name);
    let f: CompanionFile = super::parse_toml(path, text)?;
    f.validate(path)?;
    Ok(f)
}

/// Load `path`, or the embedded default when `None`.
pub fn load_or_default(path: Option<&Path>) -> Result<CompanionFile, ConfigError> {
    match path {
        Some(p) => load(p),
        None => from_str("params/companion/default.toml (embedded)", DEFAULT_TOML),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;

    #[test]
    fn embedded_default_is_valid() {
        let f = load_or_default(None).unwrap();
        assert_eq!(f.link.component_id, 191);
    }

    #[test]
    fn unknown_key_and_range_are_refused_with_the_key_named() {
        let bad = DEFAULT_TOML.replace("[link]", "[link]\nbogus = 1");
        let e = from_str("x.toml", &bad).unwrap_err().to_string();
        assert!(e.contains("bogus"), "{e}");
        let bad = DEFAULT_TOML.replace("forgetting = 0.997", "forgetting = 1.5");
        let e = from_str("x.toml", &bad).unwrap_err().to_string();
        assert!(e.contains("estimator.forgetting"), "{e}");
    }
    #[test]
    fn the_cycle_settings_stack_the_clearances() {
        let mut f = load_or_default(None).unwrap();
        f.envelope.h_min_m = 1.0;
        f.envelope.h_margin_m = 0.5;
        f.envelope.plan_clearance_m = 2.0;
        f.planner.nodes = 32;
        f.planner.control_rate_weight_w = 7.0;
        let c = f.cycle_settings();
        assert_eq!((c.nodes, c.control_rate_weight_w), (32, 7.0));
        assert_eq!(c.h_clearance_m, 3.5);
    }
}
