//! The on-board cycle optimiser: the energy-optimal periodic dynamic-soaring loiter cycle
//! (paper section 4.1, eqs. 32-36), by SQP whose QP subproblems Clarabel solves.
//!
//! # Problem
//! State `x = [V, psi, gamma, h, x, y]`, controls `u = [mu, C_L, T]` piecewise constant on `M`
//! intervals, free cycle time `t_f`. Dynamics eq. 7 integrated by RK4 (eq. 34) with
//! `substeps` steps per interval; direct multiple shooting (states at the `M + 1` nodes are
//! variables, the defects `x_{k+1} - F(x_k, u_k, t_f)` are equality constraints).
//!
//! - periodicity (eq. 35): `V, gamma, h, x, y` equal at both ends, `psi_M = psi_0 + s 2 pi`
//!   with the turn sign `s = +-1` (one full turn; both senses are tried);
//! - invariances removed: `x_0 = y_0 = 0` (translation) and `psi_0 = 0` (phase);
//! - loiter shape: `s (psi_{k+1} - psi_k) >= 0` unless `free_heading`;
//! - clearance (eq. 36) as the two smooth constraints `h_j +- (b/2) sin(mu_k) >= h_min` at
//!   both end nodes `j = k, k + 1` of every interval;
//! - bounds `0 <= C_L <= C_Lmax`, `|mu| <= mu_max`, `0 <= T <= T_max`, `V_min <= V <= V_max`,
//!   `|gamma| <= 75 deg`, `t_f` in `[t_f,min, t_f,max]`.
//!
//! Objective: maximise the cycle-average net power `E_sp / t_f` (default) or the paper's
//! eq. 32 cycle energy `E_sp`, `E_sp = E_sun - E_T` (eq. 8).
//!
//! # Solver
//! See [`sqp`]: exact first derivatives by forward-mode dual numbers through the generic
//! dynamics, stage-wise Lagrangian Hessian blocks (forward differences of those exact
//! Jacobians; the exact second-order-dual blocks are kept for the tests)
//! made positive semidefinite by eigenvalue clipping, a filter line search with an adaptive
//! proximal term, KKT termination in scaled variables (tolerances in [`SqpSettings`]).
//!
//! The problem is multimodal; [`solve_cycle`] and [`starts::solve_with_starts`] run the
//! start strategy of [`starts`]: the caller's cycles (a flown plan, a neighbouring time,
//! atlas entries from [`atlas`]) and banked circles with `t_f` from short to long in both
//! senses, screened on a coarse grid, the best refined, ranked in one place, with
//! continuation (half wind, raised floor) when nothing converges. The spread is in
//! [`CycleSolution::starts`]. No claim of a global optimum is made.

pub mod atlas;
pub mod export;
pub mod guess;
pub mod quality;
pub mod search;
pub mod sqp;
pub mod starts;
pub mod symmetry;
pub mod transcription;

use crate::physics::dynamics::{Aircraft, Control, FlightModel, State};
use crate::physics::energy::EnergyTotals;
use crate::physics::integrate::integrate_interval_f64;
use crate::physics::sun::Sun;
use crate::physics::wind::{WindField, WindProfile};
use std::time::Instant;

/// Objective of the cycle optimisation: the one type the solver file (`objective =
/// "avg_power"`; `"avg-power"` is accepted too), the command line (`--objective avg-power`),
/// the mission settings and the companion (`DS_OBJ`, [`Objective::from_code`]) share.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// Maximise the cycle-average net power `E_sp / t_f` (default: what a mission needs).
    #[default]
    #[serde(alias = "avg-power")]
    #[cfg_attr(feature = "cli", value(alias = "avg_power"))]
    AvgPower,
    /// Eq. 32: maximise the cycle energy `E_sp` (needs the `t_f` bounds, docs/paper-notes.md).
    #[serde(alias = "cycle-energy")]
    #[cfg_attr(feature = "cli", value(alias = "cycle_energy"))]
    CycleEnergy,
}

impl Objective {
    /// The numeric code of a parameter (`DS_OBJ`): 0 average power, 1 cycle energy.
    pub fn code(self) -> u8 {
        match self {
            Objective::AvgPower => 0,
            Objective::CycleEnergy => 1,
        }
    }

