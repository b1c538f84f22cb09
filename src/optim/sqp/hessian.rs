//! The QP's Hessian: the Lagrangian's curvature made convex, and its self-scaling.
//!
//! `H` is the Hessian of the Lagrangian `f + y^T c - lambda^T g` in scaled variables,
//! assembled from the stage-wise 10 x 10 blocks `[x_k, u_k, t_f]` (forward differences of the
//! exact dual-number Jacobians through RK4 (eq. 34) and eq. 7,
//! [`crate::optim::transcription::Transcription::stage_curvature_fd`]) plus the clearance
//! rows' (eq. 36) curvature in the bank and, at the interval midpoints, in `V`, `gamma`, `t_f`.
//!
//! Convexification ([`HessForm::Convex`]): each block, its `t_f` row and column removed, has
//! its negative eigenvalues clipped to 0 ([`clip_psd`]); the `t_f` curvature is the exact sum
//! over the stages, floored at 1e-4, and its cross terms are dropped: every block clipped with
//! its `t_f` row adds a positive part the other stages no longer cancel, and the `M`-fold
//! over-stated `t_f` curvature made the iterate creep toward a `t_f` bound. A proximal
//! `delta I` is added on the diagonal. The second derivatives are forward differences of the
//! exact Jacobians: the same iterations and objectives as second-order duals at a third of the
//! evaluation time ([`HessForm::Exact`], unclipped, is checked against central differences).
//!
//! Self-scaling (Oren-Luenberger): after each accepted step `s` (scaled) the secant
//! `y = grad L(z + s) - grad L(z)`, both with that iteration's QP multipliers, gives the
//! curvature the clipped Hessian `B` should have had along `s`; when `s^T y < s^T B s` the next
//! QP's Hessian (all but the proximal term) is scaled by `s^T y / s^T B s`, at least 0.1
//! ([`self_scale`], [`scale_p`]). Clipping the stage blocks' negative eigenvalues over-states
//! the curvature of the coupled problem, and this puts the step back near Newton's along the
//! direction the iterates move. It is suspended after an iteration in which feasibility first
//! held: a longer step there only adds violation to cut back.

#![allow(clippy::needless_range_loop)]

use super::workspace::var;
use super::Point;
use crate::optim::transcription::Transcription;
use crate::optim::transcription::{NW, STATE_SCALE};
use clarabel::algebra::CscMatrix;
use nalgebra::{allocator::Allocator, Const, DefaultAllocator, DimDiff, DimSub, U1};

/// Smallest self-scaling factor of the QP Hessian (see [`self_scale`]).
pub(super) const SELF_SCALE_MIN: f64 = 0.1;

/// The last accepted step for the self-scaling: the step `s` (scaled), the QP duals it was
/// taken with, the Lagrangian's gradient at its start with those duals, and `s^T B s`.
pub(super) type Secant = (Vec<f64>, Vec<f64>, Vec<f64>, f64);

/// Clip the eigenvalues of a symmetric `N x N` matrix to `>= 0` (the matrix is symmetrised
/// first): `V max(Lambda, 0) V^T` of its eigen-decomposition. A positive semidefinite matrix
/// comes back unchanged up to rounding.
pub(super) fn clip_psd<const N: usize>(h: &[[f64; N]; N]) -> [[f64; N]; N]
where
    Const<N>: DimSub<U1>,
    DefaultAllocator:
        Allocator<Const<N>, Const<N>> + Allocator<DimDiff<Const<N>, U1>> + Allocator<Const<N>>,
{
    let m = nalgebra::OMatrix::<f64, Const<N>, Const<N>>::from_fn(|r, c| 0.5 * (h[r][c] + h[c][r]));
    let eig = m.symmetric_eigen();
    let mut out = [[0.0; N]; N];
    let vals = eig.eigenvalues.map(|v| v.max(0.0));
    for (i, &l) in vals.iter().enumerate() {
        if l == 0.0 {
            continue;
        }
        let v = eig.eigenvectors.column(i);
        for r in 0..N {
            for c in 0..N {
                out[r][c] += l * v[r] * v[c];
            }
        }
    }
    out
}

