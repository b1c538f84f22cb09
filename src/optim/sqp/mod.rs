//! The SQP solver over Clarabel.
//!
//! At an iterate `z` (scaled `zeta = z / D`) with multipliers `(y, lambda)` the QP
//!
//! $$ \min_d \tfrac12 d^T (H + \delta I) d + \nabla f^T d \quad
//!    c + J_c d = 0,\; g + J_g d \ge 0,\; lb \le z + D d \le ub $$
//!
//! is solved by Clarabel. `f` is the objective: the negated cycle-average net power
//! `E_sp / t_f` in units of 10 W (default) or eq. 32's negated `E_sp` in units of 100 J,
//! plus the thrust regularisation and the smoothness penalty; `c` the RK4 defects (eq. 34),
//! the periodicity rows (eq. 35) and the invariance rows; `g` the loiter and clearance rows
//! (eq. 36). The parts:
//!
//! - [`workspace`]: the QP's fixed sparsity ([`Workspace`], kept per thread between runs of
//!   one shape) and its values `A`, `b`, `q` at an iterate;
//! - [`hessian`]: `H`, the Lagrangian's stage-wise curvature made positive semidefinite by
//!   eigenvalue clipping, `t_f` apart, and its self-scaling;
//! - [`qp`]: Clarabel's set-up and solve, and the elastic QP used when the linearised
//!   constraints are inconsistent;
//! - [`line_search`]: the filter, the backtracking and the extrapolated steps;
//! - here: the iteration, the multiplier update, the proximal term and the termination test.
//!
//! One iteration: evaluate the rows and their exact first derivatives (forward-mode dual
//! numbers through RK4 and eq. 7), assemble the QP in the [`Workspace`]'s fixed pattern with
//! the convexified Hessian of [`hessian`] (scaled by the last step's secant), solve it
//! ([`qp`]; the elastic QP when Clarabel finds it primal infeasible; a larger proximal term
//! and a refined, fresh solver when it fails otherwise), test for termination, search along
//! the step ([`line_search`]), move the multipliers by the step's share `alpha` of the QP's
//! duals, and adapt the proximal term `delta` (a quarter after a full step, ten times after
//! one shorter than 0.2). A warm-started run recomputes the second derivatives only every
//! [`SqpSettings::hessian_every`] iterations and combines them with the current multipliers
//! in between. When the line search finds nothing, the filter is cleared (when it holds
//! entries), else `delta` raised (while below 1e3), else the run ends as a line-search failure.
//!
//! Termination (all in scaled variables and rows): constraint violation `<= tol_feas`,
//! and the Lagrangian stationarity `|grad f + J^T mult|_inf` and the complementarity
//! `max |lambda_i g_i|`, both divided by `s_d = min(10, max(1, |mult|_inf / 100))`,
//! `<= tol_kkt` (IPOPT scales by the mean multiplier, uncapped; the cap keeps exploding
//! multipliers at a degenerate point from passing the test).
//!
//! The QPs are solved without iterative refinement of Clarabel's KKT solves (see
//! [`qp::qp_settings`]); after a QP that does not solve, the run refines from then on.
//!
//! Each iteration is reported as a `tracing` event at level TRACE (target
//! `dynsoar::optim::sqp`): with the `dynsoar` binary, `RUST_LOG=dynsoar::optim::sqp=trace`.

#![allow(clippy::needless_range_loop)]

mod hessian;
mod line_search;
mod qp;
mod workspace;

use super::transcription::{stage_lagrangian_hess, StageCurvature, StageEval, Transcription};
use super::{Multipliers, OptimError, SolveStatus, SqpSettings};
use clarabel::solver::{DefaultSolver, SolverStatus};
use hessian::{p_values, quad_form_upper, scale_p, self_scale, HessForm, Secant};
use line_search::{cosine, l1_violation, line_search, Current, Filter, Outcome};
use qp::{lagrangian_grad, solve_cached, solve_elastic, QpStats};
use std::cell::Cell;
use std::time::Instant;
use workspace::Workspace;
use workspace::{grad_q, qp_a_b};

/// Largest dual scaling of the KKT test (see the module doc).
const S_D_MAX: f64 = 10.0;

thread_local! {
    /// The QP structure of this thread's last run, for the next run of the same shape.
    static WORKSPACE: Cell<Option<Workspace>> = const { Cell::new(None) };
}