    /// The objective of a numeric code, `None` for any other value.
    pub fn from_code(code: f64) -> Option<Objective> {
        if code == 0.0 {
            Some(Objective::AvgPower)
        } else if code == 1.0 {
            Some(Objective::CycleEnergy)
        } else {
            None
        }
    }

    /// Short name, as the files and JSON outputs spell it.
    pub fn as_str(self) -> &'static str {
        match self {
            Objective::AvgPower => "avg_power",
            Objective::CycleEnergy => "cycle_energy",
        }
    }
}

/// The optimal control problem's settings (paper section 4.1, Table 2).
#[derive(Clone, Debug)]
pub struct OcpSettings {
    /// Number of shooting intervals `M` (Table 2: 100).
    pub nodes: usize,
    /// RK4 substeps per interval.
    pub substeps: usize,
    /// Eq. 36 clearance `h_min`, m.
    pub h_min_m: f64,
    /// Lower bound of the cycle time, s.
    pub tf_min_s: f64,
    /// Upper bound of the cycle time, s.
    pub tf_max_s: f64,
    /// Objective.
    pub objective: Objective,
    /// `false` (default): `psi` monotonic (a true loiter); `true`: heading may reverse.
    pub free_heading: bool,
    /// Maximum thrust `T_max`, N.
    pub thrust_max_n: f64,
    /// Minimum airspeed (stall margin), m/s.
    pub v_min_mps: f64,
    /// Maximum airspeed, m/s.
    pub v_max_mps: f64,
    /// Upper bound of the height, m (keeps the search in the modelled layer).
    pub h_max_m: f64,
    /// Bound of `|gamma|`, rad (keeps `cos gamma` of eq. 7 away from 0).
    pub gamma_max_rad: f64,
    /// Weight `w` of the control-smoothness penalty, W. The objective is charged
    /// `w (M / 100) sum_k sum_j ((u_{k+1,j} - u_{k,j}) / range_j)^2` watts of average power
    /// (cyclic in `k`; ranges `2 mu_max`, `C_Lmax`, `T_max`): for a smooth control this does
    /// not depend on `M` (a full-range sinusoidal sweep once per cycle costs
    /// `pi^2 w / 200 ~ 0.05 w`), while chattering between bounds costs `~ w M^2 / 100`.
    /// `0` (default, the paper's problem): bang-bang and chattering plans; a companion sets a
    /// few watts so the plan is flyable by an autopilot whose attitude lags its commands.
    pub control_rate_weight_w: f64,
}

impl OcpSettings {
    /// Defaults for an aircraft: `M = 100`, 3 RK4 substeps, `h_min = 1 m`, `t_f` in 4-40 s,
    /// average-power objective, monotonic heading, `T_max` and `V_min` from the aircraft,
    /// `V_max = 40 m/s`, `h <= 200 m`, `|gamma| <= 75 deg`.
    pub fn for_aircraft(ac: &Aircraft) -> Self {
        OcpSettings {
            nodes: 100,
            substeps: 3,
            h_min_m: 1.0,
            tf_min_s: 4.0,
            tf_max_s: 40.0,
            objective: Objective::AvgPower,
            free_heading: false,
            thrust_max_n: ac.thrust_max_n,
            v_min_mps: ac.v_min_mps,
            v_max_mps: 40.0,
            h_max_m: 200.0,
            gamma_max_rad: 75f64.to_radians(),
            control_rate_weight_w: 0.0,
        }
    }
}

/// One cycle problem: the aircraft + wind profile (in the wind-aligned frame), the sun.
#[derive(Clone, Debug)]
pub struct CycleProblem {
    /// Aircraft, wind profile, air density, gravity.
    pub model: FlightModel,
    /// Unit sun vector in the wind-aligned paper frame.
    pub sun_dir: [f64; 3],
    /// Eq. 22 `I_1`, W (0 at night).
    pub i1_w: f64,
    /// OCP settings.
    pub ocp: OcpSettings,
}

