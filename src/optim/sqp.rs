//! The SQP solver over Clarabel.
//!
//! At an iterate `z` (scaled `zeta = z / D`) with multipliers `(y, lambda)` the QP
//!
//! $$ \min_d \tfrac12 d^T (H + \delta I) d + \nabla f^T d \quad
//!    c + J_c d = 0,\; g + J_g d \ge 0,\; lb \le z + D d \le ub $$
//!
//! is solved by Clarabel (zero cone for the equalities, nonnegative cone for the rest, as
//! `A d + s = b`). `H` is the Hessian of the Lagrangian `f + y^T c - lambda^T g`, assembled
//! from stage-wise 10 x 10 blocks (forward differences of the exact dual-number Jacobians
//! through RK4 and eq. 7, [`Transcription::stage_curvature_fd`]: the same iterations and
//! objectives as second-order duals at a third of the evaluation time;
//! in a warm-started run the second derivatives are recomputed every
//! [`SqpSettings::hessian_every`] iterations and combined with the current multipliers in
//! between) plus
//! the clearance rows' curvature, each block made positive semidefinite by clipping its
//! negative eigenvalues to 0; `delta` is a proximal term adapted to the line search (large
//! after short steps, small after full steps). `t_f` is kept out of the clipping: its cross
//! terms are dropped and its curvature is the exact sum over the stages (floored at 1e-4),
//! because every block clipped with its `t_f` row adds a positive part the other stages no
//! longer cancel, and the `M`-fold over-stated `t_f` curvature made the iterate creep toward
//! a `t_f` bound.
//!
//! Globalisation: a filter line search (Fletcher-Leyffer, in the simplified form of
//! Waechter-Biegler) on the pair (l1 constraint violation, objective), with an Armijo
//! condition on the objective when the step is an "f-type" step; it does not suffer the
//! Maratos effect of an l1 merit near the solution. f-type steps need a small current
//! violation (`<= 1e-4 max(1, theta_0)`, Waechter-Biegler's switching condition); no trial
//! point may exceed `1e4 max(1, theta_0)` (IPOPT's value). When the linearised constraints
//! are inconsistent the elastic QP (Sl1QP: slacks on every row, penalised) gives the step. Feasibility first: when the QP's multipliers already
//! meet the KKT tolerance at an infeasible iterate, a trial point must lower the violation
//! (flat night cycles otherwise trade violation for objective until the iteration limit).
//!
//! Self-scaling (Oren-Luenberger): after each accepted step `s` (scaled) the secant
//! `y = grad L(z + s) - grad L(z)`, both with that iteration's QP multipliers, gives the
//! curvature the clipped Hessian `B` should have had along `s`; when `s^T y < s^T B s` the next
//! QP's Hessian (all but the proximal term) is scaled by `s^T y / s^T B s`, at least 0.1.
//! Clipping the stage blocks' negative eigenvalues over-states the curvature of the coupled
//! problem, and this puts the step back near Newton's along the direction the iterates move.
//! It is suspended after an iteration in which feasibility first held: a longer step there
//! only adds violation to cut back.
//!
//! Tail acceleration: the clipped Hessian over-states curvature, so near a solution the full
//! steps shrink linearly along a persistent direction. When the last step was full and the new
//! QP direction is within about 25 deg of it, steps 2, 4, 8, 16 times longer are tried, each
//! projected back onto the linearised constraints by one more QP with the same matrices (a
//! unit proximal term and no gradient, a second-order correction), while the result beats the
//! full step and passes the filter.
//!
//! Termination (all in scaled variables and rows): constraint violation `<= tol_feas`,
//! and the Lagrangian stationarity `|grad f + J^T mult|_inf` and the complementarity
//! `max |lambda_i g_i|`, both divided by `s_d = min(10, max(1, |mult|_inf / 100))`,
//! `<= tol_kkt` (IPOPT scales by the mean multiplier, uncapped; the cap keeps exploding
//! multipliers at a degenerate point from passing the test).
//!
//! The QPs are solved without iterative refinement of Clarabel's KKT solves (see
//! `qp_settings`); after a QP that does not solve, the run refines from then on.
//!
//! Each iteration is reported as a `tracing` event at level TRACE (target
//! `dynsoar::optim::sqp`): with the `dynsoar` binary, `RUST_LOG=dynsoar::optim::sqp=trace`.

