//! Step acceptance: a filter line search with extrapolation.
//!
//! A filter (Fletcher-Leyffer, in the simplified form of Waechter-Biegler) on the pair
//! (l1 constraint violation `theta`, objective `f`), with an Armijo condition on the objective
//! when the step is an "f-type" step ([`Filter::accepts`]); it does not suffer the Maratos
//! effect of an l1 merit near the solution. f-type steps need a small current violation
//! (`<= 1e-4 max(1, theta_0)`, Waechter-Biegler's switching condition); no trial point may
//! exceed `1e4 max(1, theta_0)` (IPOPT's value). Other steps need a decrease of `theta` or of
//! `f` by the margins `1e-5 theta` and are recorded in the filter.
//!
//! Feasibility first: when the QP's multipliers already meet the KKT tolerance at an
//! infeasible iterate, a trial point must also lower the violation ([`line_search`]); flat
//! night cycles otherwise trade violation for objective until the iteration limit.
//!
//! Tail acceleration: the clipped Hessian over-states curvature, so near a solution the full
//! steps shrink linearly along a persistent direction. After an accepted full step along a descent direction, steps 2, 4, 8
//! times longer are tried while the objective falls and the violation stays small; when the
//! last step was full too and the new direction is within about 25 deg of it, steps 2 to 16
//! times longer are projected back onto the linearised constraints by one more QP with the
//! same matrices (a unit proximal term and no gradient: a second-order correction).

#![allow(clippy::needless_range_loop)]

use super::hessian::p_diag_start;
use super::qp::QpStats;
use super::workspace::{qp_b, Workspace};
use crate::optim::transcription::Transcription;
use clarabel::solver::{DefaultSolver, IPSolver, SolverStatus};
use std::time::Instant;

/// The filter: `(theta, f)` pairs no trial point may dominate, and the start's violation
/// `theta_0` that sets its limits.
#[derive(Clone, Debug, Default)]
pub(super) struct Filter {
    entries: Vec<(f64, f64)>,
    theta0: f64,
}

impl Filter {
    /// An empty filter for a run that starts at violation `theta0`.
    pub(super) fn new(theta0: f64) -> Filter {
        Filter {
            entries: Vec::new(),
            theta0,
        }
    }

    /// Whether an entry dominates `(theta, f)` (both at least as large).
    pub(super) fn blocks(&self, theta: f64, f: f64) -> bool {
        self.entries.iter().any(|&(th, fv)| theta >= th && f >= fv)
    }

    /// Whether the filter holds no entry.
    pub(super) fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Remove every entry.
    pub(super) fn clear(&mut self) {
        self.entries.clear();
    }

    /// The filter's verdict on a trial point `(f, theta)` from the current `(f0, theta_cur)`
    /// along a step whose directional derivative of `f` is `gd` (`alpha` times the QP's):
    /// Waechter-Biegler's switching rule (an f-type step needs a small violation and a
    /// descent that dominates it, then Armijo), otherwise a sufficient decrease of either
    /// measure, recorded in the filter. The start's violation `theta0` sets the upper limit
    /// `1e4 max(1, theta0)` (IPOPT's) and the switching threshold `1e-4 max(1, theta0)`.
    pub(super) fn accepts(
        &mut self,
        (ft, tht): (f64, f64),
        (f0, viol): (f64, f64),
        gd: f64,
    ) -> bool {
        let theta_max = 1e4 * self.theta0.max(1.0);
        let theta_min = 1e-4 * self.theta0.max(1.0);
        if !(ft.is_finite() && tht.is_finite()) || tht > theta_max {
            return false;
        }
        if self.blocks(tht, ft) {
            return false;
        }
        let f_type = gd < 0.0 && viol <= theta_min && -gd > viol.powf(1.1);
        if f_type {
            ft <= f0 + 1e-4 * gd
        } else {
            let acc = tht <= (1.0 - 1e-5) * viol || ft <= f0 - 1e-5 * viol;
            if acc {
                self.entries.push(((1.0 - 1e-5) * viol, f0 - 1e-5 * viol));
            }
            acc
        }
    }
}

/// Cosine of the angle between two steps (0 when either is zero).
pub(super) fn cosine(a: &[f64], b: &[f64]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na: f64 = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    let nb: f64 = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    if na > 0.0 && nb > 0.0 {
        dot / (na * nb)
    } else {
        0.0
    }
}

/// The l1 violation `theta = sum |c_i| + sum max(0, -g_i)` of scaled rows.
pub(super) fn l1_violation(c: &[f64], g: &[f64]) -> f64 {
    c.iter().map(|v| v.abs()).sum::<f64>() + g.iter().map(|v| (-v).max(0.0)).sum::<f64>()
}

/// Where the SQP stands when it searches along `d`.
pub(super) struct Current<'a> {
    /// The iterate (physical units).
    pub z: &'a [f64],
    /// Its objective.
    pub f0: f64,
    /// Its l1 violation.
    pub viol: f64,
    /// `q^T d`: the objective's directional derivative along the full step.
    pub gd: f64,
    /// The QP's multipliers meet the KKT tolerance but the iterate is infeasible.
    pub feas_first: bool,
    /// The last iteration took a full step.
    pub prev_full: bool,
    /// The last iteration's step (scaled).
    pub prev_d: &'a [f64],
    /// The QP's `P` values of this iteration.
    pub last_p: &'a [f64],
}

