//! Direct multiple shooting of the cycle problem (eqs. 33-36): the variable layout, the
//! scaled constraint rows, their values and exact derivatives.
//!
//! # Variables (physical units)
//! `z = [x_0, u_0, x_1, u_1, ..., x_{M-1}, u_{M-1}, x_M, t_f]`, `9 M + 7` entries; node `k`'s
//! state at `9 k .. 9 k + 6`, interval `k`'s control at `9 k + 6 .. 9 k + 9`, `t_f` last.
//! The solver works in scaled variables `zeta = z / D` with [`Transcription::scale`].
//!
//! # Rows (all scaled by the scale of the state they concern)
//! Equalities `c(z) = 0`, in this order:
//! 1. defects `(x_{k+1} - F(x_k, u_k, t_f)) / D_x`, `6 M` rows, `F` = RK4 over `t_f / M`;
//! 2. periodicity (eq. 35) for `V, gamma, h, x, y`: `(x_M - x_0) / D`, then
//!    `(psi_M - psi_0 - s 2 pi) / D_psi`, 6 rows;
//! 3. fixes `x_0 / D_x`, `y_0 / D_y`, `psi_0 / D_psi`, 3 rows.
//!
//! Inequalities `g(z) >= 0`:
//! 1. unless `free_heading`: `s (psi_{k+1} - psi_k) / D_psi`, `M` rows;
//! 2. clearance (eq. 36) for every interval `k`, node `j in {k, k+1}`, sign `sigma = +-1`:
//!    `(h_j + sigma (b/2) sin(mu_k) - h_min) / D_h`, `4 M` rows (order: j = k with +, -;
//!    j = k + 1 with +, -);
//! 3. clearance between the nodes, for every interval `k` and sign `sigma = +-1`:
//!    `(h_mid,k + sigma (b/2) sin(mu_k) - h_min) / D_h`, `2 M` rows, with the cubic Hermite
//!    midpoint of the height from the node heights and climb rates `V sin(gamma)`,
//!    `h_mid,k = (h_k + h_{k+1}) / 2 + (t_f / 8 M) (V_k sin gamma_k - V_{k+1} sin gamma_{k+1})`
//!    (eq. 36 holds along the path, not only at the nodes: without these rows a long
//!    interval can dive through the sheared layer below `h_min` between two nodes above it).
//!
//! Bounds `lb <= z <= ub` separately ([`Transcription::lb`], [`Transcription::ub`]).
//! Objective (scaled): `f = -E_sp / t_f / 10 W` (average power) or `-E_sp / 100 J`.

#![allow(clippy::needless_range_loop)]

use super::{CycleProblem, Objective};
use crate::physics::dynamics::{Control, State};
use crate::physics::energy::EnergyTotals;
use crate::physics::integrate::integrate_interval;
use crate::physics::Scalar;
use num_dual::{Derivative, Dual2SVec64, DualSVec64};

/// Objective scale for the average-power objective, W.
pub const POWER_SCALE_W: f64 = 10.0;
/// Objective scale for the cycle-energy objective, J.
pub const ENERGY_SCALE_J: f64 = 100.0;
/// Scales of `[V, psi, gamma, h, x, y]`.
pub const STATE_SCALE: [f64; 6] = [10.0, 1.0, 0.3, 5.0, 20.0, 20.0];

/// Default weight of the thrust regularisation `eps sum_k (T_k / T_max)^2 / M` added to the
/// scaled objective: at most `eps * 10 W` of average power, and it makes the singular
/// (interior-thrust) arcs of the otherwise linear-in-thrust problem well posed.
pub const THRUST_REG: f64 = 1e-3;

/// Number of stage variables `w_k = [x_k, u_k, t_f]`.
pub const NW: usize = 10;

/// Values and derivatives of one shooting interval.
#[derive(Clone, Debug)]
pub struct StageEval {
    /// End state `F(w_k)`.
    pub x_end: [f64; 6],
    /// Energy integrals `[E_sun, E_T, E_wind, E_D]` over the interval, J.
    pub energy: [f64; 4],
    /// Scaled objective contribution `f_k`.
    pub obj: f64,
    /// `dF_i / dw_j` (physical), row-major 6 x 10.
    pub jac: [[f64; NW]; 6],
    /// `d f_k / dw_j` (physical).
    pub obj_grad: [f64; NW],
    /// Hessian of `f_k - sum_i y_i F_i / D_x,i` (physical), when asked for.
    pub hess: Option<[[f64; NW]; NW]>,
}

