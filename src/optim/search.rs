//! The slow, exhaustive search for the best known cycle of one problem, and the continuation
//! that carries best cycles between neighbouring problems. It is a reference for measuring the
//! production path's quality and a generator of warm starts (an atlas), not a real-time
//! solver: one problem takes seconds to minutes.
//!
//! # Search of one problem ([`search_cycle`])
//! 1. Seeds: banked circles for a ladder of cycle times `t_f` (short to long, inside the
//!    problem's bounds), both turn senses, two shapes each (a tilted circle at the default
//!    speed low over the floor, and a faster, higher, more tilted one); plus the caller's warm
//!    starts (e.g. neighbouring conditions' best cycles).
//! 2. Every seed is solved single-start on a coarse copy of the problem (`M` at most
//!    [`SearchSettings::coarse_nodes`]); the best few distinct cycles (by turn sense and
//!    `t_f`) are then re-solved at the problem's own `M` from the coarse cycle.
//! 3. The default multistart of [`super::solve_cycle`] runs as well, so the search never ends
//!    below what a default cold solve finds.
//! 4. A candidate counts only if it is feasible (scaled violation within
//!    [`SearchSettings::max_violation`], eq. 36 clearance held) and an accurate re-integration
//!    of its controls ([`reintegrate`]) reproduces its average net power and closes every
//!    interval: the transcription's RK4 with few steps per interval can be exploited by the
//!    optimiser, and such a cycle is rejected.
//!
//! # Continuation ([`continuation`])
//! Problems with a neighbour list (conditions adjacent along some axis, both directions): each
//! problem is re-solved warm from each neighbour's current best; a better valid cycle replaces
//! its best; rounds repeat until none improves (or a round limit).

use super::guess::{self, Start};
use super::symmetry::Symmetry;
use super::transcription::{Transcription, STATE_SCALE};
use super::{
    solve_cycle, CycleProblem, CycleSolution, Multipliers, OptimError, SolveStatus, SqpSettings,
};
use crate::physics::integrate::integrate_interval_f64;
use std::f64::consts::TAU;

/// Settings of the exhaustive search.
#[derive(Clone, Debug)]
pub struct SearchSettings {
    /// Cycle-time seeds, s (clamped into the problem's `t_f` bounds, duplicates dropped).
    pub tf_seeds_s: Vec<f64>,
    /// Node count of the coarse seed solves (the problem's own `M` when that is smaller).
    pub coarse_nodes: usize,
    /// How many of the best distinct coarse cycles are re-solved at the problem's `M`.
    pub refine: usize,
    /// Also run the default multistart of [`solve_cycle`] (4 starts).
    pub default_multistart: bool,
    /// SQP iteration limit of every solve.
    pub max_iter: usize,
    /// Largest scaled constraint violation of an accepted cycle (the SQP's `tol_feas` is
    /// `1e-6`; a feasible but not KKT-converged cycle is still a cycle that exists).
    pub max_violation: f64,
    /// RK4 steps per interval of the accurate re-integration.
    pub check_substeps: usize,
    /// Largest relative difference of the re-integrated average net power (together with
    /// [`Self::check_abs_w`], the larger of the two applies).
    pub check_rel: f64,
    /// Largest absolute difference of the re-integrated average net power, W.
    pub check_abs_w: f64,
    /// Largest scaled defect of one interval under the accurate re-integration (states
    /// divided by `[10 m/s, 1 rad, 0.3 rad, 5 m, 20 m, 20 m]`).
    pub check_defect: f64,
}

impl Default for SearchSettings {
    /// Seeds 5, 8, 12, 18, 26 and 36 s, coarse `M = 40`, 3 refined, the default multistart,
    /// 400 iterations, violation `<= 1e-5`, re-integration at 24 RK4 steps per interval
    /// within `max(0.5 %, 0.2 W)` and a scaled defect `<= 2e-2`.
    fn default() -> Self {
        SearchSettings {
            tf_seeds_s: vec![5.0, 8.0, 12.0, 18.0, 26.0, 36.0],
            coarse_nodes: 40,
            refine: 3,
            default_multistart: true,
            max_iter: 400,
            max_violation: 1e-5,
            check_substeps: 24,
            check_rel: 5e-3,
            check_abs_w: 0.2,
            check_defect: 2e-2,
        }
    }
}