impl CycleProblem {
    /// The same aircraft in the same sun with no wind ("no DS" variant of the paper).
    pub fn without_wind(&self) -> CycleProblem {
        let mut p = self.clone();
        p.model.wind.profile = WindProfile::Calm;
        p
    }

    /// A copy with another clearance `h_min` (eq. 36), m.
    pub fn with_h_min(&self, h_min_m: f64) -> CycleProblem {
        let mut p = self.clone();
        p.ocp.h_min_m = h_min_m;
        p
    }

    /// The same problem with the wind's reference speed scaled by `factor`.
    pub fn with_wind_scaled(&self, factor: f64) -> CycleProblem {
        let mut p = self.clone();
        let v = p.model.wind.profile.v_ref_mps();
        p.model.wind.profile = p.model.wind.profile.with_v_ref(v * factor);
        p
    }

    pub(crate) fn validate(&self) -> Result<(), OptimError> {
        let o = &self.ocp;
        let a = &self.model.aircraft;
        let finite = [
            o.h_min_m,
            o.tf_min_s,
            o.tf_max_s,
            o.thrust_max_n,
            o.v_min_mps,
            o.v_max_mps,
            o.h_max_m,
            o.gamma_max_rad,
            self.i1_w,
            self.sun_dir[0],
            self.sun_dir[1],
            self.sun_dir[2],
            a.mass_kg,
            a.wing_span_m,
            a.wing_area_m2,
            a.cd0,
            a.k_d,
            a.cl_max,
            a.bank_max_rad,
            self.model.rho_kg_m3,
            self.model.g_mps2,
            self.model.wind.profile.v_ref_mps(),
        ];
        if finite.iter().any(|v| !v.is_finite()) {
            return Err(OptimError::NonFinite);
        }
        let bad = |m: &str| Err(OptimError::BadSettings(m.to_string()));
        if o.nodes < 8 || o.nodes > 2000 {
            return bad("nodes must be in 8..=2000");
        }
        if o.substeps == 0 || o.substeps > 100 {
            return bad("substeps must be in 1..=100");
        }
        if !(o.tf_min_s > 0.0 && o.tf_max_s >= o.tf_min_s) {
            return bad("need 0 < tf_min_s <= tf_max_s");
        }
        if !(o.v_min_mps > 0.0 && o.v_max_mps > o.v_min_mps) {
            return bad("need 0 < v_min_mps < v_max_mps");
        }
        if o.thrust_max_n < 0.0 || o.h_min_m < 0.0 || o.h_max_m <= o.h_min_m + a.wing_span_m {
            return bad("need thrust_max_n >= 0, h_min_m >= 0 and h_max_m above h_min_m + b");
        }
        if !(o.gamma_max_rad > 0.0 && o.gamma_max_rad < 1.5) {
            return bad("gamma_max_rad must be in (0, 1.5)");
        }
        if a.mass_kg <= 0.0 || a.wing_area_m2 <= 0.0 || a.cl_max <= 0.0 || a.bank_max_rad <= 0.0 {
            return bad("aircraft mass, wing area, C_Lmax and bank limit must be positive");
        }
        Ok(())
    }
}

/// SQP settings.
#[derive(Clone, Debug)]
pub struct SqpSettings {
    /// Iteration limit per start.
    pub max_iter: usize,
    /// Tolerance on the scaled KKT stationarity and complementarity residuals (inf-norm,
    /// divided by `max(1, |multipliers|_inf / 100)` as IPOPT does); default `2e-3` (the
    /// convexified Hessian gives linear convergence in the tail, see [`sqp`]).
    pub tol_kkt: f64,
    /// Tolerance on the scaled constraint violation (inf-norm; rows are divided by the
    /// state scales `[10 m/s, 1 rad, 0.3 rad, 5 m, 20 m, 20 m]`); default `1e-6`.
    pub tol_feas: f64,
    /// Wall-clock limit passed in by the caller.
    pub deadline: Option<Instant>,
    /// Several starts (both turn senses, several circles) in parallel when not warm-started.
    pub multistart: bool,
    /// Worker threads for the multistart; 0 = rayon default.
    pub threads: usize,
    /// In a warm-started run, recompute the stages' second derivatives every this many
    /// iterations (1 = every iteration); in between the Hessian is lagged: the kept second
    /// derivatives with the current multipliers, while values and first derivatives are
    /// always current. Cold runs always recompute them: lagged from a cold start the SQP
    /// takes other paths, on average as good and about 30 % faster on the robustness grid,
    /// but the paper's no-DS case then ends at 46.1 W instead of 51.5 W in all four starts
    /// (docs/optimizer.md). Default 2: warm re-solves 15-18 % faster (`dynsoar bench optimizer`).
    pub hessian_every: usize,
}

