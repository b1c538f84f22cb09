//! The QP subproblem by Clarabel.
//!
//! At an iterate `z` (scaled `zeta = z / D`) the QP
//!
//! $$ \min_d \tfrac12 d^T (H + \delta I) d + \nabla f^T d \quad
//!    c + J_c d = 0,\; g + J_g d \ge 0,\; lb \le z + D d \le ub $$
//!
//! in Clarabel's form `A d + s = b`, `s` in the zero cone for the equalities and the
//! nonnegative cone for the rest. One run keeps one Clarabel solver ([`solve_cached`]) and only
//! overwrites `P`, `q`, `A`, `b` (the sparsity is fixed, [`super::workspace`]). When the
//! linearised constraints are inconsistent (Clarabel reports the QP primal infeasible) the
//! elastic QP ([`solve_elastic`], Sl1QP) gives the step: the least penalised violation of the
//! linearisation.

use crate::optim::OptimError;
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
    ZeroConeT,
};
use std::time::Instant;

/// A QP's status, primal `x`, duals `z` and interior-point iterations.
pub(super) type QpOut = Result<(SolverStatus, Vec<f64>, Vec<f64>, u32), OptimError>;

/// Clarabel's settings for the SQP's QPs. `refine`: iterative refinement of the KKT solves
/// (to 1e-10). Without it each interior-point iteration is one factorisation and two
/// triangular solves; measured with `dynsoar bench optimizer`, 15-27 % less time per solve
/// at M = 50, 100 and 200 with the same iterations (within one) and objectives, and the
/// first 100 conditions of the robustness grid unchanged (100/100, 93 from the default
/// start). The SQP turns it on for the rest of a run after any QP that does not solve.
pub(super) fn qp_settings(deadline: Option<Instant>, refine: bool) -> DefaultSettings<f64> {
    let mut settings = DefaultSettings::<f64> {
        verbose: false,
        presolve_enable: false,
        input_sparse_dropzeros: false,
        max_iter: 100,
        iterative_refinement_enable: refine,
        iterative_refinement_reltol: 1e-10,
        iterative_refinement_abstol: 1e-11,
        ..DefaultSettings::default()
    };
    if let Some(dl) = deadline {
        let rem = dl.saturating_duration_since(Instant::now()).as_secs_f64();
        settings.time_limit = rem.max(1e-3);
    }
    settings
}

/// One QP by Clarabel: status, primal `x`, duals `z`.
pub(super) fn solve_qp(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    cones: &[SupportedConeT<f64>],
    deadline: Option<Instant>,
) -> QpOut {
    // The elastic QP is the fallback of a failed one: always refined.
    let mut solver = DefaultSolver::new(p, q, a, b, cones, qp_settings(deadline, true))
        .map_err(|e| OptimError::Backend(format!("{e:?}")))?;
    solver.solve();
    Ok((
        solver.solution.status,
        solver.solution.x.clone(),
        solver.solution.z.clone(),
        solver.info.iterations,
    ))
}

/// The elastic (Sl1QP) version of the QP, always feasible: the equality rows get slacks
/// `c + J d = p - r` and the inequality rows `g + J d + w >= 0`, `p, r, w >= 0`, penalised by
/// `nu_e` per unit. Returns the step `d` and the duals of the original rows.
#[allow(clippy::too_many_arguments)]
pub(super) fn solve_elastic(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    ne: usize,
    ni: usize,
    nu_e: f64,
    deadline: Option<Instant>,
) -> QpOut {
    let (n, m) = (a.n, a.m);
    let (st, x, z, its) = elastic_qp(p, q, a, b, ne, ni, nu_e, deadline)?;
    Ok((st, x[..n].to_vec(), z[..m].to_vec(), its))
}

/// The elastic QP in full: `x = [d, p, r, w]` (the step, then the slacks of the equality rows
/// `p`, `r` and of the inequality rows `w`), `z` the duals of the original rows then of the
/// slacks' bounds.
#[allow(clippy::too_many_arguments)]
pub(super) fn elastic_qp(
    p: &CscMatrix<f64>,
    q: &[f64],
    a: &CscMatrix<f64>,
    b: &[f64],
    ne: usize,
    ni: usize,
    nu_e: f64,
    deadline: Option<Instant>,
) -> QpOut {
    let n = a.n;
    let m = a.m;
    let ns = 2 * ne + ni;
    let (mut ii, mut jj, mut vv) = (Vec::new(), Vec::new(), Vec::new());
    for c in 0..n {
        for k in a.colptr[c]..a.colptr[c + 1] {
            ii.push(a.rowval[k]);
            jj.push(c);
            vv.push(a.nzval[k]);
        }
    }
    for r in 0..ne {
        // -p + r on the equality rows.
        ii.push(r);
        jj.push(n + r);
        vv.push(-1.0);
        ii.push(r);
        jj.push(n + ne + r);
        vv.push(1.0);
    }
    for r in 0..ni {
        ii.push(ne + r);
        jj.push(n + 2 * ne + r);
        vv.push(-1.0);
    }
    for s in 0..ns {
        ii.push(m + s);
        jj.push(n + s);
        vv.push(-1.0);
    }
    let a2 = CscMatrix::new_from_triplets(m + ns, n + ns, ii, jj, vv);
    let mut colptr = p.colptr.clone();
    let last = colptr[n];
    colptr.extend(std::iter::repeat_n(last, ns));
    let p2 = CscMatrix::new(n + ns, n + ns, colptr, p.rowval.clone(), p.nzval.clone());
    let mut q2 = q.to_vec();
    q2.extend(std::iter::repeat_n(nu_e, ns));
    let mut b2 = b.to_vec();
    b2.extend(std::iter::repeat_n(0.0, ns));
    let cones = vec![ZeroConeT(ne), NonnegativeConeT(m - ne + ns)];
    solve_qp(&p2, &q2, &a2, &b2, &cones, deadline)
}

