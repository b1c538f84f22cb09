//! `params/solver/*.toml`: settings of the cycle optimiser (`[ocp]` and `[sqp]` tables).
//!
//! Every key is optional (defaults: [`crate::optim::OcpSettings::for_aircraft`] and
//! [`crate::optim::SqpSettings::default`]); unknown keys are refused.

use super::{read_toml, Checker, ConfigError};
use crate::optim::{Objective, OcpSettings, SqpSettings};
use crate::physics::dynamics::Aircraft;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The repository's default solver file, embedded.
pub const DEFAULT_TOML: &str = include_str!("../../params/solver/default.toml");

/// A solver parameter file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverFile {
    /// `[ocp]` table.
    #[serde(default)]
    pub ocp: OcpFile,
    /// `[sqp]` table.
    #[serde(default)]
    pub sqp: SqpFile,
}

/// `[ocp]`: the optimal control problem (section 4.1).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OcpFile {
    /// Shooting intervals `M`. Range 8-2000.
    pub nodes: Option<usize>,
    /// RK4 substeps per interval. Range 1-100.
    pub substeps: Option<usize>,
    /// Eq. 36 `h_min`, m. Range 0-100.
    pub h_min_m: Option<f64>,
    /// Cycle time bounds, s. Range 0.5-600.
    pub tf_min_s: Option<f64>,
    /// Upper bound of the cycle time, s. Range 0.5-600.
    pub tf_max_s: Option<f64>,
    /// `avg_power` or `cycle_energy` (eq. 32); `avg-power`, `cycle-energy` too.
    pub objective: Option<Objective>,
    /// Drop the monotonic-heading constraint.
    pub free_heading: Option<bool>,
    /// `T_max`, N (default: aircraft). Range 0-1000.
    pub thrust_max_n: Option<f64>,
    /// `V_min`, m/s (default: aircraft). Range 1-100.
    pub v_min_mps: Option<f64>,
    /// `V_max`, m/s. Range 2-200.
    pub v_max_mps: Option<f64>,
    /// Height bound, m. Range 5-5000.
    pub h_max_m: Option<f64>,
    /// `|gamma|` bound, deg. Range 10-85.
    pub gamma_max_deg: Option<f64>,
    /// Control-smoothness penalty weight, W (0 = the paper's problem). Range 0-1000.
    pub control_rate_weight_w: Option<f64>,
}

/// `[sqp]`: the solver.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SqpFile {
    /// Iteration limit per start. Range 1-10000 (the ranges of this table are
    /// [`SqpSettings::validate`]'s).
    pub max_iter: Option<usize>,
    /// KKT tolerance (scaled). Range 1e-12-1.
    pub tol_kkt: Option<f64>,
    /// Feasibility tolerance (scaled). Range 1e-12-1.
    pub tol_feas: Option<f64>,
    /// Wall-clock limit per call, s. Range 0.001-3600.
    pub time_limit_s: Option<f64>,
    /// Multistart on cold solves.
    pub multistart: Option<bool>,
    /// Threads (0 = all cores). Range 0-256.
    pub threads: Option<usize>,
    /// In warm-started runs, recompute the second derivatives every this many SQP iterations
    /// (lagged Hessian in between). Range 1-100.
    pub hessian_every: Option<usize>,
}

