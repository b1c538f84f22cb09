//! What the mission analysis needs from one optimised cycle, and the seam to the optimiser.
//!
//! [`CycleSolver`] is the thin adapter: [`crate::mission::adapter::OptimSolver`] implements
//! it with [`crate::optim::solve_cycle`]; tests may implement it with a synthetic model.

use crate::config::aircraft::AircraftFile;
use crate::config::environment::EnvironmentFile;
use crate::optim::Objective;
use crate::physics::energy::EnergyTotals;
use crate::physics::sun::Sun;
use serde::{Deserialize, Serialize};

/// Optimiser settings a mission run passes through (all optional: `None` = optimiser default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct SolveSettings {
    /// Eq. 36 clearance `h_min`, m.
    pub h_min_m: Option<f64>,
    /// Thrust cap `T_max`, N.
    pub thrust_max_n: Option<f64>,
    /// Minimum airspeed, m/s.
    pub v_min_mps: Option<f64>,
    /// Lower bound of `t_f`, s.
    pub tf_min_s: Option<f64>,
    /// Upper bound of `t_f`, s.
    pub tf_max_s: Option<f64>,
    /// Let `psi` be non-monotonic.
    pub free_heading: bool,
    /// Number of nodes `M`.
    pub nodes: Option<usize>,
    /// Objective.
    pub objective: Objective,
    /// SQP iteration limit.
    pub max_iter: Option<usize>,
    /// Wall-clock limit per cycle solve, s.
    pub time_limit_s: Option<f64>,
}

/// A scenario: aircraft, environment (wind, site, day) and optimiser settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Aircraft file.
    pub aircraft: AircraftFile,
    /// Environment file (wind profile and direction, latitude, day, attenuation).
    pub env: EnvironmentFile,
    /// Optimiser settings.
    pub solve: SolveSettings,
}

/// The conditions of one cycle solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleConditions {
    /// Local solar time, h.
    pub solar_time_h: f64,
    /// The sun (ENU), already attenuated.
    pub sun: Sun,
    /// With the wind (dynamic soaring) or without (`CycleProblem::without_wind`).
    pub with_wind: bool,
}

impl CycleConditions {
    /// No sunlight: the sun below the horizon or no irradiance left after attenuation. The
    /// cycle problem (eq. 22's `I_1 = 0`) is then the same at every such time.
    pub fn is_dark(&self) -> bool {
        self.sun.dir_enu[2] <= 0.0 || self.sun.irradiance_w_m2 <= 0.0
    }
}

/// One node of a cycle trajectory, wind-aligned paper frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrajPoint {
    /// Time in the cycle, s.
    pub t_s: f64,
    /// Downwind position, m.
    pub x_m: f64,
    /// Crosswind position, m.
    pub y_m: f64,
    /// Height, m.
    pub h_m: f64,
    /// Airspeed, m/s.
    pub v_mps: f64,
    /// Heading, deg.
    pub psi_deg: f64,
    /// Flight-path angle, deg.
    pub gamma_deg: f64,
}

/// What the mission keeps of one optimised cycle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CycleSummary {
    /// Solver status name.
    pub status: String,
    /// Converged to tolerance.
    pub converged: bool,
    /// Cycle duration `t_f`, s.
    pub tf_s: f64,
    /// Energy integrals of one cycle, J.
    pub energy: EnergyTotals,
    /// Largest thrust power `T V` in the cycle, W.
    pub p_thrust_max_w: f64,
    /// Minimum wingtip clearance above `h_min` (optimiser's definition), m.
    pub min_clearance_m: f64,
    /// SQP iterations.
    pub iterations: usize,
    /// Solve time, ms.
    pub solve_ms: f64,
    /// `+1` when `psi` increases over the cycle, `-1` otherwise.
    pub turn_sign: f64,
    /// The trajectory at the nodes.
    pub trajectory: Vec<TrajPoint>,
}