/// Stage variables other than `x_0` (4) and `y_0` (5): the ones the dual numbers carry.
const ACTIVE: [usize; 8] = [0, 1, 2, 3, 6, 7, 8, 9];
/// Their number.
const NA: usize = 8;

/// Second derivatives of one stage's outputs over its variables `w` (physical units; the
/// rows and columns of `x_0, y_0` are zero, see [`Transcription::stage_curvature`]).
#[derive(Clone, Debug)]
pub struct StageCurvature {
    /// `d2 F_i / dw2` for the six end-state components.
    pub outputs: [[[f64; NW]; NW]; 6],
    /// `d2 f_k / dw2` of the stage's objective contribution.
    pub objective: [[f64; NW]; NW],
}

/// The Hessian of the stage Lagrangian `f_k - sum_i y_i F_i / D_x,i` from the stage's
/// second derivatives.
pub fn stage_lagrangian_hess(curv: &StageCurvature, y: &[f64; 6]) -> [[f64; NW]; NW] {
    let mut hess = curv.objective;
    for (i, out) in curv.outputs.iter().enumerate() {
        let wgt = -y[i] / STATE_SCALE[i];
        if wgt != 0.0 {
            for (hr, or) in hess.iter_mut().zip(out) {
                for (h, o) in hr.iter_mut().zip(or) {
                    *h += wgt * o;
                }
            }
        }
    }
    hess
}

/// The transcribed problem for one turn sign.
#[derive(Clone, Debug)]
pub struct Transcription<'a> {
    /// The cycle problem.
    pub problem: &'a CycleProblem,
    /// Number of intervals `M`.
    pub m: usize,
    /// RK4 substeps per interval.
    pub substeps: usize,
    /// Turn sign `s`.
    pub turn_sign: f64,
    /// Variable scales `D`.
    pub scale: Vec<f64>,
    /// Lower bounds (physical; `-inf` when free).
    pub lb: Vec<f64>,
    /// Upper bounds (physical; `+inf` when free).
    pub ub: Vec<f64>,
    /// Weight of the thrust regularisation in the scaled objective.
    pub thrust_reg: f64,
}

impl<'a> Transcription<'a> {
    /// Layout, scales and bounds for `problem` with turn sign `s`.
    pub fn new(problem: &'a CycleProblem, turn_sign: f64) -> Self {
        let o = &problem.ocp;
        let a = &problem.model.aircraft;
        let m = o.nodes;
        let n = 9 * m + 7;
        let t_scale = o.thrust_max_n.max(1.0);
        let mut scale = vec![1.0; n];
        let mut lb = vec![f64::NEG_INFINITY; n];
        let mut ub = vec![f64::INFINITY; n];
        let inf = f64::INFINITY;
        let xl = [o.v_min_mps, -inf, -o.gamma_max_rad, 0.0, -inf, -inf];
        let xu = [o.v_max_mps, inf, o.gamma_max_rad, o.h_max_m, inf, inf];
        for k in 0..=m {
            for i in 0..6 {
                scale[9 * k + i] = STATE_SCALE[i];
                lb[9 * k + i] = xl[i];
                ub[9 * k + i] = xu[i];
            }
            if k < m {
                let b = 9 * k + 6;
                scale[b] = 0.5;
                scale[b + 1] = 0.5;
                scale[b + 2] = t_scale;
                lb[b] = -a.bank_max_rad;
                ub[b] = a.bank_max_rad;
                lb[b + 1] = 0.0;
                ub[b + 1] = a.cl_max;
                lb[b + 2] = 0.0;
                ub[b + 2] = o.thrust_max_n;
            }
        }
        scale[n - 1] = 5.0;
        lb[n - 1] = o.tf_min_s;
        ub[n - 1] = o.tf_max_s;
        Transcription {
            problem,
            m,
            substeps: o.substeps.max(1),
            turn_sign: if turn_sign < 0.0 { -1.0 } else { 1.0 },
            scale,
            lb,
            ub,
            thrust_reg: THRUST_REG,
        }
    }