/// An accurate re-integration of a cycle's controls from its node states.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reintegration {
    /// Average net power `E_sp / t_f` from the accurate integration, W.
    pub avg_net_power_w: f64,
    /// The transcription's average net power, W.
    pub reported_w: f64,
    /// Largest scaled defect `|x_{k+1} - F_fine(x_k, u_k)|` over the intervals.
    pub max_defect: f64,
}

impl Reintegration {
    /// Whether the re-integration agrees with the transcription within the settings.
    pub fn agrees(&self, set: &SearchSettings) -> bool {
        let tol = (set.check_rel * self.reported_w.abs()).max(set.check_abs_w);
        self.avg_net_power_w.is_finite()
            && (self.avg_net_power_w - self.reported_w).abs() <= tol
            && self.max_defect <= set.check_defect
    }
}

/// Re-integrate each interval of `sol` from its node state with `substeps` RK4 steps
/// (eq. 34 with a fine step) under its control; the energies summed over the intervals give
/// the accurate `E_sp / t_f`, the end states the defects.
pub fn reintegrate(problem: &CycleProblem, sol: &CycleSolution, substeps: usize) -> Reintegration {
    let m = sol.controls.len();
    let bad = Reintegration {
        avg_net_power_w: f64::NAN,
        reported_w: sol.avg_net_power_w,
        max_defect: f64::INFINITY,
    };
    if m == 0 || sol.states.len() != m + 1 || (sol.tf_s.is_nan() || sol.tf_s <= 0.0) {
        return bad;
    }
    let dt = sol.tf_s / m as f64;
    let mut e_sp = 0.0;
    let mut defect = 0.0f64;
    for k in 0..m {
        let (xn, e) = integrate_interval_f64(
            &problem.model,
            &sol.states[k],
            &sol.controls[k],
            dt,
            substeps.max(1),
            problem.sun_dir,
            problem.i1_w,
        );
        e_sp += e.sun_j - e.thrust_j;
        let a = xn.to_array();
        let b = sol.states[k + 1].to_array();
        for q in 0..6 {
            defect = defect.max((a[q] - b[q]).abs() / STATE_SCALE[q]);
        }
    }
    let avg = e_sp / sol.tf_s;
    if !avg.is_finite() || !defect.is_finite() {
        return bad;
    }
    Reintegration {
        avg_net_power_w: avg,
        reported_w: sol.avg_net_power_w,
        max_defect: defect,
    }
}

/// One candidate the search solved.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// Where it came from (seed, warm start, default multistart).
    pub label: String,
    /// Solver outcome.
    pub status: SolveStatus,
    /// Average net power, W.
    pub avg_net_power_w: f64,
    /// Cycle time, s.
    pub tf_s: f64,
    /// Turn sign.
    pub turn_sign: f64,
    /// Feasible and confirmed by the re-integration.
    pub valid: bool,
}

/// The result of [`search_cycle`].
#[derive(Clone, Debug)]
pub struct SearchOutcome {
    /// The best valid cycle (None when no candidate was valid).
    pub best: Option<CycleSolution>,
    /// Its label.
    pub best_label: String,
    /// Its re-integration.
    pub check: Option<Reintegration>,
    /// Every candidate solved at the problem's own `M`.
    pub candidates: Vec<Candidate>,
    /// Candidates rejected by the re-integration although feasible (exploits of the RK4).
    pub rejected_exploits: usize,
}