/// Raw result of one SQP run.
#[derive(Clone, Debug)]
pub struct SqpResult {
    /// Final point (physical units).
    pub z: Vec<f64>,
    /// Outcome.
    pub status: SolveStatus,
    /// Iterations.
    pub iterations: usize,
    /// Time in Clarabel, ms.
    pub qp_ms: f64,
    /// QPs solved (the line search's correction QPs included).
    pub qps: usize,
    /// Interior-point iterations over those QPs.
    pub qp_iterations: usize,
    /// Time in function and derivative evaluation, ms.
    pub eval_ms: f64,
    /// Wall time of the whole run, ms.
    pub total_ms: f64,
    /// Final stationarity residual.
    pub kkt: f64,
    /// Final violation.
    pub feas: f64,
    /// Final multipliers.
    pub mult: Multipliers,
}

/// Everything evaluated at one iterate.
struct Point {
    f: f64,
    c: Vec<f64>,
    g: Vec<f64>,
    stages: Vec<StageEval>,
}

/// Values, first derivatives and stage Lagrangian Hessians at `z` with the defect
/// multipliers `y`. The stages' second derivatives come from `curv` (computed at an earlier
/// iterate: a lagged Hessian, combined with the current multipliers) unless `refresh`, when
/// they are computed here and kept; first derivatives are always current.
fn evaluate(
    tr: &Transcription,
    z: &[f64],
    y: &[f64],
    curv: &mut Vec<StageCurvature>,
    refresh: bool,
) -> Point {
    let refresh = refresh || curv.len() != tr.m;
    if refresh {
        curv.clear();
    }
    let mut stages = Vec::with_capacity(tr.m);
    for k in 0..tr.m {
        let w = tr.stage_vars(z, k);
        let yk: [f64; 6] = std::array::from_fn(|i| y.get(6 * k + i).copied().unwrap_or(0.0));
        let mut ev = if refresh {
            let (ev, c) = tr.stage_curvature_fd(&w);
            curv.push(c);
            ev
        } else {
            tr.stage_jac(&w)
        };
        ev.hess = Some(stage_lagrangian_hess(&curv[k], &yk));
        stages.push(ev);
    }
    let xe: Vec<[f64; 6]> = stages.iter().map(|s| s.x_end).collect();
    let (c, g) = tr.rows_from_stages(z, &xe);
    let f = stages.iter().map(|s| s.obj).sum::<f64>() + tr.rate_penalty(z);
    Point { f, c, g, stages }
}

fn clamp_to_bounds(tr: &Transcription, z: &mut [f64]) {
    for j in 0..tr.n() {
        if !z[j].is_finite() {
            z[j] = if tr.lb[j].is_finite() { tr.lb[j] } else { 0.0 };
        }
        z[j] = z[j].clamp(tr.lb[j], tr.ub[j]);
    }
}

/// Run the SQP from `z0` (physical units), with the multipliers `warm_mult` of an earlier
/// solution when they fit (a warm start: also the lagged Hessian of
/// [`SqpSettings::hessian_every`]).
///
/// The QP's structure ([`Workspace`]) is kept per thread and reused by the next run of the
/// same shape.
pub fn solve(
    tr: &Transcription,
    z0: Vec<f64>,
    warm_mult: Option<&Multipliers>,
    set: &SqpSettings,
) -> Result<SqpResult, OptimError> {
    let ws = WORKSPACE
        .with(Cell::take)
        .filter(|w| w.fits(tr))
        .unwrap_or_else(|| Workspace::new(tr));
    let r = run(&ws, tr, z0, warm_mult, set);
    WORKSPACE.with(|c| c.set(Some(ws)));
    r
}