#![allow(clippy::needless_range_loop)]

use super::transcription::{
    stage_lagrangian_hess, StageCurvature, StageEval, Transcription, NW, STATE_SCALE,
};
use super::{Multipliers, OptimError, SolveStatus, SqpSettings};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, SupportedConeT,
    ZeroConeT,
};
use std::time::Instant;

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

/// A fixed sparsity pattern: triplets in a fixed order mapped to CSC positions.
struct Pattern {
    m: usize,
    n: usize,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    map: Vec<usize>,
}

impl Pattern {
    fn new(m: usize, n: usize, trip: &[(usize, usize)]) -> Pattern {
        let mut order: Vec<usize> = (0..trip.len()).collect();
        order.sort_by_key(|&t| (trip[t].1, trip[t].0));
        let mut colptr = vec![0usize; n + 1];
        let mut rowval = Vec::with_capacity(trip.len());
        let mut map = vec![0usize; trip.len()];
        let mut last: Option<(usize, usize)> = None;
        for &t in &order {
            let (r, c) = trip[t];
            if last != Some((r, c)) {
                rowval.push(r);
                colptr[c + 1] += 1;
                last = Some((r, c));
            }
            map[t] = rowval.len() - 1;
        }
        for c in 0..n {
            colptr[c + 1] += colptr[c];
        }
        Pattern {
            m,
            n,
            colptr,
            rowval,
            map,
        }
    }

    fn matrix(&self, vals: &[f64]) -> CscMatrix<f64> {
        let mut nz = vec![0.0; self.rowval.len()];
        for (t, v) in vals.iter().enumerate() {
            nz[self.map[t]] += v;
        }
        CscMatrix::new(self.m, self.n, self.colptr.clone(), self.rowval.clone(), nz)
    }
}

