//! The flown plan: one periodic cycle in the wind-aligned paper frame (`x` downwind, `y`
//! left of downwind, `h` up; `psi` from `+y` toward `+x`), with the lookups the tracker needs.
//!
//! A plan comes from the optimiser (`dynsoar::optim::solve_cycle`, see [`super::planner`]);
//! only converged solutions become plans.

use crate::physics::dynamics::{Control, State};
use crate::physics::energy::EnergyTotals;
use crate::physics::frames::wrap_pi;
use crate::physics::wind::WindField;

/// A periodic cycle ready to fly.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Cycle period `t_f`, s.
    pub tf_s: f64,
    /// Node times `0..t_f` (M+1).
    pub t_s: Vec<f64>,
    /// Node states (M+1), `psi` continuous (unwrapped).
    pub states: Vec<State<f64>>,
    /// Interval controls (M), piecewise constant.
    pub controls: Vec<Control<f64>>,
    /// Energies per cycle (eqs. 8, 15), J.
    pub energy: EnergyTotals,
    /// `E_sp / t_f`, W.
    pub avg_net_power_w: f64,
    /// Average net power of the same aircraft in the same sun without wind, W (None until
    /// that plan exists).
    pub no_wind_power_w: Option<f64>,
    /// +1 when `psi` increases over the cycle, -1 when it decreases.
    pub turn_sign: f64,
    /// Wind field the plan was made for (wind frame profile + FROM direction).
    pub wind: WindField,
    /// `I_1` the plan was made for, W.
    pub i1_w: f64,
    /// Battery state of charge when planned (0..1, NaN when unknown).
    pub soc: f64,
    /// Solve time, ms.
    pub solve_ms: f64,
    /// SQP iterations.
    pub iterations: usize,
}

impl Plan {
    /// Minimum height over the nodes, m.
    pub fn min_height_m(&self) -> f64 {
        self.states
            .iter()
            .map(|s| s.h_m)
            .fold(f64::INFINITY, f64::min)
    }