/// [`solve`] in the workspace `ws` (of `tr`'s shape).
fn run(
    ws: &Workspace,
    tr: &Transcription,
    z0: Vec<f64>,
    warm_mult: Option<&Multipliers>,
    set: &SqpSettings,
) -> Result<SqpResult, OptimError> {
    let t_run = Instant::now();
    let n = tr.n();
    if z0.len() != n {
        return Err(OptimError::Dimension(format!(
            "initial point has {} entries, expected {n}",
            z0.len()
        )));
    }
    let mut z = z0;
    clamp_to_bounds(tr, &mut z);
    let ne = tr.n_eq();
    let ni = tr.n_ineq();
    let mut y = vec![0.0; ne];
    let mut lam = vec![0.0; ni];
    let mut mult = Multipliers {
        eq: vec![0.0; ne],
        ineq: vec![0.0; ni],
        lower: vec![0.0; n],
        upper: vec![0.0; n],
    };
    if let Some(w) = warm_mult {
        if w.eq.len() == ne && w.ineq.len() == ni {
            y.clone_from(&w.eq);
            lam.clone_from(&w.ineq);
            mult = w.clone();
        }
    }
    let lay = &ws.lay;

    let trace = tracing::enabled!(tracing::Level::TRACE);
    let mut stats = QpStats::default();
    let mut eval_ms = 0.0;
    let te = Instant::now();
    // The lagged Hessian only for warm starts (see `SqpSettings::hessian_every`).
    let lag = warm_mult.is_some();
    let mut curv: Vec<StageCurvature> = Vec::new();
    let mut curv_age = 0usize;
    let hessian_every = set.hessian_every.max(1);
    let mut pt = evaluate(tr, &z, &y, &mut curv, true);
    eval_ms += te.elapsed().as_secs_f64() * 1e3;
    let mut nu = 1.0f64;
    let mut delta = 1e-4f64;
    let mut prev_d = vec![0.0; n];
    let mut prev_full = false;
    let mut was_feas_first = false;
    let mut secant: Option<Secant> = None;
    let rate_entries = ws.rate_entries;
    let mut cached: Option<DefaultSolver<f64>> = None;
    let mut refine = false;
    let theta0 = l1_violation(&pt.c, &pt.g);
    let mut filter = Filter::new(theta0);

    let mut status = SolveStatus::MaxIterations;
    let mut kkt = f64::INFINITY;
    let mut feas;
    let mut iterations = 0;

    for it in 0..set.max_iter {
        iterations = it;
        if let Some(dl) = set.deadline {
            if Instant::now() >= dl {
                status = SolveStatus::TimeLimit;
                break;
            }
        }
        let q = grad_q(tr, &z, &pt);
        let (a_vals, b) = qp_a_b(tr, lay, &z, &pt);
        let a_mat = ws.a_pat.matrix(&a_vals);
        // Solve the QP; on failure raise the proximal term and retry.
        let mut sol = None;
        let mut last_status = SolverStatus::Unsolved;
        let mut elastic = false;
        let mut last_p: Vec<f64> = Vec::new();
        // Self-scaling (Oren-Luenberger) of the convexified Hessian from the last step's
        // secant: B s against the change of the Lagrangian's gradient along s.
        let mut hscale = 1.0f64;
        if let Some((s_prev, zq_prev, g_prev, sbs)) = secant.as_ref() {
            let g_new = lagrangian_grad(&q, &a_mat, zq_prev);
            let sy: f64 = (0..n).map(|j| s_prev[j] * (g_new[j] - g_prev[j])).sum();
            // Not while feasibility first holds: there the step should not grow.
            hscale = self_scale(sy, *sbs, was_feas_first);
            if trace {
                tracing::trace!("   secant: s'y {sy:.3e} s'Bs {sbs:.3e} scale {hscale:.3}");
            }
        }
        for _attempt in 0..4 {
            let mut p_vals = p_values(tr, &z, &pt, &lam, delta, HessForm::Convex);
            if hscale < 1.0 {
                scale_p(&mut p_vals, n, rate_entries, delta, hscale);
            }
            let p_mat = ws.p_pat.matrix(&p_vals);
            last_p = p_vals;
            let tq = Instant::now();
            let r = if elastic {
                let nu_e = (10.0 * nu).max(100.0);
                solve_elastic(&p_mat, &q, &a_mat, &b, ne, ni, nu_e, set.deadline)
            } else {
                solve_cached(
                    &mut cached,
                    &p_mat,
                    &q,
                    &a_mat,
                    &b,
                    &ws.cones,
                    set.deadline,
                    refine,
                    trace,
                )
            };
            stats.qp_ms += tq.elapsed().as_secs_f64() * 1e3;
            let (st, x, zz, its) = r?;
            stats.qps += 1;
            stats.qp_iterations += its as usize;
            last_status = st;
            match last_status {
                SolverStatus::Solved | SolverStatus::AlmostSolved => {
                    sol = Some((x, zz));
                    break;
                }
                SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                    elastic = true;
                }
                SolverStatus::MaxTime => break,
                _ if cached.is_some() && !refine => {
                    // Refine the KKT solves from here on, in a fresh solver.
                    if trace {
                        tracing::trace!(
                            "   qp {last_status:?} without refinement: refined from now on"
                        );
                    }
                    refine = true;
                    cached = None;
                }
                _ if cached.is_some() => {
                    // The cached solver keeps the equilibration of its first QP; after a
                    // large step that scaling can stall it (one interior-point iteration):
                    // set up a fresh one before regularising more.
                    if trace {
                        tracing::trace!("   qp {last_status:?} with the cached solver: new set-up");
                    }
                    cached = None;
                }
                _ => {
                    refine = true;
                    delta = (delta * 10.0).max(1e-3);
                }
            }
        }
        let Some((d, zq)) = sol else {
            status = match last_status {
                SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                    SolveStatus::Infeasible
                }
                SolverStatus::MaxTime => SolveStatus::TimeLimit,
                _ => SolveStatus::LineSearchFailed,
            };
            break;
        };
        // Multipliers of the QP.
        let y_new = zq[..ne].to_vec();
        let lam_new = zq[ne..ne + ni].to_vec();
        let mut upper = vec![0.0; n];
        let mut lower = vec![0.0; n];
        let mut r = ne + ni;
        for &j in &lay.bound_up {
            upper[j] = zq[r];
            r += 1;
        }
        for &j in &lay.bound_lo {
            lower[j] = zq[r];
            r += 1;
        }
        // KKT residuals at z with the QP multipliers: stationarity q + A^T zq.
        let stat = lagrangian_grad(&q, &a_mat, &zq);
        let stat_inf = stat.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if trace {
            let (jm, _) = stat.iter().enumerate().fold((0, 0.0f64), |a, (j, v)| {
                if v.abs() > a.1 {
                    (j, v.abs())
                } else {
                    a
                }
            });
            let (jd, _) = d.iter().enumerate().fold((0, 0.0f64), |a, (j, v)| {
                if v.abs() > a.1 {
                    (j, v.abs())
                } else {
                    a
                }
            });
            let (jz, vz) = zq.iter().enumerate().fold((0, 0.0f64), |a, (j, v)| {
                if v.abs() > a.1 {
                    (j, v.abs())
                } else {
                    a
                }
            });
            tracing::trace!("   max mult row {jz} ({vz:.3e}) of ne {ne} ni {ni}");
            let (kh, hmin) = (0..=tr.m).fold((0, f64::INFINITY), |a, k| {
                let h = z[tr.ix(k) + 3];
                if h < a.1 {
                    (k, h)
                } else {
                    a
                }
            });
            let gmin = pt.g.iter().copied().fold(f64::INFINITY, f64::min);
            tracing::trace!(
                "   lowest node {kh} at h {hmin:.3} m (V {:.2}, gamma {:.3}), min ineq row {gmin:.2e}, t_f {:.2}",
                z[tr.ix(kh)],
                z[tr.ix(kh) + 2],
                z[tr.itf()]
            );
            tracing::trace!(
                "   max stat at var {} (k {} j {}), max step at var {} (k {} j {})",
                jm,
                jm / 9,
                jm % 9,
                jd,
                jd / 9,
                jd % 9
            );
        }
        let mut comp = 0.0f64;
        for (i, bi) in b.iter().enumerate().skip(ne) {
            comp = comp.max((zq[i] * bi).abs());
        }
        feas = tr.violation(&z, &pt.c, &pt.g);
        // IPOPT-style scaling of the dual residuals by the multipliers' size.
        let mult_inf = zq.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        // Capped at 10: multipliers past 1e3 mean a degenerate point, not a looser test
        // (uncapped, multipliers of 3e6 at a stalled no-wind night iterate "converged" with
        // the stationarity at 9e-2).
        let s_d = (mult_inf / 100.0).clamp(1.0, S_D_MAX);
        kkt = (stat_inf / s_d).max(comp / s_d);
        let step_inf = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if feas <= set.tol_feas && kkt <= set.tol_kkt {
            mult = Multipliers {
                eq: y_new,
                ineq: lam_new,
                lower,
                upper,
            };
            status = SolveStatus::Converged;
            break;
        }
        // The l1 penalty: sets the elastic QP's slack price.
        let mmax = y_new
            .iter()
            .chain(lam_new.iter())
            .fold(0.0f64, |m, v| m.max(v.abs()));
        nu = nu.max(1.1 * mmax + 1e-3);
        let viol = l1_violation(&pt.c, &pt.g);
        let te = Instant::now();
        let gd = q.iter().zip(&d).map(|(a, b)| a * b).sum::<f64>();
        let feas_first = kkt <= set.tol_kkt && feas > set.tol_feas;
        was_feas_first = feas_first;
        let cur = Current {
            z: &z,
            f0: pt.f,
            viol,
            gd,
            feas_first,
            prev_full,
            prev_d: &prev_d,
            last_p: &last_p,
        };
        let Outcome {
            accepted,
            alpha,
            soc_len,
        } = line_search(tr, ws, &cur, &d, &mut filter, &mut cached, &mut stats);
        eval_ms += te.elapsed().as_secs_f64() * 1e3;
        if trace {
            tracing::trace!(
                "   cos(d, d_prev) {:.3}, corrected extrapolation x{soc_len} ({} QPs so far)",
                cosine(&d, &prev_d),
                stats.soc_qps
            );
            tracing::trace!(
                "it {it:3} f {:+.6} viol {:.2e} kkt {:.2e} (stat {:.2e} comp {:.2e}) |d| {:.2e} alpha {:.3e} delta {:.1e} nu {:.2e}",
                pt.f, feas, kkt, stat_inf, comp, step_inf, alpha, delta, nu
            );
        }
        prev_d.clone_from(&d);
        secant = None;
        if let (Some(zt), false) = (accepted.as_ref(), last_p.is_empty()) {
            // The step actually taken (a corrected extrapolation is not a multiple of `d`),
            // against the Hessian of the last QP.
            let s_step: Vec<f64> = (0..n).map(|j| (zt[j] - z[j]) / tr.scale[j]).collect();
            let sbs = quad_form_upper(&ws.p_pat.matrix(&last_p), &s_step);
            secant = Some((s_step, zq.clone(), stat.clone(), sbs));
        }
        prev_full = accepted.is_some() && alpha >= 1.0;
        let Some(zt) = accepted else {
            if step_inf < 1e-10 && feas <= set.tol_feas * 10.0 {
                // Nothing left to gain; stationary within the QP's accuracy.
                mult = Multipliers {
                    eq: y_new,
                    ineq: lam_new,
                    lower,
                    upper,
                };
                status = SolveStatus::LineSearchFailed;
                break;
            }
            if !filter.is_empty() {
                // The filter may block progress that the current step makes: reset it.
                filter.clear();
                continue;
            }
            if delta < 1e3 {
                delta = (delta * 100.0).max(1e-2);
                continue;
            }
            if feas <= set.tol_feas && kkt <= 10.0 * set.tol_kkt {
                // No descent left at a feasible point that is close to KKT: report the
                // residuals honestly as a line-search failure, but keep the multipliers.
                mult = Multipliers {
                    eq: y_new,
                    ineq: lam_new,
                    lower,
                    upper,
                };
            }
            status = SolveStatus::LineSearchFailed;
            break;
        };
        z = zt;
        // Multipliers: the step's share of the QP duals.
        for (a, b) in y.iter_mut().zip(&y_new) {
            *a += alpha * (b - *a);
        }
        for (a, b) in lam.iter_mut().zip(&lam_new) {
            *a += alpha * (b - *a);
        }
        mult = Multipliers {
            eq: y.clone(),
            ineq: lam.clone(),
            lower,
            upper,
        };
        delta = if alpha >= 1.0 {
            (delta * 0.25).max(1e-8)
        } else if alpha < 0.2 {
            (delta * 10.0).min(1e4)
        } else {
            delta
        };
        let te = Instant::now();
        // Second derivatives every `hessian_every` iterations, first derivatives every one.
        curv_age += 1;
        let refresh = curv_age >= hessian_every || !lag;
        if refresh {
            curv_age = 0;
        }
        pt = evaluate(tr, &z, &y, &mut curv, refresh);
        eval_ms += te.elapsed().as_secs_f64() * 1e3;
        iterations = it + 1;
    }
    feas = tr.violation(&z, &pt.c, &pt.g);
    Ok(SqpResult {
        z,
        status,
        iterations,
        qp_ms: stats.qp_ms,
        qps: stats.qps,
        qp_iterations: stats.qp_iterations,
        eval_ms,
        total_ms: t_run.elapsed().as_secs_f64() * 1e3,
        kkt,
        feas,
        mult,
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::workspace::{p_layout, qp_layout};
    use super::*;
    use crate::optim::{guess, problem_with_sun, CycleProblem, OcpSettings};
    use crate::physics::dynamics::Aircraft;
    use crate::physics::sun::paper_sun;
    use crate::physics::wind::{WindField, WindProfile};

    /// The paper's dusk case (day 180, 18:00 solar time, 45 deg N, `V_R = 8 m/s`, `p = 0.25`,
    /// `H_R = 20 m`) for the paper glider, with `nodes` intervals.
    fn dusk(nodes: usize) -> CycleProblem {
        let ac = Aircraft::paper();
        let mut ocp = OcpSettings::for_aircraft(&ac);
        ocp.nodes = nodes;
        let wind = WindField::new(WindProfile::PowerLaw {
            v_ref_mps: 8.0,
            h_ref_m: 20.0,
            exponent: 0.25,
        });
        problem_with_sun(ac, wind, &paper_sun(45.0, 180.0, 18.0), 1.0, ocp)
    }

    /// The default circle start with a deterministic perturbation, so that gamma, mu and the
    /// climb rates are not zero.
    fn perturbed_start(p: &CycleProblem, tr: &Transcription) -> Vec<f64> {
        let st = &guess::default_starts(p, false)[0];
        let mut z = guess::circle(tr, st);
        for (j, v) in z.iter_mut().enumerate() {
            *v += 0.05 * tr.scale[j] * ((j as f64) * 1.7).sin();
        }
        z
    }

    /// Every row of the QP's `A` (equalities `dc/dzeta`, inequalities `-dg/dzeta`; not the bounds)
    /// against central differences of the transcription's rows in scaled variables, at a
    /// perturbed circle start of a dusk problem.
    #[test]
    fn qp_matrix_matches_central_differences_of_the_rows() {
        let p = dusk(12);
        let tr = Transcription::new(&p, 1.0);
        let z = perturbed_start(&p, &tr);
        let n = tr.n();
        let (ne, ni) = (tr.n_eq(), tr.n_ineq());
        let lay = qp_layout(&tr);
        let pt = evaluate(&tr, &z, &vec![0.0; ne], &mut Vec::new(), true);
        let (vals, _) = qp_a_b(&tr, &lay, &z, &pt);
        let mut a = vec![vec![0.0; n]; ne + ni];
        for (&(r, c), v) in lay.trip.iter().zip(&vals) {
            if r < ne + ni {
                a[r][c] += v;
            }
        }
        for j in 0..n {
            let h = 1e-6;
            let mut zp = z.clone();
            let mut zm = z.clone();
            zp[j] += h * tr.scale[j];
            zm[j] -= h * tr.scale[j];
            let (cp, gp) = tr.rows(&zp);
            let (cm, gm) = tr.rows(&zm);
            for r in 0..ne {
                let fd = (cp[r] - cm[r]) / (2.0 * h);
                assert!(
                    (fd - a[r][j]).abs() < 1e-5 * (1.0 + fd.abs()),
                    "eq row {r} var {j}: fd {fd} A {}",
                    a[r][j]
                );
            }
            for r in 0..ni {
                let fd = -(gp[r] - gm[r]) / (2.0 * h);
                let av = a[ne + r][j];
                assert!(
                    (fd - av).abs() < 1e-5 * (1.0 + fd.abs()),
                    "ineq row {r} var {j}: fd {fd} A {av}"
                );
            }
        }
    }

    /// The exact Hessian (the stage blocks before the QP clips them) against central
    /// differences of the Lagrangian's gradient `q + A^T (y, lambda)`, at a perturbed circle
    /// with deterministic multipliers.
    /// The midpoint clearance rows get `lambda = 0` here: their cross-node curvature is not
    /// assembled.
    #[test]
    fn exact_hessian_matches_central_differences_of_the_lagrangian_gradient() {
        let p = dusk(8);
        let tr = Transcription::new(&p, 1.0);
        let z = perturbed_start(&p, &tr);
        let n = tr.n();
        let (ne, ni) = (tr.n_eq(), tr.n_ineq());
        let y: Vec<f64> = (0..ne).map(|i| ((i as f64) * 0.9).cos()).collect();
        let mid = ni - 2 * tr.m;
        let lam: Vec<f64> = (0..ni)
            .map(|i| {
                if i < mid {
                    0.5 + ((i as f64) * 1.3).sin().abs()
                } else {
                    0.0
                }
            })
            .collect();
        let lay = qp_layout(&tr);
        let grad_l = |z: &[f64]| {
            let pt = evaluate(&tr, z, &y, &mut Vec::new(), true);
            let mut g = grad_q(&tr, z, &pt);
            let (vals, _) = qp_a_b(&tr, &lay, z, &pt);
            for (&(r, c), v) in lay.trip.iter().zip(&vals) {
                if r < ne {
                    g[c] += v * y[r];
                } else if r < ne + ni {
                    g[c] += v * lam[r - ne];
                }
            }
            g
        };
        let pt = evaluate(&tr, &z, &y, &mut Vec::new(), true);
        let vals = p_values(&tr, &z, &pt, &lam, 0.0, HessForm::Exact);
        let mut hd = vec![vec![0.0; n]; n];
        for (&(r, c), v) in p_layout(&tr).iter().zip(&vals) {
            hd[r][c] += v;
            if r != c {
                hd[c][r] += v;
            }
        }
        let mut worst = 0.0f64;
        for j in 0..n {
            let h = 1e-5;
            let mut zp = z.clone();
            let mut zm = z.clone();
            zp[j] += h * tr.scale[j];
            zm[j] -= h * tr.scale[j];
            let (gp, gm) = (grad_l(&zp), grad_l(&zm));
            for r in 0..n {
                let fd = (gp[r] - gm[r]) / (2.0 * h);
                let err = (fd - hd[r][j]).abs() / (1.0 + fd.abs());
                worst = worst.max(err);
                assert!(err < 1e-4, "H[{r}][{j}]: fd {fd} exact {}", hd[r][j]);
            }
        }
        assert!(worst.is_finite());
    }

    /// A workspace fits the transcriptions of its shape only, and a run in a reused workspace
    /// is the run in a fresh one, bit for bit.
    #[test]
    fn a_workspace_fits_its_shape_and_reuse_changes_nothing() {
        let p = dusk(8);
        let tr = Transcription::new(&p, 1.0);
        let ws = Workspace::new(&tr);
        assert!(ws.fits(&tr));
        assert_eq!(
            ws.lay.n_rows,
            tr.n_eq() + tr.n_ineq() + ws.lay.bound_up.len() + ws.lay.bound_lo.len()
        );
        assert!(
            ws.fits(&Transcription::new(&p, -1.0)),
            "the sense does not change the shape"
        );
        assert!(!ws.fits(&Transcription::new(&dusk(9), 1.0)));
        let mut free = p.clone();
        free.ocp.free_heading = true;
        assert!(!ws.fits(&Transcription::new(&free, 1.0)), "no loiter rows");
        let mut smooth = p.clone();
        smooth.ocp.control_rate_weight_w = 5.0;
        assert!(
            !ws.fits(&Transcription::new(&smooth, 1.0)),
            "smoothness entries in P"
        );

        let set = SqpSettings {
            max_iter: 6,
            ..SqpSettings::default()
        };
        let z0 = perturbed_start(&p, &tr);
        let fresh = run(&Workspace::new(&tr), &tr, z0.clone(), None, &set).unwrap();
        let reused = run(&ws, &tr, z0.clone(), None, &set).unwrap();
        // Through the thread's workspace, twice (the second run reuses the first's).
        let first = solve(&tr, z0.clone(), None, &set).unwrap();
        let second = solve(&tr, z0, None, &set).unwrap();
        for r in [&reused, &first, &second] {
            assert_eq!(r.z, fresh.z);
            assert_eq!(
                (r.iterations, r.qps, r.qp_iterations),
                (fresh.iterations, fresh.qps, fresh.qp_iterations)
            );
        }
    }

    /// The steady level circle of `tr` at airspeed `v` and `t_f = t_f,max`: constant control
    /// (`L cos(mu) = m g`, `T = D`, `tan(mu) = 2 pi V / (g t_f)`), the nodes integrated by the
    /// transcription's own RK4 stage from the origin.
    fn steady_circle(tr: &Transcription, v: f64) -> Vec<f64> {
        use crate::physics::aero::{drag_coefficient, q_s};
        let p = tr.problem;
        let (a, g, rho) = (&p.model.aircraft, p.model.g_mps2, p.model.rho_kg_m3);
        let tf = p.ocp.tf_max_s;
        let mu = (std::f64::consts::TAU * v / (g * tf)).atan();
        let qs = q_s(rho, a.wing_area_m2, v);
        let cl = a.mass_kg * g / (qs * mu.cos());
        let thrust = qs * drag_coefficient(a.cd0, a.k_d, cl);
        let mut z = vec![0.0; tr.n()];
        z[tr.itf()] = tf;
        let mut x = [v, 0.0, 0.0, 20.0, 0.0, 0.0];
        for k in 0..=tr.m {
            z[tr.ix(k)..tr.ix(k) + 6].copy_from_slice(&x);
            if k < tr.m {
                let iu = tr.iu(k);
                z[iu..iu + 3].copy_from_slice(&[tr.turn_sign * mu, cl, thrust]);
                x = tr.stage_generic(&tr.stage_vars(&z, k)).0;
            }
        }
        z
    }

    /// A calm night (no sun, no wind): the best cycle costs the least thrust power. The steady
    /// level circles at the longest `t_f` are feasible points of the transcription (a constant
    /// control makes the RK4 circle close), and the best of them, found by a golden-section
    /// search over `V`, bounds the optimum from above; periodic flight gains a little on
    /// steady flight (fractions of a percent here), not more. The problem is mirror symmetric,
    /// so both turn senses must reach the same cost.
    #[test]
    fn a_calm_night_cycle_converges_to_the_steady_circle_bound_in_both_senses() {
        let ac = Aircraft::paper();
        let mut ocp = OcpSettings::for_aircraft(&ac);
        ocp.nodes = 16;
        ocp.tf_max_s = 12.0;
        let calm = WindField::new(WindProfile::Calm);
        let p = problem_with_sun(ac, calm, &paper_sun(45.0, 180.0, 0.0), 0.0, ocp);
        assert_eq!(p.i1_w, 0.0);
        let tr = Transcription::new(&p, 1.0);

        // The best steady circle: feasible to rounding, its objective from the transcription.
        let cost = |v: f64| {
            let z = steady_circle(&tr, v);
            let (f, c, g) = tr.eval(&z);
            (f, tr.violation(&z, &c, &g))
        };
        let (mut x0, mut x1) = (p.ocp.v_min_mps, 20.0);
        let k = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..100 {
            let (a, b) = (x1 - k * (x1 - x0), x0 + k * (x1 - x0));
            let (fa, va) = cost(a);
            let (fb, vb) = cost(b);
            // Circles that break a bound (C_L above C_Lmax) count as infinitely costly.
            let fa = if va < 1e-12 { fa } else { f64::INFINITY };
            let fb = if vb < 1e-12 { fb } else { f64::INFINITY };
            if fa <= fb {
                x1 = b;
            } else {
                x0 = a;
            }
        }
        let v_circle = 0.5 * (x0 + x1);
        let (f_circle, viol) = cost(v_circle);
        assert!(viol < 1e-11, "steady circle violation {viol}");
        assert!(f_circle > 0.0 && f_circle.is_finite());

        let mut f_sense = Vec::new();
        for s in [1.0, -1.0] {
            let tr = Transcription::new(&p, s);
            let mut st = guess::default_starts(&p, false)[0].clone();
            st.turn_sign = s;
            let z0 = guess::circle(&tr, &st);
            assert!(
                z0[tr.itf()] < p.ocp.tf_max_s - 2.0,
                "start t_f {}",
                z0[tr.itf()]
            );
            let r = solve(&tr, z0, None, &SqpSettings::default()).unwrap();
            assert_eq!(r.status, SolveStatus::Converged, "sense {s}: {r:?}");
            assert!(r.feas <= SqpSettings::default().tol_feas);
            let (f, _, _) = tr.eval(&r.z);
            assert!(
                f <= f_circle * (1.0 + 1e-9) && f >= 0.98 * f_circle,
                "sense {s}: SQP {f} against the steady circle {f_circle} (V {v_circle:.4} m/s)"
            );
            assert!(
                (r.z[tr.itf()] - p.ocp.tf_max_s).abs() < 1e-4,
                "t_f {}",
                r.z[tr.itf()]
            );
            f_sense.push(f);
        }
        assert!(
            (f_sense[0] - f_sense[1]).abs() < 1e-4 * f_sense[0],
            "the senses differ: {f_sense:?}"
        );
    }
}