/// The starts for a cycle time `tf_s`: a circle at speed `v_mps` whose bank closes one turn in
/// `t_f` (`tan mu = 2 pi V / (g t_f)`; speed lowered when the bank would pass 85 % of the
/// limit).
fn start_for_tf(
    problem: &CycleProblem,
    tf_s: f64,
    v_mps: f64,
    h_above_m: f64,
    tilt_m: f64,
) -> Start {
    let g = problem.model.g_mps2;
    let a = &problem.model.aircraft;
    let o = &problem.ocp;
    let bank_cap = 0.85 * a.bank_max_rad;
    let mut v = v_mps;
    let mut bank = (TAU * v / (g * tf_s)).atan();
    if bank > bank_cap {
        bank = bank_cap;
        v = (tf_s * g * bank.tan() / TAU).max(o.v_min_mps * 1.05);
    }
    let bank = bank.max(3f64.to_radians());
    let h_low = o.h_min_m + 0.5 * a.wing_span_m * bank.sin() + 1.0;
    Start {
        label: String::new(),
        turn_sign: 1.0,
        v_mps: v,
        bank_rad: bank,
        h_mid_m: h_low + h_above_m + tilt_m,
        tilt_m,
    }
}

/// The seed circles of [`search_cycle`] (see the module docs), labelled.
pub fn seeds(problem: &CycleProblem, set: &SearchSettings) -> Vec<Start> {
    let o = &problem.ocp;
    let vw = problem.model.wind.profile.v_ref_mps();
    let v0 = (guess::v_min_power_mps(problem) * 1.25)
        .max(o.v_min_mps * 1.3)
        .min(o.v_max_mps * 0.8);
    let tilt = (0.6 * vw * v0 / problem.model.g_mps2).clamp(1.0, 25.0);
    let mut tfs: Vec<f64> = set
        .tf_seeds_s
        .iter()
        .map(|t| t.clamp(o.tf_min_s, o.tf_max_s))
        .filter(|t| t.is_finite())
        .collect();
    tfs.sort_by(f64::total_cmp);
    tfs.dedup_by(|a, b| (*a - *b).abs() < 0.5);
    let mut out = Vec::new();
    for &tf in &tfs {
        for s in [1.0, -1.0] {
            let shapes = [
                ("low", start_for_tf(problem, tf, v0, 0.0, tilt)),
                (
                    "high",
                    start_for_tf(problem, tf, 1.25 * v0, 6.0, (1.4 * tilt).min(30.0)),
                ),
            ];
            for (name, mut st) in shapes {
                st.turn_sign = s;
                st.label = format!("t_f {tf:.0} s {name} {}", if s > 0.0 { "+" } else { "-" });
                out.push(st);
            }
        }
    }
    out
}

/// A seed circle as a (not converged) solution, so that [`solve_cycle`] can start from it.
fn seed_solution(problem: &CycleProblem, st: &Start) -> CycleSolution {
    let tr = Transcription::new(problem, st.turn_sign);
    let z = guess::circle(&tr, st);
    point_solution(&tr, &z)
}

fn point_solution(tr: &Transcription, z: &[f64]) -> CycleSolution {
    let m = tr.m;
    let tf = z[tr.itf()];
    CycleSolution {
        status: SolveStatus::MaxIterations,
        converged: false,
        tf_s: tf,
        t_s: (0..=m).map(|k| tf * k as f64 / m as f64).collect(),
        states: (0..=m).map(|k| tr.state(z, k)).collect(),
        controls: (0..m).map(|k| tr.control(z, k)).collect(),
        energy: Default::default(),
        energy_closure_j: 0.0,
        avg_net_power_w: f64::NAN,
        p_thrust_max_w: 0.0,
        min_clearance_m: 0.0,
        h_min_m: tr.problem.ocp.h_min_m,
        iterations: 0,
        solve_ms: 0.0,
        qp_ms: 0.0,
        qps: 0,
        qp_iterations: 0,
        kkt_residual: f64::INFINITY,
        feas_residual: f64::INFINITY,
        turn_sign: tr.turn_sign,
        substeps: tr.substeps,
        starts: Vec::new(),
        multipliers: Multipliers::default(),
    }
}