    /// Number of variables `9 M + 7`.
    pub fn n(&self) -> usize {
        9 * self.m + 7
    }
    /// Index of node `k`'s state.
    pub fn ix(&self, k: usize) -> usize {
        9 * k
    }
    /// Index of interval `k`'s control.
    pub fn iu(&self, k: usize) -> usize {
        9 * k + 6
    }
    /// Index of `t_f`.
    pub fn itf(&self) -> usize {
        9 * self.m + 6
    }
    /// Number of equality rows.
    pub fn n_eq(&self) -> usize {
        6 * self.m + 9
    }
    /// Whether the monotonic-heading rows are present.
    pub fn monotone(&self) -> bool {
        !self.problem.ocp.free_heading
    }
    /// Number of inequality rows.
    pub fn n_ineq(&self) -> usize {
        6 * self.m + if self.monotone() { self.m } else { 0 }
    }

    /// Node `k`'s state.
    pub fn state(&self, z: &[f64], k: usize) -> State<f64> {
        let i = self.ix(k);
        State::from_array([z[i], z[i + 1], z[i + 2], z[i + 3], z[i + 4], z[i + 5]])
    }
    /// Interval `k`'s control.
    pub fn control(&self, z: &[f64], k: usize) -> Control<f64> {
        let i = self.iu(k);
        Control::from_array([z[i], z[i + 1], z[i + 2]])
    }

    /// Stage variables `w_k = [x_k, u_k, t_f]`.
    pub fn stage_vars(&self, z: &[f64], k: usize) -> [f64; NW] {
        let mut w = [0.0; NW];
        w[..9].copy_from_slice(&z[9 * k..9 * k + 9]);
        w[9] = z[self.itf()];
        w
    }

    /// The stage function, generic: end state, energies, scaled objective contribution.
    pub fn stage_generic<S: Scalar>(&self, w: &[S; NW]) -> ([S; 6], [S; 4], S) {
        let p = self.problem;
        let x = State::from_array([w[0], w[1], w[2], w[3], w[4], w[5]]);
        let u = Control::from_array([w[6], w[7], w[8]]);
        let tf = w[9];
        let dt = tf * (1.0 / self.m as f64);
        let (xe, e) = integrate_interval(&p.model, &x, &u, dt, self.substeps, p.sun_dir, p.i1_w);
        let esp = e[0] - e[1];
        let obj = match p.ocp.objective {
            Objective::AvgPower => -(esp / tf) * (1.0 / POWER_SCALE_W),
            Objective::CycleEnergy => -esp * (1.0 / ENERGY_SCALE_J),
        };
        // Thrust regularisation (see [`THRUST_REG`]): makes singular thrust arcs well posed.
        let tn = w[8] * (1.0 / p.ocp.thrust_max_n.max(1.0));
        let obj = obj + tn * tn * (self.thrust_reg / self.m as f64);
        (xe.to_array(), e, obj)
    }

    /// Stage values only (`f64`).
    pub fn stage_f64(&self, w: &[f64; NW]) -> ([f64; 6], [f64; 4], f64) {
        self.stage_generic(w)
    }

    /// Stage values with first derivatives (forward duals over the 8 stage variables other
    /// than the position, whose columns are exact: see [`Transcription::stage_curvature`]).
    pub fn stage_jac(&self, w: &[f64; NW]) -> StageEval {
        let c = nalgebra::Const::<NA>;
        let wd: [DualSVec64<NA>; NW] =
            std::array::from_fn(|i| match ACTIVE.iter().position(|&a| a == i) {
                Some(p) => {
                    DualSVec64::new(w[i], Derivative::derivative_generic(c, nalgebra::U1, p))
                }
                None => DualSVec64::from_re(w[i]),
            });
        let (xe, e, obj) = self.stage_generic(&wd);
        let mut jac = [[0.0; NW]; 6];
        for (i, row) in jac.iter_mut().enumerate() {
            let d = xe[i].eps.unwrap_generic(c, nalgebra::U1);
            for (p, &j) in ACTIVE.iter().enumerate() {
                row[j] = d[p];
            }
        }
        jac[4][4] = 1.0;
        jac[5][5] = 1.0;
        let og = obj.eps.unwrap_generic(c, nalgebra::U1);
        let mut obj_grad = [0.0; NW];
        for (p, &j) in ACTIVE.iter().enumerate() {
            obj_grad[j] = og[p];
        }
        StageEval {
            x_end: xe.map(|v| v.re),
            energy: e.map(|v| v.re),
            obj: obj.re,
            jac,
            obj_grad,
            hess: None,
        }
    }