/// Which Hessian [`p_values`] assembles.
#[derive(Clone, Copy)]
pub(super) enum HessForm {
    /// Stage blocks clipped to positive semidefinite, `t_f` apart (the QP's).
    Convex,
    /// The exact stage blocks, `t_f` cross terms included: what the convex form clips,
    /// checked against central differences of the Lagrangian's gradient in the tests.
    #[cfg_attr(not(test), allow(dead_code))]
    Exact,
}

/// The QP's `P` in [`super::workspace::p_layout`]'s order, scaled variables: per interval the
/// 10 x 10 block of the stage Lagrangian (defect multipliers in [`Point`]'s stages, the
/// clearance rows' curvature in the bank from `lam`), then the diagonal `delta` (with the
/// `t_f` curvature summed over the stages in the convex form), then the smoothness penalty.
pub(super) fn p_values(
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

/// Where the diagonal (proximal) entries start in [`p_values`]'s output of length `len`: after
/// the stage blocks, before the `rate_entries` of the smoothness penalty.
pub(super) fn p_diag_start(len: usize, n: usize, rate_entries: usize) -> usize {
    len - n - rate_entries
}

/// The Oren-Luenberger factor from the last step's secant: `s^T y / s^T B s` in
/// `[SELF_SCALE_MIN, 1]` when both are positive, else 1. `suspended` (feasibility first held
/// in the last iteration: a longer step there only adds violation to cut back) gives 1.
pub(super) fn self_scale(sy: f64, sbs: f64, suspended: bool) -> f64 {
    if sy > 0.0 && sbs > 0.0 && !suspended {
        (sy / sbs).clamp(SELF_SCALE_MIN, 1.0)
    } else {
        1.0
    }
}

/// Scale [`p_values`]'s output by `hscale`, all but the proximal `delta` on the diagonal.
pub(super) fn scale_p(p_vals: &mut [f64], n: usize, rate_entries: usize, delta: f64, hscale: f64) {
    let nd = p_diag_start(p_vals.len(), n, rate_entries);
    for (i, v) in p_vals.iter_mut().enumerate() {
        if i < nd {
            *v *= hscale;
        } else if i < nd + n {
            *v = delta + (*v - delta) * hscale;
        }
    }
}

/// `s^T P s` for `P` stored as its upper triangle.
pub(super) fn quad_form_upper(pm: &CscMatrix<f64>, s: &[f64]) -> f64 {
    let mut sbs = 0.0;
    for c in 0..pm.n {
        for p in pm.colptr[c]..pm.colptr[c + 1] {
            let r = pm.rowval[p];
            let w = if r == c { 1.0 } else { 2.0 };
            sbs += w * pm.nzval[p] * s[r] * s[c];
        }
    }
    sbs
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eigenvalues<const N: usize>(h: &[[f64; N]; N]) -> Vec<f64>
    where
        Const<N>: DimSub<U1>,
        DefaultAllocator:
            Allocator<Const<N>, Const<N>> + Allocator<DimDiff<Const<N>, U1>> + Allocator<Const<N>>,
    {
        let m = nalgebra::OMatrix::<f64, Const<N>, Const<N>>::from_fn(|r, c| h[r][c]);
        let mut v: Vec<f64> = m.symmetric_eigen().eigenvalues.iter().copied().collect();
        v.sort_by(f64::total_cmp);
        v
    }

    fn close<const N: usize>(a: &[[f64; N]; N], b: &[[f64; N]; N], tol: f64) -> bool {
        (0..N).all(|r| (0..N).all(|c| (a[r][c] - b[r][c]).abs() <= tol))
    }

    #[test]
    fn an_indefinite_2x2_keeps_its_positive_eigenpair() {
        // Eigenvalues 3 (along [1, 1]) and -1 (along [1, -1]).
        let h = [[1.0, 2.0], [2.0, 1.0]];
        let c = clip_psd(&h);
        assert!(close(&c, &[[1.5, 1.5], [1.5, 1.5]], 1e-12), "{c:?}");
        let ev = eigenvalues(&c);
        assert!(ev[0].abs() < 1e-12 && (ev[1] - 3.0).abs() < 1e-12, "{ev:?}");
    }

    #[test]
    fn an_indefinite_3x3_gets_its_negative_eigenvalues_clipped_to_zero() {
        // Q diag(4, -2, 1) Q^T for a rotation Q.
        let (s, c) = 0.7f64.sin_cos();
        let q = nalgebra::Matrix3::new(c, -s, 0.0, s * 0.6, c * 0.6, -0.8, s * 0.8, c * 0.8, 0.6);
        let h = q
            * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(4.0, -2.0, 1.0))
            * q.transpose();
        let ha: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|k| h[(r, k)]));
        let out = clip_psd(&ha);
        let ev = eigenvalues(&out);
        assert!(ev[0].abs() < 1e-12, "{ev:?}");
        assert!(
            (ev[1] - 1.0).abs() < 1e-12 && (ev[2] - 4.0).abs() < 1e-12,
            "{ev:?}"
        );
        let want = q
            * nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(4.0, 0.0, 1.0))
            * q.transpose();
        let wa: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|k| want[(r, k)]));
        assert!(close(&out, &wa, 1e-12), "{out:?}");
    }

    #[test]
    fn a_psd_matrix_is_unchanged_and_an_unsymmetric_one_is_symmetrised() {
        let h = [[2.0, 1.0, 0.0], [1.0, 2.0, 0.5], [0.0, 0.5, 0.0]];
        assert!(
            eigenvalues(&h)[0] < 0.0,
            "the test matrix must be indefinite"
        );
        let psd = [[2.0, 1.0, 0.0], [1.0, 2.0, 0.5], [0.0, 0.5, 1.0]];
        assert!(close(&clip_psd(&psd), &psd, 1e-12));
        // Only the symmetric part counts.
        let skew = [[2.0, 1.5, 0.0], [0.5, 2.0, 1.0], [0.0, 0.0, 1.0]];
        assert!(close(&clip_psd(&skew), &psd, 1e-12));
        // The stage block size of the QP.
        let mut big = [[0.0; NW]; NW];
        for (i, row) in big.iter_mut().enumerate() {
            row[i] = i as f64 - 3.0;
        }
        let ev = eigenvalues(&clip_psd(&big));
        assert_eq!(ev.iter().filter(|v| v.abs() < 1e-12).count(), 4, "{ev:?}");
        assert!((ev[NW - 1] - 6.0).abs() < 1e-12);
    }

    #[test]
    fn the_self_scaling_is_clamped_and_suspended() {
        assert_eq!(self_scale(0.5, 1.0, false), 0.5);
        assert_eq!(self_scale(0.01, 1.0, false), SELF_SCALE_MIN);
        assert_eq!(self_scale(3.0, 1.0, false), 1.0);
        assert_eq!(self_scale(-1.0, 1.0, false), 1.0);
        assert_eq!(self_scale(0.5, 0.0, false), 1.0);
        assert_eq!(self_scale(0.5, 1.0, true), 1.0);
        // Blocks scaled, the proximal term kept, the smoothness entries untouched.
        let (n, rate, delta) = (2, 1, 0.1);
        let mut p = vec![4.0, 2.0, delta + 1.0, delta, 7.0];
        scale_p(&mut p, n, rate, delta, 0.5);
        assert_eq!(p, vec![2.0, 1.0, delta + 0.5, delta, 7.0]);
    }

    #[test]
    fn the_quadratic_form_counts_the_off_diagonal_twice() {
        // P = [[2, 1], [1, 3]] as its upper triangle.
        let pm = CscMatrix::new(2, 2, vec![0, 1, 3], vec![0, 0, 1], vec![2.0, 1.0, 3.0]);
        let s = [1.0, -2.0];
        assert_eq!(quad_form_upper(&pm, &s), 2.0 - 4.0 + 12.0);
    }
}