impl Default for SqpSettings {
    fn default() -> Self {
        SqpSettings {
            max_iter: 200,
            tol_kkt: 2e-3,
            tol_feas: 1e-6,
            deadline: None,
            multistart: true,
            threads: 0,
            hessian_every: 2,
        }
    }
}

impl SqpSettings {
    /// Ranges: `max_iter` 1-10000, `tol_kkt` and `tol_feas` 1e-12-1, `threads` 0-256,
    /// `hessian_every` 1-100. The one place these are checked: the parameter files and the
    /// command line go through it, and [`solve_cycle`] refuses settings that fail it.
    pub fn validate(&self) -> Result<(), SettingRangeError> {
        let check = |key: &'static str, value: f64, min: f64, max: f64| {
            if (min..=max).contains(&value) {
                Ok(())
            } else {
                Err(SettingRangeError {
                    key,
                    value,
                    min,
                    max,
                })
            }
        };
        check("max_iter", self.max_iter as f64, 1.0, 10_000.0)?;
        check("tol_kkt", self.tol_kkt, 1e-12, 1.0)?;
        check("tol_feas", self.tol_feas, 1e-12, 1.0)?;
        check("threads", self.threads as f64, 0.0, 256.0)?;
        check("hessian_every", self.hessian_every as f64, 1.0, 100.0)?;
        Ok(())
    }
}

/// A solver setting outside its range (NaN included).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("`{key}` = {value} is out of range; allowed {min} ..= {max}")]
pub struct SettingRangeError {
    /// Field name, as the `[sqp]` table of a solver file spells it.
    pub key: &'static str,
    /// Value found.
    pub value: f64,
    /// Smallest allowed value.
    pub min: f64,
    /// Largest allowed value.
    pub max: f64,
}

/// Outcome of a solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolveStatus {
    /// KKT conditions met within the tolerances.
    Converged,
    /// Iteration limit reached.
    MaxIterations,
    /// The caller's deadline passed.
    TimeLimit,
    /// The QP subproblem was infeasible (the linearised constraints admit no step).
    Infeasible,
    /// The line search could not reduce the merit function.
    LineSearchFailed,
}

impl SolveStatus {
    /// Short lower-case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            SolveStatus::Converged => "converged",
            SolveStatus::MaxIterations => "max_iterations",
            SolveStatus::TimeLimit => "time_limit",
            SolveStatus::Infeasible => "infeasible",
            SolveStatus::LineSearchFailed => "line_search_failed",
        }
    }
}

/// One start of the multistart.
#[derive(Clone, Debug)]
pub struct StartReport {
    /// Which initial guess.
    pub label: String,
    /// Turn sign of that start.
    pub turn_sign: f64,
    /// Outcome.
    pub status: SolveStatus,
    /// Average net power found, W.
    pub avg_net_power_w: f64,
    /// Cycle energy found, J.
    pub e_sp_j: f64,
    /// SQP iterations.
    pub iterations: usize,
    /// Wall time of this start, ms.
    pub solve_ms: f64,
}

/// Multipliers of the transcription's constraints (scaled rows, see [`transcription`]),
/// with the convention `grad f + J_eq^T y - J_in^T lambda - z_lower + z_upper = 0` in
/// scaled variables.
#[derive(Clone, Debug, Default)]
pub struct Multipliers {
    /// Equality rows.
    pub eq: Vec<f64>,
    /// Inequality rows (`>= 0`).
    pub ineq: Vec<f64>,
    /// Lower bounds.
    pub lower: Vec<f64>,
    /// Upper bounds.
    pub upper: Vec<f64>,
}