/// SQP settings of the search's single solves: one start, one thread, the Hessian every
/// iteration (a warm start from a seed has no multipliers worth lagging).
fn single(set: &SearchSettings) -> SqpSettings {
    SqpSettings {
        max_iter: set.max_iter,
        multistart: false,
        threads: 1,
        hessian_every: 1,
        ..SqpSettings::default()
    }
}

/// Feasible (violation and clearance) and finite.
fn feasible(sol: &CycleSolution, set: &SearchSettings) -> bool {
    sol.avg_net_power_w.is_finite()
        && sol.feas_residual <= set.max_violation
        && sol.min_clearance_m >= sol.h_min_m - 1e-3
        && sol.tf_s.is_finite()
}

/// Solve `problem` from `warm` (one start) and check the result: `Ok(None)` when the solve
/// ends infeasible, `Ok(Some((solution, check)))` otherwise (`check.agrees` tells whether the
/// re-integration confirms it).
pub fn solve_from(
    problem: &CycleProblem,
    warm: &CycleSolution,
    set: &SearchSettings,
) -> Result<Option<(CycleSolution, Reintegration)>, OptimError> {
    let sol = solve_cycle(problem, &single(set), Some(warm))?;
    if !feasible(&sol, set) {
        return Ok(None);
    }
    let chk = reintegrate(problem, &sol, set.check_substeps);
    Ok(Some((sol, chk)))
}

/// The problem with another node count (the coarse copy of the search).
fn with_nodes(problem: &CycleProblem, nodes: usize) -> CycleProblem {
    let mut p = problem.clone();
    p.ocp.nodes = nodes;
    p
}

/// The exhaustive search of one problem (module docs): seeds on a coarse copy, the best
/// distinct ones refined at the problem's `M`, the caller's `warm` starts (any node count,
/// e.g. neighbouring conditions' best cycles) and the default multistart; returns the best
/// cycle that is feasible and confirmed by an accurate re-integration. Sequential (one
/// thread); run several problems in parallel for throughput.
pub fn search_cycle(
    problem: &CycleProblem,
    warm: &[&CycleSolution],
    set: &SearchSettings,
) -> Result<SearchOutcome, OptimError> {
    let m = problem.ocp.nodes;
    let coarse_m = set.coarse_nodes.clamp(8, m.max(8));
    let coarse = with_nodes(problem, coarse_m);
    let mut coarse_found: Vec<(String, CycleSolution)> = Vec::new();
    for st in seeds(problem, set) {
        let seed = seed_solution(&coarse, &st);
        if let Some((sol, chk)) = solve_from(&coarse, &seed, set)? {
            // At the coarse M only feasibility matters; the refined cycle is checked.
            if coarse_m < m || chk.agrees(set) {
                coarse_found.push((st.label.clone(), sol));
            }
        }
    }
    coarse_found.sort_by(|a, b| b.1.avg_net_power_w.total_cmp(&a.1.avg_net_power_w));
    // Distinct basins: another turn sense or a t_f more than 10 % away.
    let mut picked: Vec<(String, CycleSolution)> = Vec::new();
    for (label, sol) in coarse_found {
        let distinct = picked
            .iter()
            .all(|(_, p)| p.turn_sign != sol.turn_sign || (p.tf_s - sol.tf_s).abs() > 0.1 * p.tf_s);
        if distinct {
            picked.push((label, sol));
        }
        if picked.len() >= set.refine.max(1) {
            break;
        }
    }
    let mut out = SearchOutcome {
        best: None,
        best_label: String::new(),
        check: None,
        candidates: Vec::new(),
        rejected_exploits: 0,
    };
    let mut consider = |label: String, found: Option<(CycleSolution, Reintegration)>| {
        let Some((sol, chk)) = found else { return };
        let valid = chk.agrees(set);
        if !valid {
            out.rejected_exploits += 1;
        }
        out.candidates.push(Candidate {
            label: label.clone(),
            status: sol.status,
            avg_net_power_w: sol.avg_net_power_w,
            tf_s: sol.tf_s,
            turn_sign: sol.turn_sign,
            valid,
        });
        let better = out
            .best
            .as_ref()
            .is_none_or(|b| sol.avg_net_power_w > b.avg_net_power_w);
        if valid && better {
            out.best = Some(sol);
            out.best_label = label;
            out.check = Some(chk);
        }
    };
    for (label, sol) in &picked {
        if coarse_m == m {
            let chk = reintegrate(problem, sol, set.check_substeps);
            consider(label.clone(), Some((sol.clone(), chk)));
        } else {
            consider(format!("{label} refined"), solve_from(problem, sol, set)?);
        }
    }
    for (i, w) in warm.iter().enumerate() {
        consider(format!("warm {i}"), solve_from(problem, w, set)?);
    }
    if set.default_multistart {
        let sqp = SqpSettings {
            max_iter: set.max_iter,
            threads: 1,
            ..SqpSettings::default()
        };
        let sol = solve_cycle(problem, &sqp, None)?;
        if feasible(&sol, set) {
            let chk = reintegrate(problem, &sol, set.check_substeps);
            consider("default multistart".into(), Some((sol, chk)));
        }
    }
    Ok(out)
}