/// The QP of an SQP iteration: by the run's `cached` solver when there is one (the data
/// overwritten in place), else by a new solver with [`qp_settings`], kept in `cached` when
/// Clarabel allows data updates. (`q` and `b` as vectors: Clarabel's updates take sized data.)
#[allow(clippy::too_many_arguments, clippy::ptr_arg)]
pub(super) fn solve_cached(
    cached: &mut Option<DefaultSolver<f64>>,
    p: &CscMatrix<f64>,
    q: &Vec<f64>,
    a: &CscMatrix<f64>,
    b: &Vec<f64>,
    cones: &[SupportedConeT<f64>],
    deadline: Option<Instant>,
    refine: bool,
    trace: bool,
) -> QpOut {
    if let Some(sv) = cached.as_mut() {
        // Same sparsity every iteration: overwrite the data and re-solve.
        let up = sv
            .update_P(&p.nzval)
            .and_then(|_| sv.update_q(q))
            .and_then(|_| sv.update_A(&a.nzval))
            .and_then(|_| sv.update_b(b));
        match up {
            Ok(()) => {
                sv.solve();
                if trace {
                    tracing::trace!("   qp: {} interior-point iterations", sv.info.iterations);
                }
                Ok((
                    sv.solution.status,
                    sv.solution.x.clone(),
                    sv.solution.z.clone(),
                    sv.info.iterations,
                ))
            }
            Err(e) => Err(OptimError::Backend(format!("{e:?}"))),
        }
    } else {
        let mut sv = DefaultSolver::new(p, q, a, b, cones, qp_settings(deadline, refine))
            .map_err(|e| OptimError::Backend(format!("{e:?}")))?;
        sv.solve();
        let out = (
            sv.solution.status,
            sv.solution.x.clone(),
            sv.solution.z.clone(),
            sv.info.iterations,
        );
        if sv.is_data_update_allowed() {
            *cached = Some(sv);
        }
        Ok(out)
    }
}

/// Gradient of the QP's Lagrangian in scaled variables, `q + A^T z` (the stationarity
/// residual with multipliers `z`).
pub(super) fn lagrangian_grad(q: &[f64], a: &CscMatrix<f64>, z: &[f64]) -> Vec<f64> {
    let mut g = q.to_vec();
    for (c, gc) in g.iter_mut().enumerate().take(a.n) {
        for p in a.colptr[c]..a.colptr[c + 1] {
            *gc += a.nzval[p] * z[a.rowval[p]];
        }
    }
    g
}

/// What the QPs of one run cost.
#[derive(Clone, Debug, Default)]
pub(super) struct QpStats {
    /// Time in Clarabel, ms.
    pub qp_ms: f64,
    /// QPs solved (the line search's correction QPs included).
    pub qps: usize,
    /// Interior-point iterations over those QPs.
    pub qp_iterations: usize,
    /// The line search's correction QPs.
    pub soc_qps: usize,
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn identity(n: usize) -> CscMatrix<f64> {
        CscMatrix::new(n, n, (0..=n).collect(), (0..n).collect(), vec![1.0; n])
    }