    /// Stage values, first derivatives and the Hessian of the stage Lagrangian
    /// `f_k - sum_i y_i F_i / D_x,i` (second-order duals). `y` are the defect multipliers of
    /// this interval.
    pub fn stage_hess(&self, w: &[f64; NW], y: &[f64; 6]) -> StageEval {
        let (mut ev, curv) = self.stage_curvature(w);
        ev.hess = Some(stage_lagrangian_hess(&curv, y));
        ev
    }

    /// Stage values, first derivatives and the second derivatives of every output
    /// (second-order duals), from which [`stage_lagrangian_hess`] forms the stage Lagrangian's
    /// Hessian for any multipliers.
    ///
    /// Eq. 7 does not depend on the horizontal position (the wind depends on `h` only), so
    /// `x_end = x_0 + dx(...)`, `y_end = y_0 + dy(...)` and nothing else depends on `x_0, y_0`:
    /// the duals carry the other 8 stage variables only (64 instead of 100 second
    /// derivatives), and the position columns are filled in exactly.
    pub fn stage_curvature(&self, w: &[f64; NW]) -> (StageEval, StageCurvature) {
        let c = nalgebra::Const::<NA>;
        let wd: [Dual2SVec64<NA>; NW] =
            std::array::from_fn(|i| match ACTIVE.iter().position(|&a| a == i) {
                Some(p) => Dual2SVec64::new(
                    w[i],
                    Derivative::derivative_generic(nalgebra::U1, c, p),
                    Derivative::none(),
                ),
                None => Dual2SVec64::from_re(w[i]),
            });
        let (xe, e, obj) = self.stage_generic(&wd);
        let mut jac = [[0.0; NW]; 6];
        let mut curv = StageCurvature {
            outputs: [[[0.0; NW]; NW]; 6],
            objective: [[0.0; NW]; NW],
        };
        let spread = |v2: &Derivative<f64, f64, nalgebra::Const<NA>, nalgebra::Const<NA>>,
                      out: &mut [[f64; NW]; NW]| {
            let h = v2.unwrap_generic(c, c);
            for (r, &jr) in ACTIVE.iter().enumerate() {
                for (q, &jq) in ACTIVE.iter().enumerate() {
                    out[jr][jq] = h[(r, q)];
                }
            }
        };
        for i in 0..6 {
            let d = xe[i].v1.unwrap_generic(nalgebra::U1, c);
            for (p, &j) in ACTIVE.iter().enumerate() {
                jac[i][j] = d[p];
            }
            spread(&xe[i].v2, &mut curv.outputs[i]);
        }
        jac[4][4] = 1.0;
        jac[5][5] = 1.0;
        let og = obj.v1.unwrap_generic(nalgebra::U1, c);
        spread(&obj.v2, &mut curv.objective);
        let mut obj_grad = [0.0; NW];
        for (r, &jr) in ACTIVE.iter().enumerate() {
            obj_grad[jr] = og[r];
        }
        let ev = StageEval {
            x_end: xe.map(|v| v.re),
            energy: e.map(|v| v.re),
            obj: obj.re,
            jac,
            obj_grad,
            hess: None,
        };
        (ev, curv)
    }

    /// [`Transcription::stage_curvature`]'s second derivatives by forward differences of the
    /// exact (dual-number) first derivatives: one extra [`Transcription::stage_jac`] per
    /// carried variable, symmetrised. The values and first derivatives it returns are the
    /// exact ones at `w`.
    ///
    /// Measured on one stage (M = 100, 3 RK4 substeps): 8 perturbed Jacobians of 9 numbers
    /// per value cost about 60 us against 160 us for one second-order dual pass of 73 numbers
    /// per value. The step `h_j = 1e-7 max(|w_j|, D_j)` (`D_j` the variable's scale) is near
    /// the square root of the machine epsilon in relative terms, so the entries agree with the
    /// exact ones to about 1e-6 of the block's size (tested), far below what the convexified
    /// QP model changes.
    pub fn stage_curvature_fd(&self, w: &[f64; NW]) -> (StageEval, StageCurvature) {
        let base = self.stage_jac(w);
        let mut curv = StageCurvature {
            outputs: [[[0.0; NW]; NW]; 6],
            objective: [[0.0; NW]; NW],
        };
        for &c in ACTIVE.iter() {
            let d = if c < 9 {
                self.scale[c]
            } else {
                self.scale[self.itf()]
            };
            let h = 1e-7 * w[c].abs().max(d);
            let mut wp = *w;
            wp[c] += h;
            let h = wp[c] - w[c];
            let ev = self.stage_jac(&wp);
            for i in 0..6 {
                for &r in ACTIVE.iter() {
                    curv.outputs[i][r][c] = (ev.jac[i][r] - base.jac[i][r]) / h;
                }
            }
            for &r in ACTIVE.iter() {
                curv.objective[r][c] = (ev.obj_grad[r] - base.obj_grad[r]) / h;
            }
        }
        let sym = |m: &mut [[f64; NW]; NW]| {
            for r in 0..NW {
                for c in 0..r {
                    let v = 0.5 * (m[r][c] + m[c][r]);
                    m[r][c] = v;
                    m[c][r] = v;
                }
            }
        };
        for out in curv.outputs.iter_mut() {
            sym(out);
        }
        sym(&mut curv.objective);
        (base, curv)
    }