/// The continuation between neighbouring problems (module docs). `best[i]` is problem `i`'s
/// best cycle so far (updated in place), `neighbours[i]` its neighbours: an index and the
/// symmetry ([`super::symmetry`]) that carries that neighbour's cycle toward problem `i`'s
/// conditions. Each round re-solves every problem warm from every neighbour's best of the
/// previous round, mapped (in parallel on the current rayon pool) and keeps a valid cycle better by more than
/// `max(0.01 W, 1e-4 |P|)`; rounds repeat until none improves or `max_rounds`. `tick` is
/// called once per problem per round. Returns the number of improvements.
pub fn continuation(
    problems: &[CycleProblem],
    neighbours: &[Vec<(usize, Symmetry)>],
    best: &mut [Option<CycleSolution>],
    set: &SearchSettings,
    max_rounds: usize,
    tick: &(dyn Fn() + Sync),
) -> usize {
    use rayon::prelude::*;
    let mut improved_total = 0;
    for _ in 0..max_rounds {
        let snapshot: Vec<Option<CycleSolution>> = best.to_vec();
        let updates: Vec<Option<CycleSolution>> = (0..problems.len())
            .into_par_iter()
            .map(|i| {
                let mut mine = snapshot.get(i).cloned().flatten();
                let Some(nb) = neighbours.get(i) else {
                    tick();
                    return None;
                };
                let mut changed = false;
                for &(j, sym) in nb {
                    let Some(Some(w)) = snapshot.get(j) else {
                        continue;
                    };
                    let (w, _) = sym.cycle(w);
                    let Ok(Some((sol, chk))) = solve_from(&problems[i], &w, set) else {
                        continue;
                    };
                    let margin = |b: &CycleSolution| {
                        b.avg_net_power_w + (1e-4 * b.avg_net_power_w.abs()).max(0.01)
                    };
                    if chk.agrees(set)
                        && mine
                            .as_ref()
                            .is_none_or(|b| sol.avg_net_power_w > margin(b))
                    {
                        mine = Some(sol);
                        changed = true;
                    }
                }
                tick();
                if changed {
                    mine
                } else {
                    None
                }
            })
            .collect();
        let mut n = 0;
        for (i, u) in updates.into_iter().enumerate() {
            if let Some(s) = u {
                if let Some(slot) = best.get_mut(i) {
                    *slot = Some(s);
                    n += 1;
                }
            }
        }
        improved_total += n;
        if n == 0 {
            break;
        }
    }
    improved_total
}