/// A solved (or best-found) periodic cycle, in the wind-aligned paper frame.
#[derive(Clone, Debug)]
pub struct CycleSolution {
    /// Outcome.
    pub status: SolveStatus,
    /// `status == Converged`.
    pub converged: bool,
    /// Cycle time, s.
    pub tf_s: f64,
    /// The `M + 1` node times, 0..t_f, s.
    pub t_s: Vec<f64>,
    /// The `M + 1` node states (`x_M = x_0` except `psi_M = psi_0 + s 2 pi`).
    pub states: Vec<State<f64>>,
    /// The `M` interval controls (piecewise constant).
    pub controls: Vec<Control<f64>>,
    /// Energy integrals per cycle: `E_sun, E_T, E_wind, E_D`, J.
    pub energy: EnergyTotals,
    /// Eq. 15 closure error: `E_wind - E_D + E_T - (E_mech(t_f) - E_mech(0))`, J.
    pub energy_closure_j: f64,
    /// `E_sp / t_f`, W.
    pub avg_net_power_w: f64,
    /// Largest thrust power `T V` over the nodes (both adjacent intervals), W.
    pub p_thrust_max_w: f64,
    /// Lowest wingtip height above ground, `min_k (h - (b/2)|sin mu|)` over nodes and their
    /// adjacent intervals' bank and over the intervals' Hermite midpoints
    /// ([`transcription::Transcription::mid_height_m`]), m (eq. 36 requires `>= h_min`).
    pub min_clearance_m: f64,
    /// The `h_min` the solve used, m.
    pub h_min_m: f64,
    /// SQP iterations (of the returned start).
    pub iterations: usize,
    /// Wall time of the whole call (all starts), ms.
    pub solve_ms: f64,
    /// Time inside Clarabel (of the returned start), ms.
    pub qp_ms: f64,
    /// QPs Clarabel solved (of the returned start).
    pub qps: usize,
    /// Clarabel's interior-point iterations over those QPs.
    pub qp_iterations: usize,
    /// Final scaled KKT stationarity residual (inf-norm), as the solver measured it.
    pub kkt_residual: f64,
    /// Final scaled constraint violation (inf-norm).
    pub feas_residual: f64,
    /// `+1`: psi increases over the cycle, `-1`: decreases.
    pub turn_sign: f64,
    /// RK4 substeps per interval used.
    pub substeps: usize,
    /// Spread of the multistart (one entry per start; one entry when warm-started).
    pub starts: Vec<StartReport>,
    /// Multipliers at the returned point (for warm starts and independent KKT checks).
    pub multipliers: Multipliers,
}

impl CycleSolution {
    /// SQP iterations over every start the solve ran (the fallbacks included).
    pub fn total_iterations(&self) -> usize {
        self.starts
            .iter()
            .map(|r| r.iterations)
            .sum::<usize>()
            .max(self.iterations)
    }

    /// `E_sp = E_sun - E_T` per cycle, J.
    pub fn e_sp_j(&self) -> f64 {
        self.energy.sp_j()
    }

    /// State and control at time `t` (s), wrapping `t` modulo `t_f` (psi unwrapped
    /// continuously: each completed cycle adds `s 2 pi`). Between nodes the state is the
    /// eq. 7 flow from the node under the interval's control (the transcription's model).
    pub fn sample_with(&self, problem: &CycleProblem, t_s: f64) -> (State<f64>, Control<f64>) {
        let m = self.controls.len();
        if !self.is_sampleable(t_s) {
            return self.first_node();
        }
        let cycles = (t_s / self.tf_s).floor();
        let tau = t_s - cycles * self.tf_s;
        let dt = self.tf_s / m as f64;
        let k = ((tau / dt).floor() as usize).min(m - 1);
        let u = self.controls[k];
        let rem = (tau - k as f64 * dt).max(0.0);
        let mut x = self.states[k];
        if rem > 0.0 {
            let n = ((rem / dt) * self.substeps.max(1) as f64).ceil().max(1.0) as usize;
            x = integrate_interval_f64(&problem.model, &x, &u, rem, n, problem.sun_dir, 0.0).0;
        }
        x.psi_rad += cycles * self.turn_sign * std::f64::consts::TAU;
        (x, u)
    }