    /// Maximum height over the nodes, m.
    pub fn max_height_m(&self) -> f64 {
        self.states
            .iter()
            .map(|s| s.h_m)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// Mean height over the nodes, m.
    pub fn mean_height_m(&self) -> f64 {
        self.states.iter().map(|s| s.h_m).sum::<f64>() / self.states.len().max(1) as f64
    }

    /// The same cycle moved vertically so that its mean height is `h_mean_m`, but never so low
    /// that a node's height is below `clearance_m + half_span_m` (eq. 36's wingtip clearance
    /// at any bank). Only for calm air, where a cycle is the same at every height (no wind
    /// gradient, one air density): the optimiser leaves a calm cycle's height wherever its
    /// start was, which can be 150 m from the height flown.
    pub fn moved_to_height(&self, h_mean_m: f64, clearance_m: f64, half_span_m: f64) -> Plan {
        let mut p = self.clone();
        if !(h_mean_m.is_finite() && clearance_m.is_finite() && half_span_m.is_finite()) {
            return p;
        }
        let lowest = clearance_m + half_span_m;
        let dh = (h_mean_m - self.mean_height_m()).max(lowest - self.min_height_m());
        if dh.is_finite() {
            for s in &mut p.states {
                s.h_m += dh;
            }
        }
        p
    }

    /// Gain of dynamic soaring: average net power over the no-wind plan's, W.
    pub fn gain_w(&self) -> Option<f64> {
        self.no_wind_power_w.map(|p| self.avg_net_power_w - p)
    }

    /// Is the plan well formed (sizes, finite values, positive period)?
    pub fn is_valid(&self) -> bool {
        let m = self.controls.len();
        m >= 2
            && self.states.len() == m + 1
            && self.t_s.len() == m + 1
            && self.tf_s.is_finite()
            && self.tf_s > 0.0
            && self
                .states
                .iter()
                .all(|s| s.to_array().iter().all(|v| v.is_finite()))
            && self
                .controls
                .iter()
                .all(|u| u.to_array().iter().all(|v| v.is_finite()))
            && self.avg_net_power_w.is_finite()
    }

    /// State (linear between nodes) and control (piecewise constant) at time `t` (wrapped
    /// modulo `t_f`).
    pub fn sample(&self, t_s: f64) -> (State<f64>, Control<f64>) {
        let m = self.controls.len();
        let t = t_s.rem_euclid(self.tf_s);
        let i = match self
            .t_s
            .binary_search_by(|x| x.partial_cmp(&t).unwrap_or(std::cmp::Ordering::Less))
        {
            Ok(i) => i.min(m - 1),
            Err(i) => i.saturating_sub(1).min(m - 1),
        };
        let (t0, t1) = (self.t_s[i], self.t_s[i + 1]);
        let f = if t1 > t0 {
            ((t - t0) / (t1 - t0)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let a = self.states[i].to_array();
        let b = self.states[i + 1].to_array();
        let mut s = [0.0; 6];
        for k in 0..6 {
            s[k] = a[k] + f * (b[k] - a[k]);
        }
        (State::from_array(s), self.controls[i])
    }

    /// Time along the cycle at which the planned heading equals `psi_rad` (wind frame),
    /// choosing among the crossings the one nearest to `near_t_s` (the phase predicted from
    /// the previous one). `psi` is monotonic over a loiter cycle, so there is one crossing
    /// per cycle; `None` only if the plan never reaches that heading.
    pub fn phase_from_heading(&self, psi_rad: f64, near_t_s: Option<f64>) -> Option<f64> {
        let cost = |t: f64| match near_t_s {
            Some(n) => {
                let d = (t - n.rem_euclid(self.tf_s)).abs();
                d.min(self.tf_s - d)
            }
            None => 0.0,
        };
        self.heading_crossings(psi_rad)
            .into_iter()
            .map(|t| (cost(t), t))
            .fold(None, |best: Option<(f64, f64)>, (c, t)| match best {
                Some((bc, _)) if bc <= c => best,
                _ => Some((c, t)),
            })
            .map(|(_, t)| t)
    }

    /// Every time along the cycle at which the planned heading equals `psi_rad` (wind
    /// frame). The plan's heading can stay nearly constant over a straight segment, so there
    /// may be several (or a whole run of) crossings.
    pub fn heading_crossings(&self, psi_rad: f64) -> Vec<f64> {
        let m = self.controls.len();
        let mut out = Vec::new();
        for i in 0..m {
            let d0 = wrap_pi(self.states[i].psi_rad - psi_rad);
            let d1 = d0 + (self.states[i + 1].psi_rad - self.states[i].psi_rad);
            if (d0 <= 0.0 && d1 >= 0.0) || (d0 >= 0.0 && d1 <= 0.0) {
                let f = if (d1 - d0).abs() > 1e-12 {
                    (-d0 / (d1 - d0)).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                out.push(self.t_s[i] + f * (self.t_s[i + 1] - self.t_s[i]));
            }
        }
        out
    }
}

/// A steady banked circle at constant height and airspeed: the trivially periodic cycle of
/// eq. 7 (no height change, so no wind-gradient power). Level turn: `L cos(mu) = m g`,
/// `T = D`, `psi_dot = g tan(mu) / V`. Used as a reference in tests and as the "no DS"
/// comparison of the tracker; it is never flown as a DS plan.
pub fn steady_circle(
    model: &crate::physics::dynamics::FlightModel,
    v_mps: f64,
    h_m: f64,
    mu_rad: f64,
    nodes: usize,
) -> Plan {
    let ac = &model.aircraft;
    let g = model.g_mps2;
    let q = 0.5 * model.rho_kg_m3 * v_mps * v_mps * ac.wing_area_m2;
    let cl = ac.mass_kg * g / (q * mu_rad.cos());
    let drag = q * (ac.cd0 + ac.k_d * cl * cl);
    let psi_dot = g * mu_rad.tan() / v_mps;
    let tf = std::f64::consts::TAU / psi_dot.abs();
    let m = nodes.max(4);
    let vw = model.wind.speed_mps(h_m);
    let radius = v_mps / psi_dot;
    let mut t_s = Vec::with_capacity(m + 1);
    let mut states = Vec::with_capacity(m + 1);
    for k in 0..=m {
        let t = tf * k as f64 / m as f64;
        let psi = psi_dot * t;
        // Integral of (V sin psi + V_w, V cos psi).
        let x = radius * (1.0 - psi.cos()) + vw * t;
        let y = radius * psi.sin();
        t_s.push(t);
        states.push(State {
            v_mps,
            psi_rad: psi,
            gamma_rad: 0.0,
            h_m,
            x_m: x,
            y_m: y,
        });
    }
    let u = Control {
        mu_rad,
        cl,
        thrust_n: drag,
    };
    let drag_j = drag * v_mps * tf;
    Plan {
        tf_s: tf,
        t_s,
        states,
        controls: vec![u; m],
        energy: EnergyTotals {
            sun_j: 0.0,
            thrust_j: drag_j,
            wind_j: 0.0,
            drag_j,
        },
        avg_net_power_w: -drag * v_mps,
        no_wind_power_w: Some(-drag * v_mps),
        turn_sign: mu_rad.signum(),
        wind: model.wind,
        i1_w: 0.0,
        soc: f64::NAN,
        solve_ms: 0.0,
        iterations: 0,
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::physics::dynamics::{Aircraft, FlightModel};
    use crate::physics::wind::{WindField, WindProfile};

    fn circle() -> Plan {
        let model = FlightModel::new(Aircraft::paper(), WindField::new(WindProfile::PAPER));
        steady_circle(&model, 12.0, 20.0, 0.4, 40)
    }

    #[test]
    fn a_calm_cycle_moves_to_the_height_flown_but_never_below_its_clearance() {
        let mut high = circle();
        for s in &mut high.states {
            s.h_m += 168.0;
        }
        let moved = high.moved_to_height(40.0, 2.5, 2.16);
        assert!((moved.mean_height_m() - 40.0).abs() < 1e-9);
        // Only the heights change: the same cycle otherwise.
        for (a, b) in moved.states.iter().zip(&high.states) {
            assert!((a.h_m - b.h_m + 148.0).abs() < 1e-9, "{} {}", a.h_m, b.h_m);
            assert_eq!((a.v_mps, a.psi_rad, a.x_m), (b.v_mps, b.psi_rad, b.x_m));
        }
        assert_eq!(moved.avg_net_power_w, high.avg_net_power_w);
        // Asked to go lower than the clearance allows: it stops there.
        let low = high.moved_to_height(1.0, 2.5, 2.16);
        assert!(
            (low.min_height_m() - 4.66).abs() < 1e-9,
            "{}",
            low.min_height_m()
        );
        // A non-finite reference leaves it as it is.
        let same = high.moved_to_height(f64::NAN, 2.5, 2.16);
        assert_eq!(same.mean_height_m(), high.mean_height_m());
    }

    #[test]
    fn steady_circle_satisfies_eq7_at_equilibrium() {
        let model = FlightModel::new(Aircraft::paper(), WindField::new(WindProfile::PAPER));
        let p = circle();
        assert!(p.is_valid());
        let (x, u) = p.sample(1.234);
        let r = model.rates(&x, &u);
        assert!(r.v_mps.abs() < 1e-9 && r.gamma_rad.abs() < 1e-9, "{r:?}");
        assert!((r.psi_rad - std::f64::consts::TAU / p.tf_s).abs() < 1e-9);
    }

    #[test]
    fn heading_phase_inverts_sample() {
        let p = circle();
        for t in [0.3, 2.0, p.tf_s * 0.77] {
            let (x, _) = p.sample(t);
            let back = p.phase_from_heading(wrap_pi(x.psi_rad), Some(t)).unwrap();
            assert!((back - t).abs() < 1e-6, "{t} -> {back}");
        }
    }
}