impl SolverFile {
    /// Range checks.
    pub fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let c = Checker::new(path);
        let o = &self.ocp;
        let opt = |k: &str, v: Option<f64>, lo: f64, hi: f64, u: &'static str| match v {
            Some(v) => c.range(k, v, lo, hi, u),
            None => Ok(()),
        };
        opt("ocp.nodes", o.nodes.map(|v| v as f64), 8.0, 2000.0, "")?;
        opt("ocp.substeps", o.substeps.map(|v| v as f64), 1.0, 100.0, "")?;
        opt("ocp.h_min_m", o.h_min_m, 0.0, 100.0, " m")?;
        opt("ocp.tf_min_s", o.tf_min_s, 0.5, 600.0, " s")?;
        opt("ocp.tf_max_s", o.tf_max_s, 0.5, 600.0, " s")?;
        opt("ocp.thrust_max_n", o.thrust_max_n, 0.0, 1000.0, " N")?;
        opt("ocp.v_min_mps", o.v_min_mps, 1.0, 100.0, " m/s")?;
        opt("ocp.v_max_mps", o.v_max_mps, 2.0, 200.0, " m/s")?;
        opt("ocp.h_max_m", o.h_max_m, 5.0, 5000.0, " m")?;
        opt("ocp.gamma_max_deg", o.gamma_max_deg, 10.0, 85.0, " deg")?;
        opt(
            "ocp.control_rate_weight_w",
            o.control_rate_weight_w,
            0.0,
            1000.0,
            " W",
        )?;
        if let (Some(a), Some(b)) = (o.tf_min_s, o.tf_max_s) {
            if a > b {
                return Err(c.invalid("ocp.tf_min_s", "must not exceed ocp.tf_max_s"));
            }
        }
        if let (Some(a), Some(b)) = (o.v_min_mps, o.v_max_mps) {
            if a >= b {
                return Err(c.invalid("ocp.v_min_mps", "must be below ocp.v_max_mps"));
            }
        }
        opt(
            "sqp.time_limit_s",
            self.sqp.time_limit_s,
            0.001,
            3600.0,
            " s",
        )?;
        // The solver's own ranges (one place: `SqpSettings::validate`).
        self.sqp_settings()
            .validate()
            .map_err(|e| ConfigError::Range {
                path: path.to_path_buf(),
                key: format!("sqp.{}", e.key),
                value: e.value,
                min: e.min,
                max: e.max,
                unit: "",
            })?;
        Ok(())
    }

    /// The OCP settings for an aircraft, with this file's overrides.
    pub fn ocp_settings(&self, ac: &Aircraft) -> OcpSettings {
        let mut s = OcpSettings::for_aircraft(ac);
        let o = &self.ocp;
        if let Some(v) = o.nodes {
            s.nodes = v;
        }
        if let Some(v) = o.substeps {
            s.substeps = v;
        }
        if let Some(v) = o.h_min_m {
            s.h_min_m = v;
        }
        if let Some(v) = o.tf_min_s {
            s.tf_min_s = v;
        }
        if let Some(v) = o.tf_max_s {
            s.tf_max_s = v;
        }
        if let Some(v) = o.objective {
            s.objective = v;
        }
        if let Some(v) = o.free_heading {
            s.free_heading = v;
        }
        if let Some(v) = o.thrust_max_n {
            s.thrust_max_n = v;
        }
        if let Some(v) = o.v_min_mps {
            s.v_min_mps = v;
        }
        if let Some(v) = o.v_max_mps {
            s.v_max_mps = v;
        }
        if let Some(v) = o.h_max_m {
            s.h_max_m = v;
        }
        if let Some(v) = o.gamma_max_deg {
            s.gamma_max_rad = v.to_radians();
        }
        if let Some(v) = o.control_rate_weight_w {
            s.control_rate_weight_w = v;
        }
        s
    }

    /// The SQP settings with this file's overrides (the time limit becomes a deadline from
    /// now).
    pub fn sqp_settings(&self) -> SqpSettings {
        let mut s = SqpSettings::default();
        let q = &self.sqp;
        if let Some(v) = q.max_iter {
            s.max_iter = v;
        }
        if let Some(v) = q.tol_kkt {
            s.tol_kkt = v;
        }
        if let Some(v) = q.tol_feas {
            s.tol_feas = v;
        }
        if let Some(v) = q.time_limit_s {
            s.deadline = Some(std::time::Instant::now() + std::time::Duration::from_secs_f64(v));
        }
        if let Some(v) = q.multistart {
            s.multistart = v;
        }
        if let Some(v) = q.threads {
            s.threads = v;
        }
        if let Some(v) = q.hessian_every {
            s.hessian_every = v;
        }
        s
    }
}

/// Load and validate a solver file.
pub fn load(path: &Path) -> Result<SolverFile, ConfigError> {
    let f: SolverFile = read_toml(path)?;
    f.validate(path)?;
    Ok(f)
}

/// Load `path`, or the embedded default when `None`.
pub fn load_or_default(path: Option<&Path>) -> Result<SolverFile, ConfigError> {
    match path {
        Some(p) => load(p),
        None => {
            let p = Path::new("params/solver/default.toml (embedded)");
            let f: SolverFile = super::parse_toml(p, DEFAULT_TOML)?;
            f.validate(p)?;
            Ok(f)
        }
    }
}