    /// True when the trajectory has `M >= 1` intervals, `M + 1` nodes and `t_f > 0`, and `t`
    /// is finite: what [`Self::sample`] and [`Self::sample_with`] need to index safely.
    fn is_sampleable(&self, t_s: f64) -> bool {
        let m = self.controls.len();
        m > 0 && self.states.len() == m + 1 && self.tf_s > 0.0 && t_s.is_finite()
    }

    /// The first node's state and control (zeros for an empty solution): the safe answer of
    /// the samplers for a degenerate solution or time.
    fn first_node(&self) -> (State<f64>, Control<f64>) {
        let x = self.states.first().copied().unwrap_or(State {
            v_mps: 0.0,
            psi_rad: 0.0,
            gamma_rad: 0.0,
            h_m: 0.0,
            x_m: 0.0,
            y_m: 0.0,
        });
        let u = self.controls.first().copied().unwrap_or(Control {
            mu_rad: 0.0,
            cl: 0.0,
            thrust_n: 0.0,
        });
        (x, u)
    }

    /// State and control at time `t` (s) by linear interpolation of the node states (no model
    /// needed), wrapping `t` modulo `t_f`, psi unwrapped continuously.
    pub fn sample(&self, t_s: f64) -> (State<f64>, Control<f64>) {
        let m = self.controls.len();
        if !self.is_sampleable(t_s) {
            return self.first_node();
        }
        let cycles = (t_s / self.tf_s).floor();
        let tau = t_s - cycles * self.tf_s;
        let dt = self.tf_s / m as f64;
        let k = ((tau / dt).floor() as usize).min(m - 1);
        let a = ((tau - k as f64 * dt) / dt).clamp(0.0, 1.0);
        let x0 = self.states[k].to_array();
        let x1 = self.states[k + 1].to_array();
        let mut x = [0.0; 6];
        for i in 0..6 {
            x[i] = x0[i] + a * (x1[i] - x0[i]);
        }
        let mut s = State::from_array(x);
        s.psi_rad += cycles * self.turn_sign * std::f64::consts::TAU;
        (s, self.controls[k])
    }
}

/// Why a solve could not even start.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OptimError {
    /// NaN or infinite inputs.
    #[error("non-finite value in the cycle problem or the warm start")]
    NonFinite,
    /// Settings out of their range.
    #[error("bad optimiser settings: {0}")]
    BadSettings(String),
    /// A solver setting out of its range.
    #[error("bad solver settings: {0}")]
    SolverSetting(#[from] SettingRangeError),
    /// Inconsistent dimensions (e.g. a warm start with mismatched vectors).
    #[error("dimension fault: {0}")]
    Dimension(String),
    /// The QP backend refused the problem data.
    #[error("QP backend error: {0}")]
    Backend(String),
}

/// Atlas entries a cold multistart starts from (the nearest ones; [`atlas::Atlas::starts`]
/// adds their blend). Entries a few grid steps away still hold basins the circles miss, and
/// each costs one warm solve at full `M`.
pub const ATLAS_SEEDS: usize = 8;

/// Atlas entries a warm-started solve also starts from (the nearest one, and the blend): a
/// neighbour's cycle (the previous time of a day sweep) can hold the solve in a basin the
/// atlas knows to be worse.
pub const ATLAS_SEEDS_WARM: usize = 1;