/// The line search's outcome: the accepted point (none when every step down to `1e-5` was
/// rejected), the step length taken along `d` and the length of a corrected extrapolation
/// (0 when none was taken).
pub(super) struct Outcome {
    pub accepted: Option<Vec<f64>>,
    pub alpha: f64,
    pub soc_len: f64,
}

/// Backtrack along the scaled step `d` from `cur` by halving from 1 until the filter (and
/// feasibility first) accepts, then try the longer steps of the module doc. The correction
/// QPs use the run's `cached` solver and count in `stats`.
pub(super) fn line_search(
    tr: &Transcription,
    ws: &Workspace,
    cur: &Current<'_>,
    d: &[f64],
    filter: &mut Filter,
    cached: &mut Option<DefaultSolver<f64>>,
    stats: &mut QpStats,
) -> Outcome {
    let n = tr.n();
    let Current {
        z,
        f0,
        viol,
        gd,
        feas_first,
        prev_full,
        prev_d,
        last_p,
    } = *cur;
    let mut alpha = 1.0;
    let mut soc_len = 0.0;
    let mut accepted = None;
    while alpha >= 1e-5 {
        let zt: Vec<f64> = (0..n).map(|j| z[j] + alpha * d[j] * tr.scale[j]).collect();
        let (ft, ct, gt) = tr.eval(&zt);
        let tht = l1_violation(&ct, &gt);
        // Stationary but infeasible: only a step that lowers the violation will do
        // (otherwise flat cycles trade violation for objective without end).
        let ok = (!feas_first || tht <= (1.0 - 1e-5) * viol)
            && filter.accepts((ft, tht), (f0, viol), alpha * gd);
        if ok {
            // Extrapolation: the convexified model over-estimates curvature, so a full
            // step along a persistent direction is often too short; try longer ones
            // while the objective keeps falling and the violation stays small.
            let mut best = (zt, ft, tht);
            if alpha >= 1.0 && gd < 0.0 {
                let mut a2 = 2.0;
                while a2 <= 8.0 {
                    let z2: Vec<f64> = (0..n).map(|j| z[j] + a2 * d[j] * tr.scale[j]).collect();
                    if (0..n).any(|j| z2[j] < tr.lb[j] || z2[j] > tr.ub[j]) {
                        break;
                    }
                    let (f2, c2, g2) = tr.eval(&z2);
                    let th2 = l1_violation(&c2, &g2);
                    if f2.is_finite() && f2 < best.1 && th2 <= best.2.max(viol).max(1e-6) {
                        best = (z2, f2, th2);
                        alpha = a2;
                        a2 *= 2.0;
                    } else {
                        break;
                    }
                }
            }
            // Extrapolation with a second-order correction: in the linearly converging
            // tail (full steps along a persistent direction) a longer step along `d`
            // leaves the constraints' curvature as violation; one more QP with the same
            // matrices (and a unit proximal term) projects it back, and the point is taken
            // when it beats the full step.
            let persistent = cosine(d, prev_d) > 0.9;
            if alpha == 1.0 && prev_full && persistent && gd < 0.0 {
                if let Some(sv) = cached.as_mut() {
                    let mut p_soc = last_p.to_vec();
                    let nd = p_diag_start(p_soc.len(), n, ws.rate_entries);
                    for v in p_soc.iter_mut().skip(nd).take(n) {
                        *v += 1.0;
                    }
                    let p_soc_mat = ws.p_pat.matrix(&p_soc);
                    let zero_q = vec![0.0; n];
                    let mut a2 = 2.0;
                    while a2 <= 16.0 {
                        let z2: Vec<f64> = (0..n)
                            .map(|j| (z[j] + a2 * d[j] * tr.scale[j]).clamp(tr.lb[j], tr.ub[j]))
                            .collect();
                        let (_, c2, g2) = tr.eval(&z2);
                        let b2 = qp_b(tr, &ws.lay, &z2, &c2, &g2);
                        let tq = Instant::now();
                        let up = sv
                            .update_P(&p_soc_mat.nzval)
                            .and_then(|_| sv.update_q(&zero_q))
                            .and_then(|_| sv.update_b(&b2));
                        if up.is_err() {
                            break;
                        }
                        sv.solve();
                        stats.qp_ms += tq.elapsed().as_secs_f64() * 1e3;
                        stats.soc_qps += 1;
                        stats.qps += 1;
                        stats.qp_iterations += sv.info.iterations as usize;
                        if !matches!(
                            sv.solution.status,
                            SolverStatus::Solved | SolverStatus::AlmostSolved
                        ) {
                            break;
                        }
                        let z3: Vec<f64> = (0..n)
                            .map(|j| {
                                (z2[j] + sv.solution.x[j] * tr.scale[j]).clamp(tr.lb[j], tr.ub[j])
                            })
                            .collect();
                        let (f3, c3, g3) = tr.eval(&z3);
                        let th3 = l1_violation(&c3, &g3);
                        let filt_ok = !filter.blocks(th3, f3);
                        if f3.is_finite()
                            && f3 < best.1
                            && filt_ok
                            && th3 <= best.2.max(viol).max(1e-6)
                        {
                            best = (z3, f3, th3);
                            soc_len = a2;
                            a2 *= 2.0;
                        } else {
                            break;
                        }
                    }
                }
            }
            accepted = Some(best.0);
            break;
        }
        alpha *= 0.5;
    }
    Outcome {
        accepted,
        alpha,
        soc_len,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The envelope entry an h-type acceptance from violation `viol` at objective `f0` adds.
    fn entry(f0: f64, viol: f64) -> (f64, f64) {
        ((1.0 - 1e-5) * viol, f0 - 1e-5 * viol)
    }

    #[test]
    fn a_point_dominated_by_an_entry_is_rejected_and_one_better_in_either_measure_passes() {
        let mut f = Filter::new(1.0);
        // From (f0 = 0, theta = 1): a lower violation at a higher objective is an h-type
        // acceptance, recorded with the margins.
        assert!(f.accepts((5.0, 0.5), (0.0, 1.0), 0.0));
        let (th, fv) = entry(0.0, 1.0);
        assert!(f.blocks(th, fv) && f.blocks(2.0, 1.0));
        assert!(!f.blocks(0.9 * th, 10.0), "lower violation");
        assert!(!f.blocks(10.0, fv - 1.0), "lower objective");
        // Dominated by the entry: rejected even though it improves on a different current
        // point, and not recorded.
        assert!(!f.accepts((fv + 1.0, th), (fv + 2.0, 2.0 * th), 0.0));
        assert_eq!(f.entries.len(), 1);
        // Better than the entry in the objective: passes the filter, decreases f by the margin.
        assert!(f.accepts((fv - 1.0, 2.0), (fv, 2.0), 0.0));
        assert_eq!(f.entries.len(), 2);
        f.clear();
        assert!(f.is_empty() && !f.blocks(th, fv));
    }

    #[test]
    fn the_envelope_margins_demand_a_sufficient_decrease() {
        let (f0, viol) = (1.0, 0.5);
        // Violation down by less than the margin 1e-5 theta, objective unchanged: rejected.
        let mut f = Filter::new(1.0);
        assert!(!f.accepts((f0, (1.0 - 0.5e-5) * viol), (f0, viol), 0.0));
        assert!(f.is_empty());
        // By more than the margin: accepted.
        assert!(f.accepts((f0, (1.0 - 2e-5) * viol), (f0, viol), 0.0));
        // Objective down by less than 1e-5 theta at the same violation: rejected.
        let mut f = Filter::new(1.0);
        assert!(!f.accepts((f0 - 0.5e-5 * viol, viol), (f0, viol), 0.0));
        assert!(f.accepts((f0 - 2e-5 * viol, viol), (f0, viol), 0.0));
    }

    #[test]
    fn an_f_type_step_needs_armijo_and_is_not_recorded() {
        // theta0 = 0: switching threshold 1e-4; the current point is feasible.
        let mut f = Filter::new(0.0);
        let (f0, viol, gd) = (2.0, 0.0, -1.0);
        assert!(
            !f.accepts((f0 - 0.5e-4, 0.0), (f0, viol), gd),
            "less than Armijo's decrease"
        );
        assert!(f.accepts((f0 - 2e-4, 0.0), (f0, viol), gd));
        assert!(f.is_empty(), "f-type acceptances do not enter the filter");
        // Above the switching threshold the same descent step is h-type: recorded.
        let viol = 1e-3;
        assert!(f.accepts((f0 - 2e-4, 0.0), (f0, viol), gd));
        assert_eq!(f.entries, vec![entry(f0, viol)]);
    }

    #[test]
    fn a_trial_past_the_upper_violation_limit_or_not_finite_is_rejected() {
        let mut f = Filter::new(2.0);
        // theta_max = 1e4 max(1, theta0) = 2e4.
        assert!(!f.accepts((-1e9, 2.1e4), (0.0, 3e4), 0.0));
        assert!(f.accepts((-1e9, 1.9e4), (0.0, 3e4), 0.0));
        assert!(!f.accepts((f64::NAN, 0.0), (0.0, 1.0), 0.0));
        assert!(!f.accepts((0.0, f64::INFINITY), (0.0, 1.0), 0.0));
    }

    #[test]
    fn the_l1_violation_counts_equalities_both_ways_and_inequalities_below_zero() {
        assert_eq!(l1_violation(&[1.0, -2.0], &[3.0, -0.5]), 3.5);
        assert_eq!(l1_violation(&[], &[0.0, 1.0]), 0.0);
        assert!((cosine(&[1.0, 0.0], &[1.0, 1.0]) - 0.5f64.sqrt()).abs() < 1e-15);
        assert_eq!(cosine(&[0.0, 0.0], &[1.0, 1.0]), 0.0);
    }
}