/// Map stage variable `j` of interval `k` to the global index.
fn var(tr: &Transcription, k: usize, j: usize) -> usize {
    if j < 9 {
        9 * k + j
    } else {
        tr.itf()
    }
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

/// Clip the eigenvalues of a symmetric matrix to `>= 0`.
fn clip_psd(h: &[[f64; NW]; NW]) -> [[f64; NW]; NW] {
    let m = nalgebra::SMatrix::<f64, NW, NW>::from_fn(|r, c| 0.5 * (h[r][c] + h[c][r]));
    let eig = m.symmetric_eigen();
    let mut out = [[0.0; NW]; NW];
    let vals = eig.eigenvalues.map(|v| v.max(0.0));
    for (i, &l) in vals.iter().enumerate() {
        if l == 0.0 {
            continue;
        }
        let v = eig.eigenvectors.column(i);
        for r in 0..NW {
            for c in 0..NW {
                out[r][c] += l * v[r] * v[c];
            }
        }
    }
    out
}

/// Rows of the QP's `A` in a fixed triplet order, and the cone sizes.
struct QpLayout {
    trip: Vec<(usize, usize)>,
    n_rows: usize,
    bound_up: Vec<usize>,
    bound_lo: Vec<usize>,
}

fn qp_layout(tr: &Transcription) -> QpLayout {
    let m = tr.m;
    let mut trip = Vec::new();
    let mut row = 0usize;
    // Defects.
    for k in 0..m {
        for i in 0..6 {
            trip.push((row, tr.ix(k + 1) + i));
            for j in 0..NW {
                trip.push((row, var(tr, k, j)));
            }
            row += 1;
        }
    }
    let (i0, im) = (tr.ix(0), tr.ix(m));
    for i in [0usize, 2, 3, 4, 5, 1] {
        trip.push((row, im + i));
        trip.push((row, i0 + i));
        row += 1;
    }
    for i in [4usize, 5, 1] {
        trip.push((row, i0 + i));
        row += 1;
    }
    // Inequalities.
    if tr.monotone() {
        for k in 0..m {
            trip.push((row, tr.ix(k + 1) + 1));
            trip.push((row, tr.ix(k) + 1));
            row += 1;
        }
    }
    for k in 0..m {
        for j in [k, k + 1] {
            for _ in 0..2 {
                trip.push((row, tr.ix(j) + 3));
                trip.push((row, tr.iu(k)));
                row += 1;
            }
        }
    }
    // Clearance between the nodes: h_k, h_k1, V_k, gamma_k, V_k1, gamma_k1, t_f, mu_k.
    for k in 0..m {
        let (a, b) = (tr.ix(k), tr.ix(k + 1));
        for _ in 0..2 {
            for j in [a + 3, b + 3, a, a + 2, b, b + 2, tr.itf(), tr.iu(k)] {
                trip.push((row, j));
            }
            row += 1;
        }
    }
    let mut bound_up = Vec::new();
    let mut bound_lo = Vec::new();
    for j in 0..tr.n() {
        if tr.ub[j].is_finite() {
            trip.push((row, j));
            bound_up.push(j);
            row += 1;
        }
    }
    for j in 0..tr.n() {
        if tr.lb[j].is_finite() {
            trip.push((row, j));
            bound_lo.push(j);
            row += 1;
        }
    }
    QpLayout {
        trip,
        n_rows: row,
        bound_up,
        bound_lo,
    }
}

/// Values of `A` (same order as the layout's triplets) and `b`.
fn qp_a_b(tr: &Transcription, lay: &QpLayout, z: &[f64], pt: &Point) -> (Vec<f64>, Vec<f64>) {
    let m = tr.m;
    let d = &tr.scale;
    let mut a = Vec::with_capacity(lay.trip.len());
    for k in 0..m {
        let st = &pt.stages[k];
        for i in 0..6 {
            a.push(1.0);
            for j in 0..NW {
                a.push(-st.jac[i][j] * d[var(tr, k, j)] / STATE_SCALE[i]);
            }
        }
    }
    for _ in 0..6 {
        a.push(1.0);
        a.push(-1.0);
    }
    a.extend(std::iter::repeat_n(1.0, 3));
    let s = tr.turn_sign;
    if tr.monotone() {
        for _ in 0..m {
            a.push(-s);
            a.push(s);
        }
    }
    let b2 = 0.5 * tr.problem.model.aircraft.wing_span_m;
    for k in 0..m {
        let iu = tr.iu(k);
        let dmu = b2 * z[iu].cos() * d[iu] / STATE_SCALE[3];
        for _ in 0..2 {
            a.push(-1.0);
            a.push(-dmu);
            a.push(-1.0);
            a.push(dmu);
        }
    }
    let c8 = 1.0 / (8.0 * m as f64);
    for k in 0..m {
        let (ia, ib, iu, it) = (tr.ix(k), tr.ix(k + 1), tr.iu(k), tr.itf());
        let dt8 = z[it] * c8;
        let (sa, ca) = z[ia + 2].sin_cos();
        let (sb, cb) = z[ib + 2].sin_cos();
        let dmu = b2 * z[iu].cos();
        let sc = |j: usize, v: f64| -v * d[j] / STATE_SCALE[3];
        for sigma in [1.0, -1.0] {
            a.push(sc(ia + 3, 0.5));
            a.push(sc(ib + 3, 0.5));
            a.push(sc(ia, dt8 * sa));
            a.push(sc(ia + 2, dt8 * z[ia] * ca));
            a.push(sc(ib, -dt8 * sb));
            a.push(sc(ib + 2, -dt8 * z[ib] * cb));
            a.push(sc(it, c8 * (z[ia] * sa - z[ib] * sb)));
            a.push(sc(iu, sigma * dmu));
        }
    }
    a.extend(std::iter::repeat_n(1.0, lay.bound_up.len()));
    a.extend(std::iter::repeat_n(-1.0, lay.bound_lo.len()));
    // The layout pushes the clearance pairs as (h_k,+), (h_k,-), (h_k1,+), (h_k1,-) and the
    // loop above emits (+, -) twice, matching it.
    (a, qp_b(tr, lay, z, &pt.c, &pt.g))
}

/// The QP's right-hand side `b` for rows `c`, `g` at `z` (same row order as [`qp_a_b`]).
fn qp_b(tr: &Transcription, lay: &QpLayout, z: &[f64], c: &[f64], g: &[f64]) -> Vec<f64> {
    let d = &tr.scale;
    let mut b = Vec::with_capacity(lay.n_rows);
    b.extend(c.iter().map(|v| -v));
    b.extend_from_slice(g);
    for &j in &lay.bound_up {
        b.push(((tr.ub[j] - z[j]) / d[j]).max(0.0));
    }
    for &j in &lay.bound_lo {
        b.push(((z[j] - tr.lb[j]) / d[j]).max(0.0));
    }
    b
}

fn p_layout(tr: &Transcription) -> Vec<(usize, usize)> {
    let mut trip = Vec::new();
    for k in 0..tr.m {
        for q in 0..NW {
            for r in 0..=q {
                trip.push((var(tr, k, r), var(tr, k, q)));
            }
        }
    }
    for j in 0..tr.n() {
        trip.push((j, j));
    }
    if tr.rate_coefs().iter().any(|v| *v > 0.0) {
        for k in 0..tr.m {
            for j in 0..3 {
                let (a, b) = (tr.iu(k) + j, tr.iu((k + 1) % tr.m) + j);
                trip.push((a, a));
                trip.push((b, b));
                trip.push((a.min(b), a.max(b)));
            }
        }
    }
    trip
}

/// Which Hessian [`p_values`] assembles.
#[derive(Clone, Copy)]
enum HessForm {
    /// Stage blocks clipped to positive semidefinite, `t_f` apart (the QP's).
    Convex,
    /// The exact stage blocks, `t_f` cross terms included: what the convex form clips,
    /// checked against central differences of the Lagrangian's gradient in the tests.
    #[cfg_attr(not(test), allow(dead_code))]
    Exact,
}

fn p_values(
    tr: &Transcription,
    z: &[f64],
    pt: &Point,
    lam: &[f64],
    delta: f64,
    hess: HessForm,
) -> Vec<f64> {
    let d = &tr.scale;
    let mut vals = Vec::new();
    let b2 = 0.5 * tr.problem.model.aircraft.wing_span_m;
    let off = if tr.monotone() { tr.m } else { 0 };
    let tf_drop = matches!(hess, HessForm::Convex);
    let mut tf_sum = 0.0;
    for k in 0..tr.m {
        let mut h = pt.stages[k].hess.unwrap_or([[0.0; NW]; NW]);
        // Clearance curvature in the bank: -lambda g'' with g = (h + sigma b2 sin mu - hmin)/D_h,
        // over interval k's rows at its two nodes (4 k + q) and at its midpoint (4 M + 2 k + q).
        let iu = tr.iu(k);
        let smu = z[iu].sin();
        let mid = off + 4 * tr.m;
        let rows = (0..4)
            .map(|q| off + 4 * k + q)
            .chain((0..2).map(|q| mid + 2 * k + q));
        for (r, sigma) in rows.zip([1.0, -1.0, 1.0, -1.0, 1.0, -1.0]) {
            let l = lam.get(r).copied().unwrap_or(0.0);
            h[6][6] += l * sigma * b2 * smu / STATE_SCALE[3];
        }
        // The midpoint rows' curvature in this node's (V, gamma, t_f), from interval k
        // (sign +) and interval k - 1 (sign -, node k is its end). Cross terms between nodes
        // are dropped.
        let pair = |i: usize| {
            lam.get(mid + 2 * i).copied().unwrap_or(0.0)
                + lam.get(mid + 2 * i + 1).copied().unwrap_or(0.0)
        };
        let mut lsum = pair(k);
        if k > 0 {
            lsum -= pair(k - 1);
        }
        if lsum != 0.0 {
            let c8 = 1.0 / (8.0 * tr.m as f64);
            let ix = tr.ix(k);
            let (v, dt8) = (z[ix], z[tr.itf()] * c8);
            let (sg, cg) = z[ix + 2].sin_cos();
            // H += -(lambda / D_h) d2(h_mid): V-gamma, gamma-gamma, V-t_f, gamma-t_f.
            let w = -lsum / STATE_SCALE[3];
            h[0][2] += w * dt8 * cg;
            h[2][0] += w * dt8 * cg;
            h[2][2] -= w * dt8 * v * sg;
            h[0][9] += w * c8 * sg;
            h[9][0] += w * c8 * sg;
            h[2][9] += w * c8 * v * cg;
            h[9][2] += w * c8 * v * cg;
        }
        for r in 0..NW {
            for q in 0..NW {
                h[r][q] *= d[var(tr, k, r)] * d[var(tr, k, q)];
            }
        }
        let hc = if tf_drop {
            // t_f apart: its cross terms dropped and its curvature summed over the stages
            // before any clipping (below). Clipping every block with its t_f row would add
            // M positive parts in t_f that the stages' negative parts no longer cancel: the
            // over-stated t_f curvature made the iterate creep toward a t_f bound.
            tf_sum += h[9][9];
            let mut h9 = h;
            for r in 0..NW {
                h9[r][9] = 0.0;
                h9[9][r] = 0.0;
            }
            clip_psd(&h9)
        } else {
            h
        };
        for q in 0..NW {
            for r in 0..=q {
                vals.push(hc[r][q]);
            }
        }
    }
    for j in 0..tr.n() {
        if tf_drop && j == tr.itf() {
            vals.push(delta + tf_sum.max(1e-4));
        } else {
            vals.push(delta);
        }
    }
    // Control-smoothness penalty: c (zeta_b - zeta_a)^2 has Hessian 2c [[1, -1], [-1, 1]].
    let rc = tr.rate_coefs();
    if rc.iter().any(|v| *v > 0.0) {
        for _ in 0..tr.m {
            for c in rc {
                vals.push(2.0 * c);
                vals.push(2.0 * c);
                vals.push(-2.0 * c);
            }
        }
    }
    vals
}

fn grad_q(tr: &Transcription, z: &[f64], pt: &Point) -> Vec<f64> {
    let mut q = vec![0.0; tr.n()];
    for k in 0..tr.m {
        for j in 0..NW {
            let v = var(tr, k, j);
            q[v] += pt.stages[k].obj_grad[j] * tr.scale[v];
        }
    }
    let rc = tr.rate_coefs();
    if rc.iter().any(|v| *v > 0.0) {
        for k in 0..tr.m {
            for (j, c) in rc.iter().enumerate() {
                let (a, b) = (tr.iu(k) + j, tr.iu((k + 1) % tr.m) + j);
                let g = 2.0 * c * (z[b] - z[a]) / tr.scale[a];
                q[b] += g;
                q[a] -= g;
            }
        }
    }
    q
}

/// Gradient of the QP's Lagrangian in scaled variables, `q + A^T z` (the stationarity
/// residual with multipliers `z`).
fn lagrangian_grad(q: &[f64], a: &CscMatrix<f64>, z: &[f64]) -> Vec<f64> {
    let mut g = q.to_vec();
    for (c, gc) in g.iter_mut().enumerate().take(a.n) {
        for p in a.colptr[c]..a.colptr[c + 1] {
            *gc += a.nzval[p] * z[a.rowval[p]];
        }
    }
    g
}

/// Where the diagonal (proximal) entries start in [`p_values`]'s output of length `len`: after
/// the stage blocks, before the `rate_entries` of the smoothness penalty.
fn p_diag_start(len: usize, n: usize, rate_entries: usize) -> usize {
    len - n - rate_entries
}

/// Cosine of the angle between two steps (0 when either is zero).
fn cosine(a: &[f64], b: &[f64]) -> f64 {
    let dot: f64 = a.iter().zip(b).map(|(x, y)| x * y).sum();
    let na: f64 = a.iter().map(|x| x * x).sum::<f64>().sqrt();
    let nb: f64 = b.iter().map(|x| x * x).sum::<f64>().sqrt();
    if na > 0.0 && nb > 0.0 {
        dot / (na * nb)
    } else {
        0.0
    }
}

/// The filter's verdict on a trial point `(f, theta)` from the current `(f0, theta_cur)`
/// along a step whose directional derivative of `f` is `gd` (`alpha` times the QP's):
/// Waechter-Biegler's switching rule (an f-type step needs a small violation and a
/// descent that dominates it, then Armijo), otherwise a sufficient decrease of either
/// measure, recorded in the filter. `theta0` is the start's violation, which sets the
/// upper limit `1e4 max(1, theta0)` (IPOPT's) and the switching threshold.
fn filter_accepts(
    filter: &mut Vec<(f64, f64)>,
    (ft, tht): (f64, f64),
    (f0, viol): (f64, f64),
    gd: f64,
    theta0: f64,
) -> bool {
    let theta_max = 1e4 * theta0.max(1.0);
    let theta_min = 1e-4 * theta0.max(1.0);
    if !(ft.is_finite() && tht.is_finite()) || tht > theta_max {
        return false;
    }
    if filter.iter().any(|&(th, fv)| tht >= th && ft >= fv) {
        return false;
    }
    let f_type = gd < 0.0 && viol <= theta_min && -gd > viol.powf(1.1);
    if f_type {
        ft <= f0 + 1e-4 * gd
    } else {
        let acc = tht <= (1.0 - 1e-5) * viol || ft <= f0 - 1e-5 * viol;
        if acc {
            filter.push(((1.0 - 1e-5) * viol, f0 - 1e-5 * viol));
        }
        acc
    }
}

fn l1_violation(c: &[f64], g: &[f64]) -> f64 {
    c.iter().map(|v| v.abs()).sum::<f64>() + g.iter().map(|v| (-v).max(0.0)).sum::<f64>()
}

fn clamp_to_bounds(tr: &Transcription, z: &mut [f64]) {
    for j in 0..tr.n() {
        if !z[j].is_finite() {
            z[j] = if tr.lb[j].is_finite() { tr.lb[j] } else { 0.0 };
        }
        z[j] = z[j].clamp(tr.lb[j], tr.ub[j]);
    }
}

/// A QP's status, primal `x`, duals `z` and interior-point iterations.
type QpOut = Result<(SolverStatus, Vec<f64>, Vec<f64>, u32), OptimError>;

/// Clarabel's settings for the SQP's QPs. `refine`: iterative refinement of the KKT solves
/// (to 1e-10). Without it each interior-point iteration is one factorisation and two
/// triangular solves; measured with `dynsoar bench optimizer`, 15-27 % less time per solve
/// at M = 50, 100 and 200 with the same iterations (within one) and objectives, and the
/// first 100 conditions of the robustness grid unchanged (100/100, 93 from the default
/// start). The SQP turns it on for the rest of a run after any QP that does not solve.
fn qp_settings(deadline: Option<Instant>, refine: bool) -> DefaultSettings<f64> {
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
fn solve_qp(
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
fn solve_elastic(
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
    let (st, x, z, its) = solve_qp(&p2, &q2, &a2, &b2, &cones, deadline)?;
    Ok((st, x[..n].to_vec(), z[..m].to_vec(), its))
}

/// The last accepted step for the self-scaling: the step `s` (scaled), the QP duals it was
/// taken with, the Lagrangian's gradient at its start with those duals, and `s^T B s`.
type Secant = (Vec<f64>, Vec<f64>, Vec<f64>, f64);

/// Largest dual scaling of the KKT test (see the module doc).
const S_D_MAX: f64 = 10.0;

/// Smallest self-scaling factor of the QP Hessian (see the module doc).
const SELF_SCALE_MIN: f64 = 0.1;

/// Run the SQP from `z0` (physical units).
pub fn solve(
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
    let lay = qp_layout(tr);
    let a_pat = Pattern::new(lay.n_rows, n, &lay.trip);
    let p_trip = p_layout(tr);
    let p_pat = Pattern::new(n, n, &p_trip);
    let cones: Vec<SupportedConeT<f64>> = vec![ZeroConeT(ne), NonnegativeConeT(lay.n_rows - ne)];

    let trace = tracing::enabled!(tracing::Level::TRACE);
    let mut qp_ms = 0.0;
    let mut qps = 0usize;
    let mut qp_iterations = 0usize;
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
    let mut filter: Vec<(f64, f64)> = Vec::new();
    let mut prev_d = vec![0.0; n];
    let mut prev_full = false;
    let mut soc_qps = 0usize;
    let mut was_feas_first = false;
    let mut secant: Option<Secant> = None;
    let rate_entries = if tr.rate_coefs().iter().any(|v| *v > 0.0) {
        9 * tr.m
    } else {
        0
    };
    let mut cached: Option<DefaultSolver<f64>> = None;
    let mut refine = false;
    let theta0 = l1_violation(&pt.c, &pt.g);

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
        let (a_vals, b) = qp_a_b(tr, &lay, &z, &pt);
        let a_mat = a_pat.matrix(&a_vals);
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
            if sy > 0.0 && *sbs > 0.0 && !was_feas_first {
                hscale = (sy / sbs).clamp(SELF_SCALE_MIN, 1.0);
            }
            if trace {
                tracing::trace!("   secant: s'y {sy:.3e} s'Bs {sbs:.3e} scale {hscale:.3}");
            }
        }
        for _attempt in 0..4 {
            let mut p_vals = p_values(tr, &z, &pt, &lam, delta, HessForm::Convex);
            if hscale < 1.0 {
                let nd = p_diag_start(p_vals.len(), n, rate_entries);
                for (i, v) in p_vals.iter_mut().enumerate() {
                    if i < nd {
                        *v *= hscale;
                    } else if i < nd + n {
                        *v = delta + (*v - delta) * hscale;
                    }
                }
            }
            let p_mat = p_pat.matrix(&p_vals);
            last_p = p_vals;
            let tq = Instant::now();
            let r = if elastic {
                let nu_e = (10.0 * nu).max(100.0);
                solve_elastic(&p_mat, &q, &a_mat, &b, ne, ni, nu_e, set.deadline)
            } else if let Some(sv) = cached.as_mut() {
                // Same sparsity every iteration: overwrite the data and re-solve.
                let up = sv
                    .update_P(&p_mat.nzval)
                    .and_then(|_| sv.update_q(&q))
                    .and_then(|_| sv.update_A(&a_mat.nzval))
                    .and_then(|_| sv.update_b(&b));
                match up {
                    Ok(()) => {
                        sv.solve();
                        if trace {
                            tracing::trace!(
                                "   qp: {} interior-point iterations",
                                sv.info.iterations
                            );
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
                let mut sv = DefaultSolver::new(
                    &p_mat,
                    &q,
                    &a_mat,
                    &b,
                    &cones,
                    qp_settings(set.deadline, refine),
                )
                .map_err(|e| OptimError::Backend(format!("{e:?}")))?;
                sv.solve();
                let out = (
                    sv.solution.status,
                    sv.solution.x.clone(),
                    sv.solution.z.clone(),
                    sv.info.iterations,
                );
                if sv.is_data_update_allowed() {
                    cached = Some(sv);
                }
                Ok(out)
            };
            qp_ms += tq.elapsed().as_secs_f64() * 1e3;
            let (st, x, zz, its) = r?;
            qps += 1;
            qp_iterations += its as usize;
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
        let mut alpha = 1.0;
        let mut soc_len = 0.0;
        let mut accepted = None;
        let te = Instant::now();
        let gd = q.iter().zip(&d).map(|(a, b)| a * b).sum::<f64>();
        let feas_first = kkt <= set.tol_kkt && feas > set.tol_feas;
        was_feas_first = feas_first;
        while alpha >= 1e-5 {
            let zt: Vec<f64> = (0..n).map(|j| z[j] + alpha * d[j] * tr.scale[j]).collect();
            let (ft, ct, gt) = tr.eval(&zt);
            let tht = l1_violation(&ct, &gt);
            // Stationary but infeasible: only a step that lowers the violation will do
            // (otherwise flat cycles trade violation for objective without end).
            let ok = (!feas_first || tht <= (1.0 - 1e-5) * viol)
                && filter_accepts(&mut filter, (ft, tht), (pt.f, viol), alpha * gd, theta0);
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
                let persistent = cosine(&d, &prev_d) > 0.9;
                if alpha == 1.0 && prev_full && persistent && gd < 0.0 {
                    if let Some(sv) = cached.as_mut() {
                        let mut p_soc = last_p.clone();
                        let nd = p_diag_start(p_soc.len(), n, rate_entries);
                        for v in p_soc.iter_mut().skip(nd).take(n) {
                            *v += 1.0;
                        }
                        let p_soc_mat = p_pat.matrix(&p_soc);
                        let zero_q = vec![0.0; n];
                        let mut a2 = 2.0;
                        while a2 <= 16.0 {
                            let z2: Vec<f64> = (0..n)
                                .map(|j| (z[j] + a2 * d[j] * tr.scale[j]).clamp(tr.lb[j], tr.ub[j]))
                                .collect();
                            let (_, c2, g2) = tr.eval(&z2);
                            let b2 = qp_b(tr, &lay, &z2, &c2, &g2);
                            let tq = Instant::now();
                            let up = sv
                                .update_P(&p_soc_mat.nzval)
                                .and_then(|_| sv.update_q(&zero_q))
                                .and_then(|_| sv.update_b(&b2));
                            if up.is_err() {
                                break;
                            }
                            sv.solve();
                            qp_ms += tq.elapsed().as_secs_f64() * 1e3;
                            soc_qps += 1;
                            qps += 1;
                            qp_iterations += sv.info.iterations as usize;
                            if !matches!(
                                sv.solution.status,
                                SolverStatus::Solved | SolverStatus::AlmostSolved
                            ) {
                                break;
                            }
                            let z3: Vec<f64> = (0..n)
                                .map(|j| {
                                    (z2[j] + sv.solution.x[j] * tr.scale[j])
                                        .clamp(tr.lb[j], tr.ub[j])
                                })
                                .collect();
                            let (f3, c3, g3) = tr.eval(&z3);
                            let th3 = l1_violation(&c3, &g3);
                            let filt_ok = !filter.iter().any(|&(th, fv)| th3 >= th && f3 >= fv);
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
        eval_ms += te.elapsed().as_secs_f64() * 1e3;
        if trace {
            tracing::trace!(
                "   cos(d, d_prev) {:.3}, corrected extrapolation x{soc_len} ({soc_qps} QPs so far)",
                cosine(&d, &prev_d)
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
            let pm = p_pat.matrix(&last_p);
            let mut sbs = 0.0;
            for c in 0..n {
                for p in pm.colptr[c]..pm.colptr[c + 1] {
                    let r = pm.rowval[p];
                    let w = if r == c { 1.0 } else { 2.0 };
                    sbs += w * pm.nzval[p] * s_step[r] * s_step[c];
                }
            }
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
        qp_ms,
        qps,
        qp_iterations,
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
}