    /// `A` with rows `rows` (dense), as Clarabel's CSC.
    fn dense(rows: &[&[f64]]) -> CscMatrix<f64> {
        let (mut ii, mut jj, mut vv) = (Vec::new(), Vec::new(), Vec::new());
        for (r, row) in rows.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                if *v != 0.0 {
                    ii.push(r);
                    jj.push(c);
                    vv.push(*v);
                }
            }
        }
        CscMatrix::new_from_triplets(rows.len(), rows[0].len(), ii, jj, vv)
    }

    fn solved(st: SolverStatus) -> bool {
        matches!(st, SolverStatus::Solved | SolverStatus::AlmostSolved)
    }

    /// min d^2 / 2 with the linearisation `d = 1` (equality) and `d <= -1` (`A d + s = b`,
    /// `s >= 0`): inconsistent. The least violation `|d - 1| + max(0, d + 1)` is 2, for any
    /// `d` in [-1, 1]; the proximal term picks `d = 0`.
    #[test]
    fn an_inconsistent_linearisation_gives_the_least_violation_step_with_positive_slacks() {
        let (p, q) = (identity(1), vec![0.0]);
        let a = dense(&[&[1.0], &[1.0]]);
        let b = vec![1.0, -1.0];
        let cones = [ZeroConeT(1), NonnegativeConeT(1)];
        let (st, ..) = solve_qp(&p, &q, &a, &b, &cones, None).unwrap();
        assert!(
            matches!(
                st,
                SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible
            ),
            "{st:?}"
        );
        let (st, x, _, _) = elastic_qp(&p, &q, &a, &b, 1, 1, 100.0, None).unwrap();
        assert!(solved(st), "{st:?}");
        let (d, pe, re, w) = (x[0], x[1], x[2], x[3]);
        assert!(d.abs() < 1e-6, "d = {d}");
        // d - p + r = 1 and d + w >= ... : the slacks carry the violation, all of it positive.
        assert!(
            (pe - 0.0).abs() < 1e-6 && (re - 1.0).abs() < 1e-6,
            "p {pe} r {re}"
        );
        assert!((w - 1.0).abs() < 1e-6, "w {w}");
        assert!(x[1..].iter().all(|v| *v > -1e-8));
        let violation = (d - 1.0).abs() + (d + 1.0).max(0.0);
        assert!((violation - 2.0).abs() < 1e-6);
        // The truncating form returns the step and the original rows' duals only.
        let (_, d2, z2, _) = solve_elastic(&p, &q, &a, &b, 1, 1, 100.0, None).unwrap();
        assert_eq!((d2.len(), z2.len()), (1, 2));
        assert!((d2[0] - d).abs() < 1e-12);
    }

    /// min |d|^2 / 2 - d1 - d2 with d1 + d2 = 1 and d1 <= 0.2: the step (0.2, 0.8) with the
    /// multipliers y = 0.2, mu = 0.6.
    #[test]
    fn a_consistent_linearisation_gives_zero_slacks_and_the_ordinary_step() {
        let (p, q) = (identity(2), vec![-1.0, -1.0]);
        let a = dense(&[&[1.0, 1.0], &[1.0, 0.0]]);
        let b = vec![1.0, 0.2];
        let cones = [ZeroConeT(1), NonnegativeConeT(1)];
        let (st, d, z, _) = solve_qp(&p, &q, &a, &b, &cones, None).unwrap();
        assert!(solved(st), "{st:?}");
        assert!(
            (d[0] - 0.2).abs() < 1e-7 && (d[1] - 0.8).abs() < 1e-7,
            "{d:?}"
        );
        assert!(
            (z[0] - 0.2).abs() < 1e-6 && (z[1] - 0.6).abs() < 1e-6,
            "{z:?}"
        );
        let (st, x, ze, _) = elastic_qp(&p, &q, &a, &b, 1, 1, 100.0, None).unwrap();
        assert!(solved(st), "{st:?}");
        assert!(
            x[2..].iter().all(|s| s.abs() < 1e-7),
            "slacks {:?}",
            &x[2..]
        );
        assert!((x[0] - d[0]).abs() < 1e-7 && (x[1] - d[1]).abs() < 1e-7);
        assert!((ze[0] - z[0]).abs() < 1e-6 && (ze[1] - z[1]).abs() < 1e-6);
        // The KKT residual of the QP's Lagrangian vanishes at its solution.
        let g = lagrangian_grad(&[q[0] + d[0], q[1] + d[1]], &a, &z);
        assert!(g.iter().all(|v| v.abs() < 1e-6), "{g:?}");
    }

    #[test]
    fn the_cached_solver_re_solves_with_new_data() {
        let (p, a) = (identity(2), dense(&[&[1.0, 1.0], &[1.0, 0.0]]));
        let cones = [ZeroConeT(1), NonnegativeConeT(1)];
        let mut cached = None;
        let (st, d, ..) = solve_cached(
            &mut cached,
            &p,
            &vec![-1.0, -1.0],
            &a,
            &vec![1.0, 0.2],
            &cones,
            None,
            false,
            false,
        )
        .unwrap();
        assert!(solved(st) && cached.is_some());
        assert!((d[0] - 0.2).abs() < 1e-7);
        // Same sparsity, a looser bound: d1 <= 0.9 is inactive, d = (0.5, 0.5).
        let (st, d, ..) = solve_cached(
            &mut cached,
            &p,
            &vec![-1.0, -1.0],
            &a,
            &vec![1.0, 0.9],
            &cones,
            None,
            false,
            false,
        )
        .unwrap();
        assert!(solved(st));
        assert!(
            (d[0] - 0.5).abs() < 1e-7 && (d[1] - 0.5).abs() < 1e-7,
            "{d:?}"
        );
    }
}