/// Solve one periodic cycle. `warm`: a previous solution (possibly for slightly different
/// conditions, possibly another node count) to start from; with `warm` it starts from it
/// and, with `sqp.multistart`, from the nearest entry of the shipped atlas (fast re-plan),
/// without it the nearest entries of the shipped atlas
/// ([`atlas::builtin_for`]) and the cold multistart of
/// [`starts::StartStrategy::cold`] (or, with `sqp.multistart == false`, the default starts
/// one at a time). Other start lists (a flown plan and atlas entries together, say) go
/// through [`starts::solve_with_starts`].
pub fn solve_cycle(
    problem: &CycleProblem,
    sqp: &SqpSettings,
    warm: Option<&CycleSolution>,
) -> Result<CycleSolution, OptimError> {
    match warm {
        Some(w) => {
            let mut seeds = vec![starts::Seed {
                label: "warm start".into(),
                cycle: w.clone(),
            }];
            if sqp.multistart {
                seeds.extend(atlas::builtin_seeds(problem, ATLAS_SEEDS_WARM));
            }
            starts::solve_with_starts(problem, sqp, &starts::StartStrategy::seeds_only(), &seeds)
        }
        None => {
            let seeds = if sqp.multistart {
                atlas::builtin_seeds(problem, ATLAS_SEEDS)
            } else {
                Vec::new()
            };
            starts::solve_with_starts(
                problem,
                sqp,
                &starts::StartStrategy::cold(problem.ocp.nodes),
                &seeds,
            )
        }
    }
}

/// Build the user-facing solution from the raw SQP result.
pub(crate) fn finish(
    tr: &transcription::Transcription,
    r: &sqp::SqpResult,
    label: &str,
) -> CycleSolution {
    let m = tr.m;
    let z = &r.z;
    let tf = z[tr.itf()];
    let states: Vec<State<f64>> = (0..=m).map(|k| tr.state(z, k)).collect();
    let controls: Vec<Control<f64>> = (0..m).map(|k| tr.control(z, k)).collect();
    let energy = tr.energy_totals(z);
    let model = &tr.problem.model;
    let e_mech = model.mechanical_energy_j(&states[m]) - model.mechanical_energy_j(&states[0]);
    let b2 = 0.5 * model.aircraft.wing_span_m;
    let mut p_max = 0.0f64;
    let mut clear = f64::INFINITY;
    for k in 0..m {
        let u = &controls[k];
        for x in [&states[k], &states[k + 1]] {
            p_max = p_max.max(u.thrust_n * x.v_mps);
            clear = clear.min(x.h_m - b2 * u.mu_rad.sin().abs());
        }
        clear = clear.min(tr.mid_height_m(z, k) - b2 * u.mu_rad.sin().abs());
    }
    let avg = energy.sp_j() / tf;
    let status = r.status;
    CycleSolution {
        status,
        converged: status == SolveStatus::Converged,
        tf_s: tf,
        t_s: (0..=m).map(|k| tf * k as f64 / m as f64).collect(),
        states,
        controls,
        energy,
        energy_closure_j: energy.mechanical_j() - e_mech,
        avg_net_power_w: avg,
        p_thrust_max_w: p_max,
        min_clearance_m: clear,
        h_min_m: tr.problem.ocp.h_min_m,
        iterations: r.iterations,
        solve_ms: r.total_ms,
        qp_ms: r.qp_ms,
        qps: r.qps,
        qp_iterations: r.qp_iterations,
        kkt_residual: r.kkt,
        feas_residual: r.feas,
        turn_sign: tr.turn_sign,
        substeps: tr.substeps,
        starts: vec![StartReport {
            label: label.to_string(),
            turn_sign: tr.turn_sign,
            status,
            avg_net_power_w: avg,
            e_sp_j: energy.sp_j(),
            iterations: r.iterations,
            solve_ms: r.total_ms,
        }],
        multipliers: r.mult.clone(),
    }
}

/// The cycle problem of an aircraft in a wind field under a sun (ENU); `attenuation` scales
/// the irradiance (1 = top of atmosphere as eq. 2). Sea-level air and standard gravity
/// ([`FlightModel::new`]); `config::problem_from_files` builds it from parameter files.
pub fn problem_with_sun(
    aircraft: Aircraft,
    wind: WindField,
    sun: &Sun,
    attenuation: f64,
    ocp: OcpSettings,
) -> CycleProblem {
    let sun = sun.attenuated(attenuation);
    let dir = sun.dir_wind_frame(wind.from_rad);
    let i1 = if dir[2] > 0.0 {
        aircraft
            .solar
            .i1_w(sun.irradiance_w_m2, aircraft.wing_area_m2)
    } else {
        0.0
    };
    CycleProblem {
        model: FlightModel::new(aircraft, wind),
        sun_dir: dir,
        i1_w: i1,
        ocp,
    }
}