impl CycleSummary {
    fn avg(&self, e_j: f64) -> f64 {
        if self.tf_s > 0.0 {
            e_j / self.tf_s
        } else {
            0.0
        }
    }
    /// Cycle-average `P_sun`, W.
    pub fn p_sun_w(&self) -> f64 {
        self.avg(self.energy.sun_j)
    }
    /// Cycle-average `P_wind`, W.
    pub fn p_wind_w(&self) -> f64 {
        self.avg(self.energy.wind_j)
    }
    /// Cycle-average `P_need = P_D` (eq. 17), W.
    pub fn p_need_w(&self) -> f64 {
        self.avg(self.energy.drag_j)
    }
    /// Cycle-average `P_T`, W.
    pub fn p_thrust_w(&self) -> f64 {
        self.avg(self.energy.thrust_j)
    }
    /// Cycle-average net solar-system power `E_sp / t_f` (eq. 8), W; positive charges.
    pub fn p_sp_w(&self) -> f64 {
        self.avg(self.energy.sp_j())
    }
    /// Eq. 17 battery output `P_need - P_sun - P_wind`, W (cycle average).
    pub fn p_bat_w(&self) -> f64 {
        crate::physics::energy::battery_output_w(self.p_need_w(), self.p_sun_w(), self.p_wind_w())
    }
    /// Eq. 15 residual `E_wind - E_D + E_T`, J (zero for a closed cycle).
    pub fn mechanical_residual_j(&self) -> f64 {
        self.energy.mechanical_j()
    }
    /// Height range of the cycle `(min, max)`, m.
    pub fn h_range_m(&self) -> (f64, f64) {
        range(self.trajectory.iter().map(|p| p.h_m))
    }
    /// Airspeed range `(min, max)`, m/s.
    pub fn v_range_mps(&self) -> (f64, f64) {
        range(self.trajectory.iter().map(|p| p.v_mps))
    }
}

fn range(it: impl Iterator<Item = f64>) -> (f64, f64) {
    it.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    })
}

/// Why a mission computation failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MissionError {
    /// The optimiser refused the problem (NaN inputs, bad settings).
    #[error("cycle optimiser: {0}")]
    Optimiser(String),
    /// A budget computation was refused.
    #[error(transparent)]
    Budget(#[from] crate::mission::budget::BudgetError),
    /// A setting is out of range.
    #[error("invalid setting: {0}")]
    Invalid(String),
}

/// The seam to the cycle optimiser.
pub trait CycleSolver: Sync {
    /// What a solve hands to the next one as a warm start.
    type Warm: Clone + Send + Sync;
    /// Solve one cycle for `when`, warm-started from `warm` when given (a single start),
    /// otherwise with the optimiser's multistart.
    fn solve(
        &self,
        when: &CycleConditions,
        warm: Option<&Self::Warm>,
    ) -> Result<(CycleSummary, Self::Warm), MissionError>;

    /// Solve `when` from `warm` alone, without the other starts [`Self::solve`] adds (the
    /// atlas's nearest entries, say): the sweep's later passes, whose other starts its first
    /// pass has tried at the same time already. The default is [`Self::solve`].
    fn solve_from(
        &self,
        when: &CycleConditions,
        warm: &Self::Warm,
    ) -> Result<(CycleSummary, Self::Warm), MissionError> {
        self.solve(when, Some(warm))
    }

    /// `warm`, a cycle for `from`, carried onto a cycle for `to` when a symmetry of the
    /// cycle problem maps the one onto the other (the morning and evening suns of a wind
    /// along the meridian are mirror images; in calm air every sun of the same elevation is
    /// a turned image); `None` when none does, the default.
    fn image(
        &self,
        _warm: &Self::Warm,
        _from: &CycleConditions,
        _to: &CycleConditions,
    ) -> Option<Self::Warm> {
        None
    }

    /// Whether cycle `a` is better than `b` for the same conditions: converged before not
    /// converged, then the larger net power `E_sp / t_f`.
    fn better(&self, a: &CycleSummary, b: &CycleSummary) -> bool {
        match (a.converged, b.converged) {
            (true, false) => true,
            (false, true) => false,
            _ => a.p_sp_w() > b.p_sp_w(),
        }
    }
}