    /// The variable vector of a solution with this transcription's node count.
    pub fn pack(&self, sol: &super::CycleSolution) -> Option<Vec<f64>> {
        if sol.controls.len() != self.m || sol.states.len() != self.m + 1 {
            return None;
        }
        let mut z = vec![0.0; self.n()];
        for (k, x) in sol.states.iter().enumerate() {
            let i = self.ix(k);
            z[i..i + 6].copy_from_slice(&x.to_array());
        }
        for (k, u) in sol.controls.iter().enumerate() {
            let i = self.iu(k);
            z[i..i + 3].copy_from_slice(&u.to_array());
        }
        z[self.itf()] = sol.tf_s;
        Some(z)
    }

    /// Coefficients `c_j` of the control-smoothness penalty in scaled variables:
    /// `f_rate = sum_k sum_j c_j (zeta_{k+1,j} - zeta_{k,j})^2` (cyclic), zero when the weight
    /// is 0 (see [`super::OcpSettings::control_rate_weight_w`]).
    pub fn rate_coefs(&self) -> [f64; 3] {
        let o = &self.problem.ocp;
        let w = o.control_rate_weight_w;
        if w.is_nan() || w <= 0.0 {
            return [0.0; 3];
        }
        let a = &self.problem.model.aircraft;
        let range = [2.0 * a.bank_max_rad, a.cl_max, o.thrust_max_n];
        let base = w / POWER_SCALE_W * self.m as f64 / 100.0;
        std::array::from_fn(|j| {
            let d = self.scale[self.iu(0) + j];
            if range[j] > 0.0 {
                base * (d / range[j]).powi(2)
            } else {
                0.0
            }
        })
    }

    /// The control-smoothness penalty (scaled objective units).
    pub fn rate_penalty(&self, z: &[f64]) -> f64 {
        let c = self.rate_coefs();
        if c.iter().all(|v| *v == 0.0) {
            return 0.0;
        }
        let mut f = 0.0;
        for k in 0..self.m {
            let (a, b) = (self.iu(k), self.iu((k + 1) % self.m));
            for j in 0..3 {
                let d = (z[b + j] - z[a + j]) / self.scale[a + j];
                f += c[j] * d * d;
            }
        }
        f
    }

    /// Scaled objective `f(z)`.
    pub fn objective(&self, z: &[f64]) -> f64 {
        (0..self.m)
            .map(|k| self.stage_f64(&self.stage_vars(z, k)).2)
            .sum::<f64>()
            + self.rate_penalty(z)
    }

    /// Energy totals over the cycle with the transcription's integrator.
    pub fn energy_totals(&self, z: &[f64]) -> EnergyTotals {
        let mut e = [0.0; 4];
        for k in 0..self.m {
            let (_, ek, _) = self.stage_f64(&self.stage_vars(z, k));
            for i in 0..4 {
                e[i] += ek[i];
            }
        }
        EnergyTotals::from_array(e)
    }

