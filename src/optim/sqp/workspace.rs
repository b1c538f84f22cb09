//! The QP's fixed structure and its data at an iterate.
//!
//! The sparsity of the QP (which rows of `A`, which entries of `P`, the cone sizes) depends on
//! the transcription's shape only: `M`, the loiter rows, which bounds are finite and whether
//! the smoothness penalty is on. [`Workspace`] holds it; [`super::solve`] keeps one per thread
//! and reuses it for the next run of the same shape (the companion's re-plans, the starts of
//! a multistart), so only the values are assembled per iteration: [`qp_a_b`] (`A`, `b`),
//! [`qp_b`] (`b` alone, for the line search's correction QPs) and [`grad_q`] (`q`).
//!
//! Variables and rows are scaled: `zeta = z / D` with [`Transcription::scale`], the defect
//! rows by [`STATE_SCALE`], the clearance rows (eq. 36) by the height scale.
//! Clarabel's form is `A d + s = b`, `s` in the zero cone (defects, eq. 34; periodicity,
//! eq. 35; the invariance rows) then the nonnegative cone (loiter, clearance, bounds).

#![allow(clippy::needless_range_loop)]

use super::Point;
use crate::optim::transcription::{Transcription, NW, STATE_SCALE};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{NonnegativeConeT, SupportedConeT, ZeroConeT};

/// A fixed sparsity pattern: triplets in a fixed order mapped to CSC positions.
pub(super) struct Pattern {
    m: usize,
    n: usize,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    map: Vec<usize>,
}

impl Pattern {
    pub(super) fn new(m: usize, n: usize, trip: &[(usize, usize)]) -> Pattern {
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

    pub(super) fn matrix(&self, vals: &[f64]) -> CscMatrix<f64> {
        let mut nz = vec![0.0; self.rowval.len()];
        for (t, v) in vals.iter().enumerate() {
            nz[self.map[t]] += v;
        }
        CscMatrix::new(self.m, self.n, self.colptr.clone(), self.rowval.clone(), nz)
    }
}

/// Map stage variable `j` of interval `k` to the global index.
pub(super) fn var(tr: &Transcription, k: usize, j: usize) -> usize {
    if j < 9 {
        9 * k + j
    } else {
        tr.itf()
    }
}

/// What the QP's structure depends on: equal shapes give equal layouts.
#[derive(Clone, Debug, PartialEq)]
struct Shape {
    m: usize,
    n: usize,
    n_eq: usize,
    n_ineq: usize,
    monotone: bool,
    rate: bool,
    lb_finite: Vec<bool>,
    ub_finite: Vec<bool>,
}

impl Shape {
    fn of(tr: &Transcription) -> Shape {
        Shape {
            m: tr.m,
            n: tr.n(),
            n_eq: tr.n_eq(),
            n_ineq: tr.n_ineq(),
            monotone: tr.monotone(),
            rate: rate_on(tr),
            lb_finite: tr.lb.iter().map(|v| v.is_finite()).collect(),
            ub_finite: tr.ub.iter().map(|v| v.is_finite()).collect(),
        }
    }
}

/// Whether the control-smoothness penalty adds entries to `P` and `q`.
pub(super) fn rate_on(tr: &Transcription) -> bool {
    tr.rate_coefs().iter().any(|v| *v > 0.0)
}

/// The QP's structure for one transcription shape, kept between runs of that shape.
///
/// The Clarabel solver itself is not kept between runs: it keeps the equilibration of its
/// first QP, which suits the iterations of one run but not a new start.
pub struct Workspace {
    shape: Shape,
    /// Triplets of `A` and the bound rows.
    pub(super) lay: QpLayout,
    /// `A`'s sparsity.
    pub(super) a_pat: Pattern,
    /// `P`'s sparsity (upper triangle).
    pub(super) p_pat: Pattern,
    /// Zero cone for the equalities, nonnegative cone for the rest.
    pub(super) cones: Vec<SupportedConeT<f64>>,
    /// Entries of the smoothness penalty at the end of [`super::hessian::p_values`]'s output.
    pub(super) rate_entries: usize,
}

impl Workspace {
    /// The structure of `tr`'s QP.
    pub fn new(tr: &Transcription) -> Workspace {
        let n = tr.n();
        let ne = tr.n_eq();
        let lay = qp_layout(tr);
        let a_pat = Pattern::new(lay.n_rows, n, &lay.trip);
        let p_pat = Pattern::new(n, n, &p_layout(tr));
        let cones = vec![ZeroConeT(ne), NonnegativeConeT(lay.n_rows - ne)];
        let rate_entries = if rate_on(tr) { 9 * tr.m } else { 0 };
        Workspace {
            shape: Shape::of(tr),
            lay,
            a_pat,
            p_pat,
            cones,
            rate_entries,
        }
    }

    /// Whether this workspace is the structure of `tr`'s QP.
    pub fn fits(&self, tr: &Transcription) -> bool {
        self.shape == Shape::of(tr)
    }
}

/// Rows of the QP's `A` in a fixed triplet order, and the cone sizes.
pub(super) struct QpLayout {
    pub(super) trip: Vec<(usize, usize)>,
    pub(super) n_rows: usize,
    pub(super) bound_up: Vec<usize>,
    pub(super) bound_lo: Vec<usize>,
}

/// The triplets of `A`: defects, periodicity and invariance rows (the zero cone), then the
/// loiter, clearance and bound rows (the nonnegative cone).
pub(super) fn qp_layout(tr: &Transcription) -> QpLayout {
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
pub(super) fn qp_a_b(
    tr: &Transcription,
    lay: &QpLayout,
    z: &[f64],
    pt: &Point,
) -> (Vec<f64>, Vec<f64>) {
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
pub(super) fn qp_b(
    tr: &Transcription,
    lay: &QpLayout,
    z: &[f64],
    c: &[f64],
    g: &[f64],
) -> Vec<f64> {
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

/// Upper-triangle triplets of the QP's `P`: the stage blocks, the diagonal, the smoothness
/// penalty's pairs (the order [`super::hessian::p_values`] fills).
pub(super) fn p_layout(tr: &Transcription) -> Vec<(usize, usize)> {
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

/// The QP's linear term: the objective's gradient in scaled variables, smoothness penalty
/// included.
pub(super) fn grad_q(tr: &Transcription, z: &[f64], pt: &Point) -> Vec<f64> {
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
