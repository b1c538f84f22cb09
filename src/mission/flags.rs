//! The optimiser flags shared by every mission command (`#[command(flatten)]`).

use crate::config::{aircraft, environment};
use crate::mission::cycle::{Scenario, SolveSettings};
use crate::optim::Objective;
use std::path::PathBuf;

/// Optimiser, parameter-file and output flags common to `attitude-map`, `day`, `mission`,
/// `size` and `study`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct OptimFlags {
    /// Eq. 36 wingtip clearance h_min, m (optimiser default when omitted: 1 m).
    #[arg(long, value_name = "M")]
    pub h_min: Option<f64>,
    /// Thrust cap T_max, N (default: the aircraft file's thrust_max_n). The propulsion mass of
    /// eq. 19 follows the peak thrust power, which the cap sets (docs/paper-notes.md).
    #[arg(long, value_name = "N")]
    pub thrust_max_n: Option<f64>,
    /// Minimum airspeed, m/s (default: the aircraft file's v_min_mps).
    #[arg(long, value_name = "MPS")]
    pub v_min: Option<f64>,
    /// Lower bound of the cycle time t_f, s (optimiser default 4).
    #[arg(long, value_name = "S")]
    pub tf_min: Option<f64>,
    /// Upper bound of the cycle time t_f, s (optimiser default 40).
    #[arg(long, value_name = "S")]
    pub tf_max: Option<f64>,
    /// Let the heading be non-monotonic (default: a true loiter, psi monotonic).
    #[arg(long)]
    pub free_heading: bool,
    /// Number of nodes M (optimiser default 100).
    #[arg(long, value_name = "M")]
    pub nodes: Option<usize>,
    /// Objective of each cycle.
    #[arg(long, value_enum, default_value_t = Objective::AvgPower)]
    pub objective: Objective,
    /// SQP iteration limit per cycle (optimiser default when omitted).
    #[arg(long, value_name = "N")]
    pub max_iter: Option<usize>,
    /// Wall-clock limit per cycle solve, s (none by default).
    #[arg(long, value_name = "S")]
    pub time_limit: Option<f64>,
    /// Aircraft file (default: embedded params/aircraft/paper_glider.toml, Table 1's solar
    /// reading eta_sc*eta_asc = 0.16; params/aircraft/paper_glider_i1_553.toml is the 0.64
    /// reading that gives the text's I_1 = 553.8 W).
    #[arg(long, value_name = "FILE")]
    pub aircraft: Option<PathBuf>,
    /// Environment file: wind, latitude, day, attenuation (default: embedded
    /// params/environment/paper_dusk.toml: 45 deg N, day 180, V_R = 8 m/s, p = 0.25, H_R = 20 m).
    #[arg(long, value_name = "FILE")]
    pub env: Option<PathBuf>,
    /// Print one JSON object on stdout instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Why the flags were refused.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FlagsError {
    /// A parameter file.
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    /// A flag value.
    #[error("--{0}: {1}")]
    Value(&'static str, String),
}

fn check(name: &'static str, v: Option<f64>, lo: f64, hi: f64) -> Result<(), FlagsError> {
    match v {
        Some(x) if !(x.is_finite() && x >= lo && x <= hi) => Err(FlagsError::Value(
            name,
            format!("{x} is out of range; allowed {lo} ..= {hi}"),
        )),
        _ => Ok(()),
    }
}

impl OptimFlags {
    /// The optimiser settings, checked.
    pub fn solve_settings(&self) -> Result<SolveSettings, FlagsError> {
        check("h-min", self.h_min, 0.0, 100.0)?;
        check("thrust-max-n", self.thrust_max_n, 0.0, 1000.0)?;
        check("v-min", self.v_min, 1.0, 100.0)?;
        check("tf-min", self.tf_min, 0.5, 600.0)?;
        check("tf-max", self.tf_max, 0.5, 600.0)?;
        check("time-limit", self.time_limit, 0.001, 86400.0)?;
        if let (Some(a), Some(b)) = (self.tf_min, self.tf_max) {
            if a > b {
                return Err(FlagsError::Value(
                    "tf-min",
                    format!("{a} is above --tf-max {b}"),
                ));
            }
        }
        if let Some(m) = self.nodes {
            if !(8..=2000).contains(&m) {
                return Err(FlagsError::Value(
                    "nodes",
                    format!("{m} is out of range; allowed 8 ..= 2000"),
                ));
            }
        }
        Ok(SolveSettings {
            h_min_m: self.h_min,
            thrust_max_n: self.thrust_max_n,
            v_min_mps: self.v_min,
            tf_min_s: self.tf_min,
            tf_max_s: self.tf_max,
            free_heading: self.free_heading,
            nodes: self.nodes,
            objective: self.objective,
            max_iter: self.max_iter,
            time_limit_s: self.time_limit,
        })
    }

    /// Load the parameter files and the settings into a scenario.
    pub fn scenario(&self) -> Result<Scenario, FlagsError> {
        Ok(Scenario {
            aircraft: aircraft::load_or_default(self.aircraft.as_deref())?,
            env: environment::load_or_default(self.env.as_deref())?,
            solve: self.solve_settings()?,
        })
    }
}