    /// Equality and inequality rows at `z` (scaled), from precomputed stage end states.
    pub fn rows_from_stages(&self, z: &[f64], x_end: &[[f64; 6]]) -> (Vec<f64>, Vec<f64>) {
        let m = self.m;
        let mut c = Vec::with_capacity(self.n_eq());
        for (k, xe) in x_end.iter().enumerate().take(m) {
            let nx = self.ix(k + 1);
            for i in 0..6 {
                c.push((z[nx + i] - xe[i]) / STATE_SCALE[i]);
            }
        }
        let (i0, im) = (self.ix(0), self.ix(m));
        for i in [0usize, 2, 3, 4, 5] {
            c.push((z[im + i] - z[i0 + i]) / STATE_SCALE[i]);
        }
        c.push((z[im + 1] - z[i0 + 1] - self.turn_sign * std::f64::consts::TAU) / STATE_SCALE[1]);
        c.push(z[i0 + 4] / STATE_SCALE[4]);
        c.push(z[i0 + 5] / STATE_SCALE[5]);
        c.push(z[i0 + 1] / STATE_SCALE[1]);
        let mut g = Vec::with_capacity(self.n_ineq());
        if self.monotone() {
            for k in 0..m {
                g.push(
                    self.turn_sign * (z[self.ix(k + 1) + 1] - z[self.ix(k) + 1]) / STATE_SCALE[1],
                );
            }
        }
        let b2 = 0.5 * self.problem.model.aircraft.wing_span_m;
        let hmin = self.problem.ocp.h_min_m;
        for k in 0..m {
            let smu = z[self.iu(k)].sin();
            for j in [k, k + 1] {
                let h = z[self.ix(j) + 3];
                g.push((h + b2 * smu - hmin) / STATE_SCALE[3]);
                g.push((h - b2 * smu - hmin) / STATE_SCALE[3]);
            }
        }
        for k in 0..m {
            let smu = z[self.iu(k)].sin();
            let h = self.mid_height_m(z, k);
            g.push((h + b2 * smu - hmin) / STATE_SCALE[3]);
            g.push((h - b2 * smu - hmin) / STATE_SCALE[3]);
        }
        (c, g)
    }

    /// Height at the middle of interval `k`, m: the cubic Hermite interpolant of the node
    /// heights and climb rates `V sin(gamma)` (the wind is horizontal, so the air-relative
    /// climb rate is the inertial one), `(h_k + h_{k+1}) / 2 + (t_f / 8 M) (hdot_k - hdot_{k+1})`.
    pub fn mid_height_m(&self, z: &[f64], k: usize) -> f64 {
        let (a, b) = (self.ix(k), self.ix(k + 1));
        let dt = z[self.itf()] / self.m as f64;
        let hd = |i: usize| z[i] * z[i + 2].sin();
        0.5 * (z[a + 3] + z[b + 3]) + dt / 8.0 * (hd(a) - hd(b))
    }

    /// Equality and inequality rows at `z` (scaled).
    pub fn rows(&self, z: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let xe: Vec<[f64; 6]> = (0..self.m)
            .map(|k| self.stage_f64(&self.stage_vars(z, k)).0)
            .collect();
        self.rows_from_stages(z, &xe)
    }

    /// Objective and rows at `z` in one pass.
    pub fn eval(&self, z: &[f64]) -> (f64, Vec<f64>, Vec<f64>) {
        let mut f = 0.0;
        let xe: Vec<[f64; 6]> = (0..self.m)
            .map(|k| {
                let (x, _, o) = self.stage_f64(&self.stage_vars(z, k));
                f += o;
                x
            })
            .collect();
        let (c, g) = self.rows_from_stages(z, &xe);
        (f + self.rate_penalty(z), c, g)
    }

    /// Scaled constraint violation (inf-norm) of rows and bounds.
    pub fn violation(&self, z: &[f64], c: &[f64], g: &[f64]) -> f64 {
        let mut v = 0.0f64;
        for x in c {
            v = v.max(x.abs());
        }
        for x in g {
            v = v.max(-x);
        }
        for j in 0..self.n() {
            v = v.max((self.lb[j] - z[j]) / self.scale[j]);
            v = v.max((z[j] - self.ub[j]) / self.scale[j]);
        }
        v
    }

    /// Scaled Lagrangian `f + y^T c - lambda^T g - z_l^T (z - lb)/D + z_u^T (z - ub)/D`
    /// (the bound terms only for finite bounds), for independent KKT checks.
    pub fn lagrangian(&self, z: &[f64], mult: &super::Multipliers) -> f64 {
        let (f, c, g) = self.eval(z);
        let mut l = f;
        for (a, b) in c.iter().zip(&mult.eq) {
            l += a * b;
        }
        for (a, b) in g.iter().zip(&mult.ineq) {
            l -= a * b;
        }
        for j in 0..self.n() {
            if self.lb[j].is_finite() {
                l -=
                    mult.lower.get(j).copied().unwrap_or(0.0) * (z[j] - self.lb[j]) / self.scale[j];
            }
            if self.ub[j].is_finite() {
                l +=
                    mult.upper.get(j).copied().unwrap_or(0.0) * (z[j] - self.ub[j]) / self.scale[j];
            }
        }
        l
    }
}
